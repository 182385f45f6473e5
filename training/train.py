"""`hmi train`: a per-user gesture model from a dataset folder, exported to ONNX.

    python -m training.train --data DATASET --out MODEL.onnx [--channels ...] [--seed N]

(`hmi train` forwards here.) Few-shot training: every take is trimmed and stretched like a
live window, the null class comes from rest takes, unlabelled stream time and partial
gestures (a gesture cut short is not the gesture), augmentation per epoch, AdamW with a
cosine schedule, early stopping when the loss stops improving, an ensemble of members
with their own seeds. Deterministic for a given seed.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F

from hmi.errors import HmiError
from hmi.recognition.dataset import REST, GestureDataset, load_dataset
from hmi.recognition.features import FeatureSpec, default_spec, resample, select_channels, window_features
from training.augment import AugmentSettings, augment
from training.model import Ensemble, GestureCNN


@dataclass(frozen=True)
class TrainSettings:
    members: int = 2
    max_epochs: int = 200
    patience: int = 30
    lr: float = 3e-3
    weight_decay: float = 1e-2
    width: int = 40
    label_smoothing: float = 0.1
    window_s: float = 3.0
    hop_s: float = 0.1
    null_per_gesture: float = 1.0
    """Synthetic null examples (partial gestures, stillness) per gesture take."""
    seed: int = 0
    threads: int = 2


def take_features(data: GestureDataset, spec: FeatureSpec):
    """Features of every take and of stream events; rest from rest takes and stream gaps."""
    xs, ys, raw = [], [], []
    for take in data.takes:
        rec = take.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        xs.append(window_features(x, spec))
        ys.append(take.label)
        raw.append((take.label, x))
    for stream in data.streams:
        rec = stream.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        busy = np.zeros(len(t), dtype=bool)
        for start, end, label in stream.events:
            sel = (t >= start - 0.3) & (t <= end + 0.3)
            busy |= sel
            if sel.sum() >= 8:
                xs.append(window_features(x[sel], spec))
                ys.append(label)
                raw.append((label, x[sel]))
        step = int(1.5 * spec.rate_hz)
        win = int(3.0 * spec.rate_hz)
        for a in range(0, max(len(t) - win, 0), step):
            if not busy[a:a + win].any():
                xs.append(window_features(x[a:a + win], spec))
                ys.append(REST)
    return xs, ys, raw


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


def fit(data: GestureDataset, spec: FeatureSpec, settings: TrainSettings, progress=None):
    torch.set_num_threads(settings.threads)
    rng = np.random.default_rng(settings.seed)
    xs, ys, raw = take_features(data, spec)
    has_null = REST in ys
    nulls = null_examples(raw, spec, rng, settings.null_per_gesture)
    xs += nulls
    ys += [REST] * len(nulls)
    labels = sorted({y for y in ys if y != REST}) + [REST]
    x = np.stack(xs)
    y = np.array([labels.index(v) for v in ys])
    mean, std = x.mean(axis=(0, 2)), x.std(axis=(0, 2)) + 1e-6
    names = spec.feature_names
    rate_channels = [names.index(c) for c in spec.integrate]
    aug = AugmentSettings()
    members, history = [], []
    total = settings.members * settings.max_epochs
    t0 = time.perf_counter()
    for m in range(settings.members):
        torch.manual_seed(settings.seed * 1000 + m)
        member_rng = np.random.default_rng([settings.seed, m])
        net = GestureCNN(x.shape[1], len(labels), mean, std, width=settings.width)
        opt = torch.optim.AdamW(net.parameters(), settings.lr, weight_decay=settings.weight_decay)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, settings.max_epochs)
        best, best_state, since, smooth = np.inf, None, 0, None
        for epoch in range(settings.max_epochs):
            net.train()
            xb = augment(np.repeat(x, aug.copies, 0), names, std, member_rng, aug, rate_channels)
            yb = torch.from_numpy(np.repeat(y, aug.copies))
            loss = F.cross_entropy(net(torch.from_numpy(xb)), yb, label_smoothing=settings.label_smoothing)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            value = loss.item()
            smooth = value if smooth is None else 0.9 * smooth + 0.1 * value
            if smooth < best - 1e-4:
                best, since = smooth, 0
                best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
            else:
                since += 1
            if progress:
                progress(m * settings.max_epochs + epoch + 1, total, value)
            if since >= settings.patience:
                break
        net.load_state_dict(best_state)
        net.eval()
        members.append(net)
        history.append({"member": m, "epochs": epoch + 1, "loss": best})
    model = Ensemble(members).eval()
    with torch.no_grad():
        train_acc = float((model(torch.from_numpy(x)).argmax(1).numpy() == y).mean())
    summary = {"takes": len(data.takes), "streams": len(data.streams), "examples": len(y),
               "null_examples": int((y == labels.index(REST)).sum()),
               "had_rest_recordings": has_null, "train_accuracy": train_acc,
               "members": history, "seconds": round(time.perf_counter() - t0, 1),
               "settings": asdict(settings), "augmentation": asdict(aug)}
    return model, labels, x, summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="hmi train", description="Train a gesture model "
                                     "from a dataset folder (docs/recognition.md) and export "
                                     "it to ONNX with its contract and a model card.")
    parser.add_argument("--data", required=True, metavar="DATASET")
    parser.add_argument("--out", required=True, metavar="MODEL.onnx")
    parser.add_argument("--channels", nargs="+", default=None,
                        help="input channels (default: gyro_*_dps and acc_*_mps2 when present)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--members", type=int, default=2, help="ensemble size (default 2)")
    parser.add_argument("--epochs", type=int, default=200, help="at most this many per member")
    args = parser.parse_args(argv)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from training.export import export_model

    try:
        data = load_dataset(args.data)
        available = data.channels
        if args.channels:
            missing = [c for c in args.channels if c not in available]
            if missing:
                raise HmiError(f"{args.data} has no channel {', '.join(missing)}; it has "
                               f"{', '.join(available)}")
            spec = default_spec(args.channels)
        else:
            spec = default_spec(available)
        settings = TrainSettings(seed=args.seed, members=args.members, max_epochs=args.epochs)
        with Progress(TextColumn("training"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                      TextColumn("loss {task.fields[loss]:.3f}"), TimeRemainingColumn(),
                      transient=True) as bar:
            task = bar.add_task("train", total=settings.members * settings.max_epochs, loss=0.0)
            model, labels, x, summary = fit(
                data, spec, settings,
                progress=lambda done, total, loss: bar.update(task, completed=done, loss=loss))
        lines = export_model(model, labels, spec, x, summary, args.out, settings)
    except HmiError as exc:
        print(f"hmi train: {exc}", file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
