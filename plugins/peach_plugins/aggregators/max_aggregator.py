"""Masked element-wise max over contexts (the MaNGO public code's choice)."""

from __future__ import annotations

import torch
from torch import Tensor

from peach.interfaces.aggregator import Aggregator


class MaxAggregator(Aggregator):
    def forward(self, latents: Tensor, mask: Tensor) -> Tensor:
        m = mask.bool().unsqueeze(-1)  # [B, C, 1]
        x = torch.where(m, latents, torch.full_like(latents, float("-inf")))
        return x.amax(dim=1)
