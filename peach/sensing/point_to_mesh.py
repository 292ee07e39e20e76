"""Distance from observed points to a mesh's surface: how far a (predicted) shape lies from
what a sensor saw, the measure that needs no mesh correspondence (real depth data has none).

The surface is the deformable object's: the cells whose nodes are all free or clamped
(node types 0 and 1; colliders and rigid bodies are left out). In 2D it is the outline of
those triangles (their boundary edges); the 3D scenes' objects are shells, so in 3D it is
the triangles themselves.
"""

from __future__ import annotations

import numpy as np

from peach.fem.mesh import boundary_edges
from peach.sensing.sdf2d import signed_distance_2d
from peach.sensing.sdf3d import signed_distance_3d

DEFORMABLE_TYPES = (0, 1)


def object_surface(cells: np.ndarray, node_type: np.ndarray, dim: int) -> np.ndarray:
    """Boundary edges ``[E, 2]`` (2D) or triangles ``[F, 3]`` (3D) of the deformable object
    of a mesh with triangles ``cells [F, 3]`` and ``node_type [N]``."""
    cells = np.asarray(cells)
    own = np.isin(np.asarray(node_type), DEFORMABLE_TYPES)[cells].all(1)
    obj = cells[own]
    if len(obj) == 0:
        raise ValueError("the mesh has no cell of free or clamped nodes (types 0, 1)")
    return obj if dim == 3 else boundary_edges(obj)


def point_to_surface(points: np.ndarray, pos: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """Unsigned distance of ``points [P, D]`` to ``surface`` (from :func:`object_surface`)
    of the mesh with node positions ``pos [N, D]`` -> ``[P]``."""
    pos = np.asarray(pos, dtype=np.float64)
    if pos.shape[1] == 2:
        return np.abs(signed_distance_2d(points, pos[surface[:, 0]], pos[surface[:, 1]]))
    return np.abs(signed_distance_3d(points, pos, surface))


def spread_frames(n_observed: int, n: int) -> np.ndarray:
    """Indices of ``n`` observed frames spread evenly from the first to the last."""
    return np.unique(np.linspace(0, n_observed - 1, min(n, n_observed)).round().astype(int))
