"""Masked mean over contexts."""

from __future__ import annotations

import torch
from torch import Tensor

from peach.interfaces.aggregator import Aggregator


class MeanAggregator(Aggregator):
    def forward(self, latents: Tensor, mask: Tensor) -> Tensor:
        m = mask.bool().unsqueeze(-1)  # [B, C, 1]
        x = torch.where(m, latents, torch.zeros_like(latents))
        return x.sum(dim=1) / m.sum(dim=1).clamp_min(1).to(latents.dtype)
