"""Farthest point sampling (FPS): numpy/fpsample for data generation, torch for models.

All variants are exact FPS from a given start index, so they pick the same points (up to
ties). When a cloud has fewer points than requested, every point is returned in FPS order
and the list is padded by cycling through it again, so shapes stay fixed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

try:
    import fpsample
except ImportError:  # optional speed-up; the numpy path gives the same result
    fpsample = None


def _pad_cyclic(idx: np.ndarray, n: int) -> np.ndarray:
    return idx[np.arange(n) % len(idx)]


def _fps_numpy(points: np.ndarray, n: int, start: int) -> np.ndarray:
    # Loop over picks only; each pick updates the distance-to-selected-set of all points.
    cols = [np.ascontiguousarray(points[:, j], dtype=np.float64) for j in range(points.shape[1])]
    min_d = np.full(len(points), np.inf)
    d = np.empty(len(points))
    tmp = np.empty(len(points))
    out = np.empty(n, dtype=np.int64)
    cur = start
    for k in range(n):
        out[k] = cur
        d.fill(0.0)
        for c in cols:
            np.subtract(c, c[cur], out=tmp)
            tmp *= tmp
            d += tmp
        np.minimum(min_d, d, out=min_d)
        cur = int(np.argmax(min_d))
    return out


def farthest_point_sample(points: np.ndarray, n: int, start: int = 0) -> np.ndarray:
    """Indices of ``n`` farthest-point samples of ``points`` [N, D] -> [n] int64.

    Deterministic for a given ``start``. Uses ``fpsample`` (exact vanilla FPS) for D in
    (2, 3) when installed, else a vectorised numpy loop. If N < n, all N points come first
    (FPS order), then indices repeat cyclically up to n.
    """
    points = np.asarray(points)
    if points.ndim != 2:
        raise ValueError(f"points must be [N, D], got shape {points.shape}")
    n_pts = len(points)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n_pts == 0:
        raise ValueError("cannot sample from an empty point cloud")
    if not 0 <= start < n_pts:
        raise ValueError(f"start index {start} out of range for {n_pts} points")
    m = min(n, n_pts)
    if fpsample is not None and points.shape[1] in (2, 3) and m > 1:
        idx = fpsample.fps_sampling(points, m, start_idx=int(start)).astype(np.int64)
    else:
        idx = _fps_numpy(points, m, start)
    return _pad_cyclic(idx, n) if m < n else idx


def farthest_point_sample_torch(points: torch.Tensor, n: int, start: int = 0) -> torch.Tensor:
    """Batched FPS: ``points`` [B, N, D] -> indices [B, n] int64 on the same device.

    Same picks as ``farthest_point_sample`` (start index shared by the batch); padding by
    cyclic repetition when N < n.
    """
    import torch  # lazy: data generation needs no torch import

    if points.dim() != 3:
        raise ValueError(f"points must be [B, N, D], got shape {tuple(points.shape)}")
    b, n_pts, _ = points.shape
    if n_pts == 0:
        raise ValueError("cannot sample from an empty point cloud")
    m = min(n, n_pts)
    out = torch.empty(b, m, dtype=torch.long, device=points.device)
    min_d = torch.full((b, n_pts), float("inf"), dtype=points.dtype, device=points.device)
    cur = torch.full((b,), start, dtype=torch.long, device=points.device)
    rows = torch.arange(b, device=points.device)
    for k in range(m):
        out[:, k] = cur
        d = (points - points[rows, cur].unsqueeze(1)).square().sum(-1)
        min_d = torch.minimum(min_d, d)
        cur = torch.argmax(min_d, dim=1)
    if m < n:
        out = out[:, torch.arange(n, device=points.device) % m]
    return out
