"""The No-Context encoder: no latent, the simulator gets no material code."""

from __future__ import annotations

from peach.data.batch import TaskBatch
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec


class NoContextEncoder(ContextEncoder):
    """Reads nothing and returns ``EncoderOutput(latents=None)``; ``latent_dim`` is 0.

    Extra hyperparameters from a shared config are accepted and ignored.
    """

    consumes = "none"

    def __init__(self, spec: ModelSpec, **hparams: object) -> None:
        super().__init__(spec)
        self.latent_dim = 0

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        return EncoderOutput(latents=None)
