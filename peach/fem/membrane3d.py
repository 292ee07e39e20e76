"""St Venant-Kirchhoff constant-strain membrane triangles in 3D (total Lagrangian, batched).

Each triangle has its own in-plane reference frame ``Q0 = [e1, e2]`` ``[3, 2]``; with the
displacement gradient ``H = du/dX [3, 2]`` (X in that frame) the deformation gradient is
``F = Q0 + H`` and the Green strain ``E = (Q0^T H + H^T Q0 + H^T H) / 2`` (formed from H, not
from ``F^T F - I``, so small strains keep full relative precision). Plane stress:

    W = t A (E_v . C E_v) / 2,  E_v = [E11, E22, 2 E12],
    C = E / (1 - nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]].

Small strain but arbitrary rotation (geometric nonlinearity). Element DOFs are ordered
``[x0, y0, z0, x1, ..., z2]``.
"""

from __future__ import annotations

import numpy as np

from .svk import plane_stress_matrix  # the same Voigt convention (engineering shear strain)


class SVKMembrane:
    """Membrane energy of triangles ``cells [F, 3]`` on reference ``nodes [N, 3]``.

    ``thickness`` (m) multiplies the in-plane stiffness ``plane_stress_matrix(young, poisson)``.
    """

    def __init__(
        self, nodes: np.ndarray, cells: np.ndarray, young: float, poisson: float, thickness: float
    ):
        self.nodes = np.asarray(nodes, dtype=np.float64)
        self.cells = np.asarray(cells, dtype=np.int64)
        X = self.nodes[self.cells]  # [F, 3, 3]
        a, b = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
        n = np.cross(a, b)
        area2 = np.linalg.norm(n, axis=1)
        if np.any(area2 <= 0):
            raise ValueError("degenerate reference triangle")
        e1 = a / np.linalg.norm(a, axis=1, keepdims=True)
        e2 = np.cross(n / area2[:, None], e1)
        self.frame = np.stack([e1, e2], axis=2)  # Q0 [F, 3, 2]
        dm = np.einsum("fik,fij->fkj", self.frame, np.stack([a, b], axis=2))  # [F, 2, 2]
        inv = np.linalg.inv(dm)  # rows: gradients of N1, N2 in the local frame
        self.grads = np.concatenate([-inv.sum(1, keepdims=True), inv], axis=1)  # [F, 3, 2]
        self.area = 0.5 * area2
        self.C = plane_stress_matrix(young, poisson)
        self.tA = thickness * self.area  # [F]

    def _strain(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deformation gradient ``[F, 3, 2]`` and Voigt Green strain ``[F, 3]`` from nodal
        displacements ``d [N, 3]``."""
        H = d[self.cells].transpose(0, 2, 1) @ self.grads  # [F, 3, 2]
        Q = self.frame
        E = Q.transpose(0, 2, 1) @ H
        E = 0.5 * (E + E.transpose(0, 2, 1) + H.transpose(0, 2, 1) @ H)
        return Q + H, np.stack([E[:, 0, 0], E[:, 1, 1], 2 * E[:, 0, 1]], axis=1)

    def energy(self, d: np.ndarray) -> np.ndarray:
        """Element energies ``[F]`` (J) for nodal displacements ``d [N, 3]``."""
        _, ev = self._strain(d)
        return 0.5 * self.tA * np.einsum("fi,ij,fj->f", ev, self.C, ev)

    def gradient_hessian(
        self, d: np.ndarray, hessian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Element forces ``[F, 9]`` and tangent matrices ``[F, 9, 9]`` (None if not asked)."""
        F, ev = self._strain(d)
        sv = ev @ self.C  # second Piola-Kirchhoff stress, Voigt [F, 3]
        S = np.stack([sv[:, [0, 2]], sv[:, [2, 1]]], axis=1)  # [F, 2, 2]
        g = self.grads
        # f_a = t A F S grad N_a, as [F, node, component]
        f = (self.tA[:, None, None] * (F @ S @ g.transpose(0, 2, 1))).transpose(0, 2, 1)
        f = f.reshape(-1, 9)
        if not hessian:
            return f, None
        # dE_v / dx_(a, i): B [F, 3 nodes, 3 comps, 3 Voigt]
        B = np.stack(
            [
                F[:, None, :, 0] * g[:, :, None, 0],
                F[:, None, :, 1] * g[:, :, None, 1],
                F[:, None, :, 0] * g[:, :, None, 1] + F[:, None, :, 1] * g[:, :, None, 0],
            ],
            axis=3,
        ).reshape(-1, 9, 3)
        k = (B @ self.C) @ B.transpose(0, 2, 1)  # material part [F, 9, 9]
        gsg = g @ S @ g.transpose(0, 2, 1)  # geometric part: (grad N_a . S grad N_b) I_3
        k = k.reshape(-1, 3, 3, 3, 3)
        for i in range(3):
            k[:, :, i, :, i] += gsg
        return f, self.tA[:, None, None] * k.reshape(-1, 9, 9)
