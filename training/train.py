"""`hmi train`: a per-user gesture model from a dataset folder, exported to ONNX.

    python -m training.train --data DATASET --out MODEL.onnx [--channels ...] [--seed N]

(`hmi train` forwards here.) Few-shot training: every take becomes a window like a live
one (fixed live-sized windows of 3-3.5 s when the dataset has rest recordings or streams, a
longer gesture also as the windows sliding over it; else trimmed and stretched:
:func:`plan_windows`); the null class comes from rest takes,
unlabelled stream time and partial gestures (a gesture cut short is not the gesture);
every epoch the takes are also performed anew, at a new pace, over the user's own recorded activity
(:func:`training.examples.mixed_examples`); augmentation per epoch, AdamW on minibatches with a cosine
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
from hmi.recognition.dataset import REST, UNLABELLED, GestureDataset, load_dataset
from hmi.recognition.features import FeatureSpec, default_spec, select_channels, spec_for_channels
from training.augment import AugmentSettings, augment
from training.examples import ROOM_S, label_durations, mixed_examples, null_examples, take_features
from training.members import (
    MEMBERS,
    ROCKET_MEMBERS,
    SINGLE_TAKE_MEMBERS,
    ensemble_size,
    fit_cnn_members,
    head_draws,
    work_units,
)
from training.model import Ensemble
from training.outcome import ProgressLines, at_least_one, export_checked, few_takes_advice
from training.rocket import fit_rocket_members
from training.selftrain import self_train
from training.settings import TrainSettings
from training.templates import left_out, own_pieces, takes_rockets, with_templates

POINTS_PER_S = 64 / 3.0
"""Model input points per second of a fixed window (64 for 3 s)."""


def plan_windows(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> FeatureSpec:
    """The window for this dataset. Data for continuous recognition (rest recordings or
    streams): fixed live-sized windows, long enough for the user's slowest gesture (its
    median duration + 0.8 s, rounded up to 0.5 s, at least ``settings.window_min_s``), so that a
    take and a stream window look alike, but no longer than ``settings.window_max_s``: a
    longer gesture is told by the part of it a window holds (its windows sliding over it are
    examples too: ``settings.crop_hop_s``). Given ActRecTut's streams as streams (gestures of
    2-8 s), the uncapped 8.5-s windows gave event F1 0.615 on person 1's validation part (44
    false triggers; 0.457 with the channels named as rates) against 0.97-0.99 at 3-4 s.
    Takes alone: trimmed and stretched, and, with ``settings.template_weight``, the whole
    window beside for the nearest-template matching."""
    continuous = data.streams or any(t.label == REST for t in data.takes)
    if not continuous:
        whole = spec.fixed_s == 0 and settings.template_weight > 0
        longest_s = float(max((t.recording.t_s[-1] - t.recording.t_s[0] for t in data.takes), default=0.0))
        padded = whole and settings.whole_plain > 0 and settings.whole_rockets > 0  # the plain member's rows
        return replace(spec, whole=whole, padded_s=settings.padded_span * longest_s if padded else 0.0)
    if spec.fixed_s > 0:
        return spec
    durations = label_durations(data, spec, takes=bool(spec.integrate))
    typical = max(durations.values(), default=0.0)
    window = max(settings.window_min_s, min(settings.window_max_s, np.ceil(2 * (typical + ROOM_S)) / 2))
    return replace(spec, fixed_s=float(window), length=int(round(window * POINTS_PER_S)))


def repeats_in(data: GestureDataset, window_s: float) -> bool:
    """Whether a stream has a gesture that starts again within ``window_s`` of its last start."""
    for stream in data.streams:
        last: dict[str, float] = {}
        for start, _, label in sorted(stream.events):
            if label in last and start - last[label] < window_s:
                return True
            last[label] = start
    return False


def plan_members(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> TrainSettings:
    """``settings`` with the ensemble decided (and its random-convolution heads' draws:
    :func:`training.members.head_draws`). Fixed windows (continuous data, at most
    ``settings.window_max_s``) of channels of unknown kind (no rate channels, so nothing
    integrated: raw counts, say) for a person whose gestures do not follow themselves within a
    window: random-convolution members alone (training/rocket.py; two: ``ROCKET_MEMBERS``) — one
    of them, on ActRecTut's validation parts at 0.7, was level with two CNNs at 3 takes (0.984 / 0.947 against 0.990 /
    0.936, persons 1 / 2, seeds 0 and 1) and ahead at 5 (0.993 / 0.972 against 0.990 / 0.946),
    trained in 4 s instead of 70-120 s; given the streams as streams, at 4-s windows, 0.990 /
    0.954 against 0.979 / 0.901 (seed 0). Everything else keeps CNNs (:func:`ensemble_size`):
    repeats, where the member was behind (the earable streams, 2 takes: 0.767 against 0.843);
    rate channels (ActRecTut with its channels named as rates, at 3-s windows: 0.983 / 0.853; a
    simulated user's new session, simulated: 16 of 42 gestures found against 41); takes alone
    (with their templates and, on the whole window, members of their own: training.templates.whole_rockets;
    on the trimmed windows, on the digits' validation parts, seeds 0-2, the member beside the two
    CNNs or instead of them gave 0.958 / 0.962 against 0.950 at 5 takes and 0.964 / 0.969 against
    0.963 at 2, at 1.1-2.1 ms a window). Either count given makes the other 0 unless given too."""
    if settings.members is not None or settings.rocket_members is not None:
        settings = replace(settings, members=settings.members or 0, rocket_members=settings.rocket_members or 0)
    elif 0 < spec.fixed_s <= settings.window_max_s and not spec.integrate and not _repeats(data, spec, settings):
        settings = replace(settings, members=0, rocket_members=ROCKET_MEMBERS)
    else:
        return replace(ensemble_size(data, settings), rocket_members=0)
    return replace(settings, rocket_draws=head_draws(data, settings)) if settings.rocket_members else settings


def _repeats(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings) -> bool:
    return settings.repeats if settings.repeats is not None else repeats_in(data, spec.fixed_s or settings.window_s)


def fit(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings, progress=None):
    settings = plan_members(data, spec, settings)
    if hasattr(progress, "plan"):  # ProgressLines: the members this fit trains
        progress.plan(settings)
    if settings.members + settings.rocket_members < 1:
        raise HmiError("an ensemble needs at least one member: give members or rocket_members of 1 or more")
    torch.set_num_threads(settings.threads)
    t0 = time.perf_counter()
    rng = np.random.default_rng(settings.seed)
    durations = label_durations(data, spec)
    xs, ys, raw, backgrounds = take_features(data, spec, settings.crop_hop_s, durations)
    has_null = REST in ys
    window_s = spec.fixed_s or settings.window_s
    mixing = settings.mix_per_take > 0 and bool(backgrounds) and any(lab != REST for lab, _ in raw)
    labels = sorted({y for y in ys if y != REST}) + [REST]
    n_whole = len(spec.channels) if spec.whole else 0
    n_padded = len(spec.channels) if spec.whole and spec.padded_s > 0 else 0
    n_cnn = len(spec.feature_names) - n_whole - n_padded  # the rest: templates', then the plain member's
    n_takes = len(data.takes)
    # takes alone: the whole window's members first, so that they can say which pieces of a take
    # are the gesture itself (a steady movement's) and not 'no gesture'
    whole_members, takes_left_out = None, None
    if spec.whole:
        take_y = np.array([labels.index(v) for v in ys[:n_takes]])
        whole_members = takes_rockets(np.stack(xs[:n_takes]), take_y, n_cnn, labels, settings, n_whole)
        takes_left_out = left_out(whole_members, take_y[take_y != labels.index(REST)], labels)
    nulls, pieces_as_gesture = null_examples(raw, spec, rng, settings.null_per_gesture,
                                             own_pieces(whole_members, labels, n_cnn, settings.own_piece_share))
    xs += nulls
    ys += [REST] * len(nulls)
    x = np.stack(xs)
    y = np.array([labels.index(v) for v in ys])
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
        model = with_templates(model, x, y, n_takes, n_cnn, labels, settings, whole_members, n_whole)
        model.card["padded_s"] = spec.padded_s
    with torch.no_grad():
        train_acc = float((model(torch.from_numpy(x)).argmax(1).numpy() == y).mean())
    rates = [1.0 / float(np.median(np.diff(r.t_s))) for r in
             [t.recording for t in data.takes] + [st.recording for st in data.streams] if len(r.t_s) > 1]
    summary = {"takes": len(data.takes), "streams": len(data.streams), "examples": len(y),
               "recorded_rate_hz": round(float(np.median(rates)), 1) if rates else None,
               "null_examples": int((y == labels.index(REST)).sum()),
               "pieces_as_gesture": pieces_as_gesture, "left_out": takes_left_out,
               "had_rest_recordings": has_null, "train_accuracy": train_acc,
               "members": history, "seconds": round(time.perf_counter() - t0, 1),
               "durations_s": {k: round(v, 2) for k, v in durations.items()},
               "repeats": _repeats(data, spec, settings),
               "settings": asdict(settings), "augmentation": asdict(aug)}
    return model, labels, x, summary


MIN_EPOCH_EXAMPLES = 256
"""Two minibatches of 128."""


def train_model(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings, progress=None, stage=None):
    """What `hmi train` does between reading the dataset and exporting (the benchmarks call
    this, not :func:`fit`, so they measure the command): the window planned for the data,
    then the fit (which decides the ensemble's size), then, with recordings of ordinary use,
    the fit again with what the model found in them (training.selftrain; ``stage`` is told).
    Returns (model, labels, planned spec, examples, summary)."""
    spec = plan_windows(data, spec, settings)
    first = fit(data, spec, settings, progress=progress)
    model, labels, x, summary = self_train(data, spec, settings, first, fit, progress=progress, stage=stage)
    return model, labels, spec, x, summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="hmi train", description="Train a gesture model "
                                     "from a dataset folder (docs/recognition.md) and export "
                                     "it to ONNX with its contract and a model card.")
    parser.add_argument("--data", required=True, metavar="DATASET")
    parser.add_argument("--out", required=True, metavar="MODEL.onnx")
    parser.add_argument("--channels", nargs="+", default=None,
                        help="input channels, every one used (default: gyro_*_dps and acc_*_mps2 when present, "
                        "else gyro_x … and acc_x … named plainly, else all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--members", type=at_least_one, default=None,
                        help=f"CNN members (default {MEMBERS}, {SINGLE_TAKE_MEMBERS} when a gesture has one take; "
                        "for continuous data without repeats random-convolution members instead)")
    parser.add_argument("--epochs", type=at_least_one, default=TrainSettings.max_epochs,
                        help=f"at most this many per member (default {TrainSettings.max_epochs})")
    parser.add_argument("--repeats", action=argparse.BooleanOptionalAction, default=None,
                        help="the person does one gesture again and again, quicker than a window "
                             "(each is an event); default: decided from the streams")
    parser.add_argument("--self-train", action="store_true",
                        help="adapt to the recordings of ordinary use in DATASET/unlabelled/: train again with "
                             "the gestures and rest the first model finds in them (docs/recognition.md)")
    parser.add_argument("--force", action="store_true", help="replace MODEL.onnx (and its card) if they exist")
    args = parser.parse_args(argv)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    try:
        # the outputs are checked before half a minute of training, not after
        check_output(args.out, force=args.force, inputs=[args.data])
        check_output(os.path.splitext(args.out)[0] + ".md", force=args.force)
        data = load_dataset(args.data, min_takes=1)
        advice = few_takes_advice(data)
        available = data.channels
        if args.channels:
            missing = [c for c in args.channels if c not in available]
            if missing:
                raise HmiError(f"{args.data} has no channel {', '.join(missing)}; it has "
                               f"{', '.join(available)}")
            spec = spec_for_channels(args.channels, data.recordings)
        else:
            spec = default_spec(available, data.recordings)
        if args.self_train and not data.unlabelled:
            raise HmiError(f"--self-train: {os.path.join(args.data, UNLABELLED)} holds no recordings; put "
                           "recordings of the person's ordinary use there (hmi record, then hmi export --csv)")
        for rec in data.unlabelled if args.self_train else []:  # before the first fit, not after it
            select_channels(list(rec.channels), spec, rec.path)
        if data.unlabelled and not args.self_train:
            advice.append(f"{UNLABELLED}/ holds {len(data.unlabelled)} recording(s) of ordinary use, not used: "
                             "--self-train adapts the model to them (it finds more gestures, and may take "
                             "look-alike gestures for each other: docs/recognition.md)")
        settings = TrainSettings(seed=args.seed, members=args.members, max_epochs=args.epochs, repeats=args.repeats,
                                 self_train=args.self_train)
        spec = plan_windows(data, spec, settings)
        planned = plan_members(data, spec, settings)  # fit plans it again, for the data it is given
        if sys.stdout.isatty():
            with Progress(TextColumn("training"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                          TextColumn("loss {task.fields[loss]:.3f}"), TimeRemainingColumn(),
                          transient=True) as bar:
                task = bar.add_task("train", total=work_units(planned), loss=0.0)

                def stage(text: str) -> None:
                    bar.console.print(text)
                    bar.reset(task)

                model, labels, spec, x, summary = train_model(
                    data, spec, settings, stage=stage,
                    progress=lambda done, total, loss: bar.update(task, completed=done, total=total, loss=loss))
        else:  # a log, a pipe, the workbench: a line per tenth of the work
            model, labels, spec, x, summary = train_model(data, spec, settings, progress=ProgressLines(planned),
                                                          stage=lambda text: print(text, flush=True))
        lines = advice + export_checked(model, labels, spec, x, summary, args.out, planned, data)
    except HmiError as exc:
        print(f"hmi train: {exc}", file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
