"""A random-convolution member of the ensemble: MiniRocket's front-end (Dempster et al. 2021)
with a trained softmax head, a temporal CNN whose convolutions are not trained.

Each dilation has 84 kernels of 9 taps, weights -1 with three taps at 2 (they sum to zero, so
a channel's offset does not matter); each kernel sees the sum of a random few channels (the
input normalised per channel first). A kernel's output is pooled as the proportion of time it
is over each of a few biases (quantiles of its output on a random training example): "PPV".
Here the step is a steep sigmoid rather than a hard one, so that onnxruntime and torch agree
to 1e-4 whatever the input (a hard step flips where a value lies within rounding of a bias).
The head: a linear layer over the standardised PPV features, trained by cross-entropy on the
same augmented and mixed examples as the CNN members.

The random-convolution peers were the strongest on the real streams where the CNNs fell behind
(ActRecTut's person 2). :func:`training.train.plan_members` says where this member is used (alone,
for continuous data of channels of unknown kind without repeats) and why not elsewhere.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from itertools import combinations

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from training.model import Ensemble

TAPS = 9
KERNELS = np.array([[2.0 if i in c else -1.0 for i in range(TAPS)] for c in combinations(range(TAPS), 3)],
                   dtype=np.float32)  # (84, 9)
GOLDEN = (np.sqrt(5) - 1) / 2
STD_FLOOR = 0.05
"""A PPV feature that hardly varied in training is not let to dominate the head live."""


def dense(chosen: torch.Tensor, taps: torch.Tensor) -> torch.Tensor:
    """(kernels, C) channels chosen and (kernels, 9) taps -> (kernels, C, 9) dense weights: each
    kernel's taps on each of its channels (a product of two small buffers: the file keeps them,
    onnxruntime folds it once)."""
    return chosen.unsqueeze(2) * taps.unsqueeze(1)


def shares(x: torch.Tensor, chosen: torch.Tensor, taps: torch.Tensor, level: torch.Tensor, dilation: int,
           padding: int) -> torch.Tensor:
    """One dilation's PPV: (n, C, L) normalised input -> (n, kernels, biases), the share of the
    window each kernel's output (its ``taps`` on its ``chosen`` channels, one dense convolution)
    is over each of its ``level``s (padding 0: over the points where the kernel lies inside it)."""
    out = F.conv1d(x, dense(chosen, taps), dilation=dilation, padding=padding)
    return torch.sigmoid(out.unsqueeze(2) - level).mean(-1)


def alternate_split(dilations: list[int]) -> list[tuple[list[int], list[int]]]:
    """For each dilation, its kernels pooled as MiniRocket pools them: every other kernel
    (alternating with the dilation) over the whole zero-padded output, the others over only the
    points where the kernel lies inside the window (Dempster et al. 2021: the padded ones read a
    movement's start and end, the others its middle unbiased by them). (padded, valid) indices."""
    return [([k for k in range(len(KERNELS)) if (i + k) % 2 == 0], [k for k in range(len(KERNELS)) if (i + k) % 2])
            for i in range(len(dilations))]


class RocketMember(nn.Module):
    """(n, C, L) raw features -> (n, K) logits.

    A kernel's channel sum and its taps are one dense convolution per dilation (its weights the
    kernel's taps on each of its channels, 0 on the others): the same outputs as summing the
    channels first and convolving the sum, in one matrix product, where the sum's grouped
    convolution of 84 groups was onnxruntime's slowest step. Once the biases are fitted, each
    kernel's taps and biases are divided by its step's width, so a window's shares are
    sigmoid(output - level)."""

    def __init__(self, n_features: int, n_labels: int, mean, std, length: int, rng: np.random.Generator,
                 biases_per_kernel: int = 4, step: float = 0.02, alternate: bool = False):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).view(1, -1, 1))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32).view(1, -1, 1))
        top = max(1.0, (length - 1) / (TAPS - 1))
        self.dilations = sorted({int(d) for d in np.floor(2 ** np.linspace(0, np.log2(top), 6))})
        self.padding = [d * (TAPS - 1) // 2 for d in self.dilations]
        most = min(n_features, 9)
        chosen = np.zeros((len(self.dilations), len(KERNELS), n_features), dtype=np.float32)
        for i in range(len(self.dilations)):
            for k in range(len(KERNELS)):
                count = int(np.floor(2 ** rng.uniform(0, np.log2(most + 1))))
                chosen[i, k, rng.choice(n_features, min(count, n_features), replace=False)] = 1.0
        self.register_buffer("chosen", torch.from_numpy(chosen))  # (dilations, 84, C): a kernel's channels
        self.register_buffer("taps", torch.from_numpy(np.tile(KERNELS, (len(self.dilations), 1, 1))))  # / width
        self.step = step
        n_ppv = len(self.dilations) * len(KERNELS) * biases_per_kernel
        self.register_buffer("level", torch.zeros(len(self.dilations), len(KERNELS), biases_per_kernel, 1))
        self.register_buffer("ppv_mean", torch.zeros(1, n_ppv))
        self.register_buffer("ppv_std", torch.ones(1, n_ppv))
        self.head = nn.Linear(n_ppv, n_labels)
        self.split = alternate_split(self.dilations) if alternate else None  # else all padded

    def weights(self, i: int) -> torch.Tensor:
        """Dilation ``i``'s dense weights (84, C, 9) (:func:`dense`)."""
        return dense(self.chosen[i], self.taps[i])

    def _outputs(self, x: torch.Tensor):
        x = (x - self.mean) / self.std
        return [F.conv1d(x, self.weights(i), dilation=d, padding=p)  # each (n, 84, L)
                for i, (d, p) in enumerate(zip(self.dilations, self.padding))]

    def fit_biases(self, x: np.ndarray, rng: np.random.Generator) -> None:
        """Each kernel's biases: quantiles (a golden-ratio sequence of levels) of its output on a
        random training example; its step's width from the spread of its outputs (both then in
        units of that width: the kernel's weights divided by it)."""
        with torch.no_grad():
            outs = self._outputs(torch.from_numpy(x))
        levels = (np.arange(1, self.level.numel() + 1) * GOLDEN) % 1
        levels = levels.reshape(self.level.shape[:3])
        level = np.zeros(self.level.shape, dtype=np.float32)
        for i, out in enumerate(outs):
            out = out.numpy()
            for k in range(out.shape[1]):
                example = out[rng.integers(len(out)), k]
                width = self.step * (out[:, k].std() + 1e-6)
                level[i, k, :, 0] = np.quantile(example, 0.1 + 0.8 * levels[i, k]) / width
                self.taps[i, k] /= width
        self.level.copy_(torch.from_numpy(level))

    def ppv(self, x: torch.Tensor) -> torch.Tensor:
        """(n, C, L) -> (n, n_ppv): the share of the window each kernel's output is over each bias.
        (Each half's shares, where in the window a kernel fired, were tried and not kept:
        benchmarks/README.md.)"""
        x = (x - self.mean) / self.std
        if self.split is None:
            return torch.cat([shares(x, self.chosen[i], self.taps[i], self.level[i], d, p).flatten(1)  # (n, 84 * q)
                              for i, (d, p) in enumerate(zip(self.dilations, self.padding))], dim=1)
        parts = []  # each dilation's padded kernels, then its valid ones (the head's order)
        for i, (d, p) in enumerate(zip(self.dilations, self.padding)):
            for kept, pad in zip(self.split[i], (p, 0)):
                share = shares(x, self.chosen[i, kept], self.taps[i, kept], self.level[i, kept], d, pad)
                parts.append(share.flatten(1))
        return torch.cat(parts, dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head((self.ppv(x) - self.ppv_mean) / self.ppv_std)


def fit_rocket_members(x, y, labels, mean, std, draw, settings, progress=None, groups=None):
    """``settings.rocket_members`` members, each with its own kernels' channels and biases; its
    head trained on ``settings.rocket_draws`` epochs' draws (:func:`_fit_head`). With ``groups``
    (the take each drawn example comes from, the take itself its first row), each member also
    keeps ``left_out``: each take's probabilities from its head fitted without that take's
    examples (:func:`left_out_probabilities`)."""
    members, history = [], []
    first_seed, done = settings.members, settings.members * settings.max_epochs
    for m in range(settings.rocket_members):
        seed = first_seed + m
        net, rng = _new_member(x, labels, mean, std, settings, seed)
        examples = [draw(rng) for _ in range(settings.rocket_draws)]
        xe = np.concatenate([e[0] for e in examples])
        ye = torch.from_numpy(np.concatenate([e[1] for e in examples]))
        feats = _standardised_features(net, xe)
        loss = _fit_head(net.head, feats, ye, settings)
        if groups is not None:
            net.left_out = left_out_probabilities(net.head, feats, ye, np.asarray(groups), settings)
        net.eval()
        members.append(net)
        if progress:
            progress(done + m + 1, done + settings.rocket_members, loss)
        history.append({"member": seed, "kind": "rocket", "features": int(net.head.in_features),
                        "examples": int(len(ye)), "loss": round(loss, 4)})
    return members, history


def _new_member(x: np.ndarray, labels, mean, std, settings, seed: int, alternate: bool = False):
    """Member ``seed``'s kernels (its own random stream) with their biases fitted on ``x``: (member, rng)."""
    torch.manual_seed(settings.seed * 1000 + seed)
    rng = np.random.default_rng([settings.seed, seed])
    net = RocketMember(x.shape[1], len(labels), mean, std, x.shape[2], rng, settings.rocket_biases,
                       settings.rocket_step, alternate)
    net.fit_biases(x, rng)
    return net, rng


def _standardised_features(net: RocketMember, x: np.ndarray) -> torch.Tensor:
    """``net``'s PPV features of ``x`` (in batches), their standardisation kept in ``net``."""
    with torch.no_grad():
        xt = torch.from_numpy(x)
        feats = torch.cat([net.ppv(xt[k:k + 512]) for k in range(0, len(xt), 512)])
        net.ppv_mean.copy_(feats.mean(0, keepdim=True))
        net.ppv_std.copy_(feats.std(0, keepdim=True).clamp(min=STD_FLOOR))
        return (feats - net.ppv_mean) / net.ppv_std


def _fit_head(head: nn.Linear, feats: torch.Tensor, y: torch.Tensor, settings) -> float:
    """Multinomial logistic regression with an L2 penalty of ``settings.rocket_decay`` on the
    weights: convex, so L-BFGS finds the same optimum whatever the seed (AdamW's steps left some
    seeds far from it: a head that called most of one person's activity a gesture)."""
    opt = torch.optim.LBFGS(head.parameters(), lr=1.0, max_iter=settings.rocket_steps, history_size=20,
                            line_search_fn="strong_wolfe", tolerance_grad=1e-7, tolerance_change=1e-10)

    def objective():
        opt.zero_grad()
        loss = (F.cross_entropy(head(feats), y, label_smoothing=settings.rocket_label_smoothing)
                + 0.5 * settings.rocket_decay * head.weight.pow(2).sum())
        loss.backward()
        return loss

    opt.step(objective)
    with torch.no_grad():
        return float(F.cross_entropy(head(feats), y, label_smoothing=settings.rocket_label_smoothing))


LEFT_OUT_STEPS = 20
"""L-BFGS iterations for a head refitted without one take's examples, started from the head fitted
on all of them (the digits' 50 takes, a member of the whole window: the same 48 of 50 named right
as with 100 iterations, in a fifth of the time)."""


def left_out_probabilities(head: nn.Linear, feats: torch.Tensor, y: torch.Tensor, groups: np.ndarray,
                           settings) -> np.ndarray:
    """(takes, labels): each take's probabilities from a copy of ``head`` refitted without the
    examples of that take (``groups``: the take each row of ``feats`` comes from, the take
    itself its first row), from ``head``'s weights, ``LEFT_OUT_STEPS`` iterations at most. The
    member's kernels and its features' standardisation stay those of all the takes."""
    takes = int(groups.max()) + 1
    quick = replace(settings, rocket_steps=LEFT_OUT_STEPS)
    out = np.zeros((takes, head.out_features), dtype=np.float32)
    for take in range(takes):
        rows = groups == take
        refit = copy.deepcopy(head)
        _fit_head(refit, feats[torch.from_numpy(~rows)], y[torch.from_numpy(~rows)], quick)
        first = int(np.flatnonzero(rows)[0])
        with torch.no_grad():
            out[take] = F.softmax(refit(feats[first:first + 1]), dim=-1)[0].numpy()
    return out


RIDGE_PENALTIES = np.logspace(-3, 3, 10)
"""The ridge head's penalties to choose from by leave-one-out error (as MiniRocket's RidgeClassifierCV)."""


def fit_ridge_head(head: nn.Linear, feats: torch.Tensor, y: torch.Tensor, scale: float) -> tuple[float, torch.Tensor]:
    """MiniRocket's head: ridge regression of +1 / -1 targets (one column a label) on the centred
    features, its penalty the one of ``RIDGE_PENALTIES`` with the least leave-one-out error (in
    closed form: from the examples' Gram matrix when they are fewer than the features, else from
    the features' scatter matrix); its scores times ``scale`` become the head's logits (a label
    without examples scores -1). Returns the penalty and, at it, each example's scores from the
    head fitted without it (n, labels): its leave-one-out scores."""
    x = feats.double()
    n = len(x)
    targets = -torch.ones(n, head.out_features, dtype=torch.float64)
    targets[torch.arange(n), y] = 1.0
    x_mean, t_mean = x.mean(0, keepdim=True), targets.mean(0, keepdim=True)
    xc, tc = x - x_mean, targets - t_mean
    dual = n <= x.shape[1]
    values, vectors = torch.linalg.eigh(xc @ xc.T if dual else xc.T @ xc)
    values = values.clamp(min=0)
    z = vectors if dual else xc @ vectors  # the examples' coordinates in the eigenbasis
    zt = z.T @ tc
    best, best_err, best_loo = None, None, None
    for penalty in RIDGE_PENALTIES:
        shrink = values / (values + penalty) if dual else 1.0 / (values + penalty)
        fitted = (z * shrink) @ zt  # the centred predictions
        hat = (z.pow(2) * shrink).sum(1, keepdim=True) + 1.0 / n  # the hat matrix's diagonal (intercept unpenalised)
        residual = (tc - fitted) / (1.0 - hat)  # leave-one-out residuals
        err = residual.pow(2).mean()
        if best_err is None or err < best_err:
            best, best_err, best_loo = float(penalty), err, targets - residual
    coefficients = vectors @ (zt / (values + best)[:, None])  # the same eigenbasis, no second solve
    weight = xc.T @ coefficients if dual else coefficients  # (features, labels)
    with torch.no_grad():
        head.weight.copy_((scale * weight.T).float())
        head.bias.copy_((scale * (t_mean - x_mean @ weight)).float().squeeze(0))
    return best, best_loo


def fit_plain_member(x: np.ndarray, y: np.ndarray, labels, mean, std, settings, seed: int,
                     scale: float) -> RocketMember:
    """A member fitted as MiniRocket is: on the takes as they are (no copies), half its kernels
    pooled over the valid part only (:func:`alternate_split`), a ridge head (:func:`fit_ridge_head`).
    ``left_out`` (not exported): each take's probabilities from the head fitted without that take
    (its leave-one-out scores as logits; the kernels and the features' standardisation stay those
    of all the takes)."""
    net, _ = _new_member(x, labels, mean, std, settings, seed, alternate=True)
    _, loo = fit_ridge_head(net.head, _standardised_features(net, x), torch.as_tensor(y), scale)
    net.left_out = F.softmax(scale * loo, dim=1).float().numpy()
    return net.eval()


class WholeMembers(nn.Module):
    """The whole window's members: ``merged``'s probabilities (members fitted on augmented takes,
    one graph) and, with ``share`` of the say, the mean of the ``plain`` members' (each fitted as
    MiniRocket is: :func:`fit_plain_member`)."""

    def __init__(self, merged: "MergedMembers", plain: list[RocketMember], share: float, split: int | None = None):
        super().__init__()
        self.merged, self.plain, self.share, self.split = merged, nn.ModuleList(plain), share, split
        self.n_members, self.n_plain = merged.n_members + len(plain), len(plain)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        whole, padded = (x[:, :self.split], x[:, self.split:]) if self.split else (x, x)
        plain = torch.stack([F.softmax(m(padded), dim=-1) for m in self.plain]).mean(0)
        return (1.0 - self.share) * self.merged(whole) + self.share * plain


class MergedMembers(nn.Module):
    """Random-convolution members as one graph, for export: each dilation's kernels of all members
    one convolution, their heads one batched product (each head with its features'
    standardisation folded in), the softmax per member, then the mean: the ensemble's
    probabilities (training.model.Ensemble) in fewer, larger steps. ActRecTut's person 2 at one
    take, two members, one thread: 0.51-0.54 ms a window as the ensemble was exported before, 0.41
    with the dense convolutions, 0.37 merged (the best of 15 x 300 runs; benchmarks/README.md)."""

    def __init__(self, members: list[RocketMember]):
        super().__init__()
        first = members[0]
        self.n_members, self.dilations, self.padding = len(members), first.dilations, first.padding
        self.per = len(KERNELS) * first.level.shape[2]  # a member's features of one dilation
        self.register_buffer("mean", first.mean.clone())
        self.register_buffer("std", first.std.clone())
        self.register_buffer("chosen", torch.cat([m.chosen for m in members], dim=1))  # (dilations, M*84, C)
        self.register_buffer("taps", torch.cat([m.taps for m in members], dim=1))
        self.register_buffer("level", torch.cat([m.level for m in members], dim=1))
        weight = torch.stack([m.head.weight / m.ppv_std for m in members])  # (M, K, features)
        self.register_buffer("head_weight", weight.transpose(1, 2).contiguous())  # (M, features, K)
        self.register_buffer("head_bias", torch.stack([m.head.bias - (m.head.weight / m.ppv_std * m.ppv_mean).sum(1)
                                                       for m in members]))  # (M, K)

    @classmethod
    def of(cls, model) -> "MergedMembers | None":
        """The merged graph of ``model`` when it is an ensemble of random-convolution members alone,
        with the same input normalisation; else None."""
        members = list(getattr(model, "members", []))
        if (type(model) is not Ensemble or not members
                or not all(isinstance(m, RocketMember) for m in members)
                or any(not torch.equal(m.mean, members[0].mean) or not torch.equal(m.std, members[0].std)
                       or m.dilations != members[0].dilations for m in members)):
            return None
        return cls(members).eval()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean) / self.std
        feats = []
        for i, (d, p) in enumerate(zip(self.dilations, self.padding)):
            share = shares(x, self.chosen[i], self.taps[i], self.level[i], d, p)  # (n, M*84, q)
            feats.append(share.reshape(-1, self.n_members, self.per))  # each member's, as its own order
        logits = torch.matmul(torch.cat(feats, dim=2).unsqueeze(2), self.head_weight).squeeze(2) + self.head_bias
        return F.softmax(logits, dim=-1).mean(1)
