"""Issue 13's protocol for isolated takes, shared by bench_digits.py and bench_earable.py.

A *unit* (one person, or one session) has each gesture's performances in time order. For k
takes the first k of each gesture train; the later ones are split in two by order: the first
half is the **validation** part (ours only: where a setting may be chosen), the second the
**report** part, scored for ours (mean ± sd over the seeds) and for the peers — MiniRocket,
MultiRocket-Hydra and 1-NN DTW from aeon, on the same takes resampled to 128 points — in the
same run. Ours is `hmi train`'s own path (training.train.train_model, the export, the exported
model under onnxruntime).
"""

from __future__ import annotations

import time

import numpy as np
from protocol_settings import trained, window_times

from hmi.recognition import features
from hmi.recognition.dataset import GestureDataset, Recording, Take
from hmi.recognition.evaluation import evaluate_takes
from training.train import TrainSettings

PEERS = ("MiniRocket", "MultiRocket-Hydra", "1-NN DTW")


def split_takes(unit: dict[str, list[Recording]], k: int):
    """(train, validation, report) lists of (label, recording)."""
    train, val, rep = [], [], []
    for g in sorted(unit):
        later = unit[g][k:]
        half = len(later) // 2
        train += [(g, r) for r in unit[g][:k]]
        val += [(g, r) for r in later[:half]]
        rep += [(g, r) for r in later[half:]]
    return train, val, rep


def ours(train, parts, channels, seed: int, settings: TrainSettings | None = None):
    """Accuracy on each of ``parts`` (lists of (label, recording)), training seconds, model KB
    and inference times per window (s, one thread)."""
    gm, x, train_s, size_kb = trained(GestureDataset("unit", takes=[Take(lab, r) for lab, r in train]),
                                      channels, seed, settings)
    accs = [evaluate_takes(gm, GestureDataset("part", takes=[Take(lab, r) for lab, r in part]))["accuracy"]
            for part in parts]
    return accs, train_s, size_kb, window_times(gm.predict, x[:1])


def fixed_length(rec: Recording, n: int = 128) -> np.ndarray:
    idx = np.linspace(rec.t_s[0], rec.t_s[-1], n)
    return np.stack([np.interp(idx, rec.t_s, rec.x[:, i]) for i in range(rec.x.shape[1])])


def zero_padded(rec: Recording, n: int) -> np.ndarray:
    """(channels, n): the take's samples as recorded, zeros after them (the UCR archive's padded
    files; :func:`hmi.recognition.features.zero_padded`, what our member fitted as MiniRocket is reads)."""
    return features.zero_padded(rec.x, n).T


def unequal(*parts) -> bool:
    """Whether the takes of ``parts`` (lists of (label, Recording)) differ in their number of samples."""
    return len({len(r.t_s) for part in parts for _, r in part}) > 1


def peers_available() -> bool:
    """Whether aeon is here (a benchmark-only dependency: ``./run peers``)."""
    import importlib.util

    return importlib.util.find_spec("aeon") is not None


def peers(train, test, padded: bool = False, seeds=(0,)):
    """(accuracy, timing, spread): each peer's accuracy on ``test``, the mean over ``seeds`` (the
    random-convolution peers' ``random_state``, as ours is trained on each seed; 1-NN DTW has no
    randomness), the random-convolution peers' (fit s, predict s a window one at a time as live —
    :func:`window_times`' median, as ours is timed —, predict s a window in one batch of the whole
    part) on one thread for the first seed, and each peer's sd over the seeds; None without aeon.
    The takes resampled to 128 points (:func:`fixed_length`), or with ``padded`` as the archive
    gives takes of unequal length: each zero-padded to the longest of both parts (:func:`zero_padded`)."""
    if not peers_available():
        return None
    from aeon.classification.convolution_based import MiniRocketClassifier, MultiRocketHydraClassifier
    from aeon.distances import dtw_distance

    longest = max(len(r.t_s) for part in (train, test) for _, r in part)
    form = (lambda r: zero_padded(r, longest)) if padded else fixed_length
    xtr = np.stack([form(r) for _, r in train])
    xte = np.stack([form(r) for _, r in test])
    ytr = np.array([lab for lab, _ in train])
    yte = np.array([lab for lab, _ in test])
    out, timing, spread = {}, {}, {}
    for name, make in (("MiniRocket", MiniRocketClassifier), ("MultiRocket-Hydra", MultiRocketHydraClassifier)):
        scores = []
        for seed in seeds:
            t0 = time.perf_counter()
            clf = make(random_state=seed, n_jobs=1).fit(xtr, ytr)
            t1 = time.perf_counter()
            scores.append(float((clf.predict(xte) == yte).mean()))
            if name not in timing:
                batched_s = (time.perf_counter() - t1) / len(xte)
                timing[name] = (t1 - t0, float(np.median(window_times(clf.predict, xte[:1]))), batched_s)
        out[name], spread[name] = float(np.mean(scores)), float(np.std(scores))

    def z(x):  # 1-NN DTW on z-normalised series
        return (x - x.mean(axis=-1, keepdims=True)) / (x.std(axis=-1, keepdims=True) + 1e-9)

    ztr, zte = z(xtr), z(xte)
    pred = [ytr[int(np.argmin([dtw_distance(q, r) for r in ztr]))] for q in zte]
    out["1-NN DTW"], spread["1-NN DTW"] = float((np.array(pred) == yte).mean()), 0.0
    return out, timing, spread


