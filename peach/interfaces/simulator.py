"""``Simulator``: initial mesh state + known inputs + task latent -> predicted trajectory."""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch
from torch import Tensor, nn

from peach.data.batch import TargetBatch
from peach.interfaces.spec import ModelSpec


def masked_rollout_mse(
    pred: Tensor, target: TargetBatch, per_step: bool = False, per_sample: bool = False
) -> Tensor:
    """MSE over predicted nodes and dims, per time step, then mean over steps 1..T-1.

    pred [B, T, N, D] -> scalar; [T-1] per step (mean over the batch) when ``per_step``;
    [B] per sample when ``per_sample``.
    """
    w = target.predicted[:, None, :, None].to(pred.dtype)  # [B, 1, N, 1]
    err = (pred[:, 1:] - target.mesh_pos[:, 1:]) ** 2 * w
    denom = (w.sum(dim=(2, 3)) * pred.shape[-1]).clamp_min(1.0)  # [B, 1]
    step = err.sum(dim=(2, 3)) / denom  # [B, T-1]
    if per_sample:
        return step.mean(1)
    return step.mean(0) if per_step else step.mean()


class Simulator(nn.Module, ABC):
    """Predicts a whole mesh trajectory.

    ``latent`` is the aggregated material code [B, d], or None for No Context.  The constructor
    receives the ``ModelSpec`` and ``latent_dim`` (0 when the encoder provides no latent) plus
    the simulator's config hyperparameters.  Implementations must keep clamped nodes (type 1)
    at their initial position and scripted colliders (type 2) on their known path.
    """

    def __init__(self, spec: ModelSpec, latent_dim: int) -> None:
        super().__init__()
        self.spec = spec
        self.latent_dim = latent_dim

    @abstractmethod
    def rollout(self, target: TargetBatch, latent: Tensor | None) -> Tensor:
        """Full prediction [B, T, N, D] from ``target``'s frame 0 and known inputs."""

    def training_loss(self, target: TargetBatch, latent: Tensor | None) -> Tensor:
        """Training objective; trajectory simulators use the full-rollout MSE.

        Step-based simulators override this with their one-step objective.
        """
        return masked_rollout_mse(self.rollout(target, latent), target)

    @staticmethod
    def impose_known(pred: Tensor, target: TargetBatch) -> Tensor:
        """Clamped nodes stay at frame 0, scripted colliders follow their given path."""
        nt = target.node_type[:, None, :, None]  # [B, 1, N, 1]
        pred = torch.where(nt == 1, target.mesh_pos[:, :1].expand_as(pred), pred)
        return torch.where(nt == 2, target.mesh_pos, pred)
