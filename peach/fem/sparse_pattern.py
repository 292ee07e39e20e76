"""A fixed CSR pattern on the free DOFs of any number of DOFs per node.

The pattern is the union of arbitrary sources: element connectivities with ``dim`` DOFs per
node and explicit DOF pairs (e.g. a bending operator that couples nodes two rings apart).
Fixed DOFs are eliminated by reduction: their rows and columns are scattered into a dump
slot and dropped, so the assembled system lives on free DOFs only and its pattern is built
once. :class:`peach.fem.assembly.Assembler` is the 2D-element special case.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def element_dofs(conn: np.ndarray, dim: int = 2) -> np.ndarray:
    """Global DOFs ``[M, dim * k]`` of connectivity ``[M, k]`` (node-major, component-minor)."""
    conn = np.asarray(conn)
    return (dim * conn[:, :, None] + np.arange(dim)).reshape(conn.shape[0], -1)


def element_pairs(conn: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """All (row, col) global DOF pairs ``[M * m * m]`` of element matrices of ``conn [M, k]``."""
    d = element_dofs(conn, dim)  # [M, m]
    m = d.shape[1]
    r = np.broadcast_to(d[:, :, None], (d.shape[0], m, m)).ravel()
    c = np.broadcast_to(d[:, None, :], (d.shape[0], m, m)).ravel()
    return r, c


class FixedPattern:
    """CSR pattern on free DOFs; every assembly is one ``np.bincount`` into fixed storage.

    ``free [n_dofs]`` marks the free DOFs; ``pairs`` lists (rows, cols) arrays of global DOF
    pairs whose union (restricted to free DOFs) is the pattern.
    """

    def __init__(self, free: np.ndarray, pairs: list[tuple[np.ndarray, np.ndarray]]):
        self.free = np.asarray(free, bool)
        self.n_dofs = self.free.size
        self.free_dofs = np.flatnonzero(self.free)
        self.n_free = self.free_dofs.size
        # full DOF -> free index; fixed DOFs go to the dump slot n_free
        self.dof_map = np.full(self.n_dofs, self.n_free, dtype=np.int64)
        self.dof_map[self.free_dofs] = np.arange(self.n_free)
        keys = []
        for r, c in pairs:
            r, c = self.dof_map[r], self.dof_map[c]
            keep = (r < self.n_free) & (c < self.n_free)
            keys.append(r[keep] * self.n_free + c[keep])
        self.keys = np.unique(np.concatenate(keys))
        self.nnz = self.keys.size
        rows, self.indices = np.divmod(self.keys, self.n_free)
        self.indptr = np.searchsorted(rows, np.arange(self.n_free + 1)).astype(np.int64)

    def matrix_index(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Positions in the CSR data of entries at global DOFs (rows, cols) (dump slot ``nnz``
        for entries on fixed DOFs). Computed once per source."""
        r, c = self.dof_map[rows], self.dof_map[cols]
        keep = (r < self.n_free) & (c < self.n_free)
        key = r * self.n_free + c
        pos = np.minimum(np.searchsorted(self.keys, key), self.nnz - 1)
        if not np.all(self.keys[pos[keep]] == key[keep]):
            raise ValueError("entries outside the sparsity pattern")
        return np.where(keep, pos, self.nnz)

    def vector_index(self, dofs: np.ndarray) -> np.ndarray:
        """Free-DOF positions of global ``dofs`` (any shape, flattened; dump slot ``n_free``)."""
        return self.dof_map[np.asarray(dofs).ravel()]

    def vector(self, index: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum ``values`` (flattened like ``index``) into a free-DOF vector ``[n_free]``."""
        return np.bincount(index, values.ravel(), minlength=self.n_free + 1)[: self.n_free]

    def matrix_data(self, parts: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """CSR data ``[nnz]`` of the sum of ``(matrix_index, values)`` parts."""
        idx = np.concatenate([p[0] for p in parts])
        val = np.concatenate([np.ravel(p[1]) for p in parts])
        return np.bincount(idx, val, minlength=self.nnz + 1)[: self.nnz]

    def csr(self, data: np.ndarray) -> sp.csr_matrix:
        """The matrix with CSR ``data`` on the fixed pattern."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_free, self.n_free))

    def expand(self, u_free: np.ndarray, u_fixed: np.ndarray | None = None) -> np.ndarray:
        """Full DOF vector ``[n_dofs]`` from free values (fixed values default to zero)."""
        u = np.zeros(self.n_dofs) if u_fixed is None else np.array(u_fixed, dtype=np.float64)
        u[self.free_dofs] = u_free
        return u
