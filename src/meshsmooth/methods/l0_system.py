"""The sparse systems of L0 denoising on their fixed pattern (He and Schaefer 2013).

Every step of :mod:`meshsmooth.methods.l0` solves ``(I + alpha R^T R + beta D^T D) p = p* +
beta D^T delta`` on the free vertices. ``D`` and ``R`` couple the four vertices of each
interior edge's two faces, so the matrix has the same pattern at every step: the union of
the diagonal and the 4 x 4 blocks of the edges. :class:`L0System` finds that pattern once,
with the position in the free vertices' submatrix of every block entry, and each step only
sums the new values into it (``R^T R`` is constant: summed once). The reference is the
assembly by scipy.sparse products in :meth:`meshsmooth.methods.l0.L0Smoother.solve_step`
without a solver.

References
----------
L. He, S. Schaefer, "Mesh denoising via L0 minimization", ACM Transactions on Graphics 32(4)
(SIGGRAPH 2013), Sec. 4.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["L0System"]

#: the signs of the regularizer R(e) p = p1 - p2 + p3 - p4 on the four vertices of an edge
_R_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


class L0System:
    """The pattern of the free vertices' system, for one connectivity.

    Parameters
    ----------
    quads : (k2, 4) int array
        The four vertices of every interior edge (:func:`meshsmooth.methods.l0.edge_quads`).
    free : (n,) bool array
        The vertices that move.
    """

    def __init__(self, quads: np.ndarray, free: np.ndarray):
        free = np.asarray(free, dtype=bool)
        n = len(free)
        self.quads = np.asarray(quads, dtype=np.int64)
        self.free_index = np.flatnonzero(free)
        local = np.full(n, -1, dtype=np.int64)
        local[self.free_index] = np.arange(len(self.free_index))
        rows = np.repeat(self.quads, 4, axis=1).ravel()   # (16 k2,): a of block (a, b)
        cols = np.tile(self.quads, (1, 4)).ravel()        # (16 k2,): b
        r, c = local[rows], local[cols]
        #: block entries that fall inside the free submatrix, in the order of ``r, c``
        self._inside = (r >= 0) & (c >= 0)
        #: block entries of a free row and a fixed column: (entry, local row, vertex)
        coupled = (r >= 0) & (c < 0)
        self._coupled = (np.flatnonzero(coupled), r[coupled], cols[coupled])
        nf = len(self.free_index)
        keys = np.concatenate([r[self._inside] * nf + c[self._inside],
                               np.arange(nf) * (nf + 1)])
        unique, self._slot = np.unique(keys, return_inverse=True)
        self._n_block = int(self._inside.sum())
        self.indices = (unique % nf).astype(np.int32)
        self.indptr = np.zeros(nf + 1, dtype=np.int32)
        np.cumsum(np.bincount(unique // nf, minlength=nf), out=self.indptr[1:])
        self.nnz = len(unique)
        outer = np.outer(_R_SIGNS, _R_SIGNS).ravel()
        self._rtr = self._sum(np.tile(outer, len(self.quads)))
        self._eye = np.bincount(self._slot[self._n_block:], minlength=self.nnz).astype(float)

    @staticmethod
    def block_values(coef: np.ndarray, alpha: float, beta: float) -> np.ndarray:
        """(16 k2,) entries ``alpha R(e)_a R(e)_b + beta D(e)_a D(e)_b`` of every edge's
        4 x 4 block, block by block."""
        rtr = np.outer(_R_SIGNS, _R_SIGNS).ravel()
        return (alpha * rtr[None, :]
                + beta * (coef[:, :, None] * coef[:, None, :]).reshape(len(coef), 16)).ravel()

    def right_hand_side(self, start: np.ndarray, V: np.ndarray, coef: np.ndarray,
                        delta: np.ndarray, alpha: float, beta: float) -> np.ndarray:
        """(n_free, 3) right-hand side on the free vertices: ``p* + beta D^T delta`` less the
        coupling to the fixed vertices at their positions in ``V`` (n, 3)."""
        n = len(V)
        contrib = (coef[:, :, None] * delta[:, None, :]).reshape(-1, 3)   # (4 k2, 3)
        flat = self.quads.ravel()
        dtd = np.stack([np.bincount(flat, weights=contrib[:, j], minlength=n)
                        for j in range(3)], axis=1)
        rhs = (start + beta * dtd)[self.free_index]
        entry, row, vertex = self._coupled
        if len(entry):
            w = self.block_values(coef, alpha, beta)[entry]
            rhs -= np.stack([np.bincount(row, weights=w * V[vertex, j],
                                         minlength=len(self.free_index))
                             for j in range(3)], axis=1)
        return rhs

    def _sum(self, block_values: np.ndarray) -> np.ndarray:
        """(nnz,) sums of the (16 k2,) block values over the pattern."""
        return np.bincount(self._slot[:self._n_block], weights=block_values[self._inside],
                           minlength=self.nnz)

    def matrix(self, coef: np.ndarray, alpha: float, beta: float) -> sp.csr_matrix:
        """The free vertices' ``I + alpha R^T R + beta D^T D``, ``D`` of coefficients ``coef``
        (k2, 4) (:func:`meshsmooth.methods.l0.edge_coefficients`), as CSR."""
        import scipy.sparse as sp

        dtd = self._sum(self.block_values(coef, 0.0, 1.0))
        data = self._eye + alpha * self._rtr + beta * dtd
        nf = len(self.free_index)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(nf, nf))
