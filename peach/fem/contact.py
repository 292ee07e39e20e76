"""Frictionless penalty contact of a deformable boundary against a rigid circle.

    C(x, c) = k/2 * sum_edges integral_edge max(0, r - |x(s) - c|)^2 dS

integrated over the *reference* edge length with a composite 2-point Gauss rule.  Quadrature
points rather than nodes, because a collider smaller than an edge slips between nodes; several
sub-intervals per edge, because a straight edge tangent to the circle between two quadrature
points hides a penetration of up to (spacing/2)^2 / (2 r) (the sagitta).  Stiffness
k ~ 1e4 E / h keeps the penetration ~1e-4 h at the contact pressures of an indentation.
"""

from __future__ import annotations

import numpy as np


def composite_gauss(n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """Points ``[2 n_sub]`` in (0, 1) and weights summing to 1 of a composite 2-point rule."""
    g = 0.5 + np.array([-0.5, 0.5]) / np.sqrt(3.0)
    xi = ((np.arange(n_sub)[:, None] + g) / n_sub).ravel()
    return xi, np.full(xi.size, 1.0 / xi.size)


def segment_distance(x: np.ndarray, edges: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Distance ``[E]`` from ``point [2]`` to each segment ``edges [E, 2]`` of ``x [N, 2]``."""
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    d = b - a
    t = np.clip(np.einsum("ei,ei->e", point - a, d) / np.einsum("ei,ei->e", d, d), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d - point, axis=1)


def point_in_polygon(point: np.ndarray, x: np.ndarray, edges: np.ndarray) -> bool:
    """Whether ``point`` lies inside the region bounded by closed loops of ``edges`` (even-odd)."""
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    crosses = (a[:, 1] > point[1]) != (b[:, 1] > point[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (point[1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(crosses & (point[0] < xc)) % 2)


class CircleContact:
    """Penalty contact of boundary ``edges [E, 2]`` against a circle of ``radius``.

    ``nodes [N, 2]`` is the reference configuration (edge lengths for the integral).  Methods
    take current positions ``x [N, 2]`` and the circle centre ``center [2]``.  Edge DOFs are
    ordered ``[xa, ya, xb, yb]``.
    """

    def __init__(
        self,
        nodes: np.ndarray,
        edges: np.ndarray,
        radius: float,
        stiffness: float,
        n_sub: int = 1,
    ):
        self.edges = np.asarray(edges)
        self.radius, self.stiffness = float(radius), float(stiffness)
        self.xi, w = composite_gauss(n_sub)
        X = np.asarray(nodes, dtype=np.float64)
        length = np.linalg.norm(X[self.edges[:, 1]] - X[self.edges[:, 0]], axis=1)
        self.weight = stiffness * length[:, None] * w  # [E, Q], includes k and dS
        self.N = np.stack([1 - self.xi, self.xi], axis=1)  # [Q, 2] edge shape functions

    def _points(self, x: np.ndarray, center: np.ndarray, edges: np.ndarray):
        # only edges within reach of the circle can have active points
        active = np.flatnonzero(segment_distance(x, edges, center) < self.radius)
        xe = x[edges[active]]  # [A, 2, 2]
        xq = np.einsum("qa,eai->eqi", self.N, xe)  # [A, Q, 2]
        d = xq - center
        dist = np.linalg.norm(d, axis=2)
        pen = np.maximum(self.radius - dist, 0.0)
        return active, d, dist, pen

    def energy(self, x: np.ndarray, center: np.ndarray) -> float:
        """Total penalty energy."""
        active, _, _, pen = self._points(x, center, self.edges)
        return 0.5 * float(np.sum(self.weight[active] * pen**2))

    def gradient_hessian(
        self, x: np.ndarray, center: np.ndarray, hessian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Edge gradients ``[E, 4]``, edge Hessians ``[E, 4, 4]`` and ``dC/dcenter [2]``.

        ``-dC/dcenter`` is the force the block exerts on the circle.
        """
        E = self.edges.shape[0]
        active, d, dist, pen = self._points(x, center, self.edges)
        s = self.weight[active]  # [A, Q]
        n = d / np.where(dist > 0, dist, 1.0)[..., None]
        gq = -(s * pen)[..., None] * n  # dC/dx at each point [A, Q, 2]
        grad = np.zeros((E, 4))
        grad[active] = np.einsum("qa,eqi->eai", self.N, gq).reshape(-1, 4)
        g_center = -gq.sum(axis=(0, 1))
        if not hessian:
            return grad, None, g_center
        nn = n[..., :, None] * n[..., None, :]
        ratio = np.where(pen > 0, pen / np.where(dist > 0, dist, 1.0), 0.0)
        hq = s[..., None, None] * (
            (pen > 0)[..., None, None] * nn - ratio[..., None, None] * (np.eye(2) - nn)
        )
        hess = np.zeros((E, 4, 4))
        hess[active] = np.einsum("qa,qb,eqij->eaibj", self.N, self.N, hq).reshape(-1, 4, 4)
        return grad, hess, g_center

    def max_penetration(self, x: np.ndarray, center: np.ndarray) -> float:
        """Exact largest penetration of the circle into any edge segment (<= 0: no contact)."""
        return self.radius - float(segment_distance(x, self.edges, center).min())
