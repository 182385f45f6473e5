"""The ensemble's members, trained on the examples :func:`training.train.fit` draws.

``draw(rng)`` gives one epoch's examples (augmented takes, takes mixed over the user's
activity, rest) as numpy arrays; each member has its own seed and its own draws.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import torch
import torch.nn.functional as F

from training.model import GestureCNN

MEMBERS, SINGLE_TAKE_MEMBERS = 2, 4
ROCKET_MEMBERS = 2
"""Random-convolution members where :func:`training.train.plan_members` gives them, their
probabilities averaged (each with its own kernels' channels, biases and draws: a bagged pair is
less often sure of a wrong window than one member). Chosen on ActRecTut's validation parts (both
people, 1 / 2 / 3 takes, seeds 0-2, 18 runs; training.export.ROCKET_ENSEMBLE_THRESHOLD): one member 0.947
with 7 false positives at its 0.95, two 0.965 with 7 at 0.9 (0.958 with 3 at 0.925), three 0.969
with 4 at 0.875 — but three take 29.3 s to train the budget case (11 gestures x 5 takes, two
threads) and 0.91 ms a window, at the edge of both budgets (benchmarks/README.md)."""


def ensemble_size(data, settings):
    """``settings`` with its ensemble size decided: as given, else 4 members when a gesture has
    a single take (and no stream shows more of it: each member then costs about what one costs
    with five takes, and the variance between members is largest) and 2 otherwise. On the
    digits' validation part (1 take, seeds 0-2): 2 members 0.804, 3 0.818, 4 0.832."""
    if settings.members is not None:
        return settings
    counts = data.performances()
    single = bool(counts) and min(counts.values()) == 1
    return replace(settings, members=SINGLE_TAKE_MEMBERS if single else MEMBERS)


def head_draws(data, settings) -> int:
    """Draws of examples a random-convolution member's head is trained on: ``settings.rocket_draws``,
    or more for a gesture with few performances — as many as give it the draws of
    ``settings.rocket_draw_performances`` performances (the head sees each of its examples once,
    where a CNN sees a new draw every epoch; with one take its three draws held too little of
    how the gesture varies)."""
    counts = data.performances()
    if not counts or settings.rocket_draw_performances <= 0:
        return settings.rocket_draws
    return max(settings.rocket_draws, math.ceil(settings.rocket_draw_performances / min(counts.values())))


def work_units(settings) -> int:
    """What progress counts to: an epoch of each CNN member, and each random-convolution member."""
    return settings.members * settings.max_epochs + settings.rocket_members


def fit_cnn_members(x, y, labels, mean, std, draw, settings, progress=None):
    """Every layer trained: AdamW on minibatches, cosine schedule, early stopping on the
    smoothed loss, the best state kept."""
    members, history = [], []
    total = work_units(settings)
    for m in range(settings.members):
        torch.manual_seed(settings.seed * 1000 + m)
        member_rng = np.random.default_rng([settings.seed, m])
        net = GestureCNN(x.shape[1], len(labels), mean, std, width=settings.width)
        opt = torch.optim.AdamW(net.parameters(), settings.lr, weight_decay=settings.weight_decay)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, settings.max_epochs)
        best, best_state, since, smooth = np.inf, None, 0, None
        for epoch in range(settings.max_epochs):
            net.train()
            xe, ye = draw(member_rng)
            xb, yb = torch.from_numpy(xe), torch.from_numpy(ye)
            order = torch.from_numpy(member_rng.permutation(len(yb)))
            size = settings.batch_size or len(yb)
            total_loss = 0.0
            for k in range(0, len(yb), size):
                part = order[k:k + size]
                if len(part) < 2:
                    continue
                loss = F.cross_entropy(net(xb[part]), yb[part], label_smoothing=settings.label_smoothing)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total_loss += loss.item() * len(part)
            sched.step()
            value = total_loss / len(yb)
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
        history.append({"member": m, "kind": "cnn", "epochs": epoch + 1, "loss": best})
    return members, history
