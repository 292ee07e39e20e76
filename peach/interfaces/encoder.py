"""``ContextEncoder``: one context observation sequence -> one latent per context."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Literal

from torch import Tensor, nn

from peach.data.batch import ContextBatch, TaskBatch
from peach.interfaces.spec import ModelSpec


@dataclass
class EncoderOutput:
    latents: Tensor | None  # [B, C, d] one latent per context trajectory; None for no context
    tokens: Tensor | None = None  # [B, C, M, d_tok] patch tokens (point encoders, SDF aux)
    token_pos: Tensor | None = None  # [B, C, M, D + 1] space-time centres of the tokens
    # [K'] indices of the observed frames the tokens were built from (None: all K frames), so
    # that a loss on the tokens (the SDF aux) can ask about the frames they saw
    frames: Tensor | None = None


class ContextEncoder(nn.Module, ABC):
    """Encodes each context trajectory of a task independently.

    Subclasses set ``consumes`` to say which part of the context they read: ``"points"``
    (``ContextBatch.pc_*``), ``"mesh"`` (``ContextBatch.mesh_pos``: privileged), ``"params"``
    (the ground-truth parameters, for the Oracle) or ``"none"``.  The constructor receives the
    ``ModelSpec`` and the hyperparameters of the encoder's config as keyword arguments.

    ``latent_dim`` is the size of the latents produced (0 when there are none).  An encoder
    whose ``provides_latent`` is False is the No-Context variant: the simulator gets no code.
    ``returns_tokens`` says that ``forward`` fills ``EncoderOutput.tokens``/``token_pos``,
    which the SDF aux loss needs; the trainer checks it at start-up.
    """

    consumes: ClassVar[Literal["points", "mesh", "params", "none"]] = "points"
    returns_tokens: ClassVar[bool] = False

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        self.spec = spec
        self.latent_dim = spec.latent_dim

    @property
    def provides_latent(self) -> bool:
        return self.latent_dim > 0

    @abstractmethod
    def forward(self, batch: TaskBatch) -> EncoderOutput:
        """Encode ``batch.context`` (and, for the Oracle only, ``batch.params``)."""

    @staticmethod
    def context(batch: TaskBatch) -> ContextBatch:
        return batch.context
