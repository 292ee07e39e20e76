"""MaNGO's mesh-context encoder.

Reads the ground-truth mesh trajectories of the context (``ContextBatch.mesh_pos
[B, C, T, N, D]``, privileged information that a real sensor does not give) and, for each
context trajectory independently:

1. per node, the frame features ``[(x_t - x_0) / s, x_0]`` (``2 D`` channels over ``T`` frames) go
   through a 1D CNN over time (``TemporalCNN``: 4 x (Conv1d k3 -> activation -> MaxPool 2),
   then a global max over time);
2. the CNN feature is concatenated with ``x_0`` and an MLP gives a per-node feature
   (DeepSets' phi);
3. masked mean over the real nodes (``ContextBatch.mesh_node_mask``), then an MLP (rho) ->
   the context latent ``[latent_dim]``.

Only real nodes of real contexts are computed (they are gathered first), so padded nodes and
padded contexts (``mask`` False) cannot influence anything, even when they hold NaN; the
latents of padded contexts are zeros.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from peach.data.batch import TaskBatch
from peach.errors import ConfigError, DataError
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.encoders.mango_mesh_encoder.temporal_cnn import TemporalCNN
from peach_plugins.nn.mlp import mlp


class MangoMeshEncoder(ContextEncoder):
    """Mesh trajectories ``[B, C, T, N, D]`` -> latents ``[B, C, latent_dim]``.

    ``width``: hidden and output width of the per-node MLP and hidden width of the set MLP;
    ``cnn_widths``: channels of the temporal conv blocks; ``n_pool``: how many of them (the
    first) end with a max-pool of 2; ``activation``: used everywhere.

    ``displacement_scale`` ``s`` divides the displacement channels: ``1.0`` feeds them in
    normalised coordinates, ``"auto"`` in units of the scene's RMS displacement
    (``spec.disp_scale``). Where the motion is small against the mesh (the Sheet: RMS 0.03
    against positions of ~0.7), the node mean leaves the contexts' latents almost equal at
    initialisation, and ``"auto"`` makes their differences larger.
    """

    consumes = "mesh"

    def __init__(
        self,
        spec: ModelSpec,
        width: int = 128,
        cnn_widths: Sequence[int] = (32, 64, 64, 128),
        n_pool: int = 4,
        activation: str = "leaky_relu",
        displacement_scale: float | str = "auto",
    ) -> None:
        super().__init__(spec)
        if self.latent_dim <= 0:
            raise ConfigError("the mango_mesh encoder needs spec.latent_dim > 0")
        if width < 1:
            raise ConfigError(f"width must be >= 1, got {width}")
        if displacement_scale == "auto":
            displacement_scale = spec.disp_scale
        number = isinstance(displacement_scale, int | float) and not isinstance(
            displacement_scale, bool
        )
        if not number or not displacement_scale > 0:
            raise ConfigError(
                f"displacement_scale must be 'auto' or a number > 0, got {displacement_scale!r}"
            )
        self.displacement_scale = float(displacement_scale)
        d = spec.dim
        self.width = int(width)
        self.cnn = TemporalCNN(2 * d, cnn_widths, n_pool, activation)
        self.node_mlp = mlp(self.cnn.out_dim + d, self.width, (self.width,), activation)
        self.set_mlp = mlp(self.width, self.latent_dim, (self.width,), activation)

    def _inputs(self, batch: TaskBatch) -> tuple[Tensor, Tensor]:
        ctx = batch.context
        pos = ctx.mesh_pos
        if pos is None:
            raise DataError(
                "the mango_mesh encoder needs the mesh context (ContextBatch.mesh_pos); "
                "the data pipeline provides it when the encoder consumes 'mesh'"
            )
        b, c = ctx.mask.shape
        if pos.dim() != 5 or pos.shape[:2] != (b, c) or pos.shape[-1] != self.spec.dim:
            raise DataError(
                f"mesh_pos must be [B={b}, C={c}, T, N, D={self.spec.dim}], got {tuple(pos.shape)}"
            )
        node_mask = ctx.mesh_node_mask
        if node_mask is None:
            node_mask = torch.ones(b, c, pos.shape[3], dtype=torch.bool, device=pos.device)
        node_mask = node_mask.to(pos.device, torch.bool)
        if node_mask.shape != (b, c, pos.shape[3]):
            raise DataError(
                f"mesh_node_mask must be [B, C, N] = {(b, c, pos.shape[3])}, "
                f"got {tuple(node_mask.shape)}"
            )
        return pos, node_mask

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        pos, node_mask = self._inputs(batch)
        b, c, t, n, d = pos.shape
        mask = batch.context.mask.to(pos.device, torch.bool)
        # real nodes of real contexts: flat indices into [B*C*N]
        real = (node_mask & mask[:, :, None]).reshape(-1)
        idx = real.nonzero().squeeze(1)
        ctx_of_node = idx // n  # index into the flattened B*C contexts
        traj = pos.permute(0, 1, 3, 4, 2).reshape(b * c * n, d, t).index_select(0, idx)
        x0 = traj[:, :, :1]  # [R, D, 1]
        disp = (traj - x0) / self.displacement_scale
        feat = torch.cat([disp, x0.expand_as(traj)], dim=1)  # [R, 2D, T]
        h = self.cnn(feat)  # [R, cnn_out]
        h = self.node_mlp(torch.cat([h, x0.squeeze(2)], dim=1))  # [R, width]
        total = h.new_zeros(b * c, self.width).index_add(0, ctx_of_node, h)
        count = torch.bincount(ctx_of_node, minlength=b * c).clamp_min(1).to(h.dtype)
        pooled = total / count[:, None]  # [B*C, width]
        rows = mask.reshape(-1).nonzero().squeeze(1)
        lat = self.set_mlp(pooled.index_select(0, rows))  # only real contexts
        latents = lat.new_zeros(b * c, self.latent_dim).index_copy(0, rows, lat)
        return EncoderOutput(latents=latents.reshape(b, c, self.latent_dim))
