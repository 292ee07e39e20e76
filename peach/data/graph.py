"""Static simulation graphs: mesh edges from cells, proximity edges to colliders and rigid
bodies."""

from __future__ import annotations

import numpy as np


def mesh_edges(cells: np.ndarray) -> np.ndarray:
    """cells [F, 3] -> unique undirected edges in both directions [2, E]."""
    e = np.concatenate([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return np.concatenate([e.T, e.T[::-1]], axis=1).astype(np.int64)


def _both_ways(s: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.stack([np.concatenate([s, r]), np.concatenate([r, s])]).astype(np.int64)


def collider_edges(mesh_pos: np.ndarray, node_type: np.ndarray, radius: float) -> np.ndarray:
    """Proximity edges of the static graph: scripted colliders (type 2) and rigid bodies
    (type 3) to the object -> [2, E], both ways.

    * Scripted-collider nodes connect to every non-collider node that their given path ever
      brings within ``radius`` of that node's initial position (mesh_pos [T, N, D]).
    * Rigid-body nodes are predicted, so their path is unknown at inference: see
      ``rigid_edges``, which uses the initial state only.

    Both use only what the simulator knows at inference, so the same graph is built there.
    """
    col = np.flatnonzero(node_type == 2)
    obj = np.flatnonzero(node_type != 2)
    edges = [rigid_edges(mesh_pos[0], node_type, radius)]
    if col.size and obj.size:
        d = np.linalg.norm(mesh_pos[:, col, None, :] - mesh_pos[0, obj][None, None], axis=-1)
        ci, oi = np.nonzero(d.min(axis=0) < radius)  # [Nc, No] closest approach
        edges.insert(0, _both_ways(col[ci], obj[oi]))
    return np.concatenate(edges, axis=1)


def rigid_edges(pos0: np.ndarray, node_type: np.ndarray, radius: float) -> np.ndarray:
    """Edges between rigid-body nodes (type 3) and object nodes (types 0 and 1) from the
    initial state pos0 [N, D] alone -> [2, E], both ways.

    Assumption: a rigid body moves mainly along the last axis (the drop direction, gravity in
    the Trampoline), so the object nodes it will touch lie under (or over) it.  Each rigid
    node is therefore connected to every object node whose distance to it, measured in the
    plane orthogonal to the last axis (the first D - 1 coordinates), is below ``radius``:
    the body's footprint on the object, widened by ``radius``.  Motion across that plane
    (a ball rolling off sideways) is not anticipated by the graph.
    """
    rig = np.flatnonzero(node_type == 3)
    obj = np.flatnonzero((node_type == 0) | (node_type == 1))
    if rig.size == 0 or obj.size == 0:
        return np.zeros((2, 0), np.int64)
    plane = pos0[:, :-1]
    d = np.linalg.norm(plane[rig, None, :] - plane[None, obj, :], axis=-1)  # [Nr, No]
    ri, oi = np.nonzero(d < radius)
    return _both_ways(rig[ri], obj[oi])


def median_edge_length(pos: np.ndarray, edges: np.ndarray) -> float:
    """pos [N, D], edges [2, E] -> median length."""
    return float(np.median(np.linalg.norm(pos[edges[0]] - pos[edges[1]], axis=-1)))
