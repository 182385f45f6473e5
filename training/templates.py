"""Nearest-template matching by dynamic time warping, inside the exported network, blended with
the CNN ensemble for isolated takes (trimmed windows).

With one or two takes a gesture, the CNN has seen too little to know which differences between
performances matter; a take's nearest recorded take under time warping (1-NN DTW, the strongest
simple peer there) errs on other takes than the CNN does. The blend: ``1 - weight`` of the CNN's
probabilities plus ``weight`` of the templates' (a softmax over the gestures of each one's nearest
distance relative to the nearest of all; none for rest). The templates speak for gestures only, so
with weight 0.5 and the recommended threshold of 0.7 they can never make a detection alone: a
gesture needs 0.4 from the CNN as well. Chosen on the digits' validation parts, checked on the
earable's (benchmarks/README.md); letting the CNN's rest probability shrink the templates' share
instead made them silent on just the takes where the CNN was unsure (earable session 5, 3 takes:
0.980, the CNN's own figure, against 0.996).

Beside the templates, random-convolution members (training/rocket.py) on the same whole-window
channels take ``whole_rocket_share`` of the whole window's say (:func:`whole_rockets`; some fitted on
augmented takes, ``whole_plain`` as MiniRocket is, on the takes as they are): the take's
tempo and length, which trimming and stretching hide, are what tells walking from running
(BasicMotions). They too are fitted on gestures alone, so the whole window still gives at most
``weight``. They are fitted before the CNNs (:func:`takes_rockets`), as they also say which pieces
of a take are its gesture itself and so no null example (:func:`own_pieces`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from hmi.recognition.dataset import REST
from hmi.recognition.features import TEMPLATE_POINTS
from training.augment import AugmentSettings, augment
from training.rocket import MergedMembers, WholeMembers, fit_plain_member, fit_rocket_members

FAR = 1e30
"""Stands for 'no path' in the warping table and 'no template' for a class (finite, so no
inf - inf in the graph)."""


def z_normalised(x: torch.Tensor) -> torch.Tensor:
    """Each channel of each window to mean 0, sd 1 over time (a constant channel to 0)."""
    x = x - x.mean(-1, keepdim=True)
    return x / (x.pow(2).mean(-1, keepdim=True).sqrt() + 1e-9)


def resampling_matrix(n_in: int, n_out: int) -> np.ndarray:
    """(n_in, n_out): ``x @ M`` resamples ``x``'s last axis linearly from n_in to n_out points."""
    at = np.linspace(0, n_in - 1, n_out)
    lo = np.minimum(np.floor(at).astype(int), n_in - 2)
    frac = at - lo
    m = np.zeros((n_in, n_out), dtype=np.float32)
    m[lo, np.arange(n_out)] = 1 - frac
    m[lo + 1, np.arange(n_out)] += frac
    return m


