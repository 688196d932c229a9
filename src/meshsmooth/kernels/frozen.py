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
from .averaging import _distance, _finish_row, corner_weights, mean_edge_length
from .connectivity import CompactTopology
from .jit import kernel, launch, serial_kernel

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


@kernel
def _frozen_pass(indptr, indices, coeff, active, Y, lam, base, use_base, out):
    for r in prange(len(indptr) - 1):
        s0 = s1 = s2 = ws = 0.0
        if active[r]:
            for k in range(indptr[r], indptr[r + 1]):
                c = coeff[k]
                j = indices[k]
                s0 += c * Y[j, 0]
                s1 += c * Y[j, 1]
                s2 += c * Y[j, 2]
            ws = 1.0
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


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
                out=None) -> np.ndarray:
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

    Returns
    -------
    (n, 3) float64 array
    """
    use_base = base is not None
    if out is None:
        out = np.empty_like(Y)
    with launch(topo.n_vertices):
        _frozen_pass(topo.indptr, topo.indices, frozen.coeff, frozen.active, Y, float(lam),
                     base if use_base else Y, use_base, out)
    return out
