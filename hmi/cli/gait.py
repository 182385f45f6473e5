"""The ``hmi gait`` and ``hmi gait-history`` jobs of the command line."""

from __future__ import annotations

from hmi.cli.args import add_sensor_option

RIGHT_AXES = ("x", "-x", "y", "-y", "z", "-z")


def add_parsers(sub) -> None:
    p = sub.add_parser(
        "gait", help="strides and gait events from a foot or shank sensor",
        description="Finds each stride (initial contact to the next of the same foot) and its "
        "terminal contact in a recording of one foot or shank sensor (calibrated columns, or "
        "raw counts with --cal), at any sample rate; writes one row per stride (ic_s, tc_s, "
        "stride_time_s, stance_time_s, swing_time_s) and prints cadence. --simulate walks a "
        "simulated user with a WISP on the site instead (docs/gait.md).")
    p.add_argument("input", metavar="REC.csv", nargs="?",
                   help="the recording, or a controller's text HID capture (not with --simulate)")
    p.add_argument("--out", required=True, metavar="STRIDES.csv")
    p.add_argument("--site", choices=("foot", "shank"), default="foot")
    p.add_argument("--cal", default=None, metavar="CAL.json", help="calibrate raw counts first")
    add_sensor_option(p)
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="the sagittal rate with the events marked")
    p.add_argument("--right-axis", choices=RIGHT_AXES, default=None,
                   help="the sensor axis that points to the walker's right (default: found "
                   "from the walk)")
    p.add_argument("--user", default=None, help="store the session with this user's data")
    p.add_argument("--simulate", action="store_true",
                   help="a simulated walk (30 strides) with a WISP on the site")
    p.add_argument("--seed", type=int, default=1, help="with --simulate")
    p.add_argument("--force", action="store_true", help="replace STRIDES.csv / FILE.png")

    p = sub.add_parser("gait-history", help="a user's gait sessions compared over days",
                       description="Lists the gait sessions stored for a user (hmi gait "
                       "--user) with cadence and stride time, and plots them.")
    p.add_argument("--user", required=True)
    p.add_argument("--site", choices=("foot", "shank"), default=None)
    p.add_argument("--plot", default=None, metavar="FILE.png")
    p.add_argument("--force", action="store_true", help="replace FILE.png")


def gait(args, _console) -> list[str]:
    from hmi.app.data_home import user_paths
    from hmi.app.gait import run_gait, simulated_walk
    from hmi.errors import HmiError
    from hmi.files import check_output

    if args.simulate == (args.input is not None):
        raise HmiError("give either a recording (REC.csv) or --simulate")
    if args.user:
        user_paths(args.user)  # a bad user name is refused before any work
    inputs = [args.input, args.cal]
    check_output(args.out, force=args.force, inputs=inputs)
    if args.plot:
        check_output(args.plot, force=args.force, inputs=inputs + [args.out])
    if args.simulate:
        from hmi.gait.scoring import score

        block, walker = simulated_walk(args.seed, args.site)
        lines, events = run_gait(t_s=block.t_s, gyro_dps=block.gyro_dps, site=args.site,
                                 out=args.out, plot_path=args.plot, user=args.user,
                                 right_axis=args.right_axis,
                                 source=f"simulated walk, seed {args.seed}")
        return lines + ["simulated, against the simulator's events: "
                        + score(events, walker.ic_s, walker.tc_s).line()]
    import numpy as np

    from hmi.fusion.fuse_job import load_calibrated

    t_s, _acc, gyro, _mag, _ = load_calibrated(args.input, args.cal, args.sensor)
    rate = 1.0 / float(np.median(np.diff(t_s)))
    note = (f"{rate:.0f} Hz: events are found to about a sample ({1e3 / rate:.0f} ms) and "
            "refined between samples; docs/gait.md gives the errors measured at 40 Hz"
            if rate < 100 else None)
    lines, _ = run_gait(t_s=t_s, gyro_dps=gyro, site=args.site, out=args.out,
                        plot_path=args.plot, user=args.user, right_axis=args.right_axis,
                        source=args.input, rate_note=note)
    return lines


def gait_history(args, _console) -> list[str]:
    from hmi.app.gait import run_history
    from hmi.files import check_output

    if args.plot:
        check_output(args.plot, force=args.force, inputs=[])
    return run_history(user=args.user, site=args.site, plot_path=args.plot)


JOBS = {"gait": gait, "gait-history": gait_history}
