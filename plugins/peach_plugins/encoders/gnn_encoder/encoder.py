"""GNN baseline encoder (PEACH paper, appendix "GNN Encoder").

Per context trajectory of K observed frames of P points:

1. optional CPU-size subsampling: every ``frame_stride``-th observed frame and an FPS subset
   of ``points_per_frame`` points per frame, the same clouds PEACH and PSTNet see;
2. per frame, ``M`` centres by FPS (started at the point nearest the frame's centroid, so
   the result does not depend on the point order) and the ``patch_size`` nearest points of
   each centre (the centre included). ``M = min(n_centres, ceil(centre_ratio * P))``: 52 at
   the paper's 512 and 1,024 points with the default ratio 0.1, and at a CPU cloud size the
   tokens shrink with the points as PEACH's do (``centre_ratio=None``: ``min(n_centres, P)``);
3. PointNet patch tokens: a shared MLP on ``[neighbour - centre, onehot(type)]``, max-pooled
   over the patch -> ``token_dim``;
4. node features ``MLP([token, FF(t)])`` (Fourier features of the frame's normalised time t;
   with ``position_encoding="fourier"`` also ``FF(c)`` of the centre's absolute position c,
   wavelengths ``space_lambda_min..space_lambda_max`` as PEACH's tokens; off by default, as in
   the paper, where the graph sees positions only as differences along its edges);
   edges of the spatio-temporal graph (``graph.build_space_time_edges``: ``within_k``-NN in a
   frame, ``temporal_k``-NN to the following frames, both directions) with edge features
   ``MLP([c_dst - c_src, |c_dst - c_src|, t_dst - t_src, onehot(frame offset)])`` on the centre
   positions c;
5. ``n_layers`` message-passing blocks (edge then node MLP update, each with LayerNorm and a
   residual, mean aggregation, no global features; MaNGO's ``MessagePassingBlock``);
6. LayerNorm, attention pooling with a learned query over the K * M nodes -> Linear -> latent.

Padded contexts (``mask`` False) are not encoded at all: their latents, tokens and token
positions are zeros, whatever their content (NaN included).

For the SDF auxiliary loss the encoder also returns tokens ``[B, C, K * M, token_dim]``
(``token_source="patch"``: the PointNet tokens; ``"node"``: the node features after message
passing, ``token_dim = width``) and their space-time centres ``(c, tau * t)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach.data.batch import TaskBatch
from peach.errors import ConfigError
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.encoders.context_frames import real_context_frames, scatter_rows
from peach_plugins.encoders.gnn_encoder.graph import build_space_time_edges
from peach_plugins.encoders.peach_encoder.attention_pool import AttentionPool
from peach_plugins.encoders.peach_encoder.patches import (
    batched_gather,
    farthest_point_sample,
    knn,
)
from peach_plugins.nn.fourier import FourierFeatures
from peach_plugins.nn.mlp import mlp
from peach_plugins.simulators.mango.blocks import MessagePassingBlock, make_activation
from peach_plugins.simulators.mango.graph_ops import FlatGraph


def flat_graph(src: Tensor, dst: Tensor, num_nodes: int) -> FlatGraph:
    """A ``FlatGraph`` (MaNGO's message-passing input) of global edges ``src -> dst``."""
    deg = torch.zeros(num_nodes, device=dst.device).index_add_(
        0, dst, torch.ones_like(dst, dtype=torch.float)
    )
    inv = torch.where(deg > 0, 1.0 / deg.clamp_min(1.0), torch.zeros_like(deg))
    return FlatGraph(
        src=src,
        dst=dst,
        kept=torch.arange(src.numel(), device=src.device),
        num_nodes=num_nodes,
        inv_in_degree=inv,
        pair_index=torch.stack([src, dst + num_nodes], dim=1),
    )


class GnnEncoder(ContextEncoder):
    """Point-cloud trajectories ``[B, C, K, P, D]`` -> latents ``[B, C, latent_dim]``."""

    consumes = "points"
    returns_tokens = True

    def __init__(
        self,
        spec: ModelSpec,
        n_centres: int = 52,
        patch_size: int = 16,
        token_dim: int = 32,
        pointnet_hidden: Sequence[int] = (64, 64),
        within_k: int = 4,
        temporal_k: Sequence[int] = (2, 1),
        n_layers: int = 5,
        width: int = 128,
        mlp_layers: int = 2,
        n_heads: int = 4,
        n_frequencies: int = 8,
        time_lambda_min: float = 0.05,
        time_lambda_max: float = 4.0,
        frame_stride: int = 1,
        points_per_frame: int | None = None,
        centre_ratio: float | None = 0.1,
        n_point_types: int = 2,
        activation: str = "leaky_relu",
        tau: float = 16.0,
        token_source: str = "patch",
        fps_backend: str = "auto",
        position_encoding: str | None = None,
        space_lambda_min: float = 0.02,
        space_lambda_max: float = 4.0,
    ) -> None:
        super().__init__(spec)
        if self.latent_dim <= 0:
            raise ConfigError("the gnn encoder needs spec.latent_dim > 0")
        if position_encoding not in (None, "none", "fourier"):
            raise ConfigError(
                f"encoder.hparams.position_encoding must be null, 'none' or 'fourier', "
                f"got {position_encoding!r}"
            )
        if min(n_centres, patch_size, token_dim, width, mlp_layers, frame_stride) < 1:
            raise ConfigError(
                "n_centres, patch_size, token_dim, width, mlp_layers and frame_stride must be >= 1"
            )
        if points_per_frame is not None and points_per_frame < 1:
            raise ConfigError(f"points_per_frame must be >= 1 or None, got {points_per_frame}")
        if centre_ratio is not None and not 0 < centre_ratio <= 1:
            raise ConfigError(f"centre_ratio must be in (0, 1] or None, got {centre_ratio}")
        if n_layers < 0 or within_k < 0 or any(int(k) < 0 for k in temporal_k):
            raise ConfigError("n_layers, within_k and temporal_k must be >= 0")
        if width % n_heads:
            raise ConfigError(f"width {width} is not divisible by n_heads {n_heads}")
        try:  # the names MaNGO's message-passing block accepts
            make_activation(activation)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        if token_source not in ("patch", "node"):
            raise ConfigError(f"token_source must be 'patch' or 'node', got {token_source!r}")
        self.n_centres = int(n_centres)
        self.patch_size = int(patch_size)
        self.within_k = int(within_k)
        self.temporal_k = tuple(int(k) for k in temporal_k)
        self.width = int(width)
        self.frame_stride = int(frame_stride)
        self.points_per_frame = None if points_per_frame is None else int(points_per_frame)
        self.centre_ratio = None if centre_ratio is None else float(centre_ratio)
        self.n_point_types = int(n_point_types)
        self.tau = float(tau)
        self.token_source = token_source
        self.token_dim = int(token_dim) if token_source == "patch" else self.width
        self.fps_backend = fps_backend

        d = spec.dim
        self.pointnet = mlp(d + self.n_point_types, token_dim, tuple(pointnet_hidden), activation)
        self.time_ff = FourierFeatures(1, n_frequencies, time_lambda_min, time_lambda_max)
        try:
            self.space_ff = (
                FourierFeatures(d, n_frequencies, space_lambda_min, space_lambda_max)
                if position_encoding == "fourier"
                else None
            )
        except ValueError as err:
            raise ConfigError(f"encoder.hparams.space_lambda_min/max: {err}") from None
        hidden = [width] * (mlp_layers - 1)
        node_in = token_dim + self.time_ff.out_dim
        node_in += 0 if self.space_ff is None else self.space_ff.out_dim
        self.node_encoder = mlp(node_in, width, hidden, activation, layer_norm=True)
        self.n_offsets = 2 * len(self.temporal_k) + 1  # frame offsets -T..T
        self.edge_encoder = mlp(d + 2 + self.n_offsets, width, hidden, activation, layer_norm=True)
        self.blocks = nn.ModuleList(
            MessagePassingBlock(width, mlp_layers, activation) for _ in range(n_layers)
        )
        self.norm = nn.LayerNorm(width)
        self.pool = AttentionPool(width, n_heads, out_dim=self.latent_dim)

    def n_centres_per_frame(self, n_points: int) -> int:
        """Centres of a frame of ``n_points`` points (after ``points_per_frame``)."""
        m = min(self.n_centres, n_points)
        if self.centre_ratio is not None:
            # the tolerance keeps an exact product (0.1 * 70 = 7.000000000000001) from rounding up
            m = min(m, math.ceil(self.centre_ratio * n_points - 1e-9))
        return m

    def n_tokens(self, n_frames: int, n_points: int) -> int:
        """Graph nodes (= tokens) per context for ``n_frames`` observed frames of ``n_points``."""
        k = -(-n_frames // self.frame_stride)
        if self.points_per_frame is not None:
            n_points = min(n_points, self.points_per_frame)
        return k * self.n_centres_per_frame(n_points)

    # ---- stages -------------------------------------------------------------------------
    def tokenize(self, frames: Tensor, types: Tensor) -> tuple[Tensor, Tensor]:
        """Per-frame PointNet patches: ``frames [F, P, D]``, ``types [F, P]`` ->
        (tokens ``[F, M, token_dim]``, centres ``[F, M, D]``)."""
        m = self.n_centres_per_frame(frames.shape[1])
        centre_idx = farthest_point_sample(frames, m, backend=self.fps_backend)  # [F, M]
        centres = batched_gather(frames, centre_idx)
        nbr = knn(centres, frames, self.patch_size)  # [F, M, k]
        rel = batched_gather(frames, nbr) - centres.unsqueeze(2)  # [F, M, k, D]
        onehot = F.one_hot(types.clamp(0, self.n_point_types - 1), self.n_point_types)
        feat = torch.cat([rel, batched_gather(onehot.to(frames.dtype), nbr)], dim=-1)
        return self.pointnet(feat).amax(dim=2), centres

    def message_passing(self, tokens: Tensor, centres: Tensor, time: Tensor) -> Tensor:
        """``tokens [G, K, M, d_tok]``, ``centres [G, K, M, D]``, ``time [G, K]`` ->
        normalised node features ``[G, K * M, width]``."""
        g, k, m, d = centres.shape
        n = g * k * m
        src, dst = build_space_time_edges(centres, self.within_k, self.temporal_k)
        pos = centres.reshape(n, d)
        t = time[:, :, None].expand(g, k, m).reshape(n, 1)
        frame = torch.arange(k, device=pos.device).repeat_interleave(m).repeat(g)  # [n]
        rel = pos[dst] - pos[src]
        offset = frame[dst] - frame[src] + len(self.temporal_k)  # in [0, 2T]
        kind = F.one_hot(offset, self.n_offsets).to(pos.dtype)
        e = self.edge_encoder(
            torch.cat([rel, rel.norm(dim=-1, keepdim=True), t[dst] - t[src], kind], dim=-1)
        )
        node_in = [tokens.reshape(n, -1), self.time_ff(t)]
        if self.space_ff is not None:
            node_in.append(self.space_ff(pos))
        h = self.node_encoder(torch.cat(node_in, dim=-1))
        graph = flat_graph(src, dst, n)
        for block in self.blocks:
            h, e = block(h, e, graph)
        return self.norm(h).view(g, k * m, self.width)

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        b, c = batch.context.mask.shape
        f = real_context_frames(
            batch.context,
            self.spec.dim,
            self.frame_stride,
            self.points_per_frame,
            lambda frames, n: farthest_point_sample(frames, n, backend=self.fps_backend),
        )
        g, k, p, d = f.pos.shape
        m = self.n_centres_per_frame(p)
        rows, time = f.rows, f.time  # [G], [G, K]
        if g == 0:  # no real context at all: nothing to encode
            z = f.pos.new_zeros
            return EncoderOutput(
                latents=z(b, c, self.latent_dim),
                tokens=z(b, c, k * m, self.token_dim),
                token_pos=z(b, c, k * m, d + 1),
                frames=f.frames,
            )
        frames, types = f.pos.reshape(g * k, p, d), f.types.reshape(g * k, p)
        patch_tokens, centres = self.tokenize(frames, types)
        centres = centres.view(g, k, m, d)
        h = self.message_passing(patch_tokens.view(g, k, m, -1), centres, time)
        latents = self.pool(h)  # [G, latent_dim]
        tokens = patch_tokens.view(g, k * m, -1) if self.token_source == "patch" else h
        t = (time * self.tau)[:, :, None, None].expand(g, k, m, 1)
        token_pos = torch.cat([centres, t], dim=-1).reshape(g, k * m, d + 1)
        return EncoderOutput(
            latents=scatter_rows(latents, rows, b * c).reshape(b, c, self.latent_dim),
            tokens=scatter_rows(tokens, rows, b * c).reshape(b, c, k * m, self.token_dim),
            token_pos=scatter_rows(token_pos, rows, b * c).reshape(b, c, k * m, d + 1),
            frames=f.frames,
        )
