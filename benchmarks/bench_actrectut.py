"""Spotting arm gestures in real continuous streams (ActRecTut), beside sliding-window peers.

    .venv/bin/python benchmarks/bench_actrectut.py [--takes 3 5] [--seeds 0 1 2] [--data DIR]
                                                   [--train-as takes|streams] [--self-train]
    .venv-peers/bin/python benchmarks/bench_actrectut.py ...   (with the peers, from aeon)

Data: ../shared/data/actrectut-arm-gestures (2 people, one 33-37 min session each at 32 Hz, 3 arm
IMUs, 11 gestures x 26 performances among unlabelled real movement). Protocol
(benchmarks/stream_protocol.py): the first k performances of each gesture train; the rest of the
session is split in time into a validation part (ours printed at several thresholds: where a
setting may be chosen) and a report part (ours with the model's own settings, the peers —
MiniRocket and MultiRocket-Hydra on 3-s windows every 0.5 s, fitted on each of the same seeds — on
the same split in the same run).
False triggers are counted with the unlabelled minutes they were counted over.
"""

from __future__ import annotations

import argparse
import os

import stream_protocol as sp
from protocol_settings import settings_from
from stream_report import add_protocol_arguments, post_from, run_units

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "actrectut-arm-gestures")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", type=int, nargs="+", default=[3, 5])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--people", nargs="+", default=["subject1", "subject2"])
    ap.add_argument("--data", default=DATA)
    add_protocol_arguments(ap)
    args = ap.parse_args()
    for person in args.people:
        path = os.path.join(args.data, "streams", f"{person}.csv")
        if not os.path.isfile(path):
            raise SystemExit(f"no {path}: give the actrectut-arm-gestures folder with --data DIR")
    units = {st.name: [st] for st in sp.load_streams(args.data) if st.name in args.people}
    run_units(units, args.takes, args.seeds, not args.no_peer, settings_from(args.set),
              post_from(args.post), args.train_as == "streams", args.self_train)


if __name__ == "__main__":
    main()
