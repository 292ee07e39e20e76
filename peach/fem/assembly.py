"""Assembly of element vectors/matrices into free-DOF vectors and fixed-pattern CSR matrices.

Node ``n`` owns DOFs ``2n`` (x) and ``2n + 1`` (y).  Dirichlet DOFs are eliminated by
reduction: entries on a fixed row or column are scattered into a dump slot and dropped, so the
assembled system lives on free DOFs only and its sparsity pattern is built once.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def element_dofs(conn: np.ndarray, dim: int = 2) -> np.ndarray:
    """Global DOFs ``[M, dim * k]`` of connectivity ``[M, k]`` (node-major, component-minor)."""
    conn = np.asarray(conn)
    return (dim * conn[:, :, None] + np.arange(dim)).reshape(conn.shape[0], -1)


class Assembler:
    """Fixed CSR pattern on the free DOFs of a mesh; every assembly is one ``np.bincount``.

    ``cells [F, k]`` define the pattern; any other connectivity whose node pairs all share a
    cell (e.g. boundary edges) can be scattered into it.  ``free [2 N]`` marks free DOFs.
    """

    def __init__(self, n_nodes: int, cells: np.ndarray, free: np.ndarray | None = None):
        self.n_dofs = 2 * n_nodes
        free = np.ones(self.n_dofs, bool) if free is None else np.asarray(free, bool)
        self.free = free
        self.free_dofs = np.flatnonzero(free)
        self.n_free = self.free_dofs.size
        # map full DOF -> free index; fixed DOFs go to the dump slot n_free
        self.dof_map = np.full(self.n_dofs, self.n_free, dtype=np.int64)
        self.dof_map[self.free_dofs] = np.arange(self.n_free)

        r, c = self._pairs(cells)
        keep = (r < self.n_free) & (c < self.n_free)
        self.keys = np.unique(r[keep] * self.n_free + c[keep])
        self.nnz = self.keys.size
        rows, self.indices = np.divmod(self.keys, self.n_free)
        self.indptr = np.searchsorted(rows, np.arange(self.n_free + 1)).astype(np.int64)

    def _pairs(self, conn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self.dof_map[element_dofs(conn)]  # [M, m]
        m = d.shape[1]
        r = np.broadcast_to(d[:, :, None], (d.shape[0], m, m)).ravel()
        c = np.broadcast_to(d[:, None, :], (d.shape[0], m, m)).ravel()
        return r, c

    def matrix_index(self, conn: np.ndarray) -> np.ndarray:
        """Positions ``[M * m * m]`` in the CSR data of the element matrices of ``conn``.

        Entries on fixed DOFs point to the dump slot ``nnz``.  Computed once per connectivity.
        """
        r, c = self._pairs(conn)
        keep = (r < self.n_free) & (c < self.n_free)
        key = r * self.n_free + c
        pos = np.searchsorted(self.keys, key)
        pos = np.where(keep, pos, self.nnz)
        found = pos < self.nnz
        if not np.all(self.keys[pos[found]] == key[found]):
            raise ValueError("connectivity couples DOFs outside the sparsity pattern")
        return pos

    def vector_index(self, conn: np.ndarray) -> np.ndarray:
        """Free-DOF positions ``[M * m]`` of element vectors of ``conn`` (dump slot ``n_free``)."""
        return self.dof_map[element_dofs(conn)].ravel()

    def vector(self, index: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum element vectors ``values [M, m]`` into a free-DOF vector ``[n_free]``."""
        return np.bincount(index, values.ravel(), minlength=self.n_free + 1)[: self.n_free]

    def matrix_data(self, parts: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """CSR data ``[nnz]`` of the sum of ``(matrix_index, element matrices [M, m, m])``."""
        idx = np.concatenate([p[0] for p in parts])
        val = np.concatenate([p[1].ravel() for p in parts])
        return np.bincount(idx, val, minlength=self.nnz + 1)[: self.nnz]

    def csr(self, data: np.ndarray) -> sp.csr_matrix:
        """The matrix with CSR ``data`` on the fixed pattern."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_free, self.n_free))

    def expand(self, u_free: np.ndarray, u_fixed: np.ndarray | None = None) -> np.ndarray:
        """Full DOF vector ``[2 N]`` from free values (fixed values default to zero)."""
        u = np.zeros(self.n_dofs) if u_fixed is None else np.array(u_fixed, dtype=np.float64)
        u[self.free_dofs] = u_free
        return u
