"""``Aggregator``: combine the per-context latents of a task into one task latent."""

from __future__ import annotations

from abc import ABC, abstractmethod

from torch import Tensor, nn

from peach.interfaces.spec import ModelSpec


class Aggregator(nn.Module, ABC):
    """Permutation-invariant over contexts; padded contexts (``mask`` False) must not matter."""

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        self.spec = spec

    @abstractmethod
    def forward(self, latents: Tensor, mask: Tensor) -> Tensor:
        """latents [B, C, d], mask [B, C] bool (at least one True per row) -> [B, d]."""
