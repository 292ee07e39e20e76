"""St Venant-Kirchhoff plane stress on P2 triangles (total Lagrangian, batched over elements).

    W = a/2 E : C : E + S_h : E,      E = (F^T F - I) / 2 (Green-Lagrange strain),

with C the plane-stress elasticity tensor of (E, nu).  ``a = 1`` and ``S_h = 0`` is the
elastic law; the stiffness factor ``a`` and the fixed second Piola-Kirchhoff stress ``S_h``
per quadrature point are what an implicit step of a Kelvin-Voigt solid adds (see
:mod:`peach.fem.viscoelastic`), and keep the step a minimisation problem.

Strains and stresses are in Voigt form: ``eps = [E11, E22, 2 E12]``, ``S = [S11, S22, S12]``.
Energies are per unit thickness.  Element DOFs are node-major ``[x0, y0, x1, y1, ...]``.
"""

from __future__ import annotations

import numpy as np

from .p2 import p2_shape, quadrature


def plane_stress_matrix(young: float, poisson: float) -> np.ndarray:
    """Plane-stress elasticity matrix ``[3, 3]`` in Voigt form (``S = D eps``)."""
    if young <= 0:
        raise ValueError(f"youngs_modulus must be > 0, got {young}")
    if not -1.0 < poisson < 0.5:
        raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {poisson}")
    c = young / (1 - poisson**2)
    return c * np.array([[1, poisson, 0], [poisson, 1, 0], [0, 0, (1 - poisson) / 2]])


class StVenantKirchhoffP2:
    """SVK plane stress on 6-node triangles ``cells [F, 6]`` of reference ``nodes [N, 2]``.

    Precomputes the physical shape gradients ``G [F, Q, 6, 2]`` and the quadrature weights
    times area ``w [F, Q]`` of a rule exact to ``degree``.
    """

    def __init__(
        self, nodes: np.ndarray, cells: np.ndarray, young: float, poisson: float, degree: int = 4
    ):
        self.nodes = np.asarray(nodes, dtype=np.float64)
        self.cells = np.asarray(cells, dtype=np.int64)
        if self.cells.ndim != 2 or self.cells.shape[1] != 6:
            raise ValueError(f"cells must be [F, 6] P2 triangles, got {self.cells.shape}")
        self.D = plane_stress_matrix(young, poisson)
        xi, wq = quadrature(degree)
        _, dref = p2_shape(xi)  # [Q, 6, 2]
        X = self.nodes[self.cells]  # [F, 6, 2]
        J = np.einsum("fai,qaj->fqij", X, dref)  # dX_i / dxi_j
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        if np.any(det <= 0):
            raise ValueError("cells must be counter-clockwise and non-degenerate")
        Jinv = np.linalg.inv(J)
        self.G = np.einsum("qaj,fqjk->fqak", dref, Jinv)  # dN_a / dX_k [F, Q, 6, 2]
        self.w = wq[None] * det  # [F, Q]
        self.n_q = len(wq)

    def strain(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deformation gradients ``F [F, Q, 2, 2]`` and Green strains ``eps [F, Q, 3]`` (Voigt)
        at nodal displacements ``u [N, 2]``."""
        # H_ij = sum_a u_ai G_aj; batched matmul (einsum is several times slower here)
        F = np.swapaxes(u[self.cells], 1, 2)[:, None] @ self.G + np.eye(2)
        C = np.swapaxes(F, 2, 3) @ F
        eps = np.stack([0.5 * (C[..., 0, 0] - 1), 0.5 * (C[..., 1, 1] - 1), C[..., 0, 1]], -1)
        return F, eps

    def energy(self, u: np.ndarray, a: float = 1.0, s_hist: np.ndarray | None = None) -> float:
        """Total energy at displacements ``u [N, 2]``; ``s_hist [F, Q, 3]`` or ``None``."""
        _, eps = self.strain(u)
        s = (0.5 * a) * (eps @ self.D)
        if s_hist is not None:
            s = s + s_hist
        return float(np.sum(self.w * np.sum(s * eps, axis=-1)))

    def gradient_hessian(
        self,
        u: np.ndarray,
        a: float = 1.0,
        s_hist: np.ndarray | None = None,
        hessian: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Element gradients ``[F, 12]``, Hessians ``[F, 12, 12]`` (``None`` if not asked) and
        the elastic part of the gradient ``[F, 12]`` (from ``a C : E`` alone, a force scale)."""
        F, eps = self.strain(u)
        G, w = self.G, self.w
        M, Q = w.shape
        # B[f, q, a, i, :] = d eps / d u_{a i} = [F_i1 G_a1, F_i2 G_a2, F_i1 G_a2 + F_i2 G_a1]
        Fi1, Fi2 = F[:, :, None, :, 0], F[:, :, None, :, 1]  # [F, Q, 1, 2]
        Ga1, Ga2 = G[:, :, :, None, 0], G[:, :, :, None, 1]  # [F, Q, 6, 1]
        B = np.stack([Fi1 * Ga1, Fi2 * Ga2, Fi1 * Ga2 + Fi2 * Ga1], axis=-1).reshape(M, Q, 12, 3)
        s_el = a * (eps @ self.D)  # D is symmetric
        S = s_el if s_hist is None else s_el + s_hist
        wB = w[..., None, None] * B
        g_el = (wB @ s_el[..., None]).sum(axis=1)[..., 0]
        grad = g_el if s_hist is None else (wB @ S[..., None]).sum(axis=1)[..., 0]
        if not hessian:
            return grad, None, g_el
        # material part sum_q w B (a D) B^T, as one batched product over (q, voigt)
        X = np.swapaxes(wB @ (a * self.D), 1, 2).reshape(M, 12, 3 * Q)
        Bt = np.swapaxes(B, 1, 2).reshape(M, 12, 3 * Q)
        hess = X @ np.swapaxes(Bt, 1, 2)
        # geometric part delta_ij sum_q w G_a . S . G_b
        Sm = np.stack([S[..., 0], S[..., 2], S[..., 2], S[..., 1]], -1).reshape(M, Q, 2, 2)
        GS = np.swapaxes(w[..., None, None] * (G @ Sm), 1, 2).reshape(M, 6, 2 * Q)
        gsg = GS @ np.swapaxes(np.swapaxes(G, 1, 2).reshape(M, 6, 2 * Q), 1, 2)
        hess[:, 0::2, 0::2] += gsg
        hess[:, 1::2, 1::2] += gsg
        return grad, hess, g_el
