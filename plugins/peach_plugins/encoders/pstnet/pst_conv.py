"""Point spatio-temporal (PST) convolution (Fan et al., ICLR 2021), decomposed as in PSTNet.

Input: a sequence of L frames of N points ``xyz [G, L, N, D]`` with features
``feat [G, L, N, C_in]`` (or None), for G independent sequences.  One layer:

1. temporal windows: the frame sequence is padded by replicating its first / last frame
   (``temporal_padding = (before, after)``); output frame o has its window centred on padded
   frame ``c = kt // 2 + o * temporal_stride`` and covering padded frames ``c - kt//2 ..
   c + kt//2`` (``kt`` odd), so ``L_out = (L + before + after - kt) // temporal_stride + 1``;
2. anchors: ``M = N // spatial_stride`` points of the centre frame by FPS;
3. spatial convolution, shared by all frames of the window: in each window frame j, the ball
   query (radius r, ``n_samples`` k, see ``ball_query``) around each anchor ``a`` gives
   neighbours ``n``; per neighbour ``z = W_d (x_n - x_a) + W_f f_n`` (the 1x1 displacement
   conv ``W_d: D -> mid`` and feature conv ``W_f: C_in -> mid``, PSTNet's additive operator),
   max-pooled over the k neighbours, then BatchNorm + ReLU -> ``s_j [mid]``;
4. temporal convolution: ``y = sum_j T_j s_j`` (one ``Linear(kt * mid -> out)`` on the
   concatenated ``s_j``), then BatchNorm + ReLU.

Evaluation order (same result, much less work): ``W_d`` and ``W_f`` are linear, so
``z = (W_d x_n + W_f f_n) - W_d x_a``.  ``h = W_d x + W_f f`` is computed once per input point,
gathered for the neighbours and max-pooled; ``W_d x_a`` is a per-anchor constant, subtracted
after the pooling (max commutes with it).  The ``[.., k, C_in]`` neighbour features are never
built.

No biases before a BatchNorm (they would cancel).  BatchNorm statistics are taken over every
anchor of every sequence in the call, so callers must leave padding out.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from peach_plugins.encoders.peach_encoder.patches import batched_gather, farthest_point_sample
from peach_plugins.encoders.peach_encoder.tokenizer import PointBatchNorm
from peach_plugins.encoders.pstnet.ball_query import EMPTY_MODES, ball_query

FPS_STARTS = ("first", "centroid")


def fps(points: Tensor, n: int, start: str = "first", backend: str = "auto") -> Tensor:
    """FPS of ``n`` points per cloud, ``[G, N, D] -> [G, n]``, started at index 0 (``"first"``,
    as PointNet++'s kernel) or at the point nearest the centroid (``"centroid"``)."""
    if start not in FPS_STARTS:
        raise ValueError(f"fps start must be one of {FPS_STARTS}, got {start!r}")
    first = None
    if start == "first":
        first = torch.zeros(points.shape[0], dtype=torch.long, device=points.device)
    return farthest_point_sample(points, n, start=first, backend=backend)


def temporal_windows(
    n_frames: int, kernel: int, stride: int = 1, padding: tuple[int, int] = (0, 0)
) -> tuple[Tensor, Tensor]:
    """Frames of each output step with replicate padding (see module doc, step 1).

    Returns ``centre [L_out]`` and ``window [L_out, kernel]``, indices into the ``n_frames``
    input frames.  Empty (``L_out = 0``) when the padded sequence is shorter than the kernel.
    """
    before, after = padding
    padded = [0] * before + list(range(n_frames)) + [n_frames - 1] * after
    r = kernel // 2
    centres = list(range(r, len(padded) - r, stride))
    window = [[padded[c - r + j] for j in range(kernel)] for c in centres]
    centre = torch.tensor([padded[c] for c in centres], dtype=torch.long)
    return centre, torch.tensor(window, dtype=torch.long).reshape(len(centres), kernel)


def n_output_frames(
    n_frames: int, kernel: int, stride: int = 1, padding: tuple[int, int] = (0, 0)
) -> int:
    padded = n_frames + padding[0] + padding[1]
    return 0 if padded < kernel else (padded - kernel) // stride + 1


class PSTConv(nn.Module):
    """One PST convolution: ``(xyz [G, L, N, D], feat [G, L, N, C_in] | None)`` ->
    ``(xyz [G, L_out, M, D], feat [G, L_out, M, out_dim])`` (the anchors and their features)."""

    def __init__(
        self,
        dim: int,
        in_dim: int,
        mid_dim: int,
        out_dim: int,
        radius: float,
        n_samples: int,
        temporal_kernel: int = 1,
        spatial_stride: int = 2,
        temporal_stride: int = 1,
        temporal_padding: tuple[int, int] = (0, 0),
        fps_start: str = "first",
        empty_neighbourhood: str = "index0",
        fps_backend: str = "auto",
    ) -> None:
        super().__init__()
        if temporal_kernel < 1 or temporal_kernel % 2 == 0:
            raise ValueError(f"temporal_kernel must be odd and >= 1, got {temporal_kernel}")
        if spatial_stride < 1 or temporal_stride < 1 or n_samples < 1:
            raise ValueError("spatial_stride, temporal_stride and n_samples must be >= 1")
        if radius <= 0:
            raise ValueError(f"radius must be > 0, got {radius}")
        if len(temporal_padding) != 2 or min(temporal_padding) < 0:
            raise ValueError(f"temporal_padding must be two counts >= 0, got {temporal_padding}")
        if fps_start not in FPS_STARTS:
            raise ValueError(f"fps_start must be one of {FPS_STARTS}, got {fps_start!r}")
        if empty_neighbourhood not in EMPTY_MODES:
            raise ValueError(f"empty_neighbourhood must be one of {EMPTY_MODES}")
        self.dim, self.in_dim, self.mid_dim, self.out_dim = dim, in_dim, mid_dim, out_dim
        self.radius = float(radius)
        self.n_samples = int(n_samples)
        self.temporal_kernel = int(temporal_kernel)
        self.spatial_stride = int(spatial_stride)
        self.temporal_stride = int(temporal_stride)
        self.temporal_padding = (int(temporal_padding[0]), int(temporal_padding[1]))
        self.fps_start = fps_start
        self.empty_neighbourhood = empty_neighbourhood
        self.fps_backend = fps_backend
        self.displacement = nn.Linear(dim, mid_dim, bias=False)  # W_d, the 1x1 displacement conv
        self.feature = nn.Linear(in_dim, mid_dim, bias=False) if in_dim > 0 else None  # W_f
        self.spatial_norm = PointBatchNorm(mid_dim)
        self.temporal = nn.Linear(self.temporal_kernel * mid_dim, out_dim, bias=False)  # T_j
        self.out_norm = PointBatchNorm(out_dim)

    def n_output_frames(self, n_frames: int) -> int:
        return n_output_frames(
            n_frames, self.temporal_kernel, self.temporal_stride, self.temporal_padding
        )

    def n_anchors(self, n_points: int) -> int:
        return max(1, n_points // self.spatial_stride)

    def forward(self, xyz: Tensor, feat: Tensor | None) -> tuple[Tensor, Tensor]:
        g, n_frames, n, d = xyz.shape
        if d != self.dim:
            raise ValueError(f"expected {self.dim}-d points, got {tuple(xyz.shape)}")
        if (feat is None) != (self.feature is None):
            raise ValueError(f"in_dim is {self.in_dim}; got features {feat is not None}")
        centre, window = temporal_windows(
            n_frames, self.temporal_kernel, self.temporal_stride, self.temporal_padding
        )
        lo, kt = window.shape
        if lo == 0:
            raise ValueError(
                f"{n_frames} frames are too few for a temporal kernel of {kt} "
                f"(padding {self.temporal_padding})"
            )
        centre, window = centre.to(xyz.device), window.to(xyz.device)
        m = self.n_anchors(n)
        pos = xyz.detach()

        # 2. anchors: FPS in each window's centre frame
        centre_pts = pos[:, centre].reshape(g * lo, n, d)
        sel = fps(centre_pts, m, self.fps_start, self.fps_backend)  # [G*Lo, M]
        anchors = batched_gather(centre_pts, sel).reshape(g, lo, m, d)

        # 3. ball query of every anchor in every frame of its window
        query = anchors[:, :, None].expand(g, lo, kt, m, d).reshape(g * lo * kt, m, d)
        cand = pos[:, window].reshape(g * lo * kt, n, d)
        nbr = ball_query(query, cand, self.radius, self.n_samples, self.empty_neighbourhood)

        # z = (W_d x_n + W_f f_n) - W_d x_a, max over the neighbours n (see module doc)
        h = self.displacement(pos)
        if self.feature is not None:
            h = h + self.feature(feat)
        frame_id = torch.arange(g, device=xyz.device)[:, None, None] * n_frames + window
        flat = frame_id.reshape(-1, 1, 1) * n + nbr  # [G*Lo*kt, M, k] rows of h
        # gather + max over the k neighbours in one op, without the [.., k, mid] tensor
        pooled = F.embedding_bag(
            flat.reshape(-1, self.n_samples), h.reshape(-1, self.mid_dim), mode="max"
        ).reshape(g, lo, kt, m, self.mid_dim)
        s = pooled - self.displacement(anchors).unsqueeze(2)  # [G, Lo, kt, M, mid]
        s = F.relu(self.spatial_norm(s))

        # 4. temporal convolution over the window
        s = s.permute(0, 1, 3, 2, 4).reshape(g, lo, m, kt * self.mid_dim)
        y = F.relu(self.out_norm(self.temporal(s)))
        return anchors, y
