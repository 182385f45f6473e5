"""The ``hmi fuse`` and ``hmi rom`` jobs of the command line."""

from __future__ import annotations

from hmi.cli.args import add_sensor_option, sample_rate
from hmi.fusion.sites import BodySite

SITES = tuple(s.label for s in BodySite)


def add_parsers(sub) -> None:
    p = sub.add_parser("fuse", help="orientation, angles and rates for a recording",
                       description="Fuses a recording (calibrated columns, or raw counts with "
                       "--cal) into q_w,q_x,q_y,q_z (sensor to earth, North-West-Up), angles "
                       "from the neutral pose (the first still second) and rates, one row per "
                       "input row. Looks ahead (forward and backward) unless --live.")
    p.add_argument("input", metavar="IN.csv")
    p.add_argument("--out", required=True, metavar="OUT.csv")
    p.add_argument("--cal", default=None, metavar="CAL.json", help="calibrate raw counts first")
    add_sensor_option(p)
    p.add_argument("--force", action="store_true", help="replace OUT.csv if it exists")
    p.add_argument("--rate", type=sample_rate, default=None, metavar="HZ",
                   help="sample rate (default: from t_s)")
    p.add_argument("--no-mag", action="store_true", help="ignore the magnetometer (heading drifts)")
    p.add_argument("--live", action="store_true",
                   help="the causal filter hmi run uses (default: look ahead, more accurate)")
    p.add_argument("--site", choices=SITES, default="sensor",
                   help="name the angles for this body site (the sensor's axes on the segment's)")

    p = sub.add_parser("rom", help="a guided range-of-motion session",
                       description="Guides a range-of-motion recording: hold neutral, one "
                       "alignment move, then each axis as far as is comfortable, both ways, "
                       "three times. Reports the range per axis and stores it (with a plot) "
                       "in the user's rom folder.")
    p.add_argument("--source", metavar="URL", help="the base station (or replay:FILE)")
    add_sensor_option(p, required=True)
    p.add_argument("--site", choices=SITES[1:], default="head")
    p.add_argument("--cal", metavar="CAL.json", help="the sensor's calibration")
    p.add_argument("--user", default="default")
    p.add_argument("--simulate", action="store_true",
                   help="a simulated user with a WISP strapped on at a random angle")
    p.add_argument("--fast", action="store_true", help="with --simulate: not in real time")
    p.add_argument("--seed", type=int, default=1)


def fuse(args, _console) -> list[str]:
    from hmi.files import check_output
    from hmi.fusion.fuse_job import fuse_csv

    check_output(args.out, force=args.force, inputs=[args.input, args.cal])
    return fuse_csv(args.input, args.out, cal_path=args.cal, sensor=args.sensor,
                    rate_hz=args.rate, use_mag=not args.no_mag, site=args.site, live=args.live)


def rom(args, console) -> list[str]:
    from hmi.app.guided import rom_source_and_calibration, run_rom

    source, calibration = rom_source_and_calibration(
        site_name=args.site, sensor=args.sensor, seed=args.seed, simulate=args.simulate,
        source_url=args.source, cal_path=args.cal, realtime=not args.fast)
    return run_rom(source=source, sensor=args.sensor, site_name=args.site,
                   calibration=calibration, user=args.user, console=console)


JOBS = {"fuse": fuse, "rom": rom}
