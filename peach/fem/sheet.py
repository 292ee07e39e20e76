"""Quasi-static thin sheet: SVK membrane + quadratic bending, clamped edge, nodal loads.

* :func:`square_sheet`: a structured square sheet (alternating diagonals) with the mirrored
  ghost ring used by the clamped bending operator (:mod:`peach.fem.bending`).
* :class:`SheetProblem`: total potential ``W_mem(u) + 1/2 u^T Q u - f . u`` (conservative,
  fixed-direction nodal forces), solved by Newton along a load path with an extrapolated
  initial guess and bisection of a failing load step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .bending import clamped_bending_matrix, plate_rigidity
from .membrane3d import SVKMembrane
from .mesh import trapezoid_mesh
from .solver import BandedCholesky, ConvergenceError, NewtonResult, newton
from .sparse_pattern import FixedPattern, element_pairs


@dataclass(frozen=True)
class SquareSheet:
    """A flat square sheet on z = 0 centred at the origin, normals +z (CCW cells).

    ``nodes [N, 3]`` (node ``j * n + i`` is column i, row j), ``cells [F, 3]``, ``edge [N]``
    (bool, nodes on the outer edge); the extended mesh with one ghost ring: ``ext_nodes
    [Ne, 3]``, ``ext_cells [Fe, 3]``, ``ext_to_node [Ne]`` (sheet node each extended node
    copies: itself, or its mirror image across the edge for ghosts), ``domain_cells [Fe]``.
    """

    nodes: np.ndarray
    cells: np.ndarray
    edge: np.ndarray
    ext_nodes: np.ndarray
    ext_cells: np.ndarray
    ext_to_node: np.ndarray
    domain_cells: np.ndarray
    spacing: float


def square_sheet(n: int, side: float) -> SquareSheet:
    """``n`` x ``n`` nodes on a square of edge ``side`` (m); 15 gives 225 nodes, 392 cells."""
    if n < 3:
        raise ValueError(f"a sheet needs at least 3 x 3 nodes, got n={n}")
    h = side / (n - 1)
    m = n + 2
    ext2d, ext_cells = trapezoid_mesh(m, m, side + 2 * h, side + 2 * h, side + 2 * h)
    ext_nodes = np.pad(ext2d - [0.0, 0.5 * side + h], ((0, 0), (0, 1)))
    ii, jj = np.meshgrid(np.arange(m) - 1, np.arange(m) - 1, indexing="xy")

    def mirror(k: np.ndarray) -> np.ndarray:  # ghost index -1 -> 1, n -> n - 2
        return np.where(k < 0, -k, np.where(k > n - 1, 2 * (n - 1) - k, k))

    ext_to_node = (mirror(jj) * n + mirror(ii)).ravel()
    inside = ((ii >= 0) & (ii < n) & (jj >= 0) & (jj < n)).ravel()
    domain_cells = inside[ext_cells].all(1)
    own = np.full(m * m, -1)
    own[inside] = ext_to_node[inside]
    cells = own[ext_cells[domain_cells]]
    nodes = ext_nodes[inside][np.argsort(ext_to_node[inside])]
    i, j = np.arange(n * n) % n, np.arange(n * n) // n
    edge = (i == 0) | (i == n - 1) | (j == 0) | (j == n - 1)
    return SquareSheet(nodes, cells, edge, ext_nodes, ext_cells, ext_to_node, domain_cells, h)


class SheetProblem:
    """Clamped sheet (edge nodes fixed) of SVK membrane + quadratic bending under nodal loads.

    ``young`` (Pa), ``poisson``, ``thickness`` (m). Newton's tolerance ``rtol`` is relative to
    the larger of the internal and external force norms.
    """

    def __init__(
        self,
        sheet: SquareSheet,
        young: float,
        poisson: float,
        thickness: float,
        rtol: float = 1e-8,
        max_iter: int = 30,
    ):
        self.sheet = sheet
        self.nodes = sheet.nodes
        n = len(self.nodes)
        self.membrane = SVKMembrane(self.nodes, sheet.cells, young, poisson, thickness)
        self.rigidity = plate_rigidity(young, poisson, thickness)
        q = clamped_bending_matrix(
            sheet.ext_nodes,
            sheet.ext_cells,
            sheet.ext_to_node,
            sheet.domain_cells,
            n,
            self.rigidity,
        )
        q3 = sp.coo_matrix(sp.kron(q, sp.eye(3)))  # same operator on x, y and z
        self.pattern = pat = FixedPattern(
            np.repeat(~sheet.edge, 3), [element_pairs(sheet.cells, 3), (q3.row, q3.col)]
        )
        self._cell_m = pat.matrix_index(*element_pairs(sheet.cells, 3))
        self._cell_v = pat.vector_index(3 * sheet.cells[:, :, None] + np.arange(3))
        self._q_data = pat.matrix_data([(pat.matrix_index(q3.row, q3.col), q3.data)])
        self.q_free = pat.csr(self._q_data)
        self.linear = BandedCholesky(pat.indptr, pat.indices, pat.n_free)
        self.rtol, self.max_iter = rtol, max_iter
        self.force_floor = 1e-12 * young * thickness * sheet.spacing

    def displacements(self, u: np.ndarray) -> np.ndarray:
        """Nodal displacements ``[N, 3]`` from free displacements ``u [n_free]``."""
        return self.pattern.expand(u).reshape(-1, 3)

    def free_load(self, load: np.ndarray) -> np.ndarray:
        """Free-DOF force vector ``[n_free]`` of nodal forces ``load [N, 3]`` (N)."""
        return np.asarray(load, dtype=np.float64).ravel()[self.pattern.free_dofs]

    def energy(self, u: np.ndarray, f: np.ndarray) -> float:
        """Total potential energy (J) at free displacements ``u`` under free forces ``f``."""
        w = self.membrane.energy(self.displacements(u)).sum()
        return float(w + 0.5 * u @ (self.q_free @ u) - f @ u)

    def gradient_hessian(
        self, u: np.ndarray, f: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Gradient ``[n_free]``, CSR Hessian data ``[nnz]`` and force scale."""
        gm, hm = self.membrane.gradient_hessian(self.displacements(u))
        f_int = self.pattern.vector(self._cell_v, gm) + self.q_free @ u
        data = self.pattern.matrix_data([(self._cell_m, hm)]) + self._q_data
        scale = max(np.linalg.norm(f_int), np.linalg.norm(f), self.force_floor)
        return f_int - f, data, scale

    def solve(self, load: np.ndarray, u0: np.ndarray) -> NewtonResult:
        """Equilibrium under nodal forces ``load [N, 3]`` starting from ``u0 [n_free]``."""
        f = self.free_load(load)
        return newton(
            lambda u: self.energy(u, f),
            lambda u: self.gradient_hessian(u, f),
            self.linear,
            u0,
            rtol=self.rtol,
            max_iter=self.max_iter,
        )

    def quasi_static(self, loads: np.ndarray, max_bisections: int = 6) -> dict:
        """Equilibria along the load path ``loads [T, N, 3]`` (frame 0 must be unloaded).

        Each step starts from the linear extrapolation of the two previous equilibria in the
        load parameter; a failing step is bisected. Returns ``positions [T, N, 3]``,
        ``newton_iterations`` (total) and ``energy [T]`` (stored elastic energy, J).
        """
        loads = np.asarray(loads, dtype=np.float64)
        if np.any(loads[0]):
            raise ValueError("the load path must start unloaded (frame 0 is the initial state)")
        zero = np.zeros(self.pattern.n_free)
        state = {"u": zero, "u_prev": zero, "p": loads[0], "p_prev": loads[0]}
        iters = 0

        def step(p_new: np.ndarray, depth: int) -> None:
            nonlocal iters
            s = state
            dp_last = np.linalg.norm(s["p"] - s["p_prev"])
            ratio = np.linalg.norm(p_new - s["p"]) / dp_last if dp_last > 0 else 0.0
            res = self.solve(p_new, s["u"] + ratio * (s["u"] - s["u_prev"]))
            iters += res.iterations
            if not res.converged:
                if depth >= max_bisections:
                    raise ConvergenceError(f"no sheet equilibrium after {depth} load bisections")
                step(0.5 * (s["p"] + p_new), depth + 1)
                step(p_new, depth + 1)
                return
            s.update(u_prev=s["u"], u=res.u, p_prev=s["p"], p=p_new)

        us = [zero]
        for p in loads[1:]:
            step(p, 0)
            us.append(state["u"])
        disp = np.stack([self.displacements(u) for u in us])
        stored = [self.energy(u, np.zeros_like(u)) for u in us]
        return {
            "positions": self.nodes + disp,
            "newton_iterations": iters,
            "energy": np.array(stored),
        }
