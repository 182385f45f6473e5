"""The ``hmi calibrate`` and ``hmi rig`` jobs of the command line."""

from __future__ import annotations

import argparse
import os

from hmi.calibration import GIMBAL_MOUNTING_NAMES
from hmi.cli.args import add_sensor_option, count_bits, local_gravity, positive_seconds
from hmi.errors import CalibrationError
from hmi.files import check_output

CALIBRATE_HELP = """\
Calibrate one WISP, step by step, into one JSON file (docs/calibration.md):
  hmi calibrate accel REC.csv --out CAL.json
  hmi calibrate gyro --cal CAL.json --run REC.csv ENC.csv [--run ...] --out CAL.json
  hmi calibrate mag REC.csv --cal CAL.json --out CAL.json
  hmi calibrate noise STILL.csv --cal CAL.json --out CAL.json   (optional: 20 min lying still)
  hmi calibrate apply --cal CAL.json IN.csv --out OUT.csv
  hmi calibrate report --cal CAL.json --accel REC.csv ... --out FOLDER
Recordings are CSV: t_s, then raw counts acc_x..mag_z (extra columns ignored; mag_* only where
the sensor has one); counts other than a WISP's 12-bit unsigned: --bits N [--signed]."""


def add_parsers(sub) -> None:
    cal = sub.add_parser("calibrate", help="calibrate a WISP's accelerometer, gyroscope, magnetometer",
                         description=CALIBRATE_HELP,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    steps = cal.add_subparsers(dest="step", metavar="STEP", required=True)

    def common(p, out_help="calibration file to write (other sections in it are kept)"):
        p.add_argument("--out", required=True, metavar="CAL.json", help=out_help)
        add_sensor_option(p)
        p.add_argument("--force", action="store_true",
                       help="replace an existing --out that is not the --cal file being extended")
        p.add_argument("--keep-worse", action="store_true",
                       help="store the new fit even when the stored one is better or made another way")
        p.add_argument("--accept-poor-fit", action="store_true",
                       help="store a fit past its quality limit (docs/calibration.md)")

    def widths(p):
        p.add_argument("--bits", type=count_bits, default=None, metavar="N",
                       help="the raw counts are N bits wide (default: a WISP's 12, or what the "
                       "--cal file says); stored in the calibration file")
        p.add_argument("--signed", action="store_true",
                       help="the counts are signed (most MEMS chips), not unsigned about mid-scale")

    p = steps.add_parser("accel", help="from still poses in one recording",
                         description="Finds the still poses in one continuous recording "
                         "(hold each of 18 orientations still for 3-5 s), checks their "
                         "number and spread, and fits the accelerometer so that |a| = g.")
    p.add_argument("recording", metavar="REC.csv")
    common(p)
    p.add_argument("--model", choices=("9", "8"), default="9",
                   help="9: bias, scale, non-orthogonality (default); 8: the paper's model")
    p.add_argument("--gravity", type=local_gravity, default=9.81, metavar="MPS2",
                   help="local gravity in m/s^2 (default 9.81, the paper's)")
    p.add_argument("--cal", default=None, metavar="CAL.json", help="start from this file")
    widths(p)

    p = steps.add_parser("gyro", help="against pendulum runs, or from still poses",
                         description="Fits the gyroscope's 3x3 matrix (misalignment, "
                         "non-orthogonality, units) against the pendulum's encoder, using the "
                         "accelerometer calibration in --cal. Each run must start with 3 s of "
                         "rest (the bias comes from it). Without a pendulum: --poses REC.csv.")
    p.add_argument("--cal", required=True, metavar="CAL.json",
                   help="file with the accelerometer calibration")
    p.add_argument("--run", nargs=2, action="append", default=[], metavar=("REC.csv", "ENC.csv"),
                   help="a pendulum run: the WISP recording and its encoder file (t_s,angle_deg)")
    p.add_argument("--poses", metavar="REC.csv", default=None,
                   help="equipment-free: a recording of still poses with moves between")
    common(p, "file to write (holds the accelerometer and the gyroscope)")
    widths(p)

    p = steps.add_parser("mag", help="the run-time procedure: rotate, each axis north and south",
                         description="Rotate the sensor until each axis has pointed to "
                         "magnetic north and south, then tumble it a while. Fits an ellipsoid "
                         "when the readings cover enough directions, else min/max.")
    p.add_argument("recording", metavar="REC.csv", nargs="?", default=None,
                   help="a recording of the rotation (or use --source to do it live)")
    p.add_argument("--source", metavar="URL", default=None,
                   help="live: read this base station (or sim:, replay:FILE) while the sensor "
                   "is rotated, with per-axis coverage shown; needs --sensor")
    p.add_argument("--seconds", type=positive_seconds, default=90.0,
                   help="live: stop after this long (default 90; Ctrl-C stops earlier)")
    p.add_argument("--cal", default=None, metavar="CAL.json", help="start from this file")
    p.add_argument("--method", choices=("ellipsoid", "minmax"), default="ellipsoid")
    p.add_argument("--align", metavar="POSES.csv", default=None,
                   help="turn the magnetometer's axes onto the accelerometer's using the "
                   "still poses of this recording (e.g. the accelerometer's)")
    common(p)

    p = steps.add_parser("noise", help="the sensor's noise, from a recording of it lying still",
                         description="Measures the gyroscope's and accelerometer's noise on a "
                         "recording of the sensor lying still (20 minutes or more give the "
                         "Allan deviation: bias instability and bias walk; shorter ones the "
                         "white noise only) and stores it with the live chain's settings that "
                         "follow from it (docs/fusion.md). hmi calibrate accel measures the "
                         "white noise on its poses already.")
    p.add_argument("recording", metavar="STILL.csv")
    p.add_argument("--cal", required=True, metavar="CAL.json",
                   help="file with the accelerometer (and gyroscope) calibration")
    common(p)

    p = steps.add_parser("apply", help="add calibrated columns to a recording",
                         description="Writes IN's columns plus acc_*_mps2, gyro_*_dps, "
                         "mag_*_norm. A recording that starts at rest takes its gyroscope bias "
                         "from that rest, and the bias is followed whenever the sensor is still.")
    p.add_argument("--cal", required=True, metavar="CAL.json")
    p.add_argument("input", metavar="IN.csv")
    p.add_argument("--out", required=True, metavar="OUT.csv")
    add_sensor_option(p)
    p.add_argument("--force", action="store_true", help="replace OUT.csv if it exists")

    p = steps.add_parser("report", help="a Table-1-style report with plots",
                         description="Measures a calibration the way the paper's Table 1 "
                         "does, and draws pose coverage, residuals, the pendulum alignment and "
                         "the magnetometer coverage.")
    p.add_argument("--cal", required=True, metavar="CAL.json")
    p.add_argument("--accel", metavar="REC.csv", help="still-pose recording")
    p.add_argument("--run", nargs=2, action="append", default=[], metavar=("REC.csv", "ENC.csv"))
    p.add_argument("--mag", metavar="REC.csv", help="run-time rotation recording")
    p.add_argument("--gimbal", nargs=3, action="append", default=[],
                   metavar=("MOUNTING", "REC.csv", "ENC.csv"),
                   help=f"motorised gimbal runs, mountings {', '.join(GIMBAL_MOUNTING_NAMES)}")
    add_sensor_option(p)
    p.add_argument("--out", required=True, metavar="FOLDER")
    p.add_argument("--force", action="store_true", help="replace a report already in FOLDER")

    rig = sub.add_parser("rig", help="simulated calibration rig runs as CSV files",
                         description="Runs one of the paper's calibration rigs with a simulated "
                         "WISP and writes OUT.csv (and OUT.enc.csv) with the truth beside.")
    rig.add_argument("rig", choices=("fixture", "pendulum", "hand", "gimbal", "still"))
    rig.add_argument("--seed", type=int, default=1)
    rig.add_argument("--sensor", type=int, default=1, help="which simulated WISP (default 1)")
    rig.add_argument("--orientation", type=int, default=0, choices=range(18), metavar="0-17",
                     help="pendulum: the gimbal's locked orientation")
    rig.add_argument("--mounting", choices=GIMBAL_MOUNTING_NAMES, default="z-up",
                     help="gimbal: which axis points up")
    rig.add_argument("--feedback", action="store_true",
                     help="hand: follow live coverage feedback (aim until within a degree)")
    rig.add_argument("--minutes", type=float, default=21.0,
                     help="still: how long the sensor lies still (default 21)")
    rig.add_argument("--out", required=True, metavar="PREFIX")
    rig.add_argument("--force", action="store_true", help="replace PREFIX.csv and the files beside it")


def rig(args, _console) -> list[str]:
    from hmi.simulator.rig_files import write_rig

    suffixes = [".csv", ".truth.csv", ".truth.json"] + ([".enc.csv"] if args.rig in ("pendulum", "gimbal") else [])
    for suffix in suffixes:
        check_output(args.out + suffix, force=args.force)

    if args.rig == "still" and not 0.05 <= args.minutes <= 240:
        raise CalibrationError("--minutes must be between 0.05 and 240")
    return write_rig(args.rig, seed=args.seed, sensor=args.sensor, out=args.out,
                     orientation=args.orientation, mounting=args.mounting,
                     feedback=args.feedback, minutes=args.minutes)


def counts_of(args):
    """--bits N [--signed] as a count format (None: as the calibration file says)."""
    from hmi.io.counts import CountFormat

    if args.bits is None:
        if args.signed:
            raise CalibrationError("--signed goes with --bits N (e.g. --bits 16 --signed)")
        return None
    return CountFormat(args.bits, args.signed)


def calibrate(args, console) -> list[str]:
    from hmi.calibration import jobs

    storing = jobs.Storing(force=getattr(args, "force", False),
                           keep_worse=getattr(args, "keep_worse", False),
                           accept_poor_fit=getattr(args, "accept_poor_fit", False))
    if args.step == "accel":
        from hmi.fusion.noise_job import chain_dict

        return jobs.calibrate_accel(args.recording, args.out, sensor=args.sensor,
                                    model=args.model, gravity_mps2=args.gravity,
                                    storing=storing, base=args.cal, settings_for=chain_dict,
                                    counts=counts_of(args))
    if args.step == "noise":
        from hmi.fusion.noise_job import calibrate_noise

        return calibrate_noise(args.recording, args.cal, args.out, sensor=args.sensor,
                               storing=storing)
    if args.step == "gyro":
        return jobs.calibrate_gyro(args.cal, [tuple(r) for r in args.run], args.out,
                                   sensor=args.sensor, storing=storing, poses_path=args.poses,
                                   counts=counts_of(args))
    if args.step == "mag":
        recording = args.recording
        if args.source:
            if args.sensor is None:
                raise CalibrationError("live calibration needs --sensor ID (hmi demo shows the ids)")
            from hmi.app.guided import run_calibrate_mag_live

            # both outputs checked before the user rotates the sensor for a minute and a half
            csv_out = check_output(os.path.splitext(args.out)[0] + ".mag-rotation.csv",
                                   force=args.force)
            jobs.start_file(args.out, args.cal, [csv_out], storing)
            recording = run_calibrate_mag_live(
                url=args.source, sensor=args.sensor, seconds=args.seconds,
                csv_out=csv_out, console=console)
        elif recording is None:
            raise CalibrationError("give a recording of the rotation (REC.csv), or --source URL "
                                   "--sensor ID to record it live")
        return jobs.calibrate_mag(recording, args.cal, args.out, sensor=args.sensor,
                                  method=args.method, align_path=args.align, storing=storing)
    if args.step == "apply":
        check_output(args.out, force=args.force, inputs=[args.input, args.cal])
        return jobs.apply_calibration(args.cal, args.input, args.out, sensor=args.sensor)
    from hmi.calibration.report import write_report

    check_output(args.out, folder=True, inputs=[args.cal])
    if os.path.isdir(args.out):  # a report there already is replaced only with --force
        check_output(os.path.join(args.out, "report.md"), force=args.force)
    return write_report(cal_path=args.cal, out=args.out, sensor=args.sensor,
                        accel_path=args.accel, runs=[tuple(r) for r in args.run],
                        mag_path=args.mag, gimbal=[tuple(g) for g in args.gimbal])


JOBS = {"calibrate": calibrate, "rig": rig}
