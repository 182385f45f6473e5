"""`hmi train`: a per-user gesture model from a dataset folder, exported to ONNX.

    python -m training.train --data DATASET --out MODEL.onnx [--channels ...] [--seed N]

(`hmi train` forwards here.) Few-shot training: every take becomes a window like a live
one (fixed live-sized windows when the dataset has rest recordings or streams, else
trimmed and stretched: :func:`plan_windows`); the null class comes from rest takes,
unlabelled stream time and partial gestures (a gesture cut short is not the gesture);
every epoch the takes are also performed anew, at a new pace, over the user's own recorded activity
(:func:`mixed_examples`); augmentation per epoch, AdamW on minibatches with a cosine
schedule, early stopping when the loss stops improving, an ensemble of members with their
own seeds. Deterministic for a given seed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import asdict, replace

import numpy as np
import torch

from hmi.errors import HmiError
from hmi.files import check_output
from hmi.recognition.dataset import REST, GestureDataset, load_dataset
from hmi.recognition.features import FeatureSpec, default_spec, resample, select_channels, window_features
from training.augment import AugmentSettings, augment
from training.members import MEMBERS, SINGLE_TAKE_MEMBERS, ensemble_size, fit_cnn_members, work_units
from training.model import Ensemble
from training.outcome import at_least_one, export_checked, few_takes_advice, progress_lines
from training.rocket import fit_rocket_members
from training.settings import TrainSettings
from training.templates import with_templates

POINTS_PER_S = 64 / 3.0
"""Model input points per second of a fixed window (64 for 3 s)."""


def plan_windows(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> FeatureSpec:
    """The window for this dataset. Data for continuous recognition (rest recordings or
    streams): fixed live-sized windows, long enough for the user's slowest gesture (its
    median duration + 0.8 s, rounded up to 0.5 s, at least ``settings.window_s``), so that a
    take and a stream window look alike. Takes alone: trimmed and stretched, and, with
    ``settings.template_weight``, the whole window beside for the nearest-template matching."""
    continuous = data.streams or any(t.label == REST for t in data.takes)
    if not continuous:
        return replace(spec, whole=spec.fixed_s == 0 and settings.template_weight > 0)
    if spec.fixed_s > 0:
        return spec
    durations = label_durations(data, spec, takes=bool(spec.integrate))
    typical = max(durations.values(), default=0.0)
    window = max(settings.window_s, np.ceil(2 * (typical + 0.8)) / 2)
    return replace(spec, fixed_s=float(window), length=int(round(window * POINTS_PER_S)))


def label_durations(data: GestureDataset, spec: FeatureSpec, takes: bool = True) -> dict[str, float]:
    """Each gesture's median duration (s): its stream labels, and (``takes``) the movement in
    its takes (:func:`_movement`, or where the take's motion energy is over a quarter of its
    peak when the spec has no rate channels)."""
    found: dict[str, list[float]] = {}
    for stream in data.streams:
        for start, end, label in stream.events:
            found.setdefault(label, []).append(end - start)
    for take in data.takes if takes else []:
        if take.label == REST:
            continue
        rec = take.recording
        _, x = resample(rec.t_s, rec.x[:, select_channels(list(rec.channels), spec, rec.path)], spec.rate_hz)
        if spec.integrate:
            found.setdefault(take.label, []).append(_movement_s(x, spec))
            continue
        k = max(1, int(round(0.2 * spec.rate_hz)))
        energy = np.convolve(np.linalg.norm((x - np.median(x, 0)) / (x.std(0) + 1e-9), axis=1),
                             np.ones(k) / k, mode="same")
        active = np.flatnonzero(energy > 0.25 * energy.max()) if energy.max() > 0 else []
        if len(active):
            found.setdefault(take.label, []).append((active[-1] - active[0]) / spec.rate_hz)
    return {lab: float(np.median(v)) for lab, v in found.items() if lab != REST}


def repeats_in(data: GestureDataset, window_s: float) -> bool:
    """Whether a stream has a gesture that starts again within ``window_s`` of its last start."""
    for stream in data.streams:
        last: dict[str, float] = {}
        for start, _, label in sorted(stream.events):
            if label in last and start - last[label] < window_s:
                return True
            last[label] = start
    return False


def _movement(x: np.ndarray, spec: FeatureSpec) -> tuple[int, int]:
    """Where a take's movement is (first and last sample): where its angle (the integral of
    its rates) is over a fifth of its largest excursion from rest; tremor barely moves the
    angle. The whole take when the spec has no rate channels."""
    if not spec.integrate:
        return 0, len(x) - 1
    rates = x[:, [spec.channels.index(c) for c in spec.integrate]]
    angle = np.cumsum(rates - np.median(rates, axis=0), axis=0) / spec.rate_hz
    edge = max(2, int(0.3 * spec.rate_hz))
    rest = 0.5 * (angle[:edge].mean(0) + angle[-edge:].mean(0))
    excursion = np.linalg.norm(angle - rest, axis=1)
    active = np.flatnonzero(excursion > 0.2 * excursion.max())
    return (int(active[0]), int(active[-1])) if len(active) else (0, len(x) - 1)


def _movement_s(x: np.ndarray, spec: FeatureSpec) -> float:
    lo, hi = _movement(x, spec)
    return (hi - lo) / spec.rate_hz


def take_features(data: GestureDataset, spec: FeatureSpec):
    """Features of every take and of stream events; rest from rest takes and stream gaps."""
    xs, ys, raw, backgrounds = [], [], [], []
    for take in data.takes:
        rec = take.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        xs.append(window_features(x, spec))
        ys.append(take.label)
        raw.append((take.label, x))
        if take.label == REST:
            backgrounds.append(x)
    for stream in data.streams:
        rec = stream.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        busy = np.zeros(len(t), dtype=bool)
        for start, end, label in stream.events:
            sel = (t >= start - 0.3) & (t <= end + 0.3)
            busy |= sel
            if spec.fixed_s > 0:  # the gesture in its own context, as a live window sees it
                mid = 0.5 * (start + end)
                sel = (t >= mid - spec.fixed_s / 2) & (t < mid + spec.fixed_s / 2)
            if sel.sum() >= 8:
                xs.append(window_features(x[sel], spec))
                ys.append(label)
                raw.append((label, x[sel]))
        step = int(1.5 * spec.rate_hz)
        win = int((spec.fixed_s or 3.0) * spec.rate_hz)
        for a in range(0, max(len(t) - win, 0), step):
            if not busy[a:a + win].any():
                xs.append(window_features(x[a:a + win], spec))
                ys.append(REST)
                backgrounds.append(x[a:a + win])
    return xs, ys, raw, backgrounds


def mixed_examples(raw, backgrounds, spec: FeatureSpec, rng: np.random.Generator,
                   per_take: float, window_s: float, prefix_share: float = 0.0, speed: float = 1.0):
    """Gesture takes performed over recorded activity, cut as live windows cut them.

    A take's movement (its samples minus its resting level) is added to a stretch of the
    user's rest or activity, somewhere inside a live-sized window: for small rotations
    the rates add, and the specific force changes by the gesture's own change."""
    out, labels = [], []
    takes = [(lab, x) for lab, x in raw if lab != REST]
    backs = [b for b in backgrounds if len(b) >= 8]
    if not takes or not backs:
        return out, labels
    win = int(round(window_s * spec.rate_hz))
    edge = max(2, int(0.2 * spec.rate_hz))
    for _ in range(int(per_take * len(takes))):
        lab, g = takes[rng.integers(len(takes))]
        g = g - 0.5 * (g[:edge].mean(0) + g[-edge:].mean(0))
        if speed > 1:
            g = _stretched(g, float(np.exp(rng.uniform(-np.log(speed), np.log(speed)))), spec)
        n = max(win, len(g))
        pieces = []
        while sum(map(len, pieces)) < n:
            pieces.append(backs[rng.integers(len(backs))])
        back = np.vstack(pieces)
        a = rng.integers(0, len(back) - n + 1)
        window = back[a:a + n].copy()
        cut = _mid_swing_cut(g, spec, rng) if rng.random() < prefix_share else None
        if cut is not None:  # under way at the window's end: not yet the gesture
            g, at = g[:cut], n - cut
        else:
            at = rng.integers(0, n - len(g) + 1)
        window[at:at + len(g)] += g
        out.append(window_features(window, spec))
        labels.append(REST if cut is not None else lab)
    return out, labels


