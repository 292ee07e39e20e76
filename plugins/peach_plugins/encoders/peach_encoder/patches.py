"""Space-time patches: farthest point sampling (FPS) of centres and chunked KNN neighbourhoods.

Everything works on a batch of G independent clouds ``[G, N, F]`` of equal size.  Indices are
int64 on the device of the points; no gradients flow through the selection.

Order independence: FPS starts from the point nearest to the cloud's centroid (centroid in
float64), not from index 0, so permuting the input points permutes the returned indices but
selects the same points in the same order (barring exact distance ties).  KNN returns the
neighbours sorted by distance, which likewise does not depend on the input order.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

try:
    import fpsample
except ImportError:  # the numpy and torch loops give the same picks
    fpsample = None

# From this many clouds on, the batched numpy FPS beats one fpsample call per cloud on the CPU
# (what it buys an encoding: docs/results/speed.md, benchmarks/fps_backends.py).
NUMPY_FPS_MIN_CLOUDS = 16

# Elements of one [G, chunk, N] distance block in ``knn`` (16 Mi floats = 64 MB).
KNN_MAX_ELEMENTS = 1 << 24


def batched_gather(x: Tensor, idx: Tensor) -> Tensor:
    """Per-cloud gather: ``x [G, N, *f]``, ``idx [G, *i]`` (values in [0, N)) -> ``[G, *i, *f]``."""
    g, n = x.shape[:2]
    feat = x.shape[2:]
    offset = torch.arange(g, device=idx.device).view(g, *([1] * (idx.dim() - 1))) * n
    flat = (idx + offset).reshape(-1)
    return x.reshape(g * n, *feat).index_select(0, flat).reshape(*idx.shape, *feat)


@torch.no_grad()
def fps_start_index(points: Tensor) -> Tensor:
    """Index of the point nearest to the centroid of each cloud: ``[G, N, F] -> [G]``."""
    p = points.detach().double()
    centroid = p.mean(dim=1, keepdim=True)
    return (p - centroid).square().sum(-1).argmin(dim=1)


@torch.no_grad()
def _fps_torch(points: Tensor, n: int, start: Tensor) -> Tensor:
    """Batched exact FPS, a Python loop over the n picks only: ``[G, N, F] -> [G, n]``."""
    g, n_pts, _ = points.shape
    out = torch.empty(g, n, dtype=torch.long, device=points.device)
    min_d = torch.full((g, n_pts), float("inf"), dtype=points.dtype, device=points.device)
    rows = torch.arange(g, device=points.device)
    cur = start.to(device=points.device, dtype=torch.long)
    for k in range(n):
        out[:, k] = cur
        d = (points - points[rows, cur].unsqueeze(1)).square().sum(-1)
        torch.minimum(min_d, d, out=min_d)
        cur = n_pts - 1 - min_d.flip(1).argmax(dim=1)  # ties: the last index, as fpsample
    return out


def _fps_numpy(points: Tensor, n: int, start: Tensor) -> Tensor:
    """Batched exact FPS in numpy, coordinate-major so that every step is a few contiguous
    passes over all G clouds at once: ``[G, N, F] -> [G, n]``. For many small clouds (the
    per-frame subsampling of C contexts) this beats one fpsample call per cloud ~2x."""
    x = points.detach().to("cpu", torch.float32).numpy()
    g, n_pts, f = x.shape
    xt = np.ascontiguousarray(x.transpose(2, 0, 1))  # [F, G, N]
    out = np.empty((g, n), np.int64)
    rows = np.arange(g)
    min_d = np.full((g, n_pts), np.inf, np.float32)
    d, tmp = np.empty_like(min_d), np.empty_like(min_d)
    cur = start.cpu().numpy().astype(np.int64)
    for k in range(n):
        out[:, k] = cur
        np.subtract(xt[0], xt[0][rows, cur][:, None], out=d)
        np.multiply(d, d, out=d)
        for j in range(1, f):
            np.subtract(xt[j], xt[j][rows, cur][:, None], out=tmp)
            np.multiply(tmp, tmp, out=tmp)
            d += tmp
        np.minimum(min_d, d, out=min_d)
        cur = n_pts - 1 - min_d[:, ::-1].argmax(axis=1)  # ties: the last index, as fpsample
    return torch.from_numpy(out).to(points.device)


def _fps_fpsample(points: Tensor, n: int, start: Tensor) -> Tensor:
    arr = points.detach().to("cpu", torch.float32).numpy()
    starts = start.tolist()
    idx = np.stack(
        [fpsample.fps_sampling(arr[i], n, start_idx=int(starts[i])) for i in range(len(arr))]
    )
    return torch.from_numpy(idx.astype(np.int64)).to(points.device)


@torch.no_grad()
def farthest_point_sample(
    points: Tensor, n: int, start: Tensor | None = None, backend: str = "auto"
) -> Tensor:
    """Exact FPS of ``n`` points per cloud: ``points [G, N, F] -> [G, n]`` int64.

    ``start`` [G] is the first pick (default: nearest to the centroid, see module doc).
    ``backend``: ``"fpsample"`` (Rust, one call per cloud), ``"numpy"`` (one batched loop
    over the picks), ``"torch"`` (the same loop in torch; the default off the CPU) or
    ``"auto"``: on the CPU, numpy for ``NUMPY_FPS_MIN_CLOUDS`` clouds or more, fpsample
    below (where it is installed). All give the same picks, ties included (the last of
    equally far points).
    With fewer than ``n`` points, all points come first (FPS order) and then repeat cyclically.
    """
    if points.dim() != 3:
        raise ValueError(f"points must be [G, N, F], got shape {tuple(points.shape)}")
    g, n_pts, _ = points.shape
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if n_pts == 0:
        raise ValueError("cannot sample from an empty point cloud")
    if start is None:
        start = fps_start_index(points)
    m = min(n, n_pts)
    if backend == "auto":
        if points.device.type != "cpu":
            backend = "torch"
        elif g >= NUMPY_FPS_MIN_CLOUDS or fpsample is None:
            backend = "numpy"
        else:
            backend = "fpsample"
    if g == 0:
        out = torch.empty(0, m, dtype=torch.long, device=points.device)
    elif m == 1:
        out = start.to(device=points.device, dtype=torch.long).view(g, 1)
    elif backend == "fpsample":
        if fpsample is None:
            raise RuntimeError("backend 'fpsample' requested but fpsample is not installed")
        out = _fps_fpsample(points, m, start)
    elif backend == "torch":
        out = _fps_torch(points, m, start)
    elif backend == "numpy":
        out = _fps_numpy(points, m, start)
    else:
        raise ValueError(f"unknown FPS backend {backend!r}")
    if m < n:
        out = out[:, torch.arange(n, device=out.device) % m]
    return out


@torch.no_grad()
def knn(query: Tensor, points: Tensor, k: int, max_elements: int = KNN_MAX_ELEMENTS) -> Tensor:
    """Indices of the ``k`` nearest ``points`` of every query, nearest first.

    ``query [G, M, F]``, ``points [G, N, F]`` -> ``[G, M, k]`` int64.  Exact Euclidean distances
    (``torch.cdist`` without the matmul shortcut) over chunks of queries, so that one chunk's
    distance block holds at most ``max_elements`` values.  With fewer than ``k`` points the
    list repeats cyclically.
    """
    if query.dim() != 3 or points.dim() != 3 or query.shape[0] != points.shape[0]:
        raise ValueError(
            f"need query [G, M, F] and points [G, N, F], got {tuple(query.shape)}, "
            f"{tuple(points.shape)}"
        )
    g, m, _ = query.shape
    n_pts = points.shape[1]
    if n_pts == 0:
        raise ValueError("cannot search an empty point cloud")
    kk = min(k, n_pts)
    query, points = query.detach(), points.detach()
    chunk = max(1, max_elements // max(1, g * n_pts))
    out = []
    for s in range(0, m, chunk):
        d = torch.cdist(
            query[:, s : s + chunk], points, compute_mode="donot_use_mm_for_euclid_dist"
        )
        out.append(d.topk(kk, dim=-1, largest=False, sorted=True).indices)
    idx = torch.cat(out, dim=1) if out else query.new_zeros(g, 0, kk, dtype=torch.long)
    if kk < k:
        idx = idx[..., torch.arange(k, device=idx.device) % kk]
    return idx


@torch.no_grad()
def knn_framewise(
    query: Tensor,
    query_frame: Tensor,
    points: Tensor,
    frame_time: Tensor,
    k: int,
    max_elements: int = KNN_MAX_ELEMENTS,
) -> Tensor:
    """Exact KNN (same result as ``knn``) for frame-major space-time clouds, searching nearby
    frames first.

    ``points [G, K*P, F]`` holds frame f at rows ``f*P:(f+1)*P``, and the last coordinate of
    every point of frame f is ``frame_time[g, f]``.  ``query [G, M, F]`` with ``query_frame
    [G, M]`` (the frame a query lies in; it only chooses where to search first).  Queries are
    taken in frame order, about one frame's worth per chunk; a chunk searches the contiguous
    frames its queries lie in (union over the G clouds).  A query whose k-th distance exceeds
    the time gap to the nearest unsearched frame (a lower bound on the distance to any point
    there) is searched again over all points, so the result is exact for any time scaling;
    with well separated frames (PEACH's tau = 16) that fallback is rare.
    """
    g, m, _ = query.shape
    n_frames = frame_time.shape[1]
    n_pts = points.shape[1]
    p = n_pts // max(1, n_frames)
    if n_frames == 0 or p * n_frames != n_pts:
        raise ValueError(f"{n_pts} points do not split into {n_frames} frames")
    kk = min(k, n_pts)
    query, points = query.detach(), points.detach()
    times = frame_time.detach().to(query.dtype)
    order = query_frame.argsort(dim=1, stable=True)
    qs, fs = batched_gather(query, order), batched_gather(query_frame, order)
    chunk = max(1, min(-(-m // n_frames), max_elements // max(1, 4 * g * p)))
    frame_ids = torch.arange(n_frames, device=query.device)
    parts, bads = [], []
    for s in range(0, m, chunk):
        q, fr = qs[:, s : s + chunk], fs[:, s : s + chunk]
        lo, hi = int(fr.min()), int(fr.max())
        cand = points[:, lo * p : (hi + 1) * p]
        kc = min(kk, cand.shape[1])
        d = torch.cdist(q, cand, compute_mode="donot_use_mm_for_euclid_dist")
        dist, idx = d.topk(kc, dim=-1, largest=False, sorted=True)
        idx = idx + lo * p
        unsearched = (frame_ids < lo) | (frame_ids > hi)  # [K]
        if kc < kk:  # too few candidates: search everything for this chunk
            idx = knn(q, points, kk, max_elements)
            bad = torch.zeros(q.shape[:2], dtype=torch.bool, device=q.device)
        elif bool(unsearched.any()):
            gap = (times[:, None, :] - q[..., -1:]).abs()  # [G, c, K]
            gap = gap.masked_fill(~unsearched, float("inf")).amin(dim=-1)
            bad = dist[..., -1] > gap
        else:
            bad = torch.zeros(q.shape[:2], dtype=torch.bool, device=q.device)
        parts.append(idx)
        bads.append(bad)
    out = torch.cat(parts, dim=1)  # [G, M, kk] in frame order
    bad = torch.cat(bads, dim=1)  # [G, M]
    n_bad = int(bad.sum(dim=1).max())
    if n_bad > 0:  # exact search over all points for the unresolved queries (padded per cloud)
        sel = bad.to(torch.int8).argsort(dim=1, descending=True, stable=True)[:, :n_bad]
        full = knn(batched_gather(qs, sel), points, kk, max_elements)  # exact for any query
        out = out.scatter(1, sel.unsqueeze(-1).expand_as(full), full)
    res = torch.empty_like(out).scatter_(1, order.unsqueeze(-1).expand_as(out), out)
    if kk < k:
        res = res[..., torch.arange(k, device=res.device) % kk]
    return res


def build_patches(
    points: Tensor,
    n_centres: int,
    patch_size: int,
    fps_backend: str = "auto",
    frame_time: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """FPS centres and their KNN patches: ``[G, N, F] -> (centres [G, M], neighbours [G, M, k])``.

    Both are indices into the N points; a centre is its own nearest neighbour.  With
    ``frame_time [G, K]`` the points are taken as frame-major space-time clouds and the
    neighbour search uses ``knn_framewise`` (same result, less work).
    """
    centre_idx = farthest_point_sample(points, n_centres, backend=fps_backend)
    centres = batched_gather(points.detach(), centre_idx)
    if frame_time is None:
        return centre_idx, knn(centres, points, patch_size)
    p = points.shape[1] // frame_time.shape[1]
    return centre_idx, knn_framewise(centres, centre_idx // p, points, frame_time, patch_size)
