"""Incompressible neo-Hookean membrane on constant-strain triangles (total Lagrangian).

Kinematics of one triangle: reference coordinates X in the sheet plane (2D), current
positions x in 3D, in-plane deformation gradient F = sum_a x_a (grad N_a)^T, a 3 x 2 matrix,
and the in-plane right Cauchy-Green tensor C = F^T F (2 x 2).  Incompressibility (J = 1,
the paper's nu = 0.499) fixes the thickness stretch lambda_3 = det(C)^(-1/2), so the
current thickness is t0 / sqrt(det C) and the plane-stress condition removes the pressure.
The strain energy per reference volume is W = mu/2 (tr C + 1/det C - 3) with mu = E/3, whose
second Piola-Kirchhoff stress is S = mu (I - C^-1 / det C).

The viscoelastic response (``prony.py``) acts on this elastic stress; this module only
computes F, S_e, forces and energies, batched over every triangle.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def grid_with_centres(n: int, size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Square ``size`` x ``size`` (centred at the origin) of ``n`` x ``n`` quads, each split
    into four triangles by an extra node at its centre.

    Returns ``nodes [(n+1)^2 + n^2, 2]`` (corner nodes row-major first, then the quad
    centres), ``cells [4 n^2, 3]`` int64 counter-clockwise, and the boolean ``boundary [N]``
    of nodes on the square's edge.  n = 24 gives 1,201 nodes and 2,304 triangles; n = 25 (the scene) 1,301 and 2,500.
    """
    s = np.linspace(-size / 2, size / 2, n + 1)
    gx, gy = np.meshgrid(s, s, indexing="xy")
    corners = np.stack([gx.ravel(), gy.ravel()], axis=1)
    c = 0.5 * (s[1:] + s[:-1])
    cx, cy = np.meshgrid(c, c, indexing="xy")
    centres = np.stack([cx.ravel(), cy.ravel()], axis=1)
    nodes = np.concatenate([corners, centres])

    j, i = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    n00 = (j * (n + 1) + i).ravel()
    n10, n01, n11 = n00 + 1, n00 + n + 1, n00 + n + 2
    mid = (n + 1) ** 2 + (j * n + i).ravel()
    # four triangles around the centre, each CCW (bottom, right, top, left)
    cells = np.stack(
        [
            np.stack([n00, n10, mid], 1),
            np.stack([n10, n11, mid], 1),
            np.stack([n11, n01, mid], 1),
            np.stack([n01, n00, mid], 1),
        ],
        axis=1,
    ).reshape(-1, 3)
    tol = 1e-9 * size
    boundary = (np.abs(np.abs(nodes) - size / 2) < tol).any(axis=1)
    return nodes, cells.astype(np.int64), boundary


