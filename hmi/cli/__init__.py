"""The ``hmi`` command: one subcommand per job, one module per family of jobs. Each family
adds its parsers and maps each job to a handler that checks its arguments and outputs,
calls one function of the composition root (``hmi.app``) or a stage with typed arguments,
and returns the lines to print. Errors print as one line that says what to do."""

from __future__ import annotations

import argparse
import sys

from rich.console import Console

from hmi import __version__
from hmi.cli import calibrate, fusion, gait, live, profiles, recognition, streams, ui
from hmi.errors import HmiError, SessionCut

DESCRIPTION = """\
wisp-hmi turns small body movements, measured by WISP inertial sensors, into keyboard and
mouse input. Each job below has its own help: hmi JOB --help."""

FAMILIES = (live, streams, calibrate, fusion, gait, recognition, profiles, ui)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hmi", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"wisp-hmi {__version__}")
    sub = parser.add_subparsers(dest="job", metavar="JOB", required=True)
    for family in FAMILIES:
        family.add_parsers(sub)
    return parser


def _handlers() -> dict:
    return {job: handler for family in FAMILIES for job, handler in family.JOBS.items()}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train"]:  # everything after 'train' belongs to the training package
        return recognition.run_train(argv[1:])
    args = build_parser().parse_args(argv)
    console = Console(soft_wrap=True)
    try:
        result = _handlers()[args.job](args, console)
    except SessionCut as exc:  # what was kept first, then why it stopped
        for line in exc.kept:
            console.print(line, highlight=False, markup=False)
        print(f"hmi {args.job}: {exc}", file=sys.stderr)
        return 130 if exc.interrupted else 2
    except HmiError as exc:
        print(f"hmi {args.job}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if isinstance(result, int):
        return result
    for line in result or ():
        console.print(line, highlight=False, markup=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
