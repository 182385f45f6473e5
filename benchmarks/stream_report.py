"""Printing for the stream benchmarks: ours on the validation part at each threshold, then ours
(the model's own settings) and the peers on the report part, per unit and k."""

from __future__ import annotations

import numpy as np
import stream_protocol as sp


def add_protocol_arguments(ap) -> None:
    """The stream benchmarks' shared options: without peers, settings to try on validation."""
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                    help="training settings to try on the validation part, e.g. members=3")
    ap.add_argument("--post", nargs="+", default=[], metavar="NAME=VALUE",
                    help="post-processing to try on the validation part, e.g. rearm_dip=1.0 "
                         "(in the model's rearm_dip_units)")
    ap.add_argument("--train-as", choices=("takes", "streams"), default="takes",
                    help="give hmi train the training performances cut as takes (default), or each "
                         "stream's training part as a labelled stream")
    ap.add_argument("--self-train", action="store_true",
                    help="also give hmi train each stream's validation part as a recording of ordinary use "
                         "(DATASET/unlabelled/, its labels withheld): the model adapts to it "
                         "(training.selftrain); the validation figures are then on what it adapted to, "
                         "the report part stays held out; the peers are not given it")


POST_SETTINGS = ("release", "refractory_s", "rearm_dip", "same_gesture_gap_durations")


def post_from(pairs: list[str]) -> dict[str, float]:
    """``--post NAME=VALUE`` pairs as numbers (the post-processing's settings are numbers)."""
    out = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        if name not in POST_SETTINGS:
            raise SystemExit(f"--post {pair}: no post-processing setting {name!r}; they are {', '.join(POST_SETTINGS)}")
        try:
            out[name] = float(text)
        except ValueError:
            raise SystemExit(f"--post {pair}: give NAME=NUMBER, e.g. rearm_dip=0.1") from None
    return out


def run_units(units: dict[str, list], takes: list[int], seeds: list[int], with_peers: bool,
              settings=None, post: dict | None = None, as_streams: bool = False, unlabelled: bool = False) -> dict:
    """Every unit at every k; prints as it goes; returns the pooled validation F1 per threshold.
    The peers run on each of ``seeds`` too (their ``random_state``): mean ± sd, false triggers the
    seeds' mean, times the first seed's."""
    pooled: dict[float, list[float]] = {}
    print(f"{'unit':>10s} {'k':>2s} {'val F1 at ' + '/'.join(f'{t:g}' for t in sp.THRESHOLDS):>34s} "
          f"{'report F1 (mean±sd)':>19s} {'FT/in null (null min)':>21s} {'train s':>7s} {'KB':>5s} {'ms/win':>6s}"
          "   peers on the report part")
    for k in takes:
        for name, streams in units.items():
            splits = sp.split_unit(streams, k)
            runs = [sp.ours(splits, seed, settings, post, as_streams, unlabelled) for seed in seeds]
            scored = {thr: [sp.score(splits, r[0][thr], "validation") for r in runs] for thr in sp.THRESHOLDS}
            val = {thr: np.mean([s[0] for s in v]) for thr, v in scored.items()}
            val_ft = {thr: (np.mean([s[1] for s in v]), np.mean([s[3] for s in v])) for thr, v in scored.items()}
            for thr, v in val.items():
                pooled.setdefault(thr, []).append(v)
            rep = [sp.score(splits, r[0][None], "report") for r in runs]
            f1 = np.array([r[0] for r in rep])
            ft, in_null = np.mean([r[1] for r in rep]), np.mean([r[3] for r in rep])
            line = (f"{name:>10s} {k:2d} {' '.join(f'{v:.3f}' for v in val.values()):>34s} "
                    f"{f1.mean():11.3f} ± {f1.std():.3f} {ft:5.1f}/{in_null:4.1f}  ({rep[0][2]:5.1f}) "
                    f"{np.mean([r[1] for r in runs]):7.1f} {runs[0][2]:5.0f} {np.mean([r[3] for r in runs]):6.2f}  ")
            if with_peers:
                for peer in sp.PEERS:
                    results = [sp.peer(splits, peer, seed, timed=i == 0) for i, seed in enumerate(seeds)]
                    if results[0] is None:
                        line += " (no aeon: ./run peers)"
                        break
                    scores = [sp.score(splits, found, "report") for found, _, _ in results]
                    pf1 = np.array([r[0] for r in scores])
                    pft, pnull = np.mean([r[1] for r in scores]), np.mean([r[3] for r in scores])
                    _, batched_ms, one_ms = results[0]
                    line += (f" {peer} {pf1.mean():.3f} ± {pf1.std():.3f} FT {pft:.1f}/{pnull:.1f} "
                             f"({one_ms:.2f} ms a window, {batched_ms:.2f} batched);")
            print(line, flush=True)
            print(f"{'':>13s} false triggers / in null movement on the validation part "
                  f"({scored[sp.THRESHOLDS[0]][0][2]:.1f} null min) at "
                  + ", ".join(f"{t:g}: {ft:.1f}/{null:.1f}" for t, (ft, null) in val_ft.items()), flush=True)
    print("pooled validation F1 by threshold: " +
          ", ".join(f"{t:g}: {np.mean(v):.3f}" for t, v in pooled.items()))
    return pooled
