"""The ``hmi`` command: one subcommand per job. Errors print as one line that says what to do."""

from __future__ import annotations

import argparse
import sys

from rich.console import Console

from hmi import __version__
from hmi.errors import HmiError
from hmi.io.protocol import MAX_WISPS

DESCRIPTION = """\
wisp-hmi turns small body movements, measured by WISP inertial sensors, into keyboard and
mouse input. Each job below has its own help: hmi JOB --help."""


def _fraction(text: str) -> float:
    value = float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError("give a fraction from 0 up to (not including) 1, e.g. 0.02")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("give a positive number of seconds")
    return value


def _wisps(text: str) -> int:
    value = int(text)
    if not 1 <= value <= MAX_WISPS:
        raise argparse.ArgumentTypeError(f"give 1 to {MAX_WISPS} (3 radio channels x 5 slots)")
    return value


def _add_sim_options(p: argparse.ArgumentParser, default_wisps: int) -> None:
    p.add_argument("--wisps", type=_wisps, default=default_wisps, metavar="N",
                   help=f"how many simulated WISPs (1-{MAX_WISPS}; default {default_wisps})")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of every random draw; the same seed gives the same bytes (default 1)")
    p.add_argument("--loss", type=_fraction, default=0.0, metavar="P",
                   help="fraction of radio packets lost, e.g. 0.02 (default 0)")
    p.add_argument("--corrupt", type=_fraction, default=0.0, metavar="P",
                   help="fraction of USB bytes corrupted, e.g. 0.01 (default 0)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hmi", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"wisp-hmi {__version__}")
    sub = parser.add_subparsers(dest="job", metavar="JOB", required=True)

    p = sub.add_parser("monitor", help="watch simulated WISPs stream through the real reader",
                       description="Starts a simulated base station with WISPs on a "
                       "pseudo-terminal, reads it with the same reader a real port uses, and "
                       "shows every sensor's packet rate, counts and losses live.")
    _add_sim_options(p, default_wisps=MAX_WISPS)
    p.add_argument("--seconds", type=_positive, default=None,
                   help="stop after this long (default: run until Ctrl-C)")
    p.add_argument("--record", metavar="LOG", default=None,
                   help="also record everything received to this log file")

    p = sub.add_parser("simulate", help="a simulated base station: a port to open, or a capture file",
                       description="Without --out: creates a pseudo-terminal that behaves like "
                       "the base station's USB port, prints its path and streams in real time "
                       "once a reader opens it. With --out: writes a byte capture of --seconds "
                       "(as fast as possible) and the ground truth beside it "
                       "(FILE.truth.csv, FILE.truth.json).")
    _add_sim_options(p, default_wisps=MAX_WISPS)
    p.add_argument("--seconds", type=_positive, default=None,
                   help="how long (default: until Ctrl-C; 60 with --out)")
    p.add_argument("--out", metavar="FILE", default=None, help="write a byte capture instead")
    p.add_argument("--link", metavar="PATH", default=None,
                   help="also make PATH a symlink to the port (stays the same across restarts)")

    p = sub.add_parser("record", help="record everything a base station sends to a log",
                       description="Reads the base station and writes every sample, gap and "
                       "counter to a log (docs/recording-log.md). A crash loses at most the "
                       "last half second. Ctrl-C stops and closes the log.")
    p.add_argument("--source", "--port", dest="source", required=True, metavar="URL",
                   help="the base station: /dev/ttyUSB0, COM3, a pyserial URL, "
                   "replay:FILE or sim:")
    p.add_argument("--out", metavar="LOG", default=None,
                   help="log file (default: a new file in the user's recordings folder)")
    p.add_argument("--user", default="default", help="whose recordings folder (default 'default')")
    p.add_argument("--seconds", type=_positive, default=None, help="stop after this long")
    p.add_argument("--force", action="store_true", help="replace LOG if it exists")

    p = sub.add_parser("replay", help="play a log or a byte capture back through the pipeline",
                       description="Plays a recording back through the same decoding and view "
                       "as a live port, in real time or (--fast) as fast as possible.")
    p.add_argument("file", metavar="FILE", help="a log from `hmi record` or a byte capture")
    p.add_argument("--fast", action="store_true", help="as fast as possible, not in real time")

    p = sub.add_parser("export", help="a log or byte capture as CSV for spreadsheets",
                       description="Writes one row per sample: t_s (seconds, sensor clock), "
                       "sensor, then the raw counts acc_x..mag_z.")
    p.add_argument("file", metavar="IN", help="a log or a byte capture")
    p.add_argument("--csv", required=True, metavar="OUT", help="CSV file to write")
    p.add_argument("--cal", action="append", default=[], metavar="CAL.json",
                   help="add calibrated columns (acc_*_mps2, gyro_*_dps, mag_*_norm) for the "
                   "sensor this file calibrates; repeat for more sensors")

    sub.add_parser("ports", help="list the serial ports of this computer",
                   description="Lists serial ports, to find the base station's.")

    from hmi import cli_calibrate, cli_fusion, cli_live, cli_profiles, cli_recognition

    cli_live.add_parsers(sub, _add_sim_options)
    cli_calibrate.add_parsers(sub)
    cli_fusion.add_parsers(sub)
    cli_recognition.add_parsers(sub)
    cli_recognition.add_recording_parser(sub)
    cli_profiles.add_parsers(sub)

    p = sub.add_parser("paths", help="where each user's data is kept",
                       description="Prints the data folders of a user (set WISP_HMI_HOME to "
                       "move them all).")
    p.add_argument("--user", default="default")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train"]:  # everything after 'train' belongs to the training package
        from hmi.cli_recognition import run_train

        return run_train(argv[1:])
    args = build_parser().parse_args(argv)
    console = Console(soft_wrap=True)
    try:
        return _dispatch(args, console)
    except HmiError as exc:
        print(f"hmi {args.job}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _dispatch(args, console: Console) -> int:
    from hmi import app
    from hmi.simulator.system import SimulationSettings

    if args.job in ("run", "demo"):
        from hmi.cli_live import dispatch

        return dispatch(args, console)
    if args.job == "monitor":
        app.run_monitor(seconds=args.seconds, n_wisps=args.wisps, seed=args.seed,
                     packet_loss=args.loss, byte_error_rate=args.corrupt,
                     record_path=args.record, console=console)
    if args.job == "simulate":
        settings = SimulationSettings(n_wisps=args.wisps, seed=args.seed,
                                      packet_loss=args.loss, byte_error_rate=args.corrupt)
        if args.out:
            app.run_simulate_capture(out=args.out, seconds=args.seconds or 60.0,
                                     settings=settings, console=console)
        else:
            app.run_simulate_port(settings=settings, seconds=args.seconds, link=args.link,
                                  console=console)
    elif args.job == "record":
        app.run_record(url=args.source, out=args.out, user=args.user, seconds=args.seconds,
                       force=args.force, console=console)
    elif args.job == "replay":
        app.run_replay(path=args.file, fast=args.fast, console=console)
    elif args.job == "export":
        app.run_export(path=args.file, csv_path=args.csv, console=console, cal_paths=args.cal)
    elif args.job == "ports":
        from serial.tools import list_ports

        ports = list(list_ports.comports())
        if not ports:
            console.print("no serial ports found: plug in the base station (or run "
                          "`hmi simulate` for a simulated one)")
        for port in ports:
            console.print(f"{port.device}\t{port.description}", highlight=False)
    elif args.job in ("calibrate", "rig"):
        from hmi.cli_calibrate import dispatch

        for line in dispatch(args, console):
            console.print(line, highlight=False, markup=False)
    elif args.job == "profile":
        from hmi.cli_profiles import dispatch

        for line in dispatch(args):
            console.print(line, highlight=False, markup=False)
    elif args.job in ("evaluate", "recognize", "record-gestures"):
        from hmi.cli_recognition import dispatch

        for line in dispatch(args, console):
            console.print(line, highlight=False, markup=False)
    elif args.job in ("fuse", "rom"):
        from hmi.cli_fusion import dispatch

        for line in dispatch(args, console):
            console.print(line, highlight=False, markup=False)
    elif args.job == "paths":
        from hmi.paths import KINDS, user_paths

        paths = user_paths(args.user)
        console.print(f"data home: {paths.root}", highlight=False)
        for kind in KINDS:
            console.print(f"{kind}: {paths.folder / kind}", highlight=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