def dtw(x: torch.Tensor, templates: torch.Tensor, tables: dict[str, torch.Tensor]) -> torch.Tensor:
    """(n, C, P) windows and (T, C, P) templates -> (n, T) DTW distances (squared Euclidean cost
    summed along the best path, no band: as aeon's ``dtw_distance``).

    The table is filled an anti-diagonal at a time (each needs the two before), from both corners
    at once — forward from (0, 0) and backward from (P-1, P-1), as the forward pass of the table
    turned round (the window and the templates reversed in time), stacked in one tensor — up to
    the middle anti-diagonal, where the best path either has a cell (forward + backward - that
    cell's cost) or steps diagonally across it. Every cell's cost comes from one matrix product:
    |x_i - t_j|^2 as [x_i, |x_i|^2, 1] . [-2 t_j, 1, |t_j|^2], the templates' side a function of
    constants that onnxruntime folds when it loads the model, with one more point j = P whose
    cost is FAR ('no path'). A gather of constant indices lays the cells out by anti-diagonal d
    and row i (cell (i, d - i), or the FAR point where that is outside the table), with one more
    row, P, always FAR: row 0's row before it. Then P - 1 steps of a gather of rows (row i - 1 to
    row i), two minima and a sum; no shape arithmetic in the graph. One product and one gather
    instead of products by row and element-wise sums, and no FAR added to row 0 each step: the
    warping alone at the budget case's sizes (30 templates, 6 channels) 0.39 -> 0.24 ms a window,
    its whole model 1.00 -> 0.83 ms (benchmarks/README.md). ``tables``: :func:`warping_tables`."""
    n, p, t = x.shape[0], x.shape[-1], templates.shape[0]
    both = torch.stack([x, x[..., tables["reverse"]]]).transpose(2, 3)  # (2, n, P, C)
    points = torch.cat([both, both.pow(2).sum(-1, keepdim=True), torch.ones_like(both[..., :1])], -1)
    cost = torch.matmul(points, _cost_factors(templates, tables)[:, None])  # (2, n, P rows, (P + 1) * T)
    cost = cost.reshape(2, n, p * (p + 1), t)[:, :, tables["cell"]]  # (2, n, P diagonals, P + 1 rows, T)
    steps = cost.unbind(2)  # each (2, n, P + 1 rows, T)
    up = tables["up"]
    last, before, shifted_before = steps[0], None, None
    for d in range(1, p):
        shifted = last[:, :, up]  # (i - 1, j) from the last diagonal; row 0 gets row P's FAR
        best = torch.minimum(last, shifted)  # (i, j - 1) or (i - 1, j)
        if shifted_before is not None:
            best = torch.minimum(best, shifted_before)  # (i - 1, j - 1)
        before, shifted_before, last = last, shifted, steps[d] + best
    reverse = tables["reverse"]
    forward, backward = last[0, :, :p], last[1][:, reverse]
    through = (forward + backward - steps[p - 1][0, :, :p]).amin(1)  # a cell on the middle diagonal
    across = (before[0][:, up][:, :p] + before[1][:, reverse]).amin(1)  # (i-1, j-1) -> (i, j) over it
    # a window equal to a template: 0, not the product's rounding below it
    return torch.minimum(through, across).clamp(min=0)


def _cost_factors(templates: torch.Tensor, tables: dict[str, torch.Tensor]) -> torch.Tensor:
    """(T, C, P) -> (2, C + 2, (P + 1) * T): for each point j of each template, forward and turned
    round, the factors [-2 t_j, 1, |t_j|^2] of [x_i, |x_i|^2, 1]; point P's are [0, 0, FAR]."""
    turned = torch.stack([templates, templates[..., tables["reverse"]]]).permute(0, 2, 3, 1)  # (2, C, P, T)
    factors = torch.cat([-2 * turned, torch.ones_like(turned[:, :1]), turned.pow(2).sum(1, keepdim=True)], 1)
    far = torch.zeros_like(factors[:, :, :1])
    far[:, -1] = FAR
    return torch.cat([factors, far], 2).flatten(2)


def warping_tables(p: int) -> dict[str, np.ndarray]:
    """For :func:`dtw` at P points: ``cell``, for diagonal d and row i, the cell (i, d - i) of the
    P x (P + 1) costs (point P the FAR one, also where d - i < 0 and for row P); ``up`` gathers row
    i - 1 into row i and row P into row 0; ``reverse`` turns the points (and a diagonal's rows)
    round."""
    d, i = np.meshgrid(np.arange(p), np.arange(p), indexing="ij")
    cell = i * (p + 1) + np.where(d - i >= 0, d - i, p)  # (P diagonals, P rows)
    cell = np.concatenate([cell, np.full((p, 1), p)], 1)  # row P: row 0's FAR point
    return {"cell": cell.astype(np.int64), "up": np.concatenate([[p], np.arange(p)]).astype(np.int64),
            "reverse": np.arange(p)[::-1].copy().astype(np.int64)}


