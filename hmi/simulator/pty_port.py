"""A pseudo-terminal that looks like the base station's USB serial port.

The simulator writes to the master side; a reader opens the slave side (a /dev/pts/N path,
or a stable symlink to it, as udev's /dev/serial/by-id/ links are) exactly as it would open
/dev/ttyUSB0. Closing the master makes the slave vanish, the way unplugging a USB adapter
does; re-creating it points the symlink at a new pseudo-terminal.
"""

from __future__ import annotations

import os
import select
import threading
import tty

from hmi.errors import SimulationError

_SETTLE_S = 0.05  # pyserial flushes the input buffer right after it opens the port


class PseudoTerminalPort:
    """One simulated COM port. ``device`` is the current /dev/pts path, ``path`` what a
    reader should open (the symlink when one was asked for)."""

    def __init__(self, link_path: str | None = None):
        self.link_path = link_path
        self._master: int | None = None
        self.device: str | None = None

    @property
    def path(self) -> str:
        if self.link_path:
            return self.link_path
        if self.device is None:
            raise SimulationError("the simulated port is not open")
        return self.device

    def open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        self.device = os.ttyname(slave)
        os.close(slave)
        os.set_blocking(master, False)
        self._master = master
        if self.link_path:
            tmp = f"{self.link_path}.{os.getpid()}.tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.device, tmp)
            os.replace(tmp, self.link_path)

    def close(self) -> None:
        """Unplug: the slave side disappears and a reader's next read fails."""
        if self._master is not None:
            os.close(self._master)
            self._master = None

    def remove_link(self) -> None:
        if self.link_path and os.path.lexists(self.link_path):
            os.unlink(self.link_path)

    def reader_attached(self) -> bool:
        """True once some process holds the slave side open (the master stops reporting HUP)."""
        if self._master is None:
            return False
        poller = select.poll()
        poller.register(self._master, select.POLLHUP)
        return not any(ev & select.POLLHUP for _, ev in poller.poll(0))

    def wait_for_reader(self, stop: threading.Event, check_every_s: float = 0.01) -> bool:
        """Block until a reader opened the port (then a short settle), or stop is set."""
        while not stop.is_set():
            if self.reader_attached():
                return not stop.wait(_SETTLE_S)
            stop.wait(check_every_s)
        return False

    def write(self, data: bytes, max_wait_s: float = 0.2) -> int:
        """Write data, waiting up to max_wait_s for room; returns the bytes written. What does
        not fit is dropped, as a USB device drops what a host does not read."""
        if self._master is None:
            return 0
        view = memoryview(data)
        written = 0
        while written < len(data):
            try:
                written += os.write(self._master, view[written:])
            except BlockingIOError:
                if not self.reader_attached():
                    break
                if not select.select([], [self._master], [], max_wait_s)[1]:
                    break
            except OSError:
                break
        return written

    def drain_input(self) -> None:
        """Discard anything a reader wrote towards the base station."""
        try:
            while select.select([self._master], [], [], 0)[0]:
                if not os.read(self._master, 4096):
                    break
        except OSError:
            pass

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
        self.remove_link()