def _stretched(g: np.ndarray, factor: float, spec: FeatureSpec) -> np.ndarray:
    """A take's movement done over ``factor`` times as long: the same path, so its rates are
    ``factor`` times smaller (the channels of ``spec.integrate``); other channels keep their
    values (a specific force's change with the pose does; the amplitude is augmented anyway)."""
    n = max(2, int(round(len(g) * factor)))
    at = np.linspace(0, len(g) - 1, n)
    out = np.stack([np.interp(at, np.arange(len(g)), g[:, k]) for k in range(g.shape[1])], axis=1)
    rates = [spec.channels.index(c) for c in spec.integrate]
    out[:, rates] *= (len(g) - 1) / (n - 1)
    return out


def _mid_swing_cut(g: np.ndarray, spec: FeatureSpec, rng: np.random.Generator) -> int | None:
    """A sample 30-70 % into the movement where it is moving fast (over 40 % of its peak
    rate), or None: a shake cut there has begun its second swing, a flick is half done."""
    if not spec.integrate:
        return None
    lo, hi = _movement(g, spec)
    speed = np.linalg.norm(g[:, [spec.channels.index(c) for c in spec.integrate]], axis=1)
    span = np.arange(lo + int(0.3 * (hi - lo)), lo + int(0.7 * (hi - lo)) + 1)
    fast = span[speed[span] > 0.4 * speed[lo:hi + 1].max()] if len(span) and hi > lo else []
    return int(rng.choice(fast)) if len(fast) else None