class Membrane:
    """Batched CST kernels of an incompressible neo-Hookean sheet.

    ``ref [N, 2]`` stress-free reference nodes (m), ``cells [T, 3]`` CCW triangles,
    ``young`` E (Pa), ``thickness`` t0 of the stress-free sheet (m), ``density`` (kg/m^3).
    """

    def __init__(
        self,
        ref: np.ndarray,
        cells: np.ndarray,
        young: float,
        thickness: float,
        density: float,
    ) -> None:
        if young <= 0 or thickness <= 0 or density <= 0:
            raise ValueError("young, thickness and density must be positive")
        self.ref, self.cells = np.asarray(ref, float), np.asarray(cells, np.int64)
        self.mu = young / 3.0  # incompressible: E = 2 mu (1 + 1/2)
        self.thickness, self.density = float(thickness), float(density)
        N, T = len(self.ref), len(self.cells)
        xe = self.ref[self.cells]  # [T, 3, 2]
        d1, d2 = xe[:, 1] - xe[:, 0], xe[:, 2] - xe[:, 0]
        det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        if np.any(det <= 0):
            raise ValueError("cells must be counter-clockwise with positive area")
        self.area = 0.5 * det  # [T] reference areas
        # gradients of the three linear shape functions w.r.t. X: [T, 3, 2]
        inv = np.stack([np.stack([d2[:, 1], -d2[:, 0]], 1), np.stack([-d1[:, 1], d1[:, 0]], 1)], 1)
        inv /= det[:, None, None]  # rows: dxi/dX, deta/dX
        g1, g2 = inv[:, 0], inv[:, 1]
        self.grads = np.stack([-g1 - g2, g1, g2], axis=1)
        self.volume = self.area * self.thickness  # [T] reference element volumes
        # B maps node positions [N, 3] to the stacked columns of F: rows j*T + t <- F[t, :, j]
        rows = (np.arange(2)[:, None, None] * T + np.arange(T)[None, :, None]).repeat(3, 2)
        cols = np.broadcast_to(self.cells[None], (2, T, 3))
        vals = np.moveaxis(self.grads, 2, 0)  # [2, T, 3]
        self.B = sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(2 * T, N))
        self.BT = self.B.T.tocsr()
        # lumped mass: a third of each triangle's mass to each of its nodes
        self.mass = np.bincount(
            self.cells.ravel(), np.repeat(self.density * self.volume / 3.0, 3), minlength=N
        )

    def deformation(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x [N, 3] -> the two columns of F, each [T, 3]."""
        f = self.B @ x
        T = len(self.cells)
        return f[:T], f[T:]

    @staticmethod
    def metric(f1: np.ndarray, f2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Columns of F [T, 3] each -> components C11, C22, C12 [T] of C = F^T F."""
        c11 = np.einsum("ti,ti->t", f1, f1)
        c22 = np.einsum("ti,ti->t", f2, f2)
        c12 = np.einsum("ti,ti->t", f1, f2)
        return c11, c22, c12

    def elastic_stress(self, f1: np.ndarray, f2: np.ndarray) -> np.ndarray:
        """Columns of F [T, 3] each -> elastic PK2 stress (S11, S22, S12) as [T, 3]."""
        c11, c22, c12 = self.metric(f1, f2)
        det = c11 * c22 - c12 * c12
        k = self.mu / (det * det)  # C^-1 / det C = adj(C) / det^2
        return np.stack([self.mu - k * c22, self.mu - k * c11, k * c12], axis=1)

    def forces(self, f1: np.ndarray, f2: np.ndarray, stress: np.ndarray) -> np.ndarray:
        """Internal nodal forces [N, 3] (the negative energy gradient) for a PK2 ``stress``
        [T, 3] (S11, S22, S12): f = -B^T (V0 F S)."""
        s11, s22, s12 = stress[:, 0:1], stress[:, 1:2], stress[:, 2:3]
        v = self.volume[:, None]
        p = np.concatenate([v * (f1 * s11 + f2 * s12), v * (f1 * s12 + f2 * s22)])  # [2T, 3]
        return -(self.BT @ p)

    def energy(self, x: np.ndarray) -> float:
        """Elastic strain energy (J) of positions x [N, 3]."""
        c11, c22, c12 = self.metric(*self.deformation(x))
        det = c11 * c22 - c12 * c12
        return float(np.sum(self.volume * 0.5 * self.mu * (c11 + c22 + 1.0 / det - 3.0)))

    def thickness_stretch(self, x: np.ndarray) -> np.ndarray:
        """lambda_3 = t / t0 = det(C)^(-1/2) per triangle [T] (incompressibility)."""
        c11, c22, c12 = self.metric(*self.deformation(x))
        return 1.0 / np.sqrt(c11 * c22 - c12 * c12)


def prestretch_stress(young: float, stretch: float) -> float:
    """Cauchy stress (Pa) of the equibiaxially stretched incompressible neo-Hookean sheet:
    sigma = mu (lambda^2 - lambda^-4), mu = E / 3."""
    return young / 3.0 * (stretch**2 - stretch**-4)
