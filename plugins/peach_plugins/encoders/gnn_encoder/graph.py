"""The spatio-temporal token graph of the GNN encoder.

Nodes are the patch centres of every observed frame of every context: ``centres [G, K, M, D]``
(G contexts, K frames, M centres per frame), node ``(g, f, m)`` has the index
``(g * K + f) * M + m``.  Edges, all built from centre positions and vectorised over contexts
and frames (a Python loop runs over the few frame offsets only):

* within a frame: every node and its ``within_k`` nearest other nodes of the same frame;
* across frames: every node of frame f and its ``temporal_k[o - 1]`` nearest nodes of frame
  ``f + o`` (paper: 2 at o = 1, 1 at o = 2).

Every relation is added in both directions, and the union is deduplicated (a pair of mutual
within-frame neighbours gives one edge each way, not two), so the result is a symmetric simple
directed graph.  No gradients flow through the construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from peach_plugins.encoders.peach_encoder.patches import KNN_MAX_ELEMENTS, knn


@torch.no_grad()
def knn_excluding_self(points: Tensor, k: int, max_elements: int = KNN_MAX_ELEMENTS) -> Tensor:
    """The ``min(k, M - 1)`` nearest *other* points of every point: ``[G, M, F] -> [G, M, k']``.

    Nearest first.  Searches ``k' + 1`` neighbours with ``knn`` and drops the point itself, or
    (when exact duplicates push it out of the list) the farthest entry, so the result is the
    k' nearest others either way.
    """
    g, m, _ = points.shape
    kk = min(int(k), m - 1)
    if kk <= 0:
        return torch.zeros(g, m, 0, dtype=torch.long, device=points.device)
    idx = knn(points, points, kk + 1, max_elements)  # [G, M, kk + 1], kk + 1 <= M: no cycling
    own = idx == torch.arange(m, device=points.device)[:, None]
    drop = own.clone()
    drop[..., -1] |= ~own.any(dim=-1)  # exactly one dropped entry per row
    return idx[~drop].view(g, m, kk)


@torch.no_grad()
def build_space_time_edges(
    centres: Tensor,
    within_k: int = 4,
    temporal_k: Sequence[int] = (2, 1),
    max_elements: int = KNN_MAX_ELEMENTS,
) -> tuple[Tensor, Tensor]:
    """Directed edges ``(src [E], dst [E])`` of the token graph of ``centres [G, K, M, D]``.

    Node indices as in the module doc; both directions of every relation, no duplicates,
    sorted by ``(src, dst)``.  ``temporal_k[o - 1]`` is the number of neighbours in frame
    ``f + o``; an offset with 0 neighbours, or beyond the last frame, adds nothing.
    """
    if centres.dim() != 4:
        raise ValueError(f"centres must be [G, K, M, D], got shape {tuple(centres.shape)}")
    g, k, m, d = centres.shape
    n = g * k * m
    dev = centres.device
    centres = centres.detach()
    base = (torch.arange(g * k, device=dev) * m).view(g, k)  # index of node (g, f, 0)
    ids = base[..., None] + torch.arange(m, device=dev)  # [G, K, M]
    pairs: list[tuple[Tensor, Tensor]] = []

    nbr = knn_excluding_self(centres.reshape(g * k, m, d), within_k, max_elements)
    if nbr.shape[-1] > 0:
        a = ids.reshape(g * k, m, 1).expand_as(nbr)
        pairs.append((a, base.reshape(g * k, 1, 1) + nbr))

    for o, kt in enumerate(temporal_k, start=1):
        kt = min(int(kt), m)
        if kt <= 0 or o >= k:
            continue
        q = centres[:, :-o].reshape(g * (k - o), m, d)
        p = centres[:, o:].reshape(g * (k - o), m, d)
        nbr = knn(q, p, kt, max_elements)  # [G * (K - o), M, kt]
        a = ids[:, :-o].reshape(g * (k - o), m, 1).expand_as(nbr)
        pairs.append((a, base[:, o:].reshape(g * (k - o), 1, 1) + nbr))

    if not pairs:
        empty = torch.zeros(0, dtype=torch.long, device=dev)
        return empty, empty.clone()
    src = torch.cat([t.reshape(-1) for a, b in pairs for t in (a, b)])
    dst = torch.cat([t.reshape(-1) for a, b in pairs for t in (b, a)])
    key = torch.unique(src * n + dst)  # sorted, deduplicated
    return key // n, key % n
