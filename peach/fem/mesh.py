"""P1 triangle meshes in 2D: a structured trapezoid, its boundary, and a rigid disk.

All triangles are counter-clockwise (positive signed area in the reference configuration).
"""

from __future__ import annotations

import numpy as np


def trapezoid_mesh(
    nx: int = 9,
    ny: int = 9,
    bottom_width: float = 1.0,
    top_width: float = 1.0,
    height: float = 1.0,
    top_shift: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Structured ``nx`` x ``ny`` node grid of a trapezoid.

    The bottom edge spans ``[-bottom_width/2, bottom_width/2]`` at ``y = 0``, the top edge
    ``top_shift + [-top_width/2, top_width/2]`` at ``y = height``; rows are evenly spaced and
    each row is evenly divided.  Node ``j * nx + i`` is column ``i``, row ``j`` (row 0 is the
    bottom edge).  Quads are split along alternating diagonals (a checkerboard) so that the
    mesh has no preferred shear direction.

    Returns ``nodes [nx*ny, 2]`` float64 and ``cells [2 (nx-1)(ny-1), 3]`` int64 (CCW);
    9 x 9 gives 81 nodes and 128 triangles.
    """
    s = np.linspace(0.0, 1.0, ny)[:, None]  # row parameter
    t = np.linspace(0.0, 1.0, nx)[None, :]  # column parameter
    left = (1 - s) * (-0.5 * bottom_width) + s * (top_shift - 0.5 * top_width)
    right = (1 - s) * (0.5 * bottom_width) + s * (top_shift + 0.5 * top_width)
    x = left + t * (right - left)
    y = np.broadcast_to(s * height, x.shape)
    nodes = np.stack([x.ravel(), y.ravel()], axis=1)

    j, i = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    n00 = (j * nx + i).ravel()
    n10, n01, n11 = n00 + 1, n00 + nx, n00 + nx + 1
    flip = ((i + j) % 2 == 1).ravel()
    # diagonal n00-n11 where not flipped, n10-n01 where flipped; both splits CCW
    tri_a = np.where(flip[:, None], np.stack([n00, n10, n01], 1), np.stack([n00, n10, n11], 1))
    tri_b = np.where(flip[:, None], np.stack([n10, n11, n01], 1), np.stack([n00, n11, n01], 1))
    cells = np.stack([tri_a, tri_b], axis=1).reshape(-1, 3)
    return nodes, cells.astype(np.int64)


def boundary_edges(cells: np.ndarray) -> np.ndarray:
    """Boundary edges ``[E, 2]`` of a CCW triangle mesh (edges used by one triangle only).

    Each edge ``(a, b)`` keeps the orientation it has in its triangle, so walking from ``a``
    to ``b`` the domain lies on the left and the outward normal points to the *right*:
    ``n = (dy, -dx) / |d|`` with ``d = x_b - x_a``.  Edges are sorted by their first node.
    """
    cells = np.asarray(cells)
    edges = np.concatenate([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    out = edges[counts[inverse.ravel()] == 1]
    return out[np.argsort(out[:, 0], kind="stable")]


def disk_mesh(
    center: np.ndarray | tuple[float, float], radius: float, n_boundary: int = 24
) -> tuple[np.ndarray, np.ndarray]:
    """Fan mesh of a disk: node 0 is the centre, nodes ``1..n_boundary`` the boundary ring.

    Returns ``nodes [n_boundary + 1, 2]`` and CCW ``cells [n_boundary, 3]``; the ring's
    boundary edges are ``(k, k+1)`` (CCW, outward normal to the right as in
    :func:`boundary_edges`).
    """
    phi = 2 * np.pi * np.arange(n_boundary) / n_boundary
    ring = np.asarray(center, dtype=np.float64) + radius * np.stack([np.cos(phi), np.sin(phi)], 1)
    nodes = np.concatenate([np.asarray(center, dtype=np.float64)[None], ring])
    k = np.arange(1, n_boundary + 1)
    cells = np.stack([np.zeros_like(k), k, k % n_boundary + 1], axis=1)
    return nodes, cells.astype(np.int64)
