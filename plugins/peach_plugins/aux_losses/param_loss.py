"""Auxiliary regression of the normalised physical parameters from the task latent."""

from __future__ import annotations

from collections.abc import Sequence

import torch.nn.functional as F
from torch import Tensor

from peach.data.batch import TaskBatch
from peach.errors import ConfigError
from peach.interfaces.aux_loss import AuxLoss
from peach.interfaces.encoder import EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.nn.mlp import mlp


class ParamLoss(AuxLoss):
    """``MSE(MLP(r), params)`` on the aggregated latent ``r [B, d]`` and ``batch.params [B, A]``
    (normalised to [-1, 1]); paper scale 0.02."""

    requires = "latent"

    def __init__(
        self,
        spec: ModelSpec,
        latent_dim: int,
        scale: float = 0.02,
        hidden: Sequence[int] | int = (128, 128),
        activation: str = "gelu",
    ) -> None:
        super().__init__(spec, latent_dim, scale)
        if latent_dim <= 0:
            raise ConfigError("the param aux loss needs an encoder that provides a latent")
        if spec.n_params <= 0:
            raise ConfigError("the param aux loss needs a scene with physical parameters")
        self.head = mlp(latent_dim, spec.n_params, hidden, activation)
        self._last: Tensor | None = None

    def predict(self, latent: Tensor) -> Tensor:
        """Predicted normalised parameters ``[B, A]`` from the task latent ``[B, d]``."""
        return self.head(latent)

    def forward(self, enc: EncoderOutput, latent: Tensor | None, batch: TaskBatch) -> Tensor:
        if latent is None:
            raise ConfigError("the param aux loss got no latent (No-Context encoder?)")
        loss = F.mse_loss(self.predict(latent), batch.params.to(latent.dtype))
        self._last = loss.detach()
        return loss

    def metrics(self) -> dict[str, float]:
        return {} if self._last is None else {"param_mse": float(self._last)}
