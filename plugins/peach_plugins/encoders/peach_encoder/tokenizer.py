"""Point-MAE mini-PointNet patch tokenizer.

Per patch of k points with F features (Point-MAE's widths in brackets):

    h = Lin(F -> w1) -> BN -> ReLU -> Lin(w1 -> w2)            [3 -> 128 -> 256]
    h = [max_k h (broadcast to every point), h]                 [512]
    h = Lin(2 w2 -> w3) -> BN -> ReLU -> Lin(w3 -> d)          [512 -> 512 -> d]
    s = max_k h                                                 [d]

Point-MAE writes the pointwise layers as ``Conv1d(kernel=1)`` on ``[patches, C, k]``; a Linear
on channels-last ``[patches, k, C]`` is the same map, and ``BatchNorm1d`` over all
``patches * k`` points is the same normalisation.  The Linear on the concatenation
``[global, local]`` is evaluated as ``W_g global + W_l local`` (same weights, same result):
the global term once per patch, and the concatenated tensor is never built.

Batch statistics are taken over every point of every patch in the call, so callers must leave
padding out (the encoder does).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch.nn.functional as F
from torch import Tensor, nn


class PointBatchNorm(nn.BatchNorm1d):
    """BatchNorm1d over the last (channel) axis of a tensor of any leading shape."""

    def forward(self, x: Tensor) -> Tensor:
        return super().forward(x.reshape(-1, x.shape[-1])).reshape(x.shape)


class PointMAETokenizer(nn.Module):
    """``[..., k, in_dim]`` point features of patches -> ``[..., out_dim]`` patch embeddings."""

    def __init__(self, in_dim: int, out_dim: int, widths: Sequence[int] = (128, 256, 512)) -> None:
        super().__init__()
        if len(widths) != 3:
            raise ValueError(f"tokenizer_widths must have 3 entries (w1, w2, w3), got {widths}")
        w1, w2, w3 = (int(w) for w in widths)
        self.in_dim, self.out_dim, self.w2 = in_dim, out_dim, w2
        self.first = nn.Sequential(
            nn.Linear(in_dim, w1), PointBatchNorm(w1), nn.ReLU(inplace=True), nn.Linear(w1, w2)
        )
        self.mix = nn.Linear(2 * w2, w3)  # acts on [global (first w2), local (last w2)]
        self.second = nn.Sequential(
            PointBatchNorm(w3), nn.ReLU(inplace=True), nn.Linear(w3, out_dim)
        )

    def forward(self, x: Tensor) -> Tensor:
        if x.shape[-1] != self.in_dim:
            raise ValueError(f"expected {self.in_dim} point features, got {tuple(x.shape)}")
        lead, k = x.shape[:-2], x.shape[-2]
        x = x.reshape(-1, k, self.in_dim)  # [n, k, F]
        h = self.first(x)  # [n, k, w2]
        g = h.amax(dim=1, keepdim=True)  # [n, 1, w2]
        w = self.mix.weight
        h = F.linear(h, w[:, self.w2 :]) + F.linear(g, w[:, : self.w2], self.mix.bias)
        h = self.second(h)  # [n, k, d]
        return h.amax(dim=1).reshape(*lead, self.out_dim)
