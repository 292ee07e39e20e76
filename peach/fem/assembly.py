"""Assembly of 2D element vectors/matrices into free-DOF vectors and fixed-pattern CSR matrices.

Node ``n`` owns DOFs ``2n`` (x) and ``2n + 1`` (y). The pattern is that of the mesh's cells;
Dirichlet DOFs are eliminated by reduction (see :mod:`peach.fem.sparse_pattern`).
"""

from __future__ import annotations

import numpy as np

from .sparse_pattern import FixedPattern, element_dofs, element_pairs

__all__ = ["Assembler"]


class Assembler(FixedPattern):
    """Fixed CSR pattern on the free DOFs of a 2D mesh, addressed by connectivity.

    ``cells [F, k]`` define the pattern; any other connectivity whose node pairs all share a
    cell (e.g. boundary edges) can be scattered into it.  ``free [2 N]`` marks free DOFs.
    """

    def __init__(self, n_nodes: int, cells: np.ndarray, free: np.ndarray | None = None):
        free = np.ones(2 * n_nodes, bool) if free is None else free
        super().__init__(free, [element_pairs(cells, 2)])

    def matrix_index(self, conn: np.ndarray) -> np.ndarray:  # type: ignore[override]
        """Positions ``[M * m * m]`` in the CSR data of the element matrices of ``conn``."""
        return super().matrix_index(*element_pairs(conn, 2))

    def vector_index(self, conn: np.ndarray) -> np.ndarray:  # type: ignore[override]
        """Free-DOF positions ``[M * m]`` of element vectors of ``conn`` (dump slot ``n_free``)."""
        return super().vector_index(element_dofs(conn, 2))
