"""Kernels of a polynomial low-pass filter evaluated by the Chebyshev three-term recurrence.

A filter ``p(K) x = sum_j c_j T_j(I - K / 2) x`` of the operator ``K = I - W`` (``W`` the
row-normalized stencil: each row the mean of its stencil neighbours, ``K = -L`` for the
uniform Laplacian ``L``) is computed with ``x_0 = x``, ``x_1 = x_0 - K x_0 / 2`` and

    x_j = 2 x_{j-1} - x_{j-2} - K x_{j-1} = x_{j-1} - x_{j-2} + W x_{j-1},

accumulating ``c_j x_j``: one pass over the stencil per degree. Each pass here is one fused
row loop that gathers the neighbours of ``x_{j-1}``, writes ``x_j`` over ``x_{j-2}`` (a row
reads ``x_{j-2}`` only at itself, so the overwrite is safe) and adds ``c_j x_j`` to the sum:
three position arrays in all, five streams per pass.

The coordinates are filtered relative to a centre ``o`` (``x - o`` enters the recurrence and
``o`` is added back at the end); rows without a stencil keep their input positions bit for
bit. Rows list their neighbours by increasing original index, so that the sums do not depend
on the internal numbering; the loops run by blocks of rows as those of
:mod:`meshsmooth.kernels.averaging` (whose neighbour sum they share).

References
----------
G. Taubin, T. Zhang and G. Golub, "Optimal surface smoothing as filter design", ECCV 1996
(IBM research report RC-20404, 1996), Sec. 4: the evaluation by the Chebyshev recurrence.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .averaging import _row_sum
from .connectivity import CompactTopology, _renumbered
from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["Stencil", "compact_stencil", "chebyshev_filter"]


class Stencil:
    """The rows of ``W`` in the internal numbering of a :class:`CompactTopology`.

    Attributes
    ----------
    indptr : (n + 1,) unsigned array
    indices : (nnz,) uint32 array
        Stencil neighbours of each internal row, by increasing original index.
    inverse_degree : (n,) float64 array
        ``1 / (number of stencil neighbours)`` of the rows that move, 0 for the others.
    n_vertices : int
    """

    def __init__(self, indptr, indices, inverse_degree):
        self.indptr = indptr
        self.indices = indices
        self.inverse_degree = inverse_degree
        self.n_vertices = len(inverse_degree)


def compact_stencil(topo: CompactTopology, S=None) -> Stencil:
    """The stencil of ``S`` (original numbering) renumbered for ``topo``'s kernels.

    Parameters
    ----------
    topo : CompactTopology
        Its :attr:`~CompactTopology.movable` rows are those that move.
    S : (n, n) scipy.sparse CSR matrix, optional
        Nonzero pattern = stencil neighbours of each vertex, sorted indices; default the
        vertex adjacency (``topo``'s own rows).

    Returns
    -------
    Stencil
    """
    if S is None:
        return Stencil(topo.indptr, topo.indices, topo.inverse_degree)
    indptr, indices = _renumbered(S.indptr.astype(np.int64), S.indices, topo.order, topo.rank)
    degree = np.diff(indptr.astype(np.int64))
    moving = (topo.movable > 0) & (degree > 0)
    inverse_degree = np.zeros(topo.n_vertices)
    inverse_degree[moving] = 1.0 / degree[moving]
    return Stencil(indptr, indices, inverse_degree)


@serial_kernel(inline="always")
def _write_term(term, acc, r, z0, z1, z2, a0, a1, a2, last, o0, o1, o2):
    """``term[r] = z``; ``acc[r] = a``, plus the centre ``o`` after the last term."""
    term[r, 0] = z0
    term[r, 1] = z1
    term[r, 2] = z2
    if last:
        a0 += o0
        a1 += o1
        a2 += o2
    acc[r, 0] = a0
    acc[r, 1] = a1
    acc[r, 2] = a2


@serial_kernel
def _start_rows(start, stop, indptr, indices, inverse_degree, X, o0, o1, o2, c0, c1, last,
                X1, acc):
    """``x_1 = y + (W y - y) / 2`` with ``y = x - o``; ``acc = c0 y + c1 x_1`` (``+ o`` when
    ``last``); rows without a stencil: ``x_1 = y``, ``acc = x``."""
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        y0 = X[r, 0] - o0
        y1 = X[r, 1] - o1
        y2 = X[r, 2] - o2
        if w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, X)
            # the mean of the neighbours of y is the mean of x minus o
            z0 = y0 + 0.5 * ((s0 * w - o0) - y0)
            z1 = y1 + 0.5 * ((s1 * w - o1) - y1)
            z2 = y2 + 0.5 * ((s2 * w - o2) - y2)
            _write_term(X1, acc, r, z0, z1, z2, c0 * y0 + c1 * z0, c0 * y1 + c1 * z1,
                        c0 * y2 + c1 * z2, last, o0, o1, o2)
        else:
            X1[r, 0] = y0
            X1[r, 1] = y1
            X1[r, 2] = y2
            acc[r, 0] = X[r, 0]
            acc[r, 1] = X[r, 1]
            acc[r, 2] = X[r, 2]


@serial_kernel
def _recurrence_rows(start, stop, indptr, indices, inverse_degree, X1, X0, s0, s1, s2, cj,
                     last, o0, o1, o2, acc):
    """``X0 <- x_j = x_{j-1} - (X0 - s) + W x_{j-1}`` and ``acc += cj x_j`` (``+ o`` when
    ``last``); rows without a stencil: ``X0 <- x_{j-1}``, ``acc`` unchanged."""
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        if w > 0:
            m0, m1, m2 = _row_sum(indptr, indices, r, X1)
            z0 = (X1[r, 0] - (X0[r, 0] - s0)) + m0 * w
            z1 = (X1[r, 1] - (X0[r, 1] - s1)) + m1 * w
            z2 = (X1[r, 2] - (X0[r, 2] - s2)) + m2 * w
            _write_term(X0, acc, r, z0, z1, z2, acc[r, 0] + cj * z0, acc[r, 1] + cj * z1,
                        acc[r, 2] + cj * z2, last, o0, o1, o2)
        else:
            X0[r, 0] = X1[r, 0]
            X0[r, 1] = X1[r, 1]
            X0[r, 2] = X1[r, 2]


@kernel
def _start(indptr, indices, inverse_degree, X, o0, o1, o2, c0, c1, last, X1, acc):
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        _start_rows(b * BLOCK, min(n, (b + 1) * BLOCK), indptr, indices, inverse_degree, X,
                    o0, o1, o2, c0, c1, last, X1, acc)


@kernel
def _recurrence(indptr, indices, inverse_degree, X1, X0, s0, s1, s2, cj, last, o0, o1, o2,
                acc):
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        _recurrence_rows(b * BLOCK, min(n, (b + 1) * BLOCK), indptr, indices, inverse_degree,
                         X1, X0, s0, s1, s2, cj, last, o0, o1, o2, acc)


def chebyshev_filter(X, stencil: Stencil, coefficients, center, *, work, out) -> np.ndarray:
    """``o + sum_j c_j T_j(I - K/2) (X - o)`` on the rows that move; the others keep ``X``.

    Parameters
    ----------
    X : (n, 3) float64 C-contiguous array, internal numbering
        Positions; overwritten (it holds the recurrence's terms).
    stencil : Stencil
    coefficients : (d + 1,) float array
        ``c_0 ... c_d``, ``d >= 1``.
    center : (3,) array_like
        The centre ``o`` the coordinates are filtered relative to.
    work, out : (n, 3) float64 arrays
        Scratch and result, distinct from each other and from ``X``.

    Returns
    -------
    (n, 3) float64 array
        ``out``.
    """
    c = [float(v) for v in coefficients]
    d = len(c) - 1
    if d < 1:
        raise ValueError(f"the filter needs a degree >= 1, got {d}")
    o0, o1, o2 = (float(v) for v in center)
    st = stencil
    with launch(st.n_vertices):
        _start(st.indptr, st.indices, st.inverse_degree, X, o0, o1, o2, c[0], c[1], d == 1,
               work, out)
        # the first x_{j-2} is X itself, not yet shifted by o
        prev, cur, shift = X, work, (o0, o1, o2)
        for j in range(2, d + 1):
            _recurrence(st.indptr, st.indices, st.inverse_degree, cur, prev, *shift, c[j],
                        j == d, o0, o1, o2, out)
            prev, cur, shift = cur, prev, (0.0, 0.0, 0.0)
    return out
