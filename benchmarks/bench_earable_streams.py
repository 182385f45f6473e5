"""Spotting head gestures in real in-ear IMU streams (earable), beside sliding-window peers.

    .venv/bin/python benchmarks/bench_earable_streams.py [--takes 2 3] [--seeds 0 1 2] [--data DIR] [--as-recorded]
    .venv-peers/bin/python benchmarks/bench_earable_streams.py ...   (with the peers, from aeon)

Data: ../shared/data/earable-head-gestures (6 sessions x 5 head gestures; each gesture's stream
holds its 20-100 performances with short pauses). One model per session, for k takes: the first
k performances in each of the session's five streams train (with the pauses before and between
them as rest), the rest of each stream is split in time into a validation part (ours at several
thresholds) and a report part (ours with the model's own settings; MiniRocket and
MultiRocket-Hydra on 3-s windows every 0.5 s, the same split, the same run) — the protocol of
benchmarks/stream_protocol.py. The null time here is only the pauses: false triggers are
printed with the minutes they were counted over. Ours is trained as `hmi train --repeats` (what a
therapist would say of a person who does one gesture again and again like this: each is an
event; the training takes are cut from the streams, so the trainer cannot see it itself).
Accelerometer and gyroscope as
bench_earable.py reads them (m/s², the device's rate unit; ``--as-recorded``: named as the files
name them); the magnetometer is left out.
"""

from __future__ import annotations

import argparse
import glob
import os
from dataclasses import replace

import stream_protocol as sp
from bench_digits import AS_RECORDED, CHANNELS
from protocol_settings import settings_from
from stream_report import add_protocol_arguments, post_from, run_units

from hmi.recognition.dataset import Stream

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "earable-head-gestures")


def load_units(folder: str, as_recorded: bool = False) -> dict[str, list[Stream]]:
    """session -> its five streams, accelerometer and gyroscope named as bench_earable.py names them
    (``as_recorded``: as the files name them, ``acc_x`` … ``gyro_z``, what ``hmi train`` is given
    when nobody renames the columns)."""
    units: dict[str, list[Stream]] = {}
    for st in sp.load_streams(folder):
        names = st.recording.channels[:6] if as_recorded else CHANNELS
        rec = replace(st.recording, x=st.recording.x[:, :6], channels=names)
        units.setdefault(st.name.split("_", 1)[0], []).append(replace(st, recording=rec))
    return units


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--sessions", nargs="+", default=None, help="e.g. session1 session4 (default: all)")
    ap.add_argument("--data", default=DATA)
    ap.add_argument("--as-recorded", action="store_true", help=AS_RECORDED)
    add_protocol_arguments(ap)
    args = ap.parse_args()
    if not glob.glob(os.path.join(args.data, "streams", "session*.csv")):
        raise SystemExit(f"no streams/session*.csv in {os.path.abspath(args.data)}: give the "
                         "earable-head-gestures folder with --data DIR")
    units = load_units(args.data, args.as_recorded)
    if args.sessions:
        units = {k: v for k, v in units.items() if k in args.sessions}
    settings = settings_from(["repeats=True", *args.set])  # what a therapist says of these streams
    run_units(units, args.takes, args.seeds, not args.no_peer, settings,
              post_from(args.post), args.train_as == "streams", args.self_train)


if __name__ == "__main__":
    main()
