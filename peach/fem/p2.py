"""Quadratic (P2, 6-node) triangles in 2D: mesh lifting, shape functions, quadrature, edge loads.

A P2 mesh is built from a P1 mesh by adding one node at the midpoint of every edge.  The P1
vertices keep their indices ``0 .. N1 - 1`` and the midside nodes follow, so a P2 solution
restricted to its first ``N1`` nodes is the solution at the P1 vertices.  A 6-node cell is
ordered ``[v0, v1, v2, m01, m12, m20]`` (vertices of the CCW P1 triangle, then the midpoints
of its edges 0-1, 1-2, 2-0).  Straight-sided elements only (midpoints stay at the midpoints).
"""

from __future__ import annotations

import numpy as np

# Symmetric rules on the reference triangle {xi, eta >= 0, xi + eta <= 1} (area 1/2):
# points [Q, 2] and weights [Q] summing to 1/2.
_A4, _B4 = 0.445948490915965, 0.091576213509771
_W4A, _W4B = 0.223381589678011 / 2, 0.109951743655322 / 2
QUADRATURE = {
    # degree 2: exact for the stiffness of linear elasticity on P2 (integrand of degree 2)
    2: (np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]]), np.full(3, 1 / 6)),
    # degree 4 (Strang-Fix / Dunavant 6-point)
    4: (
        np.array(
            [
                [_A4, _A4],
                [1 - 2 * _A4, _A4],
                [_A4, 1 - 2 * _A4],
                [_B4, _B4],
                [1 - 2 * _B4, _B4],
                [_B4, 1 - 2 * _B4],
            ]
        ),
        np.array([_W4A] * 3 + [_W4B] * 3),
    ),
}


def quadrature(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Points ``[Q, 2]`` and weights ``[Q]`` of a triangle rule exact to ``degree`` (2 or 4)."""
    if degree not in QUADRATURE:
        raise ValueError(f"quadrature degree must be one of {sorted(QUADRATURE)}, got {degree}")
    return QUADRATURE[degree]


def p2_shape(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P2 shape functions ``[Q, 6]`` and their reference gradients ``[Q, 6, 2]`` at ``xi [Q, 2]``."""
    xi = np.atleast_2d(np.asarray(xi, dtype=np.float64))
    s, t = xi[:, 0], xi[:, 1]
    lam = np.stack([1 - s - t, s, t], axis=1)  # barycentric coordinates [Q, 3]
    dlam = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])  # d lam_i / d(xi, eta)
    pairs = np.array([[0, 1], [1, 2], [2, 0]])
    n_v = lam * (2 * lam - 1)
    n_m = 4 * lam[:, pairs[:, 0]] * lam[:, pairs[:, 1]]
    g_v = (4 * lam - 1)[:, :, None] * dlam[None]
    g_m = 4 * (
        lam[:, pairs[:, 1], None] * dlam[pairs[:, 0]][None]
        + lam[:, pairs[:, 0], None] * dlam[pairs[:, 1]][None]
    )
    return np.concatenate([n_v, n_m], axis=1), np.concatenate([g_v, g_m], axis=1)


def p2_mesh(nodes: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lift a P1 mesh (``nodes [N1, 2]``, CCW ``cells [F, 3]``) to P2.

    Returns ``nodes2 [N1 + E, 2]`` (vertices first, then edge midpoints), ``cells2 [F, 6]``
    (``[v0, v1, v2, m01, m12, m20]``) and ``edges [E, 2]`` (the vertex pair of midside node
    ``N1 + e``).
    """
    nodes = np.asarray(nodes, dtype=np.float64)
    cells = np.asarray(cells, dtype=np.int64)
    local = cells[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 3, 2)  # [F, 3, 2] edges of each cell
    edges, inverse = np.unique(np.sort(local, axis=2).reshape(-1, 2), axis=0, return_inverse=True)
    mid = len(nodes) + inverse.reshape(-1, 3)
    nodes2 = np.concatenate([nodes, nodes[edges].mean(axis=1)])
    return nodes2, np.concatenate([cells, mid], axis=1), edges


def p2_boundary_edges(cells2: np.ndarray) -> np.ndarray:
    """Boundary edges ``[E, 3]`` of a P2 mesh as ``(a, b, midside)``, oriented as in the CCW
    cell (domain on the left of ``a -> b``)."""
    cells2 = np.asarray(cells2)
    loc = np.array([[0, 1, 3], [1, 2, 4], [2, 0, 5]])
    edges = cells2[:, loc].reshape(-1, 3)
    _, inverse, counts = np.unique(
        np.sort(edges[:, :2], axis=1), axis=0, return_inverse=True, return_counts=True
    )
    return edges[counts[inverse.ravel()] == 1]


def edge_load_p2(
    n_nodes: int, edges3: np.ndarray, traction: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Consistent nodal forces ``[n_nodes, 2]`` of a uniform dead ``traction [2]`` (force per
    reference length) on straight P2 edges ``edges3 [E, 3]`` (``a, b, midside``) of
    reference positions ``x [N, 2]``: each edge of length ``l`` gives ``l/6, l/6, 2l/3``."""
    edges3 = np.asarray(edges3)
    length = np.linalg.norm(x[edges3[:, 1]] - x[edges3[:, 0]], axis=1)
    out = np.zeros((n_nodes, 2))
    w = length[:, None] * np.array([1 / 6, 1 / 6, 2 / 3])  # [E, 3]
    np.add.at(out, edges3.ravel(), w.ravel()[:, None] * np.asarray(traction, dtype=np.float64))
    return out


def edge_load_p1(
    n_nodes: int, edges: np.ndarray, traction: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Consistent nodal forces ``[n_nodes, 2]`` of a uniform ``traction [2]`` on straight P1
    edges ``edges [E, 2]``: half of each edge's force to each of its two vertices."""
    edges = np.asarray(edges)[:, :2]
    length = np.linalg.norm(x[edges[:, 1]] - x[edges[:, 0]], axis=1)
    out = np.zeros((n_nodes, 2))
    w = np.repeat(0.5 * length, 2)
    np.add.at(out, edges.ravel(), w[:, None] * np.asarray(traction, dtype=np.float64))
    return out
