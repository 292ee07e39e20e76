"""Learned softmax aggregation over contexts (PEACH).

``r = sum_c alpha_c * r_c`` with ``alpha_c = softmax_c(beta * r_c)`` element-wise over the
context axis; ``beta`` is a learnable inverse temperature (init 1).  Padded contexts get
``-inf`` logits, i.e. zero weight.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from peach.interfaces.aggregator import Aggregator
from peach.interfaces.spec import ModelSpec


class SoftmaxAggregator(Aggregator):
    def __init__(self, spec: ModelSpec, beta_init: float = 1.0) -> None:
        super().__init__(spec)
        self.beta = nn.Parameter(torch.tensor(float(beta_init)))

    def forward(self, latents: Tensor, mask: Tensor) -> Tensor:
        m = mask.bool().unsqueeze(-1)  # [B, C, 1]
        x = torch.where(m, latents, torch.zeros_like(latents))  # padded values may be anything
        logits = (self.beta * x).masked_fill(~m, float("-inf"))
        w = torch.softmax(logits, dim=1)
        return (w * x).sum(dim=1)