def null_examples(raw, spec: FeatureSpec, rng: np.random.Generator, per_gesture: float):
    """Partial gestures (the first or last 20-50 %) and near-stillness: the null class."""
    out = []
    gestures = [(lab, x) for lab, x in raw if lab != REST]
    for _ in range(int(per_gesture * len(gestures))):
        lab, x = gestures[rng.integers(len(gestures))]
        n = len(x)
        part = int(n * rng.uniform(0.2, 0.5))
        piece = x[:part] if rng.random() < 0.5 else x[n - part:]
        if len(piece) >= 8:
            out.append(window_features(piece, spec))
    still = rng.normal(0, 1, (int(3 * spec.rate_hz), len(spec.channels))) * 0.02
    out.append(window_features(still, spec, trim=False))
    return out


def plan_members(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> TrainSettings:
    """``settings`` with the ensemble decided. Fixed windows (continuous data) of the shortest
    length (``settings.window_s``: the gestures are short enough for it) of channels of unknown
    kind (no rate channels, so nothing integrated: raw counts, say) for a person whose gestures do
    not follow themselves within a window: one random-convolution member alone
    (training/rocket.py) — on ActRecTut's validation parts at 0.7 it was level with two CNNs at 3
    takes (0.984 / 0.947 against 0.990 / 0.936, persons 1 / 2, seeds 0 and 1) and ahead at 5
    (0.993 / 0.972 against 0.990 / 0.946), trained in 4 s instead of 70-120 s. Everything else
    keeps CNNs (:func:`ensemble_size`): repeats, where the member was behind (the earable
    streams, 2 takes: 0.767 against 0.843); longer windows (ActRecTut at 8.5-s windows, as its
    stream labels plan them: 0.558 / 0.547, seeds 0 and 1, 3 takes); rate channels (ActRecTut
    with its channels named as rates, at 3-s windows: 0.983 / 0.853; a simulated user's new
    session, simulated: 16 of 42 gestures found against 41); takes alone (with their templates;
    the member not tried there). Either count given makes the other 0 unless given too."""
    if settings.members is not None or settings.rocket_members is not None:
        return replace(settings, members=settings.members or 0, rocket_members=settings.rocket_members or 0)
    if 0 < spec.fixed_s <= settings.window_s and not spec.integrate and not _repeats(data, spec, settings):
        return replace(settings, members=0, rocket_members=1)
    return replace(ensemble_size(data, settings), rocket_members=0)


def _repeats(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> bool:
    return settings.repeats if settings.repeats is not None else repeats_in(data, spec.fixed_s or settings.window_s)


def fit(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings, progress=None):
    settings = plan_members(data, spec, settings)
    if settings.members + settings.rocket_members < 1:
        raise HmiError("an ensemble needs at least one member: give members or rocket_members of 1 or more")
    torch.set_num_threads(settings.threads)
    t0 = time.perf_counter()
    rng = np.random.default_rng(settings.seed)
    xs, ys, raw, backgrounds = take_features(data, spec)
    has_null = REST in ys
    window_s = spec.fixed_s or settings.window_s
    mixing = settings.mix_per_take > 0 and bool(backgrounds) and any(lab != REST for lab, _ in raw)
    nulls = null_examples(raw, spec, rng, settings.null_per_gesture)
    xs += nulls
    ys += [REST] * len(nulls)
    labels = sorted({y for y in ys if y != REST}) + [REST]
    x = np.stack(xs)
    y = np.array([labels.index(v) for v in ys])
    n_cnn = len(spec.feature_names) - (len(spec.channels) if spec.whole else 0)  # the rest: templates'
    xc = x[:, :n_cnn]  # the CNN's channels: only these are repeated and augmented
    mean, std = xc.mean(axis=(0, 2)), xc.std(axis=(0, 2)) + 1e-6
    names = spec.feature_names[:n_cnn]
    rate_channels = [names.index(c) for c in spec.integrate]
    aug = AugmentSettings()
    # at least MIN_EPOCH_EXAMPLES augmented examples an epoch: with one or two takes a gesture
    # would otherwise get a single optimiser step an epoch and the model would never fit them
    copies = max(aug.copies, int(np.ceil(MIN_EPOCH_EXAMPLES / len(x))))

    def draw(member_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One epoch's examples: the examples repeated and augmented, takes mixed anew."""
        xe, ye = np.repeat(xc, copies, 0), np.repeat(y, copies)
        if mixing:
            fx, fy = mixed_examples(raw, backgrounds, spec, member_rng,
                                    settings.mix_per_take, window_s, settings.mix_prefix_share,
                                    settings.mix_speed)
            if fx:
                xe = np.concatenate([xe, np.stack(fx)[:, :n_cnn]])
                ye = np.concatenate([ye, [labels.index(v) for v in fy]])
        return augment(xe, names, std, member_rng, aug, rate_channels), ye

    members, history = fit_cnn_members(xc, y, labels, mean, std, draw, settings, progress)
    rockets, rocket_history = fit_rocket_members(xc, y, labels, mean, std, draw, settings, progress)
    members, history = members + rockets, history + rocket_history
    model = Ensemble(members).eval()
    if spec.whole:
        model = with_templates(model, x, y, len(data.takes), n_cnn, labels, settings)
    with torch.no_grad():
        train_acc = float((model(torch.from_numpy(x)).argmax(1).numpy() == y).mean())
    rates = [1.0 / float(np.median(np.diff(r.t_s))) for r in
             [t.recording for t in data.takes] + [st.recording for st in data.streams] if len(r.t_s) > 1]
    summary = {"takes": len(data.takes), "streams": len(data.streams), "examples": len(y),
               "recorded_rate_hz": round(float(np.median(rates)), 1) if rates else None,
               "null_examples": int((y == labels.index(REST)).sum()),
               "had_rest_recordings": has_null, "train_accuracy": train_acc,
               "members": history, "seconds": round(time.perf_counter() - t0, 1),
               "durations_s": {k: round(v, 2) for k, v in label_durations(data, spec).items()},
               "repeats": _repeats(data, spec, settings),
               "settings": asdict(settings), "augmentation": asdict(aug)}
    return model, labels, x, summary


MIN_EPOCH_EXAMPLES = 256
"""Two minibatches of 128."""


def train_model(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings, progress=None):
    """What `hmi train` does between reading the dataset and exporting (the benchmarks call
    this, not :func:`fit`, so they measure the command): the window planned for the data,
    then the fit (which decides the ensemble's size). Returns (model, labels, planned spec,
    examples, summary)."""
    spec = plan_windows(data, spec, settings)
    model, labels, x, summary = fit(data, spec, settings, progress=progress)
    return model, labels, spec, x, summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="hmi train", description="Train a gesture model "
                                     "from a dataset folder (docs/recognition.md) and export "
                                     "it to ONNX with its contract and a model card.")
    parser.add_argument("--data", required=True, metavar="DATASET")
    parser.add_argument("--out", required=True, metavar="MODEL.onnx")
    parser.add_argument("--channels", nargs="+", default=None,
                        help="input channels (default: gyro_*_dps and acc_*_mps2 when present)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--members", type=at_least_one, default=None,
                        help=f"CNN members (default {MEMBERS}, {SINGLE_TAKE_MEMBERS} when a gesture has one take; "
                        "for continuous data without repeats a random-convolution member instead)")
    parser.add_argument("--epochs", type=at_least_one, default=TrainSettings.max_epochs,
                        help=f"at most this many per member (default {TrainSettings.max_epochs})")
    parser.add_argument("--repeats", action=argparse.BooleanOptionalAction, default=None,
                        help="the person does one gesture again and again, quicker than a window "
                             "(each is an event); default: decided from the streams")
    parser.add_argument("--force", action="store_true", help="replace MODEL.onnx (and its card) if they exist")
    args = parser.parse_args(argv)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    try:
        # the outputs are checked before half a minute of training, not after
        check_output(args.out, force=args.force, inputs=[args.data])
        check_output(os.path.splitext(args.out)[0] + ".md", force=args.force)
        data = load_dataset(args.data, min_takes=1)
        few_lines = few_takes_advice(data)
        available = data.channels
        if args.channels:
            missing = [c for c in args.channels if c not in available]
            if missing:
                raise HmiError(f"{args.data} has no channel {', '.join(missing)}; it has "
                               f"{', '.join(available)}")
            spec = default_spec(args.channels)
        else:
            spec = default_spec(available)
        settings = TrainSettings(seed=args.seed, members=args.members, max_epochs=args.epochs, repeats=args.repeats)
        spec = plan_windows(data, spec, settings)
        settings = plan_members(data, spec, settings)
        if sys.stdout.isatty():
            with Progress(TextColumn("training"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                          TextColumn("loss {task.fields[loss]:.3f}"), TimeRemainingColumn(),
                          transient=True) as bar:
                task = bar.add_task("train", total=work_units(settings), loss=0.0)
                model, labels, spec, x, summary = train_model(
                    data, spec, settings,
                    progress=lambda done, total, loss: bar.update(task, completed=done, loss=loss))
        else:  # a log, a pipe, the workbench: a line per tenth of the work
            model, labels, spec, x, summary = train_model(data, spec, settings,
                                                          progress=progress_lines(settings))
        lines = few_lines + export_checked(model, labels, spec, x, summary, args.out, settings, data)
    except HmiError as exc:
        print(f"hmi train: {exc}", file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
