"""Linear and nonlinear solvers, and the quasi-static indentation of a neo-Hookean body.

* :class:`BandedCholesky`: one reverse Cuthill-McKee ordering of a fixed pattern, then a
  banded Cholesky per solve (several times faster than sparse slicing + ``spsolve`` at a few
  hundred DOFs).
* :func:`newton`: full Newton with a backtracking line search on the energy and *relative*
  tolerances; states of infinite energy are rejected by the line search.
* :class:`IndentationProblem`: neo-Hookean body, clamped nodes, penalty contact with a rigid
  circle moved along a prescribed path, solved quasi-statically step by step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .assembly import Assembler
from .contact import CircleContact, point_in_polygon
from .mesh import boundary_edges
from .neohookean import NeoHookean


class ConvergenceError(RuntimeError):
    """Newton (with load-step bisection) failed to find an equilibrium."""


class BandedCholesky:
    """Solve SPD systems on a fixed symmetric CSR pattern ``(indptr, indices)`` of size ``n``."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, n: int):
        pattern = sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(n, n))
        self.perm = reverse_cuthill_mckee(pattern, symmetric_mode=True).astype(np.int64)
        inv = np.empty(n, np.int64)
        inv[self.perm] = np.arange(n)
        rows = np.repeat(np.arange(n), np.diff(indptr))
        i, j = inv[rows], inv[indices]
        self.upper = np.flatnonzero(i <= j)  # CSR entries stored in the upper band
        i, j = i[self.upper], j[self.upper]
        self.bandwidth = int((j - i).max()) if i.size else 0
        self.n = n
        self.band_index = (self.bandwidth + i - j) * n + j  # flat index into ab [u + 1, n]
        self.diag_index = self.bandwidth * n + np.arange(n)

    def solve(self, data: np.ndarray, rhs: np.ndarray, shift: float = 0.0) -> np.ndarray:
        """Solve ``(A + shift I) x = rhs`` for CSR ``data`` of A; raises ``LinAlgError``
        when the matrix is not positive definite."""
        ab = np.zeros((self.bandwidth + 1) * self.n)
        ab[self.band_index] = data[self.upper]
        if shift:
            ab[self.diag_index] += shift
        ab = ab.reshape(self.bandwidth + 1, self.n)
        factor = cholesky_banded(ab, lower=False, check_finite=False)
        y = cho_solve_banded((factor, False), rhs[self.perm], check_finite=False)
        x = np.empty_like(y)
        x[self.perm] = y
        return x


@dataclass
class NewtonResult:
    u: np.ndarray
    energy: float
    iterations: int
    converged: bool


def newton(
    energy: Callable[[np.ndarray], float],
    gradient_hessian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, float]],
    linear: BandedCholesky,
    u0: np.ndarray,
    rtol: float = 1e-9,
    xtol: float = 0.0,
    max_iter: int = 50,
) -> NewtonResult:
    """Minimise ``energy`` from ``u0`` by Newton's method with an energy line search.

    ``gradient_hessian(u)`` returns the gradient, the CSR data of the Hessian and a force
    scale; convergence is ``|g| <= rtol * scale`` (relative, because absolute tolerances sit
    below round-off for stiff penalties) or a step shorter than ``xtol``.  The backtracking
    line search asks for sufficient energy decrease (Armijo); where the energy change is at
    round-off level it accepts a step that lowers the residual instead.  Indefinite
    Hessians are shifted towards their diagonal until the step is a descent direction.
    """
    u = np.array(u0, dtype=np.float64)
    e = energy(u)
    if not np.isfinite(e):
        return NewtonResult(u, e, 0, False)
    for it in range(max_iter + 1):
        g, data, scale = gradient_hessian(u)
        gnorm = np.linalg.norm(g)
        if gnorm <= rtol * scale:
            return NewtonResult(u, e, it, True)
        if it == max_iter:
            break
        du, shift = None, 0.0
        diag_scale = np.abs(data).max()
        for _ in range(12):
            try:
                du = linear.solve(data, -g, shift)
                if np.all(np.isfinite(du)) and g @ du < 0:
                    break
            except LinAlgError:
                pass
            du, shift = None, max(10 * shift, 1e-8 * diag_scale)
        if du is None:
            break
        slope = g @ du
        alpha, accepted = 1.0, False
        while alpha > 1e-12:
            e_trial = energy(u + alpha * du)
            if e_trial <= e + 1e-4 * alpha * slope:
                accepted = True
            elif np.isfinite(e_trial) and e_trial - e <= 1e-12 * abs(e):
                # near the solution energy changes drown in round-off: let the residual decide
                accepted = np.linalg.norm(gradient_hessian(u + alpha * du)[0]) < gnorm
            if accepted:
                break
            alpha *= 0.5
        if not accepted:
            break
        u, e = u + alpha * du, e_trial
        if alpha * np.abs(du).max() <= xtol:
            return NewtonResult(u, e, it + 1, True)
    return NewtonResult(u, e, it, False)


