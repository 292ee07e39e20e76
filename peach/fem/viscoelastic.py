"""Quasi-static Kelvin-Voigt solid on P2 triangles: BDF2 in time, Newton in space.

Second Piola-Kirchhoff stress of the Kelvin-Voigt law (St Venant-Kirchhoff spring and a
dashpot in parallel, one relaxation time ``tau`` for both, as in ``S_v = tau C : dE/dt``):

    S = C : (E + tau dE/dt).

Without inertia, equilibrium at every instant is ``int B(u)^T S = f_ext(t)``.  BDF2 on the
strain at each quadrature point, ``dE/dt ~ (3/2 E_{n+1} - 2 E_n + 1/2 E_{n-1}) / dt``
(backward Euler for the first step), turns a step into

    S_{n+1} = a C : E_{n+1} + S_h,   a = 1 + c tau / dt,   S_h = -(tau / dt) C : (history),

which is the gradient of ``a/2 E:C:E + S_h:E``: each step minimises an energy, so the energy
line-search Newton of :func:`peach.fem.solver.newton` and the banded Cholesky apply.  Loads are
dead loads (fixed direction and magnitude per reference node).  Strain is a rotation-invariant
measure, so the dashpot dissipates nothing under rigid rotation (large deformation is fine).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .assembly import Assembler
from .solver import BandedCholesky, ConvergenceError, newton
from .svk import StVenantKirchhoffP2


class KelvinVoigtP2:
    """Quasi-static Kelvin-Voigt (SVK) solid on ``cells [F, 6]`` of reference ``nodes [N, 2]``.

    ``fixed [N]`` bool marks clamped nodes (zero displacement).  ``tau = 0`` is the elastic
    solid.  ``rtol``: Newton tolerance on the residual relative to the largest of the external,
    elastic and viscous-history force norms (the paper's solver used 1e-8).
    """

    def __init__(
        self,
        nodes: np.ndarray,
        cells: np.ndarray,
        fixed: np.ndarray,
        young: float,
        poisson: float,
        tau: float,
        degree: int = 4,
        rtol: float = 1e-8,
        max_iter: int = 30,
    ):
        if tau < 0:
            raise ValueError(f"relaxation_time must be >= 0, got {tau}")
        self.nodes = np.asarray(nodes, dtype=np.float64)
        self.cells = np.asarray(cells, dtype=np.int64)
        self.material = StVenantKirchhoffP2(self.nodes, self.cells, young, poisson, degree)
        self.tau = float(tau)
        fixed = np.asarray(fixed, bool)
        if fixed.shape != (len(self.nodes),):
            raise ValueError(f"fixed must be [N] = [{len(self.nodes)}] booleans, got {fixed.shape}")
        self.asm = Assembler(len(self.nodes), self.cells, np.repeat(~fixed, 2))
        self._m = self.asm.matrix_index(self.cells)
        self._v = self.asm.vector_index(self.cells)
        self.linear = BandedCholesky(self.asm.indptr, self.asm.indices, self.asm.n_free)
        self.rtol, self.max_iter = rtol, max_iter
        size = float(np.ptp(self.nodes, axis=0).max())
        self.xtol = 1e-13 * size
        self.force_floor = 1e-14 * young * size

    def displacements(self, u: np.ndarray) -> np.ndarray:
        """Nodal displacements ``[N, 2]`` from free DOFs ``u [n_free]``."""
        return self.asm.expand(u).reshape(-1, 2)

    def solve_step(
        self, f_ext: np.ndarray, a: float, s_hist: np.ndarray | None, guesses: list[np.ndarray]
    ) -> tuple[np.ndarray, int]:
        """Minimise ``W(u; a, s_hist) - f_ext . u`` (free DOFs ``[n_free]``); ``f_ext [N, 2]``.

        Newton starts from the first of ``guesses`` and falls back on the next ones: linear
        extrapolation in time is usually best, but under fast large rotation it stretches
        the body and Newton can stall there.  Returns the free displacements and
        the Newton iterations (all tries).
        """
        f = f_ext.reshape(-1)[self.asm.free_dofs]
        f_norm = float(np.linalg.norm(f))
        mat, asm = self.material, self.asm

        def energy(u: np.ndarray) -> float:
            return mat.energy(self.displacements(u), a, s_hist) - float(f @ u)

        def grad_hess(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
            g, h, g_el = mat.gradient_hessian(self.displacements(u), a, s_hist)
            f_int, f_el = asm.vector(self._v, g), asm.vector(self._v, g_el)
            scale = max(
                f_norm,
                float(np.linalg.norm(f_el)),
                float(np.linalg.norm(f_int - f_el)),
                self.force_floor,
            )
            return f_int - f, asm.matrix_data([(self._m, h)]), scale

        iters = 0
        for u0 in guesses:
            res = newton(energy, grad_hess, self.linear, u0, self.rtol, self.xtol, self.max_iter)
            iters += res.iterations
            if res.converged:
                return res.u, iters
        raise ConvergenceError(
            f"Newton did not converge from {len(guesses)} initial guesses ({iters} iterations)"
        )

    def simulate(
        self,
        load: Callable[[float], np.ndarray],
        t_end: float,
        n_steps: int,
        record_every: int = 1,
    ) -> dict:
        """Integrate from rest (zero displacement and strain rate at t = 0) to ``t_end``.

        ``load(t)`` gives the nodal force ``[N, 2]`` at time ``t``; ``n_steps`` equal steps;
        states are recorded at steps ``0, record_every, ...`` (``n_steps`` must be a multiple).
        Returns ``times [T]``, ``displacements [T, N, 2]`` and ``newton_iterations`` (total).
        """
        if n_steps < 1 or n_steps % record_every:
            raise ValueError(
                f"n_steps ({n_steps}) must be a positive multiple of record_every ({record_every})"
            )
        dt = t_end / n_steps
        D = self.material.D
        n_free = self.asm.n_free
        u_prev2 = u_prev = u = np.zeros(n_free)
        eps_prev = eps = np.zeros((len(self.cells), self.material.n_q, 3))
        out_t, out_u, iters = [0.0], [self.displacements(u)], 0
        for n in range(1, n_steps + 1):
            t = n * dt
            r = self.tau / dt
            if n == 1:  # backward Euler start
                a, s_hist, guesses = 1 + r, -r * eps @ D, [u]
            else:
                a, s_hist = 1 + 1.5 * r, -r * (2 * eps - 0.5 * eps_prev) @ D
                # quadratic extrapolation in time once three states exist (fewer iterations)
                lin = 2 * u - u_prev
                guesses = [lin, u] if n == 2 else [3 * (u - u_prev) + u_prev2, lin, u]
            if self.tau == 0:
                s_hist = None
            u_new, k = self.solve_step(np.asarray(load(t), dtype=np.float64), a, s_hist, guesses)
            iters += k
            u_prev2, u_prev, u = u_prev, u, u_new
            eps_prev, eps = eps, self.material.strain(self.displacements(u))[1]
            if n % record_every == 0:
                out_t.append(t)
                out_u.append(self.displacements(u))
        return {
            "times": np.array(out_t),
            "displacements": np.stack(out_u),
            "newton_iterations": iters,
        }
