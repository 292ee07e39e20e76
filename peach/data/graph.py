"""Static simulation graphs: mesh edges from cells, proximity edges to scripted colliders."""

from __future__ import annotations

import numpy as np


def mesh_edges(cells: np.ndarray) -> np.ndarray:
    """cells [F, 3] -> unique undirected edges in both directions [2, E]."""
    e = np.concatenate([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return np.concatenate([e.T, e.T[::-1]], axis=1).astype(np.int64)


def collider_edges(mesh_pos: np.ndarray, node_type: np.ndarray, radius: float) -> np.ndarray:
    """Edges between scripted-collider nodes and object nodes that ever come within ``radius``.

    Uses only known inputs: the colliders' given path and the object's initial state
    (mesh_pos [T, N, D]), so the same graph is available at inference.  -> [2, E] both ways.
    """
    col = np.flatnonzero(node_type == 2)
    obj = np.flatnonzero(node_type != 2)
    if col.size == 0 or obj.size == 0:
        return np.zeros((2, 0), np.int64)
    d = np.linalg.norm(mesh_pos[:, col, None, :] - mesh_pos[0, obj][None, None], axis=-1).min(
        axis=0
    )  # [Nc, No]
    ci, oi = np.nonzero(d < radius)
    s, r = col[ci], obj[oi]
    return np.stack([np.concatenate([s, r]), np.concatenate([r, s])]).astype(np.int64)


def median_edge_length(pos: np.ndarray, edges: np.ndarray) -> float:
    """pos [N, D], edges [2, E] -> median length."""
    return float(np.median(np.linalg.norm(pos[edges[0]] - pos[edges[1]], axis=-1)))