def spread_of(accuracy: dict, spread: dict, peer: str) -> str:
    """A peer's mean accuracy over the seeds with its sd (:func:`peers`), as ours is printed."""
    return f"{accuracy[peer]:.3f} ± {spread[peer]:.3f}"


def timing_line(timing: dict, runs: list, times: np.ndarray, settings: TrainSettings | None) -> str:
    """Ours (``runs``' training seconds, ``times`` a window) beside each peer's fit and window
    (:func:`peers`' ``timing``), as ratios."""
    ours_s, ours_ms = np.mean([r[1] for r in runs]), 1e3 * np.median(times)
    return (f"timing beside the peers (one thread each; ours trains on "
            f"{settings.threads if settings else TrainSettings.threads}): "
            + "; ".join(f"{p} fit {f:.1f} s, {1e3 * w:.3f} ms a window one at a time as ours, "
                        f"{1e3 * b:.3f} in one batch (ours / it: training {ours_s / f:.2f}, "
                        f"a window {ours_ms / (1e3 * w):.2f})" for p, (f, w, b) in timing.items()))


def run_units(units: dict[str, dict[str, list[Recording]]], channels, takes: list[int], seeds: list[int],
              settings: TrainSettings | None = None) -> None:
    """Print, per k and unit, ours on validation and report parts and the peers on the report
    part (where the takes differ in length, also on them zero-padded: :func:`peers`), each the
    mean ± sd over ``seeds``; then, per k, the means over the units (worst unit beside) and the best
    peer in either form."""
    print(f"{'unit':>10s} {'k':>2s} {'ours val':>8s} {'ours report (mean±sd)':>21s} {'train s':>7s} "
          f"{'KB':>5s} {'p50 ms':>6s} {'p99 ms':>6s}  " + "  ".join(f"{p:>17s}" for p in PEERS))
    for k in takes:
        rows = []
        for name, unit in units.items():
            train, val, rep = split_takes(unit, k)
            runs = [ours(train, [val, rep], channels, seed, settings) for seed in seeds]
            v = np.mean([r[0][0] for r in runs])
            rp = np.array([r[0][1] for r in runs])
            times = np.concatenate([r[3] for r in runs])
            peer, timing, spread = peers(train, rep, seeds=seeds) or (None, {}, {})
            padded, _, padded_spread = (peers(train, rep, padded=True, seeds=seeds) if peer and unequal(train, rep)
                                        else (None, {}, {}))
            rows.append((v, rp.mean(), peer and {**peer, **{f"{p} zero-padded": (padded or peer)[p] for p in PEERS}}))
            line = (f"{name:>10s} {k:2d} {v:8.3f} {rp.mean():13.3f} ± {rp.std():.3f} "
                    f"{np.mean([r[1] for r in runs]):7.1f} {runs[0][2]:5.0f} {1e3 * np.median(times):6.3f} "
                    f"{1e3 * np.percentile(times, 99):6.3f}  ")
            line += ("  ".join(f"{spread_of(peer, spread, p):>17s}" for p in PEERS) if peer
                     else "peers skipped (./run peers)")
            print(line, flush=True)
            if peer:
                print(f"{'':>13s} " + timing_line(timing, runs, times, settings), flush=True)
            if padded:  # takes of unequal length: the peers on them zero-padded to the longest as well
                print(f"{'':>13s} the peers on the takes zero-padded to the longest: "
                      + ", ".join(f"{p} {spread_of(padded, padded_spread, p)}" for p in PEERS), flush=True)
        ours_rep = np.array([r[1] for r in rows])
        line = (f"{'mean':>10s} {k:2d} {np.mean([r[0] for r in rows]):8.3f} {ours_rep.mean():13.3f} "
                f"(worst {ours_rep.min():.3f})")
        if rows[0][2]:  # the best peer in either form, on the mean over the units
            best = max(rows[0][2], key=lambda p: np.mean([r[2][p] for r in rows]))
            b = np.array([r[2][best] for r in rows])
            line += (f"; best peer {best} {b.mean():.3f} (worst {b.min():.3f}); "
                     f"ours / best {ours_rep.mean() / b.mean():.3f}")
        print(line, flush=True)
