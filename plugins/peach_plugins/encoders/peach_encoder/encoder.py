"""PEACH's spatio-temporal point cloud encoder.

One context trajectory (K observed frames of P points in D dims) is treated as a single cloud
in (D+1)-dim space-time: point ``(x, tau * t)`` with ``t`` the frame time, already normalised
to [0, 1] over the trajectory by the data pipeline (``ContextBatch.pc_time``), and ``tau`` the
time scaling (paper: 16).  Then:

1. optional CPU-size subsampling: every ``frame_stride``-th observed frame, and an FPS subset
   of ``points_per_frame`` points per frame (spatial FPS, started at the frame's centroid);
2. ``M = round(fps_ratio * N)`` patch centres by space-time FPS over the N points (start:
   the point nearest the centroid, so the result does not depend on the point order), and the
   ``patch_size`` nearest space-time neighbours of each centre (the centre included);
3. per-point features: Fourier features of the neighbour's space-time position *relative to
   its patch centre* (as Point-MAE normalises patches by their centre; absolute position is
   carried by the centre embedding), concatenated with the one-hot point type;
4. Point-MAE tokenizer -> ``s``; centre embedding ``c = Lin(GELU(Lin([FF(centre),
   onehot(type of centre)])))`` with its own, coarser wavelengths; tokens ``t = s + c``;
5. ``n_layers`` pre-norm transformer encoder layers (GELU, feed-forward ``ff_mult * d``), a
   final LayerNorm, attention pooling with a learned query -> ``Linear`` -> latent.

Wavelength defaults (coordinates normalised to about unit scale; ``tau = 16`` puts the
trajectory's time axis on [0, 16]):

* point features ``lambda in [0.02, 4]``: offsets inside a patch are ~0.01-0.3 in space and 0
  or one frame spacing (16 / (K-1), about 0.6) in time; 0.02 resolves the point spacing of a
  512-point surface scan, 4 keeps offsets up to ~2 unambiguous.
* centre embedding ``lambda in [0.1, 64]``: absolute centres span a few units in space and
  [0, tau] in time; the longest wavelength is > 2 * (tau + scene extent), so the embedding is
  injective over the scene, the shortest resolves the token spacing.

Padded contexts (``mask`` False) are not encoded at all: their latents, tokens and token
positions are zeros.  This also keeps them out of the BatchNorm statistics.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach.data.batch import TaskBatch
from peach.errors import ConfigError
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec
from peach_plugins.encoders.context_frames import real_context_frames, scatter_rows
from peach_plugins.encoders.peach_encoder.attention_pool import AttentionPool
from peach_plugins.encoders.peach_encoder.patches import (
    batched_gather,
    build_patches,
    farthest_point_sample,
)
from peach_plugins.encoders.peach_encoder.tokenizer import PointMAETokenizer
from peach_plugins.nn.fourier import FourierFeatures


class PeachEncoder(ContextEncoder):
    """Point-cloud trajectories ``[B, C, K, P, D]`` -> latents ``[B, C, latent_dim]``.

    Also returns the patch tokens ``[B, C, M, token_dim]`` and their space-time centres
    ``[B, C, M, D + 1]`` for the SDF auxiliary loss (``token_source``: ``"patch"`` gives the
    tokenizer tokens ``t = s + c`` that the paper's SDF head supervises, ``"transformer"`` the
    refined tokens after the transformer and final norm).
    """

    consumes = "points"
    returns_tokens = True

    def __init__(
        self,
        spec: ModelSpec,
        tau: float = 16.0,
        fps_ratio: float = 0.1,
        patch_size: int = 16,
        n_frequencies: int = 8,
        token_dim: int = 128,
        tokenizer_widths: Sequence[int] = (128, 256, 512),
        n_heads: int = 4,
        n_layers: int = 1,
        frame_stride: int = 1,
        points_per_frame: int | None = None,
        lambda_min: float = 0.02,
        lambda_max: float = 4.0,
        centre_lambda_min: float = 0.1,
        centre_lambda_max: float = 64.0,
        n_point_types: int = 2,
        ff_mult: int = 4,
        dropout: float = 0.0,
        token_source: str = "patch",
        fps_backend: str = "auto",
    ) -> None:
        super().__init__(spec)
        if self.latent_dim <= 0:
            raise ConfigError("the peach encoder needs spec.latent_dim > 0")
        if token_dim % n_heads:
            raise ConfigError(f"token_dim {token_dim} is not divisible by n_heads {n_heads}")
        if not 0 < fps_ratio <= 1:
            raise ConfigError(f"fps_ratio must be in (0, 1], got {fps_ratio}")
        if frame_stride < 1 or patch_size < 1:
            raise ConfigError("frame_stride and patch_size must be >= 1")
        if points_per_frame is not None and points_per_frame < 1:
            raise ConfigError(f"points_per_frame must be >= 1 or None, got {points_per_frame}")
        if token_source not in ("patch", "transformer"):
            raise ConfigError(f"token_source must be 'patch' or 'transformer', got {token_source}")
        self.tau = float(tau)
        self.fps_ratio = float(fps_ratio)
        self.patch_size = int(patch_size)
        self.token_dim = int(token_dim)
        self.frame_stride = int(frame_stride)
        self.points_per_frame = None if points_per_frame is None else int(points_per_frame)
        self.n_point_types = int(n_point_types)
        self.token_source = token_source
        self.fps_backend = fps_backend

        st_dim = spec.dim + 1
        self.point_ff = FourierFeatures(st_dim, n_frequencies, lambda_min, lambda_max)
        self.centre_ff = FourierFeatures(
            st_dim, n_frequencies, centre_lambda_min, centre_lambda_max
        )
        in_dim = self.point_ff.out_dim + self.n_point_types
        self.tokenizer = PointMAETokenizer(in_dim, token_dim, tuple(tokenizer_widths))
        self.pos_embed = nn.Sequential(
            nn.Linear(self.centre_ff.out_dim + self.n_point_types, token_dim),
            nn.GELU(),
            nn.Linear(token_dim, token_dim),
        )
        self.layers = nn.ModuleList(
            nn.TransformerEncoderLayer(
                token_dim,
                n_heads,
                dim_feedforward=ff_mult * token_dim,
                dropout=dropout,
                activation="gelu",
                batch_first=True,
                norm_first=True,
            )
            for _ in range(n_layers)
        )
        self.norm = nn.LayerNorm(token_dim)
        self.pool = AttentionPool(token_dim, n_heads, out_dim=self.latent_dim, dropout=dropout)

    def n_tokens(self, n_points: int) -> int:
        """Patch count M for a space-time cloud of ``n_points`` points."""
        return max(1, int(self.fps_ratio * n_points + 0.5))

    def space_time_points(self, batch: TaskBatch) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """The (subsampled) space-time clouds of the real contexts.

        Returns ``points [G, N, D+1]`` (frame-major, N = K' * P'), ``types [G, N]``, the
        scaled frame times ``[G, K']``, ``rows [G]`` (indices into the flattened ``B * C``
        contexts) for the G contexts whose mask is True, and the kept frames ``[K']``.
        """
        f = real_context_frames(
            batch.context,
            self.spec.dim,
            self.frame_stride,
            self.points_per_frame,
            lambda frames, n: farthest_point_sample(frames, n, backend=self.fps_backend),
        )
        pos, typ, time, rows = f.pos, f.types, f.time, f.rows
        g, k, p, d = pos.shape
        ftime = time * self.tau  # [G, K']
        t = ftime[:, :, None, None].expand(g, k, p, 1)
        points = torch.cat([pos, t], dim=-1).reshape(g, k * p, d + 1)
        return points, typ.reshape(g, k * p), ftime, rows, f.frames

    def encode_points(
        self, points: Tensor, types: Tensor, frame_time: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``points [G, N, D+1]``, ``types [G, N]`` -> (latents [G, d_r], tokens [G, M, d],
        centres [G, M, D+1]).  ``frame_time [G, K']``, when the points are frame-major, only
        speeds up the neighbour search."""
        m = self.n_tokens(points.shape[1])
        centre_idx, nbr_idx = build_patches(
            points, m, self.patch_size, self.fps_backend, frame_time
        )
        centres = batched_gather(points, centre_idx)  # [G, M, D+1]
        rel = batched_gather(points, nbr_idx) - centres.unsqueeze(2)  # [G, M, k, D+1]
        onehot = F.one_hot(types.clamp(0, self.n_point_types - 1), self.n_point_types)
        onehot = onehot.to(points.dtype)
        feat = torch.cat([self.point_ff(rel), batched_gather(onehot, nbr_idx)], dim=-1)
        s = self.tokenizer(feat)  # [G, M, d]
        c = self.pos_embed(
            torch.cat([self.centre_ff(centres), batched_gather(onehot, centre_idx)], dim=-1)
        )
        tokens = s + c
        h = tokens
        for layer in self.layers:
            h = layer(h)
        h = self.norm(h)
        latents = self.pool(h)
        return latents, (tokens if self.token_source == "patch" else h), centres

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        b, c = batch.context.mask.shape
        points, types, frame_time, rows, frames = self.space_time_points(batch)
        g, n, st = points.shape
        if g == 0:  # no real context at all: nothing to encode
            m = self.n_tokens(n)
            z = points.new_zeros
            return EncoderOutput(
                latents=z(b, c, self.latent_dim),
                tokens=z(b, c, m, self.token_dim),
                token_pos=z(b, c, m, st),
                frames=frames,
            )
        latents, tokens, centres = self.encode_points(points, types, frame_time)
        m = tokens.shape[1]
        return EncoderOutput(
            latents=scatter_rows(latents, rows, b * c).reshape(b, c, self.latent_dim),
            tokens=scatter_rows(tokens, rows, b * c).reshape(b, c, m, self.token_dim),
            token_pos=scatter_rows(centres, rows, b * c).reshape(b, c, m, st),
            frames=frames,
        )
