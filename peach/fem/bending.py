"""Quadratic (constant-Hessian) bending of thin sheets from the cotan Laplacian.

For a plate whose reference state is flat, the Kirchhoff bending energy with clamped edges
(w = dw/dn = 0) reduces to ``D/2 int (Lap w)^2 dA`` (the Gaussian-curvature term integrates
to a boundary term that vanishes there), ``D = E t^3 / (12 (1 - nu^2))``. Applied to every
displacement component, with the discrete Laplacian ``Lap_i = (L u)_i / A_i`` (cotan weights
``L``, mixed Voronoi areas ``A``), this gives ``E_b = D/2 sum_i a_i |Lap_i|^2``: quadratic in
the displacements, so its Hessian is constant (the "quadratic bending" model), and invariant
under rigid motions of a free sheet because every row of ``L`` sums to zero.

Clamping enters through a ring of ghost nodes outside the edge whose displacement mirrors the
first interior row (``u_ghost = u_mirror``: zero slope across the clamped edge, the even
reflection used by finite-difference plate solvers); the edge nodes themselves are fixed.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def _corner_cotangents(
    x: np.ndarray, cells: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cotangent of each triangle's angle at each corner ``[F, 3]``, squared opposite edge
    lengths ``[F, 3]`` (corner k is opposite the edge between corners k+1 and k+2) and twice
    the triangle areas ``[F]``."""
    if x.shape[1] == 2:  # embed plane meshes in 3D for the cross products
        x = np.pad(x, ((0, 0), (0, 1)))
    t = x[cells]  # [F, 3, 3]
    e1 = np.roll(t, -1, axis=1) - t  # corner k -> k+1
    e2 = np.roll(t, 1, axis=1) - t  # corner k -> k+2
    dot = (e1 * e2).sum(2)
    cross = np.linalg.norm(np.cross(e1, e2), axis=2)  # twice the area, at every corner
    opp = np.roll(t, 1, axis=1) - np.roll(t, -1, axis=1)
    return dot / cross, (opp * opp).sum(2), cross[:, 0]


def cotan_laplacian(nodes: np.ndarray, cells: np.ndarray) -> sp.csr_matrix:
    """Cotan Laplacian ``L [N, N]``: ``L_ij = (cot a_ij + cot b_ij) / 2`` on edges, rows sum to 0.

    ``nodes [N, 2 or 3]``, ``cells [F, 3]``. ``(L x)_i`` is ``A_i`` times the discrete
    Laplace-Beltrami of ``x`` at node i (negative semi-definite).
    """
    x = np.asarray(nodes, dtype=np.float64)
    c = np.asarray(cells, dtype=np.int64)
    cot, _, _ = _corner_cotangents(x, c)
    i = np.roll(c, -1, axis=1).ravel()  # the edge opposite each corner
    j = np.roll(c, 1, axis=1).ravel()
    w = 0.5 * cot.ravel()
    rows = np.concatenate([i, j, i, j])
    cols = np.concatenate([j, i, i, j])
    vals = np.concatenate([w, w, -w, -w])
    return sp.csr_matrix((vals, (rows, cols)), shape=(len(x), len(x)))


def mixed_voronoi_areas(nodes: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Mixed Voronoi area of each node ``[N]`` (Meyer et al. 2003): the Voronoi part of each
    non-obtuse triangle, half/quarter of an obtuse one; they sum to the mesh area."""
    x = np.asarray(nodes, dtype=np.float64)
    c = np.asarray(cells, dtype=np.int64)
    cot, len2, area2 = _corner_cotangents(x, c)
    area = 0.5 * area2
    # Voronoi share of corner k: edges k-(k+1) and k-(k+2), weighted by the opposite cotangents
    vor = (np.roll(len2, 1, axis=1) * np.roll(cot, 1, axis=1)) / 8 + (
        np.roll(len2, -1, axis=1) * np.roll(cot, -1, axis=1)
    ) / 8
    obtuse = cot < 0  # [F, 3]
    any_obtuse = obtuse.any(1, keepdims=True)
    share = np.where(any_obtuse, np.where(obtuse, 0.5, 0.25) * area[:, None], vor)
    return np.bincount(c.ravel(), share.ravel(), minlength=len(x))


def clamped_bending_matrix(
    ext_nodes: np.ndarray,
    ext_cells: np.ndarray,
    ext_to_node: np.ndarray,
    domain_cells: np.ndarray,
    n_nodes: int,
    rigidity: float,
) -> sp.csr_matrix:
    """Bending Hessian ``Q [N, N]`` per displacement component: ``E_b = 1/2 sum_c u_c^T Q u_c``.

    The extended mesh ``ext_nodes [Ne, 2 or 3]``, ``ext_cells [Fe, 3]`` is the sheet plus its
    ghost ring; ``ext_to_node [Ne]`` names the sheet node whose displacement each extended
    node takes (itself for sheet nodes, the mirrored node for ghosts); ``domain_cells [Fe]``
    (bool) marks the sheet's own triangles. The Laplacian at every sheet node uses the extended
    stencil and area; its squared value is weighted with the node's area inside the sheet.
    ``rigidity`` = D (N m).
    """
    ext_cells = np.asarray(ext_cells, dtype=np.int64)
    lap = cotan_laplacian(ext_nodes, ext_cells)
    a_ext = mixed_voronoi_areas(ext_nodes, ext_cells)
    a_dom = mixed_voronoi_areas(ext_nodes, ext_cells[np.asarray(domain_cells, bool)])
    rows = np.flatnonzero(a_dom > 0)
    ne = len(a_ext)
    p = sp.csr_matrix((np.ones(ne), (np.arange(ne), np.asarray(ext_to_node))), shape=(ne, n_nodes))
    g = sp.diags(1.0 / a_ext[rows]) @ lap[rows] @ p  # [Ns, N]: Laplacian at the sheet nodes
    q = rigidity * (g.T @ sp.diags(a_dom[rows]) @ g)
    return sp.csr_matrix(q)


def plate_rigidity(young: float, poisson: float, thickness: float) -> float:
    """Flexural rigidity ``D = E t^3 / (12 (1 - nu^2))`` (N m)."""
    return young * thickness**3 / (12 * (1 - poisson**2))
