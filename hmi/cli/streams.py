"""The stream jobs: ``monitor``, ``simulate``, ``record``, ``replay``, ``export``, ``ports``
and ``paths``."""

from __future__ import annotations

from hmi.cli.args import add_sim_options, positive_seconds, sensor_id
from hmi.files import check_output
from hmi.io.protocol import MAX_WISPS


def add_parsers(sub) -> None:
    p = sub.add_parser("monitor", help="watch simulated WISPs stream through the real reader",
                       description="Starts a simulated base station with WISPs on a "
                       "pseudo-terminal, reads it with the same reader a real port uses, and "
                       "shows every sensor's packet rate, counts and losses live.")
    add_sim_options(p, default_wisps=MAX_WISPS)
    p.add_argument("--seconds", type=positive_seconds, default=None,
                   help="stop after this long (default: run until Ctrl-C)")
    p.add_argument("--record", metavar="LOG", default=None,
                   help="also record everything received to this log file")

    p = sub.add_parser("simulate", help="a simulated base station: a port to open, or a capture file",
                       description="Without --out: creates a pseudo-terminal that behaves like "
                       "the base station's USB port, prints its path and streams in real time "
                       "once a reader opens it. With --out: writes a byte capture of --seconds "
                       "(as fast as possible) and the ground truth beside it "
                       "(FILE.truth.csv, FILE.truth.json).")
    add_sim_options(p, default_wisps=MAX_WISPS)
    p.add_argument("--seconds", type=positive_seconds, default=None,
                   help="how long (default: until Ctrl-C; 60 with --out)")
    p.add_argument("--out", metavar="FILE", default=None, help="write a byte capture instead")
    p.add_argument("--force", action="store_true", help="with --out: replace existing files")
    p.add_argument("--link", metavar="PATH", default=None,
                   help="also make PATH a symlink to the port (stays the same across restarts)")
    p.add_argument("--device", choices=("dualshock4-usb", "dualshock4-bt", "dualsense-usb",
                                        "dualsense-bt", "joycon-l", "joycon-r",
                                        "procontroller-usb", "procontroller-bt"), default=None,
                   help="with --out: a simulated game controller instead, as a text HID capture "
                   "(--corrupt: the share of Bluetooth reports damaged after their CRC)")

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
    p.add_argument("--seconds", type=positive_seconds, default=None, help="stop after this long")
    p.add_argument("--force", action="store_true", help="replace LOG if it exists")

    p = sub.add_parser("replay", help="play a log or a byte capture back through the pipeline",
                       description="Plays a recording back through the same decoding and view "
                       "as a live port, in real time or (--fast) as fast as possible.")
    p.add_argument("file", metavar="FILE", help="a log from `hmi record` or a byte capture")
    p.add_argument("--fast", action="store_true", help="as fast as possible, not in real time")

    p = sub.add_parser("export", help="a log or byte capture as CSV for spreadsheets",
                       description="Writes one row per sample: t_s (seconds, sensor clock), "
                       "sensor, then the raw counts acc_x..mag_z. A text HID capture of a "
                       "game controller (first line '# device=KIND', docs/sensors.md) gives its "
                       "raw counts and its factory-calibrated columns.")
    p.add_argument("file", metavar="IN", help="a log, a byte capture or a text HID capture")
    p.add_argument("--csv", required=True, metavar="OUT", help="CSV file to write")
    p.add_argument("--cal", action="append", default=[], metavar="CAL.json",
                   help="add calibrated columns (acc_*_mps2, gyro_*_dps, mag_*_norm) for the "
                   "sensor this file calibrates; repeat for more sensors")
    p.add_argument("--sensor", type=sensor_id, action="append", default=[], metavar="ID",
                   help="only this sensor's rows; repeat for more (default: every sensor)")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")

    for name in ("devices", "ports"):
        p = sub.add_parser(name, help="what is plugged in and usable: serial ports and "
                           "controllers" + (" (the same as hmi devices)" if name == "ports" else ""),
                           description="Lists the serial ports (a WISP base station) and the "
                           "known game controllers among the HID devices, with what each offers, "
                           "and what to do when one is there but cannot be opened.")
        p.add_argument("--json", action="store_true", help="a JSON list, for scripts")

    p = sub.add_parser("paths", help="where each user's data is kept",
                       description="Prints the data folders of a user (set WISP_HMI_HOME to "
                       "move them all).")
    p.add_argument("--user", default="default")


def monitor(args, console) -> None:
    from hmi.app.simulated import run_monitor

    run_monitor(seconds=args.seconds, n_wisps=args.wisps, seed=args.seed,
                packet_loss=args.loss, byte_error_rate=args.corrupt,
                record_path=args.record, console=console)