class TemplateBlend(nn.Module):
    """The CNN ensemble on the window's features, nearest templates on its whole-window channels.

    ``x[:, :n_cnn]`` are the CNN's channels; the next ``n_whole`` the window untrimmed, resampled to
    the spec's length (features.py), here z-normalised and resampled to TEMPLATE_POINTS; any rows
    after them (the take zero-padded) are the members' alone."""

    def __init__(self, ensemble: nn.Module, n_cnn: int, whole: np.ndarray, template_labels: list[int],
                 n_labels: int, weight: float, tau: float, rockets: nn.Module | None = None,
                 rocket_share: float = 0.0, identity: float = 0.0, rest: int | None = None,
                 n_whole: int | None = None):
        super().__init__()
        self.n_whole = n_whole or whole.shape[1]
        whole = whole[:, :self.n_whole]
        self.ensemble, self.n_cnn, self.weight, self.tau, self.identity = ensemble, n_cnn, weight, tau, identity
        gestures = np.ones((1, n_labels), dtype=np.float32)
        gestures[0, n_labels - 1 if rest is None else rest] = 0.0
        self.register_buffer("gestures", torch.from_numpy(gestures))
        self.rockets, self.rocket_share = rockets, rocket_share if rockets is not None else 0.0
        self.register_buffer("to_points", torch.from_numpy(resampling_matrix(whole.shape[-1], TEMPLATE_POINTS)))
        self.register_buffer("templates", self._points(torch.from_numpy(whole)))
        mask = np.full((len(template_labels), n_labels), FAR, dtype=np.float32)
        mask[np.arange(len(template_labels)), template_labels] = 0.0
        self.register_buffer("class_mask", torch.from_numpy(mask))
        tables = warping_tables(TEMPLATE_POINTS)
        self.warping = list(tables)
        for name, table in tables.items():
            self.register_buffer(f"warping_{name}", torch.from_numpy(table))
        self.card = {"count": len(template_labels), "points": TEMPLATE_POINTS, "weight": weight, "tau": tau,
                     "rocket_members": getattr(rockets, "n_members", 0), "rocket_share": self.rocket_share,
                     "identity": identity, "plain_members": getattr(rockets, "n_plain", 0),
                     "plain_share": getattr(rockets, "share", 0.0)}

    @property
    def members(self):
        """The ensemble's CNNs (their normalisation goes into the contract)."""
        return self.ensemble.members

    def _points(self, whole: torch.Tensor) -> torch.Tensor:
        return z_normalised(whole @ self.to_points)

    def template_distances(self, x: torch.Tensor) -> torch.Tensor:
        """(n, T): each window's warping distance to each template."""
        return dtw(self._points(x[:, self.n_cnn:self.n_cnn + self.n_whole]), self.templates,
                   {name: getattr(self, f"warping_{name}") for name in self.warping})

    def template_probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """(n, K): a softmax over the gestures of -(nearest / nearest of all - 1) / tau."""
        dist = self.template_distances(x)
        nearest = (dist[:, :, None] + self.class_mask[None]).amin(1)  # (n, K)
        relative = (nearest + 1e-6) / (nearest.amin(1, keepdim=True) + 1e-6)
        return F.softmax(-(relative - 1.0) / self.tau, dim=1)

    def whole_probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """(n, K): the whole window's say — the templates', and, with ``rockets``, ``rocket_share``
        of it theirs (random-convolution members on the whole-window channels)."""
        p = self.template_probabilities(x)
        if self.rockets is None:
            return p
        return (1.0 - self.rocket_share) * p + self.rocket_share * self.rockets(x[:, self.n_cnn:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``1 - weight`` of the CNN's probabilities and ``weight`` of the whole window's; then, with
        ``identity``, that share of the CNN's say for the gestures (all but its rest) goes by the
        whole window's choice among them instead of its own. Rest stays the CNN's alone, so the
        whole window still cannot make a detection by itself: a window the CNN calls rest gives a
        gesture at most ``weight``."""
        cnn, whole = self.ensemble(x[:, :self.n_cnn]), self.whole_probabilities(x)
        out = (1.0 - self.weight) * cnn + self.weight * whole
        if not self.identity:
            return out
        cnn_gestures = (1.0 - self.weight) * cnn * self.gestures  # (n, K), rest's 0
        chosen = whole * self.gestures
        chosen = chosen / (chosen.sum(1, keepdim=True) + 1e-12)  # the whole window's choice among the gestures
        return out + self.identity * (cnn_gestures.sum(1, keepdim=True) * chosen - cnn_gestures)


def with_templates(model: nn.Module, x: np.ndarray, y: np.ndarray, n_takes: int, n_cnn: int,
                   labels: list[str], settings, rockets: nn.Module | None = None,
                   n_whole: int | None = None) -> TemplateBlend:
    """The ensemble blended with the first ``settings.templates_per_gesture`` takes of each
    gesture as templates (``x``'s first ``n_takes`` rows are the dataset's takes, in order) and
    ``rockets``, the whole window's members (:func:`takes_rockets`, fitted before the CNNs)."""
    rest, picked, count = labels.index(REST), [], {}
    for i in range(n_takes):
        if y[i] != rest and count.get(y[i], 0) < settings.templates_per_gesture:
            count[y[i]] = count.get(y[i], 0) + 1
            picked.append(i)
    blend = TemplateBlend(model, n_cnn, x[picked, n_cnn:], [int(y[i]) for i in picked], len(labels),
                          settings.template_weight, settings.template_tau, rockets, settings.whole_rocket_share,
                          settings.whole_identity, rest, n_whole).eval()
    blend.card["per_gesture"] = settings.templates_per_gesture
    takes = [i for i in range(n_takes) if y[i] != rest]  # the rows the whole window's members were fitted on
    weigh_parts(blend, x[takes], y[takes], [takes.index(i) for i in picked], settings.part_weight_per_left_out)
    return blend


def weigh_parts(blend: TemplateBlend, x: np.ndarray, y: np.ndarray, picked: list[int], per_left_out: float) -> None:
    """The whole window's say shared among its parts — the templates, the members fitted on
    augmented takes, the ones fitted as MiniRocket is — for this person: each part's default share
    (1 - ``whole_rocket_share``; ``whole_rocket_share`` x (1 - ``whole_plain_share``);
    ``whole_rocket_share`` x ``whole_plain_share``: a third each) times exp(``per_left_out`` x the
    share of the gesture takes it names right with that take left out), normalised. Which part is
    strongest differs by person and sensor (on the validation parts: the Wiimote's single channel
    the MiniRocket-style one, 0.56-0.75 against 0.475-0.62; the digits the templates and the
    augmented members; BasicMotions both kinds of members, the templates far behind), and the takes
    left out say so too (benchmarks/README.md). Only takes of gestures with 2 or more (a single
    take left out leaves its gesture nothing); none such (one take each), or no members' figures:
    the defaults. ``x``, ``y``: the gesture takes as :func:`takes_rockets` fitted them; ``picked``:
    which of them are the templates. Sets ``blend.rocket_share`` and the members' ``share``, and
    the card's figures."""
    rockets = blend.rockets
    said = getattr(rockets, "left_out", None)
    kept = np.bincount(y)[y] >= 2
    if not per_left_out or said is None or not kept.any():
        return
    with torch.no_grad():
        dist = blend.template_distances(torch.from_numpy(np.ascontiguousarray(x))).numpy()
    dist[picked, np.arange(len(picked))] = np.inf  # a take is not its own template
    template_of = np.array([int(y[i]) for i in picked])
    named = {"templates": template_of[dist.argmin(1)]} | {part: p.argmax(1) for part, p in said.items()}
    accuracy = {part: float((pred[kept] == y[kept]).mean()) for part, pred in named.items()}
    plain = said.get("plain") is not None
    prior = {"templates": 1.0 - blend.rocket_share,
             "augmented": blend.rocket_share * (1.0 - rockets.share if plain else 1.0),
             **({"plain": blend.rocket_share * rockets.share} if plain else {})}
    top = max(accuracy.values())
    weight = {part: prior[part] * np.exp(per_left_out * (accuracy[part] - top)) for part in prior}
    total = sum(weight.values())
    blend.rocket_share = float(1.0 - weight["templates"] / total)
    if plain:
        rockets.share = float(weight["plain"] / (weight["plain"] + weight["augmented"]))
    blend.card.update(rocket_share=blend.rocket_share, plain_share=float(getattr(rockets, "share", 0.0)),
                      left_out_named={part: round(a, 3) for part, a in accuracy.items()},
                      left_out_takes=int(kept.sum()))


def takes_rockets(x: np.ndarray, y: np.ndarray, n_cnn: int, labels: list[str], settings,
                  n_whole: int | None = None) -> nn.Module | None:
    """:func:`whole_rockets` on the gesture takes' whole-window channels (``x``: the takes' rows)."""
    gestures = y != labels.index(REST)
    return whole_rockets(x[gestures, n_cnn:], y[gestures], labels, settings, n_whole)


def left_out(rockets: nn.Module | None, y: np.ndarray, labels: list[str]) -> dict | None:
    """How the gesture takes fare left out one at a time: each named by the whole window's member
    fitted as MiniRocket is (training.rocket.fit_plain_member) with its head fitted without that
    take, in closed form (its kernels stay those of every take). A model of one take fewer, and one
    part of the model: a therapist's guide to which gestures look alike, not the model's accuracy.
    ``y``: the gesture takes' labels, as :func:`takes_rockets` fits them. Only gestures of 2 or more
    takes (a single take left out leaves its gesture nothing to be named by). {"takes", "named",
    "confused": {gesture: {taken for: count}}}; None without such a member or such gestures."""
    plain = getattr(rockets, "plain", None)
    if not plain:
        return None
    named = plain[0].left_out.argmax(1)
    counts = np.bincount(y, minlength=len(labels))
    kept = counts[y] >= 2
    if not kept.any():
        return None
    confused: dict[str, dict[str, int]] = {}
    for truth, said in zip(y[kept], named[kept]):
        if truth != said:
            row = confused.setdefault(labels[truth], {})
            row[labels[said]] = row.get(labels[said], 0) + 1
    return {"takes": int(kept.sum()), "named": int((y[kept] == named[kept]).sum()), "confused": confused}


def left_out_described(said: dict) -> str:
    """:func:`left_out`'s figures in words (the model card's and ``hmi train``'s)."""
    head = (f"each gesture take left out in turn: the model's MiniRocket-style part, refitted without it, named "
            f"{said['named']} of {said['takes']} right (as a model of one take fewer would)")
    if not said["confused"]:
        return head
    pairs = sorted(((n, truth, other) for truth, row in said["confused"].items() for other, n in row.items()),
                   key=lambda p: (-p[0], p[1], p[2]))
    named = ", ".join(f"{truth} taken for {other} ({n})" for n, truth, other in pairs)
    return f"{head}; {named}: these look alike to it"


def own_pieces(rockets: nn.Module | None, labels: list[str], n_cnn: int, share: float):
    """For training.examples.null_examples: a judge that takes a piece of a take for its own
    gesture when the whole window's members (:func:`whole_rockets`, never trained on rest) give
    it at least ``share`` of it. On BasicMotions' validation part at one take (seed 0) the model
    called 4 of its 36 takes rest (0.861), the CNN having learned 'no gesture' from pieces of
    steady movements, where the members alone got every take right. None (every piece kept)
    without members or at a ``share`` of 1 or more (a saturated softmax can give exactly 1)."""
    if rockets is None or share >= 1:
        return None

    def judge(features: np.ndarray, of: list[str]) -> np.ndarray:
        with torch.no_grad():
            p = rockets(torch.from_numpy(np.ascontiguousarray(features[:, n_cnn:], dtype=np.float32))).numpy()
        return p[np.arange(len(of)), [labels.index(lab) for lab in of]] >= share

    return judge


def whole_rockets(whole: np.ndarray, y: np.ndarray, labels: list[str], settings,
                  n_whole: int | None = None) -> nn.Module | None:
    """``settings.whole_rockets`` random-convolution members (training/rocket.py) on the takes'
    whole-window channels, as one graph (the ``whole_plain`` ones beside it); None for none. Each
    head is fitted on the gestures' takes and their augmented copies (at least
    ``settings.whole_rocket_examples`` in all), never on rest: like the templates, they say which
    gesture a movement is, not whether it is one. With
    ``settings.whole_plain``, that many more fitted as MiniRocket is (training.rocket.fit_plain_member:
    the takes as they are, a ridge head) take ``settings.whole_plain_share`` of their say
    (training.rocket.WholeMembers): the augmented copies that help the digits hurt the Wiimote
    (benchmarks/README.md, bench_archive.py). With ``n_whole`` fewer than ``whole``'s rows, the
    rows after the first ``n_whole`` are the take zero-padded (``FeatureSpec.padded_s``): the plain
    members read those, the others the first ``n_whole``."""
    if settings.whole_rockets <= 0 or len(set(y.tolist())) < 2:
        return None
    split = n_whole if n_whole and whole.shape[1] > n_whole else None  # padded rows after: the plain members'
    padded = whole[:, split:] if split else whole
    whole = whole[:, :split] if split else whole
    mean, std = whole.mean(axis=(0, 2)), whole.std(axis=(0, 2)) + 1e-6
    pmean, pstd = (padded.mean(axis=(0, 2)), padded.std(axis=(0, 2)) + 1e-6) if split else (mean, std)
    own = replace(settings, members=(settings.members or 0) + (settings.rocket_members or 0),  # seeds of their own
                  rocket_members=settings.whole_rockets, rocket_draws=1)
    copies = int(np.ceil(settings.whole_rocket_examples / len(whole))) if settings.whole_rocket_examples else 0
    names = tuple(f"c{i}" for i in range(whole.shape[1]))  # unnamed: no x/y/z axes, so no rotation (as chosen)

    def draw(rng):
        if not copies:
            return whole, y
        more = augment(np.repeat(whole, copies, 0), names, std, rng, AugmentSettings(), [])
        return np.concatenate([whole, more]), np.concatenate([y, np.repeat(y, copies)])

    # each take's examples (itself, then its copies), to leave out together: only when some gesture
    # has a take to spare (training.templates.weigh_parts)
    groups = (np.concatenate([np.arange(len(whole)), np.repeat(np.arange(len(whole)), copies)])
              if settings.part_weight_per_left_out and np.bincount(y).max() >= 2 else None)
    members, _ = fit_rocket_members(whole, y, labels, mean, std, draw, own, groups=groups)
    plain = [fit_plain_member(padded, y, labels, pmean, pstd, own, own.members + settings.whole_rockets + i,
                              settings.whole_plain_scale) for i in range(settings.whole_plain)]
    merged = MergedMembers(members).eval()
    out = WholeMembers(merged, plain, settings.whole_plain_share, split).eval() if plain else merged
    out.left_out = None  # each part's probabilities for the takes left out (training.templates.weigh_parts)
    if groups is not None:
        out.left_out = {"augmented": np.mean([m.left_out for m in members], axis=0)}
        if plain:
            out.left_out["plain"] = np.mean([m.left_out for m in plain], axis=0)
    return out
