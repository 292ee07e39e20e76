import torch
from torch import nn

from peach.data.batch import TaskBatch
from peach.interfaces import ContextEncoder, EncoderOutput, ModelSpec


class MeanPointEncoder(ContextEncoder):
    """Mean and std of each observed frame's points -> MLP -> one latent per context."""

    consumes = "points"

    def __init__(self, spec: ModelSpec, hidden: int = 64) -> None:
        super().__init__(spec)
        self.net = nn.Sequential(
            nn.Linear(2 * spec.dim * spec.n_observed, hidden),
            nn.GELU(),
            nn.Linear(hidden, self.latent_dim),
        )

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        pc = batch.context.pc_pos  # [B, C, K, P, D]
        feats = torch.cat([pc.mean(3), pc.std(3)], dim=-1).flatten(2)  # [B, C, 2*K*D]
        return EncoderOutput(latents=self.net(feats))  # [B, C, d]