def simulate(args, console):
    from hmi.app.simulated import run_simulate_capture, run_simulate_port
    from hmi.simulator.system import SimulationSettings

    if args.device:
        return simulate_controller(args)
    settings = SimulationSettings(n_wisps=args.wisps, seed=args.seed,
                                  packet_loss=args.loss, byte_error_rate=args.corrupt)
    if args.out:
        for path in (args.out, args.out + ".truth.csv", args.out + ".truth.json"):
            check_output(path, force=args.force)
        run_simulate_capture(out=args.out, seconds=args.seconds or 60.0, settings=settings,
                             console=console)
    else:
        run_simulate_port(settings=settings, seconds=args.seconds, link=args.link,
                          console=console)


def simulate_controller(args) -> list[str]:
    """``hmi simulate --device KIND --out CAPTURE``: a simulated controller's text HID capture
    and its truth (CAPTURE.truth.csv)."""
    from hmi.errors import HmiError
    from hmi.files import atomic_write
    from hmi.simulator.controller import simulated_capture

    if not args.out:
        raise HmiError("--device writes a capture: give --out CAPTURE.txt")
    truth_path = args.out + ".truth.csv"
    for path in (args.out, truth_path):
        check_output(path, force=args.force)
    lines, (t, gyro, acc) = simulated_capture(args.device, args.seconds or 60.0, args.seed,
                                              corrupt=args.corrupt)
    atomic_write(args.out, (line + "\n" for line in lines))
    atomic_write(truth_path, ["t_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,acc_x_mps2,acc_y_mps2,acc_z_mps2\n",
                              *(f"{t[i]:.6f}," + ",".join(f"{v:.5f}" for v in (*gyro[i], *acc[i]))
                                + "\n" for i in range(len(t)))])
    return [f"wrote {len(lines) - 2} {args.device} reports (simulated) to {args.out}, the truth "
            f"to {truth_path}; hmi export {args.out} --csv OUT.csv decodes them"]


def record(args, console) -> None:
    from hmi.app.streaming import run_record

    run_record(url=args.source, out=args.out, user=args.user, seconds=args.seconds,
               force=args.force, console=console)


def replay(args, console) -> None:
    from hmi.app.streaming import run_replay

    run_replay(path=args.file, fast=args.fast, console=console)


def export(args, console):
    from hmi.app.streaming import run_export
    from hmi.io.hid_capture import is_capture

    check_output(args.csv, force=args.force, inputs=[args.file, *args.cal])
    if is_capture(args.file):
        return export_hid_capture(args)
    run_export(path=args.file, csv_path=args.csv, console=console, cal_paths=args.cal,
               sensors=args.sensor)


def export_hid_capture(args) -> list[str]:
    """A text HID capture (a controller's reports) as CSV on the device's clock."""
    import numpy as np

    from hmi.errors import HmiError
    from hmi.files import atomic_write
    from hmi.io.hid_capture import csv_lines, read_capture

    if args.cal or args.sensor:
        raise HmiError("a controller capture carries its own factory calibration and one "
                       "device: leave out --cal and --sensor")
    cap = read_capture(args.file)
    atomic_write(args.csv, csv_lines(cap))
    rate = 1.0 / float(np.median(np.diff(cap.t_s))) if len(cap.t_s) > 1 else float("nan")
    notes = [f"{cap.kind}: {len(cap.t_s)} reports over {cap.t_s[-1]:.2f} s on the device's "
             f"clock ({rate:.0f} Hz); {cap.calibration.source}"]
    if cap.crc_failures:
        notes.append(f"{cap.crc_failures} Bluetooth reports failed their CRC and were dropped")
    if cap.other_reports:
        notes.append(f"{cap.other_reports} reports of another id were skipped (a Bluetooth "
                     "controller sends reduced reports until it is switched to full ones)")
    return notes + [f"wrote {len(cap.t_s)} rows to {args.csv}"]


def devices(args, _console) -> list[str]:
    import json

    from hmi.errors import SourceError
    from hmi.io.devices import as_dicts, hid_devices, serial_devices

    found, notes = serial_devices(), []
    try:
        found += hid_devices()
    except SourceError as exc:
        notes.append(f"HID devices not listed: {exc}")
    if args.json:
        return [json.dumps(as_dicts(found), indent=1)]
    if not found:
        return notes + ["nothing found: plug in the base station or a controller (or run "
                        "`hmi simulate` for a simulated base station)"]
    return notes + [d.line() for d in found]


def paths(args, _console) -> list[str]:
    from hmi.app.data_home import KINDS, user_paths

    where = user_paths(args.user)
    return [f"data home: {where.root}", *(f"{kind}: {where.folder / kind}" for kind in KINDS)]


JOBS = {"monitor": monitor, "simulate": simulate, "record": record, "replay": replay,
        "export": export, "devices": devices, "ports": devices, "paths": paths}
