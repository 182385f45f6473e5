"""A small temporal CNN: residual dilated convolutions, mean and max pooling, one linear
layer. Input normalisation is inside the network, so the ONNX file takes raw features."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


class GestureCNN(nn.Module):
    def __init__(self, n_features: int, n_labels: int, mean, std, width: int = 48,
                 dilations=(2, 4, 8), dropout: float = 0.2):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).view(1, -1, 1))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32).view(1, -1, 1))
        self.convs = nn.ModuleList([nn.Conv1d(n_features, width, 5, padding=2)] +
                                   [nn.Conv1d(width, width, 3, padding=d, dilation=d)
                                    for d in dilations])
        self.norms = nn.ModuleList([nn.BatchNorm1d(width) for _ in self.convs])
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(2 * width, n_labels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(n, C, L) raw features -> (n, K) logits."""
        x = (x - self.mean) / self.std
        for i, (conv, norm) in enumerate(zip(self.convs, self.norms)):
            y = F.gelu(norm(conv(x)))
            x = y if i == 0 else x + y
        return self.head(self.drop(torch.cat([x.mean(-1), x.amax(-1)], dim=1)))


class Ensemble(nn.Module):
    """Members' softmax averaged: what is exported (probabilities, not logits)."""

    def __init__(self, members: list[GestureCNN]):
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.stack([F.softmax(m(x), dim=1) for m in self.members]).mean(0)
