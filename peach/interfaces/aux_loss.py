"""``AuxLoss``: a training-only loss on encoder outputs (parameter regression, SDF)."""

from __future__ import annotations

from abc import ABC, abstractmethod

from torch import Tensor, nn

from peach.data.batch import TaskBatch
from peach.interfaces.encoder import EncoderOutput
from peach.interfaces.spec import ModelSpec


class AuxLoss(nn.Module, ABC):
    """Gets the encoder output and the aggregated latent; returns an unscaled scalar loss.

    ``scale`` (from config) multiplies the loss in the total objective.  ``requires`` names
    what it needs from the encoder: ``"latent"`` (the aggregated latent) or ``"tokens"``
    (patch tokens with space-time positions); the trainer refuses incompatible pairs.
    The trainer also passes the encoder's ``tau`` and ``token_dim`` attributes, when the
    encoder has them and the constructor accepts them, so a head matches its encoder.
    """

    requires: str = "latent"

    def __init__(self, spec: ModelSpec, latent_dim: int, scale: float = 1.0) -> None:
        super().__init__()
        self.spec = spec
        self.latent_dim = latent_dim
        self.scale = scale

    @abstractmethod
    def forward(self, enc: EncoderOutput, latent: Tensor | None, batch: TaskBatch) -> Tensor:
        """Unscaled loss (scalar)."""

    def metrics(self) -> dict[str, float]:
        """Extra values to log after the last forward (e.g. parameter MSE)."""
        return {}
