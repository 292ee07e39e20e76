"""Compressible neo-Hookean law for P1 triangles in plane stress (total Lagrangian, batched).

    W(F) = mu/2 (I1/J - 2) + kappa/4 (J^2 - 1 - 2 ln J),   I1 = tr(F^T F), J = det F,
    mu = E / (2 (1 + nu)),  kappa = E / (2 (1 - nu))  (2D plane-stress bulk modulus).

At small strain W -> mu |dev eps|^2 + kappa/2 tr(eps)^2, i.e. linear plane-stress elasticity,
so the tangent at zero displacement is the linear-elastic stiffness.  Unlike St Venant-Kirchhoff
both terms blow up as J -> 0+, which keeps elements from inverting under a small indenter.
Energies are per unit thickness.  Element DOFs are ordered ``[x0, y0, x1, y1, x2, y2]`` and
deformation and displacement gradients are flattened row-major as ``[F11, F12, F21, F22]``.
"""

from __future__ import annotations

import numpy as np

# d(cof F)/dF for vec(cof F) = [F22, -F21, -F12, F11]: the (constant) second derivative of J
_D2J = np.array([[0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]], dtype=np.float64)


def lame_plane_stress(young: float, poisson: float) -> tuple[float, float]:
    """Shear modulus ``mu`` and 2D bulk modulus ``kappa`` of plane stress."""
    return young / (2 * (1 + poisson)), young / (2 * (1 - poisson))


def shape_gradients(nodes: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference P1 shape-function gradients ``dN_a/dX [F, 3, 2]`` and signed areas ``[F]``."""
    X = nodes[cells]  # [F, 3, 2]
    Dm = np.stack([X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]], axis=2)  # columns are edge vectors
    inv = np.linalg.inv(Dm)  # rows: gradients of N1, N2
    grads = np.concatenate([-inv.sum(axis=1, keepdims=True), inv], axis=1)
    return grads, 0.5 * np.linalg.det(Dm)


def _gradient_operator(grads: np.ndarray) -> np.ndarray:
    """``D [F, 4, 6]`` with ``vec(F) = D @ x_e``: ``D[2i+J, 2a+i] = dN_a/dX_J``."""
    D = np.zeros((grads.shape[0], 4, 6))
    for i in range(2):
        for J in range(2):
            D[:, 2 * i + J, i::2] = grads[:, :, J]
    return D


_IDENTITY = np.array([1.0, 0.0, 0.0, 1.0])
# Taylor coefficients of t - ln(1 + t) = sum_{k >= 2} (-1)^k t^k / k, enough for |t| < 0.1
_SERIES = np.array([(-1.0) ** k / k for k in range(2, 21)])


def _volume_change(H: np.ndarray) -> np.ndarray:
    """``J - 1 = tr H + det H`` from flattened ``H [F, 4]``, without forming ``det(I + H)``."""
    return H[:, 0] + H[:, 3] + H[:, 0] * H[:, 3] - H[:, 1] * H[:, 2]


def _t_minus_log1p(t: np.ndarray) -> np.ndarray:
    """``t - ln(1 + t)`` to full relative precision (a series where the direct form cancels)."""
    small = np.abs(t) < 0.1
    ts = np.where(small, t, 0.0)
    series = ts**2 * np.polyval(_SERIES[::-1], ts)
    with np.errstate(invalid="ignore", divide="ignore"):
        direct = t - np.log1p(t)
    return np.where(small, series, direct)


class NeoHookean:
    """Per-element energy, gradient ``[F, 6]`` and Hessian ``[F, 6, 6]`` of a P1 mesh.

    ``nodes [N, 2]`` is the reference configuration; all methods take nodal displacements
    ``u [N, 2]`` (total Lagrangian).  Reference gradients and areas are computed once here.
    """

    def __init__(self, nodes: np.ndarray, cells: np.ndarray, young: float, poisson: float):
        self.cells = np.asarray(cells)
        grads, self.area = shape_gradients(np.asarray(nodes, dtype=np.float64), self.cells)
        if np.any(self.area <= 0):
            raise ValueError("reference triangles must be counter-clockwise and non-degenerate")
        self.D = _gradient_operator(grads)
        self.DT = np.ascontiguousarray(self.D.transpose(0, 2, 1))
        self.mu, self.kappa = lame_plane_stress(young, poisson)

    def displacement_gradient(self, u: np.ndarray) -> np.ndarray:
        """Flattened displacement gradients ``H = F - I [F, 4]`` from displacements ``u [N, 2]``.

        Working with ``u`` rather than positions keeps small strains free of round-off.
        """
        return np.einsum("fij,fj->fi", self.D, u[self.cells].reshape(-1, 6))

    @staticmethod
    def jacobian(H: np.ndarray) -> np.ndarray:
        """``J = det(I + H) [F]`` from flattened displacement gradients ``H [F, 4]``."""
        return 1.0 + _volume_change(H)

    def energy(self, u: np.ndarray) -> np.ndarray:
        """Element energies ``[F]``; ``inf`` where an element is inverted (J <= 0)."""
        H = self.displacement_gradient(u)
        t = _volume_change(H)  # J - 1
        out = np.full(t.shape, np.inf)
        ok = t > -1
        H, t = H[ok], t[ok]
        # I1 - 2 J = (H11 - H22)^2 + (H12 + H21)^2 and J^2 - 1 - 2 ln J = t^2 + 2 (t - ln(1 + t)),
        # both without cancellation, so that energy differences at small strain stay resolved
        iso = ((H[:, 0] - H[:, 3]) ** 2 + (H[:, 1] + H[:, 2]) ** 2) / (1 + t)
        vol = t**2 + 2 * _t_minus_log1p(t)
        out[ok] = self.area[ok] * (0.5 * self.mu * iso + 0.25 * self.kappa * vol)
        return out

    def gradient_hessian(
        self, u: np.ndarray, hessian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Element gradients ``[F, 6]`` and Hessians ``[F, 6, 6]`` (``None`` if not asked)
        at displacements ``u [N, 2]``.

        Assumes J > 0 everywhere (trial states with inverted elements are rejected before).
        """
        mu, kappa = self.mu, self.kappa
        H = self.displacement_gradient(u)
        J = self.jacobian(H)
        f = H + _IDENTITY
        I1 = np.einsum("fi,fi->f", f, f)
        c = np.stack([f[:, 3], -f[:, 2], -f[:, 1], f[:, 0]], axis=1)  # cof F = dJ/dF
        a = mu / J  # 2 dW/dI1
        b = -0.5 * mu * I1 / J**2 + 0.5 * kappa * (J - 1 / J)  # dW/dJ
        P = a[:, None] * f + b[:, None] * c  # first Piola-Kirchhoff stress, flattened
        grad = self.area[:, None] * np.einsum("fij,fi->fj", self.D, P)
        if not hessian:
            return grad, None
        fc = f[:, :, None] * c[:, None, :]
        cc = (mu * I1 / J**3 + 0.5 * kappa * (1 + 1 / J**2))[:, None, None] * (
            c[:, :, None] * c[:, None, :]
        )
        H4 = (
            a[:, None, None] * np.eye(4)
            - (mu / J**2)[:, None, None] * (fc + fc.transpose(0, 2, 1))
            + cc
            + b[:, None, None] * _D2J
        )
        hess = self.area[:, None, None] * (self.DT @ H4 @ self.D)
        return grad, hess
