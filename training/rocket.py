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

from itertools import combinations

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

TAPS = 9
KERNELS = np.array([[2.0 if i in c else -1.0 for i in range(TAPS)] for c in combinations(range(TAPS), 3)],
                   dtype=np.float32)  # (84, 9)
GOLDEN = (np.sqrt(5) - 1) / 2
STD_FLOOR = 0.05
"""A PPV feature that hardly varied in training is not let to dominate the head live."""


class RocketMember(nn.Module):
    """(n, C, L) raw features -> (n, K) logits."""

    def __init__(self, n_features: int, n_labels: int, mean, std, length: int, rng: np.random.Generator,
                 biases_per_kernel: int = 4, step: float = 0.02, spans: int = 1):
        super().__init__()
        self.spans = spans
        self.edges = [int(v) for v in np.linspace(0, length, spans + 1).round()]
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).view(1, -1, 1))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32).view(1, -1, 1))
        top = max(1.0, (length - 1) / (TAPS - 1))
        self.dilations = sorted({int(d) for d in np.floor(2 ** np.linspace(0, np.log2(top), 6))})
        self.mix = nn.ModuleList()
        self.taps = nn.ModuleList()
        most = min(n_features, 9)
        for d in self.dilations:
            mix = nn.Conv1d(n_features, len(KERNELS), 1, bias=False)
            w = np.zeros((len(KERNELS), n_features, 1), dtype=np.float32)
            for k in range(len(KERNELS)):
                count = int(np.floor(2 ** rng.uniform(0, np.log2(most + 1))))
                w[k, rng.choice(n_features, min(count, n_features), replace=False), 0] = 1.0
            mix.weight.data = torch.from_numpy(w)
            taps = nn.Conv1d(len(KERNELS), len(KERNELS), TAPS, dilation=d, padding=d * (TAPS - 1) // 2,
                             groups=len(KERNELS), bias=False)
            taps.weight.data = torch.from_numpy(KERNELS[:, None, :].copy())
            self.mix.append(mix)
            self.taps.append(taps)
        for p in self.parameters():
            p.requires_grad_(False)
        self.step = step
        n_ppv = len(self.dilations) * len(KERNELS) * biases_per_kernel * spans
        self.register_buffer("bias", torch.zeros(len(self.dilations), len(KERNELS), biases_per_kernel, 1))
        self.register_buffer("scale", torch.ones(len(self.dilations), len(KERNELS), 1, 1))
        self.register_buffer("ppv_mean", torch.zeros(1, n_ppv))
        self.register_buffer("ppv_std", torch.ones(1, n_ppv))
        self.head = nn.Linear(n_ppv, n_labels)

    def _outputs(self, x: torch.Tensor):
        x = (x - self.mean) / self.std
        return [taps(mix(x)) for mix, taps in zip(self.mix, self.taps)]  # each (n, 84, L)

    def fit_biases(self, x: np.ndarray, rng: np.random.Generator) -> None:
        """Each kernel's biases: quantiles (a golden-ratio sequence of levels) of its output on a
        random training example; its step's width from the spread of its outputs."""
        with torch.no_grad():
            outs = self._outputs(torch.from_numpy(x))
        levels = (np.arange(1, self.bias.numel() + 1) * GOLDEN) % 1
        levels = levels.reshape(self.bias.shape[:3])
        bias = np.zeros(self.bias.shape, dtype=np.float32)
        scale = np.zeros(self.scale.shape, dtype=np.float32)
        for i, out in enumerate(outs):
            out = out.numpy()
            for k in range(out.shape[1]):
                example = out[rng.integers(len(out)), k]
                bias[i, k, :, 0] = np.quantile(example, 0.1 + 0.8 * levels[i, k])
                scale[i, k] = self.step * (out[:, k].std() + 1e-6)
        self.bias.copy_(torch.from_numpy(bias))
        self.scale.copy_(torch.from_numpy(scale))

    def ppv(self, x: torch.Tensor) -> torch.Tensor:
        """(n, C, L) -> (n, n_ppv): the share of time each kernel's output is over each bias, in
        each of ``spans`` equal spans of the window (MiniRocket's PPV is the whole window's: blind
        to where in it a kernel fired)."""
        parts = []
        for i, out in enumerate(self._outputs(x)):
            over = torch.sigmoid((out.unsqueeze(2) - self.bias[i]) / self.scale[i])  # (n, 84, q, L)
            if self.spans == 1:
                parts.append(over.mean(-1).flatten(1))
                continue
            parts += [over[..., a:b].mean(-1).flatten(1) for a, b in zip(self.edges[:-1], self.edges[1:])]
        return torch.cat(parts, dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head((self.ppv(x) - self.ppv_mean) / self.ppv_std)


def fit_rocket_members(x, y, labels, mean, std, draw, settings, progress=None):
    """``settings.rocket_members`` members, each with its own kernels' channels and biases; its
    head trained on ``settings.rocket_draws`` epochs' draws (:func:`_fit_head`)."""
    members, history = [], []
    first_seed, done = settings.members, settings.members * settings.max_epochs
    for m in range(settings.rocket_members):
        seed = first_seed + m
        torch.manual_seed(settings.seed * 1000 + seed)
        rng = np.random.default_rng([settings.seed, seed])
        net = RocketMember(x.shape[1], len(labels), mean, std, x.shape[2], rng,
                           settings.rocket_biases, settings.rocket_step, settings.rocket_spans)
        net.fit_biases(x, rng)
        examples = [draw(rng) for _ in range(settings.rocket_draws)]
        xe = torch.from_numpy(np.concatenate([e[0] for e in examples]))
        ye = torch.from_numpy(np.concatenate([e[1] for e in examples]))
        with torch.no_grad():
            feats = torch.cat([net.ppv(xe[k:k + 512]) for k in range(0, len(xe), 512)])
            net.ppv_mean.copy_(feats.mean(0, keepdim=True))
            net.ppv_std.copy_(feats.std(0, keepdim=True).clamp(min=STD_FLOOR))
            feats = (feats - net.ppv_mean) / net.ppv_std
        loss = _fit_head(net.head, feats, ye, settings)
        net.eval()
        members.append(net)
        if progress:
            progress(done + m + 1, done + settings.rocket_members, loss)
        history.append({"member": seed, "kind": "rocket", "features": int(feats.shape[1]),
                        "examples": int(len(ye)), "loss": round(loss, 4)})
    return members, history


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
