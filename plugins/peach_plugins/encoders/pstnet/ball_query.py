"""Spatial ball query as PointNet++ / PSTNet define it, vectorised over clouds and anchors.

For every query (anchor) the result lists the *first* ``k`` point indices, in index order, whose
distance to the query is strictly below ``radius``; when fewer than ``k`` points
lie within the radius, the remaining slots repeat the first hit.  The result therefore depends
on the order of the points (by definition; it is not a nearest-neighbour search).

A query with no point within the radius gets ``k`` copies of index 0 (``empty="index0"``, what
the PointNet++ CUDA kernel used by PSTNet returns: its output is zero-initialised and never
written) or of its nearest point (``empty="nearest"``).  An anchor searched in its own frame
always has itself as a hit, so this only happens in the other frames of a temporal window.
"""

from __future__ import annotations

import torch
from torch import Tensor

# Elements of one [clouds, queries, points] distance block (4 Mi: 16 MB of float32).
BALL_QUERY_MAX_ELEMENTS = 1 << 22

EMPTY_MODES = ("index0", "nearest")


def _block(q: Tensor, p: Tensor, radius: float, k: int, empty: str) -> Tensor:
    """Ball query of one block: ``q [c, m, D]``, ``p [c, n, D]`` -> ``[c, m, k]``."""
    c, m, _ = q.shape
    n = p.shape[1]
    # exact Euclidean distances (no matmul shortcut, which loses precision near the radius)
    dist = torch.cdist(q, p, compute_mode="donot_use_mm_for_euclid_dist")
    within = dist < radius
    rank = within.cumsum(dim=-1, dtype=torch.int16 if n < 2**15 else torch.int32)
    keep = within & (rank <= k)  # the first k hits of every row
    ci, mi, ji = keep.nonzero(as_tuple=True)  # row-major: hits of a row in index order
    idx = torch.full((c, m, k), n, dtype=torch.long, device=q.device)
    idx[ci, mi, rank[ci, mi, ji].long() - 1] = ji
    head = idx[..., :1]
    empty_rows = head == n
    if bool(empty_rows.any()):
        if empty == "nearest":
            head = torch.where(empty_rows, dist.argmin(dim=-1, keepdim=True), head)
        else:
            head = head.masked_fill(empty_rows, 0)
    return torch.where(idx < n, idx, head)  # fewer than k hits: repeat the first hit


@torch.no_grad()
def ball_query(
    query: Tensor,
    points: Tensor,
    radius: float,
    k: int,
    empty: str = "index0",
    max_elements: int = BALL_QUERY_MAX_ELEMENTS,
) -> Tensor:
    """First ``k`` points within ``radius`` of every query (see module doc).

    ``query [G, M, D]``, ``points [G, N, D]`` -> ``[G, M, k]`` int64 indices into the N points
    of the same cloud.  Distances are computed in blocks of at most ``max_elements``
    query-point pairs (whole clouds per block when they fit, else chunks of one cloud's
    queries); no Python loop over points or queries.
    """
    if query.dim() != 3 or points.dim() != 3 or query.shape[0] != points.shape[0]:
        raise ValueError(
            f"need query [G, M, D] and points [G, N, D], got {tuple(query.shape)}, "
            f"{tuple(points.shape)}"
        )
    if query.shape[-1] != points.shape[-1]:
        raise ValueError(f"query dim {query.shape[-1]} != points dim {points.shape[-1]}")
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if empty not in EMPTY_MODES:
        raise ValueError(f"empty must be one of {EMPTY_MODES}, got {empty!r}")
    g, m, _ = query.shape
    n = points.shape[1]
    if n == 0:
        raise ValueError("cannot search an empty point cloud")
    query, points = query.detach(), points.detach()
    idx = torch.empty(g, m, k, dtype=torch.long, device=query.device)
    if g == 0 or m == 0:
        return idx
    clouds = max(1, max_elements // (m * n))
    rows = m if m * n <= max_elements else max(1, max_elements // n)
    for s in range(0, g, clouds):
        for t in range(0, m, rows):
            q = query[s : s + clouds, t : t + rows]
            idx[s : s + clouds, t : t + rows] = _block(q, points[s : s + clouds], radius, k, empty)
    return idx
