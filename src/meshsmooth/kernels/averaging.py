"""Fused kernels of the averaging Laplacian ``L = D^-1 W - I`` and of the explicit steps.

One pass over the vertices computes, for every movable vertex ``i``,

    out_i = base_i + lam * (sum_j w_ij y_j / sum_j w_ij - y_i)

with the weights ``w_ij`` evaluated on the fly from positions ``P`` (the current mesh):

* ``uniform``: 1;
* ``inverse-distance``: ``1 / max(|p_i - p_j|, 1e-8 * mean edge length)``, the mean taken
  over the unique edges of ``P`` in a separate pass;
* ``cotangent``: ``(cot alpha + cot beta) / 2`` summed per incident face of ``i`` (the two
  corners of the face not at ``i``), with the guards of :mod:`meshsmooth.operators`: the
  floored corner cotangent, and a uniform row where the weight sum is not above ``1e-8``
  times the sum of the absolute per-corner contributions.

Fixed and unreferenced vertices get ``out_i = base_i`` (a zero row of ``L``). With
``base = y`` the pass is the explicit step ``y + lam L y``; without a base it is
``lam L y`` (the bilaplacian applies ``L`` twice).

Every output row is written by one loop iteration that sums its neighbours in a fixed order,
so the results are independent of the thread count. The references are
:func:`reference_step` and :func:`reference_apply`, built on
:func:`meshsmooth.operators.averaging_laplacian`.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4.
G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995.
M. Desbrun et al., "Implicit fairing of irregular meshes", SIGGRAPH 1999 (cotangent weights).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ..operators import _COT_FLOOR, _LENGTH_FLOOR, _ROW_SUM_FLOOR, WEIGHTS, averaging_laplacian
from .connectivity import CompactTopology
from .jit import BLOCK, LAUNCH_LOCK, kernel, n_blocks, serial_kernel

__all__ = [
    "laplacian_pass",
    "averaging_step",
    "taubin_iteration",
    "bilaplacian_step",
    "mean_edge_length",
    "reference_step",
    "reference_apply",
]

# -- shared pieces ------------------------------------------------------------------------
@serial_kernel(inline="always")
def _neighbour_sum(indices, a, b, Y):
    """Sum of ``Y[indices[a:b]]`` in order, as three scalars."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    for k in range(a, b):
        j = indices[k]
        s0 += Y[j, 0]
        s1 += Y[j, 1]
        s2 += Y[j, 2]
    return s0, s1, s2


@serial_kernel(inline="always")
def _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws):
    """``out[r] = base[r] + lam * (s / ws - Y[r])`` (``lam * (...)`` without base); the
    displacement is zero where ``ws`` is not positive (a zero row of ``L``)."""
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    if ws > 0:
        inv = 1.0 / ws
        d0 = lam * (s0 * inv - Y[r, 0])
        d1 = lam * (s1 * inv - Y[r, 1])
        d2 = lam * (s2 * inv - Y[r, 2])
    if use_base:
        out[r, 0] = base[r, 0] + d0
        out[r, 1] = base[r, 1] + d1
        out[r, 2] = base[r, 2] + d2
    else:
        out[r, 0] = d0
        out[r, 1] = d1
        out[r, 2] = d2


# -- uniform ------------------------------------------------------------------------------
@kernel
def _uniform_pass(indptr, indices, movable, Y, lam, base, use_base, out):
    for r in prange(len(indptr) - 1):
        a = indptr[r]
        b = indptr[r + 1]
        s0 = s1 = s2 = ws = 0.0
        if movable[r] and b > a:
            s0, s1, s2 = _neighbour_sum(indices, a, b, Y)
            ws = float(b - a)
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