class IndentationProblem:
    """Neo-Hookean body with clamped nodes pressed by a rigid circle (frictionless penalty).

    Trial states get infinite energy when an element inverts (J <= 0), when the circle's centre
    lies inside the deformed body, or when the penetration exceeds a quarter of the radius:
    a line search on energy alone can otherwise accept a step in which the circle has tunnelled
    through the surface (the body then snaps back to zero displacement).

    ``nodes [N, 2]``, CCW ``cells [F, 3]``, ``fixed [N]`` bool.  ``h`` is the element size
    ``sqrt(2 * mean area)`` (the grid spacing of a structured mesh); the penalty stiffness is
    ``stiffness_factor * E / h``.  ``n_sub`` sub-intervals of 2 Gauss points per edge default
    to a quadrature spacing (on the longest reference edge) whose sagitta on the circle stays
    below ``2e-4 h``.  ``rtol`` is the Newton tolerance relative to the internal/contact force.
    """

    def __init__(
        self,
        nodes: np.ndarray,
        cells: np.ndarray,
        fixed: np.ndarray,
        young: float,
        poisson: float,
        radius: float,
        stiffness_factor: float = 1e4,
        n_sub: int | None = None,
        rtol: float = 1e-9,
        max_iter: int = 40,
    ):
        self.nodes = np.asarray(nodes, dtype=np.float64)
        self.cells = np.asarray(cells)
        self.material = NeoHookean(self.nodes, self.cells, young, poisson)
        self.h = float(np.sqrt(2 * self.material.area.mean()))
        self.edges = boundary_edges(self.cells)
        if n_sub is None:
            length = np.linalg.norm(np.diff(self.nodes[self.edges], axis=1), axis=2).max()
            spacing = 2 * np.sqrt(2 * radius * 2e-4 * self.h)  # sagitta (spacing/2)^2/(2r)
            n_sub = max(1, int(np.ceil(length / np.sqrt(3) / spacing)))
        self.contact = CircleContact(
            self.nodes, self.edges, radius, stiffness_factor * young / self.h, n_sub
        )
        self.radius = float(radius)
        self.asm = Assembler(len(self.nodes), self.cells, np.repeat(~np.asarray(fixed), 2))
        # scatter positions of element and edge contributions, computed once
        self._cell_m, self._cell_v = self.asm.matrix_index(cells), self.asm.vector_index(cells)
        self._edge_m = self.asm.matrix_index(self.edges)
        self._edge_v = self.asm.vector_index(self.edges)
        self.linear = BandedCholesky(self.asm.indptr, self.asm.indices, self.asm.n_free)
        self.rtol, self.max_iter = rtol, max_iter
        self.force_floor = 1e-12 * young * self.h

    def displacements(self, u: np.ndarray) -> np.ndarray:
        """Nodal displacements ``[N, 2]`` from free displacements ``u [n_free]``."""
        return self.asm.expand(u).reshape(-1, 2)

    def positions(self, u: np.ndarray) -> np.ndarray:
        """Current node positions ``[N, 2]`` from free displacements ``u [n_free]``."""
        return self.nodes + self.displacements(u)

    def energy(self, u: np.ndarray, center: np.ndarray) -> float:
        """Total potential energy; ``inf`` for rejected trial states."""
        d = self.displacements(u)
        x = self.nodes + d
        w = self.material.energy(d).sum()
        if not np.isfinite(w) or point_in_polygon(center, x, self.edges):
            return np.inf
        if self.contact.max_penetration(x, center) > 0.25 * self.radius:
            return np.inf
        return float(w) + self.contact.energy(x, center)

    def gradient_hessian(
        self, u: np.ndarray, center: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Free-DOF gradient ``[n_free]``, CSR Hessian data ``[nnz]`` and force scale."""
        d = self.displacements(u)
        x = self.nodes + d
        gm, hm = self.material.gradient_hessian(d)
        gc, hc, _ = self.contact.gradient_hessian(x, center)
        f_int = self.asm.vector(self._cell_v, gm)
        f_con = self.asm.vector(self._edge_v, gc)
        data = self.asm.matrix_data([(self._cell_m, hm), (self._edge_m, hc)])
        scale = max(np.linalg.norm(f_int), np.linalg.norm(f_con), self.force_floor)
        return f_int + f_con, data, scale

    def solve(self, center: np.ndarray, u0: np.ndarray) -> NewtonResult:
        """Equilibrium for a fixed circle position, starting from ``u0``."""
        return newton(
            lambda u: self.energy(u, center),
            lambda u: self.gradient_hessian(u, center),
            self.linear,
            u0,
            rtol=self.rtol,
            xtol=1e-14 * self.h,
            max_iter=self.max_iter,
        )

    def center_force(self, u: np.ndarray, center: np.ndarray) -> np.ndarray:
        """``dC/dcenter [2]``: the force with which the driver pushes the circle."""
        return self.contact.gradient_hessian(self.positions(u), center, hessian=False)[2]

    def _frame(self, u: np.ndarray, center: np.ndarray) -> tuple[np.ndarray, float, float]:
        d = self.displacements(u)
        j = self.material.jacobian(self.material.displacement_gradient(d))
        x = self.nodes + d
        return x, float(j.min()), self.contact.max_penetration(x, center)

    def quasi_static(self, centers: np.ndarray, max_bisections: int = 6) -> dict:
        """Equilibria along the circle path ``centers [T, 2]`` (frame 0 must be contact-free).

        Each step starts from the linear extrapolation of the two previous equilibria (or the
        last one when that state is rejected); a failing step is bisected.  The driver's work
        is integrated with the trapezoidal rule over all (sub)steps.

        Returns ``positions [T, N, 2]``, ``min_J [T]``, ``max_penetration [T]`` (exact, over
        edge segments), ``work``, ``stored_energy`` (final elastic + penalty energy) and
        ``newton_iterations`` (total).
        """
        centers = np.asarray(centers, dtype=np.float64)
        u = np.zeros(self.asm.n_free)
        if self.contact.max_penetration(self.nodes, centers[0]) > 1e-12 * self.h:
            raise ValueError("the circle must not touch the body in frame 0")
        state = {"u": u, "u_prev": u, "c": centers[0], "c_prev": centers[0], "f": np.zeros(2)}
        work, iters = 0.0, 0
        frames = [self._frame(u, centers[0])]

        def step(c_new: np.ndarray, depth: int) -> None:
            nonlocal work, iters
            s = state
            dc_last = np.linalg.norm(s["c"] - s["c_prev"])
            ratio = np.linalg.norm(c_new - s["c"]) / dc_last if dc_last > 0 else 0.0
            guess = s["u"] + ratio * (s["u"] - s["u_prev"])
            if not np.isfinite(self.energy(guess, c_new)):
                guess = s["u"]
            res = self.solve(c_new, guess)
            iters += res.iterations
            if not res.converged:
                if depth >= max_bisections:
                    raise ConvergenceError(
                        f"no equilibrium at collider position {c_new} after {depth} bisections"
                    )
                mid = 0.5 * (s["c"] + c_new)
                step(mid, depth + 1)
                step(c_new, depth + 1)
                return
            f = self.center_force(res.u, c_new)
            work += 0.5 * float((s["f"] + f) @ (c_new - s["c"]))
            s.update(u_prev=s["u"], u=res.u, c_prev=s["c"], c=c_new, f=f)

        for c in centers[1:]:
            step(c, 0)
            frames.append(self._frame(state["u"], c))
        x, min_j, pen = (np.array(v) for v in zip(*frames, strict=True))
        return {
            "positions": x,
            "min_J": min_j,
            "max_penetration": pen,
            "work": work,
            "stored_energy": self.energy(state["u"], state["c"]),
            "newton_iterations": iters,
        }
