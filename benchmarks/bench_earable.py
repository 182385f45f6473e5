"""Head gestures from an in-ear IMU (real data), few takes per session, beside the peers.

    .venv/bin/python benchmarks/bench_earable.py [--takes 1 2 3 5] [--seeds 0 1 2] [--data DIR] [--as-recorded]
    .venv-peers/bin/python benchmarks/bench_earable.py ...   (with the peers, from aeon)

Data: ../shared/data/earable-head-gestures (6 sessions x 5 head gestures, each gesture's stream
labelled performance by performance). Per session and for k takes: the first k performances of
each gesture (cut from its stream, 0.2 s either side of its label) train; the session's later
performances are split into a validation part (the earlier half) and a report part (the later
half; benchmarks/takes_protocol.py) — the few-shot case of a therapist recording a tiring
person (issue 13: "head gestures from 2 takes train and beat 1-NN DTW"). Ours: `hmi train`'s
path on the takes alone, then the exported model; peers (aeon, when installed): MiniRocket,
MultiRocket-Hydra and 1-NN DTW on the same takes resampled to 128 points. Isolated
performances; spotting in the streams is bench_earable_streams.py.
"""

from __future__ import annotations

import argparse
import glob
import os

from bench_digits import AS_RECORDED
from bench_earable_streams import load_units
from protocol_settings import settings_from
from stream_protocol import cut
from takes_protocol import run_units

from hmi.recognition.dataset import Recording

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "earable-head-gestures")
MARGIN_S = 0.2


def load_sessions(folder: str, as_recorded: bool = False) -> dict[str, dict[str, list[Recording]]]:
    """session -> gesture -> its performances in time order, each a Recording cut from its stream
    (read as ``hmi train`` reads streams: bench_earable_streams.load_units)."""
    out: dict[str, dict[str, list[Recording]]] = {}
    for session, streams in load_units(folder, as_recorded).items():
        for st in streams:
            t = st.recording.t_s
            for start, end, label in st.events:
                if ((t >= start - MARGIN_S) & (t <= end + MARGIN_S)).sum() >= 8:
                    out.setdefault(session, {}).setdefault(label, []).append(
                        cut(st, start - MARGIN_S, end + MARGIN_S, f"{st.name}@{start:.2f}"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--takes", type=int, nargs="+", default=[1, 2, 3, 5])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--data", default=DATA)
    parser.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                        help="training settings to try on the validation part")
    parser.add_argument("--as-recorded", action="store_true", help=AS_RECORDED)
    args = parser.parse_args()
    if not glob.glob(os.path.join(args.data, "streams", "session*.csv")):
        raise SystemExit(f"no streams/session*.csv in {os.path.abspath(args.data)}: give the "
                         "earable-head-gestures folder with --data DIR")
    sessions = load_sessions(args.data, args.as_recorded)
    print(f"{len(sessions)} sessions from {args.data}; seeds {args.seeds}")
    channels = next(iter(next(iter(sessions.values())).values()))[0].channels
    run_units(sessions, channels, args.takes, args.seeds, settings_from(args.set))


if __name__ == "__main__":
    main()
