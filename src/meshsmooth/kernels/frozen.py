"""Frozen weights: the averaging Laplacian's coefficients computed once, read once per pass.

With ``freeze_weights=True`` the inverse-distance and cotangent weights of the explicit
filters come from the input mesh and never change. Instead of evaluating them again in every
pass (a square root per edge, a triangle per incident face), :class:`FrozenWeights` stores,
for every adjacency entry ``(i, j)`` of the kernels' connectivity, the normalized
coefficient ``w_ij / sum_k w_ik`` of ``L = D^-1 W - I``; a pass then costs what the uniform
pass costs plus reading one float64 per entry:

    out_i = base_i + lam * (sum_j c_ij y_j - y_i)

The coefficients carry the same guards as the on-the-fly passes of
:mod:`meshsmooth.kernels.averaging` (the floored edge length and corner cotangent, the
uniform row where the cotangent sum is not safely positive); rows of fixed and unreferenced
vertices are zero rows. The result equals the reference
:func:`meshsmooth.operators.averaging_laplacian` to round-off (the sums run over the
normalized coefficients instead of dividing the weighted sum).

References
----------
G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995.
M. Desbrun et al., "Implicit fairing of irregular meshes", SIGGRAPH 1999 (cotangent weights).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..operators import _LENGTH_FLOOR, _ROW_SUM_FLOOR
from .averaging import _NO_PARTS, _distance, corner_weights, mean_edge_length, six_from
from .bounds import box_rows
from .connectivity import CompactTopology
from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["FrozenWeights", "frozen_pass"]


@serial_kernel(inline="always")
def _entry(indices, a, b, j):
    """Position of neighbour ``j`` in the row ``indices[a:b]``."""
    for k in range(a, b):
        if indices[k] == j:
            return k
    return a


@serial_kernel(inline="always")
def _normalize(coeff, a, b, ws, active, r):
    if ws > 0:
        inv = 1.0 / ws
        for k in range(a, b):
            coeff[k] *= inv
        active[r] = 1


@kernel
def _inverse_distance_coefficients(indptr, indices, movable, P, floor, coeff, active):
    for r in prange(len(indptr) - 1):
        a = indptr[r]
        b = indptr[r + 1]
        active[r] = 0
        ws = 0.0
        for k in range(a, b):
            w = 0.0
            if movable[r]:
                w = 1.0 / max(_distance(P, r, indices[k]), floor)
            coeff[k] = w
            ws += w
        _normalize(coeff, a, b, ws, active, r)


@kernel
def _cotangent_coefficients(vf_indptr, corners, indptr, indices, movable, P, coeff, active):
    for r in prange(len(indptr) - 1):
        a = indptr[r]
        b = indptr[r + 1]
        active[r] = 0
        for k in range(a, b):
            coeff[k] = 0.0
        if not movable[r]:
            continue
        ws = 0.0
        was = 0.0
        for t in range(vf_indptr[r], vf_indptr[r + 1]):
            j = corners[t, 0]
            k = corners[t, 1]
            wj, wk = corner_weights(P, r, j, k)
            coeff[_entry(indices, a, b, j)] += wj
            coeff[_entry(indices, a, b, k)] += wk
            ws += wj + wk
            was += abs(wj) + abs(wk)
        if was > 0 and ws <= _ROW_SUM_FLOOR * was:  # uniform fallback over the row
            for k in range(a, b):
                coeff[k] = 1.0
            ws = float(b - a)
        _normalize(coeff, a, b, ws, active, r)


@serial_kernel(inline="always")
def _weighted_sum(indices, coeff, a, b, Y):
    """``sum_k coeff[k] * Y[indices[k]]`` over ``k`` in ``a:b``, in order, as three scalars;
    rows of six neighbours take an unrolled path with the same left-to-right order and the
    same fused multiply-adds (the loop's result bit for bit), as
    :func:`~meshsmooth.kernels.averaging._neighbour_sum` does for the uniform sum."""
    if b - a == 6:
        j0, j1, j2, j3, j4, j5 = six_from(indices, a)
        c0, c1, c2, c3, c4, c5 = six_from(coeff, a)
        # accumulated term by term from zero, as the loop does: a product and the running
        # sum fuse into one multiply-add (``contract``), and from ``c0 * y0 + c1 * y1`` the
        # compiler may fuse either product; from zero it makes the loop's fusions
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s0 += c0 * Y[j0, 0]
        s1 += c0 * Y[j0, 1]
        s2 += c0 * Y[j0, 2]
        s0 += c1 * Y[j1, 0]
        s1 += c1 * Y[j1, 1]
        s2 += c1 * Y[j1, 2]
        s0 += c2 * Y[j2, 0]
        s1 += c2 * Y[j2, 1]
        s2 += c2 * Y[j2, 2]
        s0 += c3 * Y[j3, 0]
        s1 += c3 * Y[j3, 1]
        s2 += c3 * Y[j3, 2]
        s0 += c4 * Y[j4, 0]
        s1 += c4 * Y[j4, 1]
        s2 += c4 * Y[j4, 2]
        s0 += c5 * Y[j5, 0]
        s1 += c5 * Y[j5, 1]
        s2 += c5 * Y[j5, 2]
        return s0, s1, s2
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    for k in range(a, b):
        c = coeff[k]
        j = indices[k]
        s0 += c * Y[j, 0]
        s1 += c * Y[j, 1]
        s2 += c * Y[j, 2]
    return s0, s1, s2


# The frozen pass has the shape of the uniform one (:mod:`meshsmooth.kernels.averaging`): a
# parallel loop over blocks of rows, each handed to a serial function with an unsigned row
# index, and the block's bounding box taken on the rows just written when ``parts`` asks.
@serial_kernel
def _frozen_rows(start, stop, indptr, indices, coeff, active, Y, lam, base, use_base, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        if active[r]:
            s0, s1, s2 = _weighted_sum(indices, coeff, indptr[r], indptr[r + np.uint64(1)],
                                       Y)
            d0 = lam * (s0 - Y[r, 0])
            d1 = lam * (s1 - Y[r, 1])
            d2 = lam * (s2 - Y[r, 2])
            if use_base:  # in a branch of its own, the add stays unfused, as it always was
                d0 += base[r, 0]
                d1 += base[r, 1]
                d2 += base[r, 2]
            out[r, 0] = d0
            out[r, 1] = d1
            out[r, 2] = d2
        elif use_base:
            out[r, 0] = base[r, 0]
            out[r, 1] = base[r, 1]
            out[r, 2] = base[r, 2]
        else:
            out[r, 0] = 0.0
            out[r, 1] = 0.0
            out[r, 2] = 0.0


@kernel
def _frozen_pass(indptr, indices, coeff, active, Y, lam, base, use_base, out, parts):
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        start, stop = b * BLOCK, min(n, (b + 1) * BLOCK)
        _frozen_rows(start, stop, indptr, indices, coeff, active, Y, lam, base, use_base, out)
        if len(parts):
            box_rows(out, start, stop, parts, b)


class FrozenWeights:
    """The normalized coefficients of ``L`` at fixed positions, per adjacency entry.

    Parameters
    ----------
    topo : CompactTopology
    weights : {"inverse-distance", "cotangent"}
    P : (n, 3) float64 array
        Positions the weights are computed from, internal numbering.

    Attributes
    ----------
    coeff : (nnz,) float64 array
        ``w_ij / sum_k w_ik`` for the entries of ``topo.indices`` (0 on zero rows).
    active : (n,) uint8 array
        0 for the zero rows (fixed, unreferenced, or without a positive weight sum).
    """

    def __init__(self, topo: CompactTopology, weights: str, P: np.ndarray):
        P = np.ascontiguousarray(P, dtype=np.float64)
        self.weights = weights
        self.coeff = np.empty(len(topo.indices))
        self.active = np.empty(topo.n_vertices, dtype=np.uint8)
        if weights == "inverse-distance":
            floor = _LENGTH_FLOOR * max(mean_edge_length(P, topo), np.finfo(float).tiny)
            with launch(topo.n_vertices):
                _inverse_distance_coefficients(topo.indptr, topo.indices, topo.movable, P,
                                               floor, self.coeff, self.active)
        elif weights == "cotangent":
            vf_indptr, corners = topo.vertex_corners
            with launch(topo.n_vertices):
                _cotangent_coefficients(vf_indptr, corners, topo.indptr, topo.indices,
                                        topo.movable, P, self.coeff, self.active)
        else:
            raise ValueError(f"frozen weights are inverse-distance or cotangent, got "
                             f"{weights!r}")


def frozen_pass(Y, topo: CompactTopology, frozen: FrozenWeights, lam: float, *, base=None,
                out=None, parts=None) -> np.ndarray:
    """``base + lam * L Y`` (``lam * L Y`` without ``base``) with frozen coefficients.

    Parameters
    ----------
    Y : (n, 3) float64 C-contiguous array, internal numbering
    topo : CompactTopology
    frozen : FrozenWeights
        Built for ``topo``.
    lam : float
    base : (n, 3) float64 array, optional
    out : (n, 3) float64 array, optional
        Must not be ``Y`` or ``base``; a new array by default.
    parts : (blocks, 7) float64 array, optional
        Receives the per-block bounding boxes of the result, taken by the pass on the rows
        it has just written (:func:`~meshsmooth.kernels.bounds.block_parts`).

    Returns
    -------
    (n, 3) float64 array
    """
    use_base = base is not None
    if out is None:
        out = np.empty_like(Y)
    with launch(topo.n_vertices):
        _frozen_pass(topo.indptr, topo.indices, frozen.coeff, frozen.active, Y, float(lam),
                     base if use_base else Y, use_base, out,
                     _NO_PARTS if parts is None else parts)
    return out