# -- inverse distance ---------------------------------------------------------------------
@serial_kernel(inline="always")
def _distance(P, i, j):
    d0 = P[j, 0] - P[i, 0]
    d1 = P[j, 1] - P[i, 1]
    d2 = P[j, 2] - P[i, 2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@kernel
def _row_length_sums(indptr, indices, P, out):
    for r in prange(len(indptr) - 1):
        s = 0.0
        for k in range(indptr[r], indptr[r + 1]):
            s += _distance(P, r, indices[k])
        out[r] = s


@kernel
def _ordered_sum(values, order, block):
    """Sum of ``values[order]`` by fixed blocks, independent of the thread count."""
    n = len(order)
    nb = (n + block - 1) // block
    partial = np.zeros(max(nb, 1))
    for b in prange(nb):
        s = 0.0
        for t in range(b * block, min(n, (b + 1) * block)):
            s += values[order[t]]
        partial[b] = s
    total = 0.0
    for b in range(nb):
        total += partial[b]
    return total


@kernel
def _inverse_distance_pass(indptr, indices, movable, P, Y, lam, floor, base, use_base, out):
    for r in prange(len(indptr) - 1):
        a = indptr[r]
        b = indptr[r + 1]
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            for k in range(a, b):
                j = indices[k]
                w = 1.0 / max(_distance(P, r, j), floor)
                s0 += w * Y[j, 0]
                s1 += w * Y[j, 1]
                s2 += w * Y[j, 2]
                ws += w
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


# -- cotangent ----------------------------------------------------------------------------
@serial_kernel(inline="always")
def other_corners(faces, f, r):
    """The vertices ``(j, k)`` at corners ``c + 1`` and ``c + 2`` of face ``f``, where ``r``
    is at corner ``c``."""
    v0 = faces[f, 0]
    v1 = faces[f, 1]
    v2 = faces[f, 2]
    if v0 == r:
        return v1, v2
    if v1 == r:
        return v2, v0
    return v0, v1


@serial_kernel(inline="always")
def face_cross(P, v0, v1, v2):
    """``(p1 - p0) x (p2 - p0)`` as three scalars (twice the area times the unit normal)."""
    e0 = P[v1, 0] - P[v0, 0]
    e1 = P[v1, 1] - P[v0, 1]
    e2 = P[v1, 2] - P[v0, 2]
    g0 = P[v2, 0] - P[v0, 0]
    g1 = P[v2, 1] - P[v0, 1]
    g2 = P[v2, 2] - P[v0, 2]
    return e1 * g2 - e2 * g1, e2 * g0 - e0 * g2, e0 * g1 - e1 * g0


@serial_kernel(inline="always")
def _corner_cot(P, c, u, v):
    """Cotangent of the corner at ``c`` of the triangle (c, u, v), guarded as in
    :func:`meshsmooth.operators.corner_cotangents` (``a = p_u - p_c``, ``b = p_v - p_c``)."""
    a0 = P[u, 0] - P[c, 0]
    a1 = P[u, 1] - P[c, 1]
    a2 = P[u, 2] - P[c, 2]
    b0 = P[v, 0] - P[c, 0]
    b1 = P[v, 1] - P[c, 1]
    b2 = P[v, 2] - P[c, 2]
    dot = a0 * b0 + a1 * b1 + a2 * b2
    x = a1 * b2 - a2 * b1
    y = a2 * b0 - a0 * b2
    z = a0 * b1 - a1 * b0
    cross = math.sqrt(x * x + y * y + z * z)
    scale = max(a0 * a0 + a1 * a1 + a2 * a2, b0 * b0 + b1 * b1 + b2 * b2)
    denom = max(cross, _COT_FLOOR * scale)
    if denom > 0:
        return dot / denom
    return 0.0


@kernel
def _cotangent_pass(vf_indptr, vf_faces, faces, indptr, indices, movable, P, Y, lam, base,
                    use_base, out):
    for r in prange(len(indptr) - 1):
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            was = 0.0
            for t in range(vf_indptr[r], vf_indptr[r + 1]):
                j, k = other_corners(faces, vf_faces[t], r)
                # the edge (r, j) is opposite corner k, the edge (r, k) opposite corner j
                wj = 0.5 * _corner_cot(P, k, r, j)
                wk = 0.5 * _corner_cot(P, j, k, r)
                s0 += wj * Y[j, 0] + wk * Y[k, 0]
                s1 += wj * Y[j, 1] + wk * Y[k, 1]
                s2 += wj * Y[j, 2] + wk * Y[k, 2]
                ws += wj + wk
                was += abs(wj) + abs(wk)
            if was > 0 and ws <= _ROW_SUM_FLOOR * was:
                # uniform fallback over the adjacency row
                s0, s1, s2 = _neighbour_sum(indices, indptr[r], indptr[r + 1], Y)
                ws = float(indptr[r + 1] - indptr[r])
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


# -- Python entry points (internal numbering) ------------------------------------------------
def _check_weights(weights: str) -> None:
    if weights not in WEIGHTS:
        raise ValueError(f"unknown weights {weights!r}; valid: {', '.join(WEIGHTS)}")


def mean_edge_length(P: np.ndarray, topo: CompactTopology) -> float:
    """Mean length of the unique edges at positions ``P`` (n, 3), internal numbering.

    Summed per vertex and then over the vertices in their original order by fixed blocks:
    the value does not depend on the thread count nor on the internal numbering.
    """
    sums = np.empty(topo.n_vertices)
    with LAUNCH_LOCK:
        _row_length_sums(topo.indptr, topo.indices, P, sums)
        total = _ordered_sum(sums, topo.rank, BLOCK)
    nnz = len(topo.indices)
    return total / nnz if nnz else 0.0


def laplacian_pass(Y, topo: CompactTopology, weights: str, lam: float, *, P=None, base=None,
                   out=None) -> np.ndarray:
    """``base + lam * L(P) Y`` (or ``lam * L(P) Y`` without ``base``), internal numbering.

    Parameters
    ----------
    Y : (n, 3) float64 C-contiguous array
        Values the operator is applied to.
    topo : CompactTopology
    weights : {"uniform", "inverse-distance", "cotangent"}
    lam : float
    P : (n, 3) float64 array, optional
        Positions the weights are computed from (default ``Y``).
    base : (n, 3) float64 array, optional
    out : (n, 3) float64 array, optional
        Where to write (must not be ``Y``, ``P`` or ``base``); a new array by default.

    Returns
    -------
    (n, 3) float64 array
        Rows of fixed and unreferenced vertices are ``base`` (or zero).
    """
    _check_weights(weights)
    P = Y if P is None else P
    use_base = base is not None
    b = base if use_base else Y
    if out is None:
        out = np.empty_like(Y)
    lam = float(lam)
    if weights == "uniform":
        with LAUNCH_LOCK:
            _uniform_pass(topo.indptr, topo.indices, topo.movable, Y, lam, b, use_base, out)
    elif weights == "inverse-distance":
        h = mean_edge_length(P, topo)
        floor = _LENGTH_FLOOR * max(h, np.finfo(float).tiny)
        with LAUNCH_LOCK:
            _inverse_distance_pass(topo.indptr, topo.indices, topo.movable, P, Y, lam, floor,
                                   b, use_base, out)
    else:
        vf_indptr, vf_faces = topo.vertex_faces
        with LAUNCH_LOCK:
            _cotangent_pass(vf_indptr, vf_faces, topo.faces, topo.indptr, topo.indices,
                            topo.movable, P, Y, lam, b, use_base, out)
    return out


def averaging_step(X, topo: CompactTopology, weights: str, lam: float, *, out=None):
    """One explicit step ``X + lam * L(X) X`` (weights from ``X``), internal numbering."""
    return laplacian_pass(X, topo, weights, lam, base=X, out=out)


def taubin_iteration(X, topo: CompactTopology, weights: str, lam: float, mu: float, *,
                     work=None, out=None):
    """One lambda|mu iteration: a ``lam`` step then a ``mu`` step, weights recomputed from
    the current positions before each; internal numbering.

    ``work`` and ``out`` are optional (n, 3) buffers (distinct from ``X``).
    """
    Y = averaging_step(X, topo, weights, lam, out=work)
    return averaging_step(Y, topo, weights, mu, out=out)


def bilaplacian_step(X, topo: CompactTopology, weights: str, lam: float, *, work=None,
                     out=None):
    """One bilaplacian step ``X - lam * L (L X)``, ``L`` from the weights at ``X`` (the
    inner ``L X`` is zero at fixed vertices); internal numbering."""
    D = laplacian_pass(X, topo, weights, 1.0, P=X, out=work)
    return laplacian_pass(D, topo, weights, -lam, P=X, base=X, out=out)


# -- references (original numbering) -----------------------------------------------------------
def reference_apply(V, topology, weights: str, *, fixed=None, P=None) -> np.ndarray:
    """``L(P) V`` with scipy: the reference of :func:`laplacian_pass` without base."""
    L = averaging_laplacian(V if P is None else P, topology, weights, fixed=fixed)
    return L @ V


def reference_step(V, topology, weights: str, lam: float, *, fixed=None) -> np.ndarray:
    """``V + lam * L(V) V`` with scipy: the reference of :func:`averaging_step`."""
    return V + lam * reference_apply(V, topology, weights, fixed=fixed)
