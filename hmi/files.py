"""Output files, for every command: checked before any work, written whole or not at all,
never over an existing file unless the user asked (``--force``), never over one of the
command's own inputs.

A command calls :func:`check_output` for each output right after parsing, before it reads
or computes anything, and writes with :func:`atomic_write`. Files a command exists to
update in place (a calibration file that the procedures extend step by step, a profile that
``profile set`` edits) go through
:func:`replace_keeping_previous`, which keeps the previous version beside it as
``NAME.bak``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable

from hmi.errors import OutputFileError


def same_file(a: str, b: str) -> bool:
    """True when the two paths name one file (links and relative paths resolved)."""
    if os.path.exists(a) and os.path.exists(b):
        return os.path.samefile(a, b)
    return os.path.realpath(a) == os.path.realpath(b)


def check_output(path: str, *, force: bool = False, inputs: Iterable[str] = (),
                 folder: bool = False) -> str:
    """Refuse an output that cannot or must not be written; return it unchanged.

    Raises :class:`OutputFileError` (one line that says what to do) when ``path`` is one of
    ``inputs`` (with or without ``force``), when it exists and ``force`` is not set, when
    its folder does not exist (it is not created), or when it is a folder (``folder=False``)
    or a file (``folder=True``)."""
    for given in inputs:
        if given and same_file(path, given):
            raise OutputFileError(f"{path} is also an input of this command: write the "
                                  "output to another file")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise OutputFileError(f"no folder {parent} for {path}: create it first, or choose "
                              "another output")
    if folder:
        if os.path.exists(path) and not os.path.isdir(path):
            raise OutputFileError(f"{path} is a file, not a folder: choose a folder for the output")
        return path
    if os.path.isdir(path):
        raise OutputFileError(f"{path} is a folder: give a file name for the output")
    if os.path.lexists(path) and not force:
        raise OutputFileError(f"{path} exists already: choose another name, or add --force "
                              "to replace it")
    return path


def atomic_write(path: str, chunks: Iterable[str | bytes], *, binary: bool = False) -> None:
    """Write chunks to path: afterwards path is the old file or the complete new one."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".part", dir=folder)
    except OSError as exc:
        raise OutputFileError(f"cannot write in {folder} ({exc.strerror}): choose a folder you "
                              "can write to") from None
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as f:
            for chunk in chunks:
                f.write(chunk)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a finished file reads like any other
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def backup_path(path: str) -> str:
    """Where :func:`replace_keeping_previous` keeps the version it replaced."""
    return path + ".bak"


def replace_keeping_previous(path: str, chunks: Iterable[str | bytes], *,
                             binary: bool = False) -> str | None:
    """Update a file in place: the previous version (if any) is copied to ``PATH.bak``
    first, then the new one replaces it atomically. Returns the backup's path, or None
    when there was nothing to keep."""
    kept = None
    if os.path.isfile(path):
        kept = backup_path(path)
        with open(path, "rb") as old:
            atomic_write(kept, [old.read()], binary=True)
        shutil.copymode(path, kept)
    atomic_write(path, chunks, binary=binary)
    return kept
