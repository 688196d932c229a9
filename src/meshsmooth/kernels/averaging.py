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
  times the sum of the absolute per-corner contributions; the pass itself is
  :func:`meshsmooth.kernels.cotangent.cotangent_pass` (each face's cotangents once per pass,
  in a window of faces that stays in cache).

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

from ..operators import _COT_FLOOR, _LENGTH_FLOOR, WEIGHTS, averaging_laplacian
from .bounds import box_blocks, box_rows
from .connectivity import CompactTopology
from .jit import BLOCK, kernel, launch, serial_kernel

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
#: The ``parts`` argument of the uniform and frozen passes that asks for no bounding boxes.
_NO_PARTS = np.empty((0, 7))


@serial_kernel(inline="always")
def six_from(values, a):
    """``values[a:a + 6]`` as six scalars: the entries of a row of six neighbours, read by
    the unrolled paths of the passes."""
    return (values[a], values[a + 1], values[a + 2], values[a + 3], values[a + 4],
            values[a + 5])


@serial_kernel(inline="always")
def _neighbour_sum(indices, a, b, Y):
    """Sum of ``Y[indices[a:b]]`` in order, as three scalars.

    Rows of six neighbours (every interior vertex of a regular triangulation, most vertices
    of subdivided and remeshed surfaces) take an unrolled path with the same left-to-right
    order, so the result is bit for bit the loop's (but for the sign of an all-zero sum: the
    loop starts from +0.0, the unrolled path from the first value); the loop's exit is then
    never guessed wrong and the row costs about a third fewer instructions.
    """
    if b - a == 6:
        j0, j1, j2, j3, j4, j5 = six_from(indices, a)
        s0 = Y[j0, 0] + Y[j1, 0] + Y[j2, 0] + Y[j3, 0] + Y[j4, 0] + Y[j5, 0]
        s1 = Y[j0, 1] + Y[j1, 1] + Y[j2, 1] + Y[j3, 1] + Y[j4, 1] + Y[j5, 1]
        s2 = Y[j0, 2] + Y[j1, 2] + Y[j2, 2] + Y[j3, 2] + Y[j4, 2] + Y[j5, 2]
        return s0, s1, s2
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
def _row_sum(indptr, indices, r, Y):
    """Sum of ``Y`` over the neighbours of row ``r`` (unsigned: no wrap-around check on the
    loads), as three scalars: :func:`_neighbour_sum` of the row's CSR range."""
    return _neighbour_sum(indices, indptr[r], indptr[r + np.uint64(1)], Y)


@serial_kernel(inline="always")
def _store_row(out, r, x0, x1, x2):
    """``out[r] = (x0, x1, x2)``."""
    out[r, 0] = x0
    out[r, 1] = x1
    out[r, 2] = x2


@serial_kernel(inline="always")
def finish_values(y0, y1, y2, b0, b1, b2, use_base, lam, s0, s1, s2, ws):
    """The output row ``b + lam * (s / ws - y)`` (``lam * (...)`` without base) from scalars;
    the displacement is zero where ``ws`` is not positive (a zero row of ``L``), and with a
    base the row is then ``b`` itself, bit for bit (:func:`_finish_row` applies it to a
    row)."""
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    if ws > 0:
        inv = 1.0 / ws
        d0 = lam * (s0 * inv - y0)
        d1 = lam * (s1 * inv - y1)
        d2 = lam * (s2 * inv - y2)
    if use_base and ws > 0:
        return b0 + d0, b1 + d1, b2 + d2
    if use_base:
        return b0, b1, b2
    return d0, d1, d2


@serial_kernel(inline="always")
def _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws):
    """``out[r] = base[r] + lam * (s / ws - Y[r])`` (``lam * (...)`` without base):
    :func:`finish_values` of row ``r``."""
    o0, o1, o2 = finish_values(Y[r, 0], Y[r, 1], Y[r, 2], base[r, 0], base[r, 1],
                               base[r, 2], use_base, lam, s0, s1, s2, ws)
    out[r, 0] = o0
    out[r, 1] = o1
    out[r, 2] = o2


# -- uniform ------------------------------------------------------------------------------
# The uniform passes are a parallel loop over blocks of rows, each block handed to a serial
# function: compiled on its own, the row loop keeps the array pointers in registers (inside a
# ``prange`` body numba reloads them), and its row index is unsigned, so that no load pays for
# negative-index wrap-around. Together with the unrolled six-neighbour rows this runs the pass
# about 1.4x faster than a plain ``prange`` over the rows (556k vertices, two cores).
@serial_kernel
def _uniform_rows(start, stop, indptr, indices, inverse_degree, Y, lam, base, use_base, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        if use_base and w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, Y)
            out[r, 0] = base[r, 0] + lam * (s0 * w - Y[r, 0])
            out[r, 1] = base[r, 1] + lam * (s1 * w - Y[r, 1])
            out[r, 2] = base[r, 2] + lam * (s2 * w - Y[r, 2])
        elif use_base:
            out[r, 0] = base[r, 0]
            out[r, 1] = base[r, 1]
            out[r, 2] = base[r, 2]
        elif w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, Y)
            out[r, 0] = lam * (s0 * w - Y[r, 0])
            out[r, 1] = lam * (s1 * w - Y[r, 1])
            out[r, 2] = lam * (s2 * w - Y[r, 2])
        else:
            out[r, 0] = 0.0
            out[r, 1] = 0.0
            out[r, 2] = 0.0


@serial_kernel
def _uniform_step_rows(start, stop, indptr, indices, inverse_degree, Y, lam, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        y0 = Y[r, 0]
        y1 = Y[r, 1]
        y2 = Y[r, 2]
        if w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, Y)
            y0 += lam * (s0 * w - y0)
            y1 += lam * (s1 * w - y1)
            y2 += lam * (s2 * w - y2)
        out[r, 0] = y0
        out[r, 1] = y1
        out[r, 2] = y2


# ``parts``: an empty array, or one row per block that receives the block's bounding box
# (:func:`~meshsmooth.kernels.bounds.box_rows`, on the rows just written, still in cache): the
# divergence check of the iterations that are checked, without a pass of its own
@kernel
def _uniform_pass(indptr, indices, inverse_degree, Y, lam, base, use_base, out, parts):
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        start, stop = b * BLOCK, min(n, (b + 1) * BLOCK)
        _uniform_rows(start, stop, indptr, indices, inverse_degree, Y, lam, base, use_base,
                      out)
        if len(parts):
            box_rows(out, start, stop, parts, b)


@kernel
def _uniform_step(indptr, indices, inverse_degree, Y, lam, out, parts):
    """``_uniform_pass`` with ``base = Y``: the explicit step, its common case."""
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        start, stop = b * BLOCK, min(n, (b + 1) * BLOCK)
        _uniform_step_rows(start, stop, indptr, indices, inverse_degree, Y, lam, out)
        if len(parts):
            box_rows(out, start, stop, parts, b)


# -- inverse distance ---------------------------------------------------------------------
@serial_kernel(inline="always")
def _distance(P, i, j):
    d0 = P[j, 0] - P[i, 0]
    d1 = P[j, 1] - P[i, 1]
    d2 = P[j, 2] - P[i, 2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@kernel
def _row_length_sums(indptr, indices, upper, P, out):
    """Per row, the lengths of its edges to neighbours of larger original index (each edge
    of the mesh counted once, at its end of smaller original index)."""
    for r in prange(len(indptr) - 1):
        s = 0.0
        for k in range(upper[r], indptr[r + 1]):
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
def edge_products(u0, u1, u2, v0, v1, v2):
    """Of the triangle with edge vectors ``u = p_j - p_r``, ``v = p_k - p_r``: the squared
    edge lengths ``|u|^2, |v|^2, |v - u|^2``, ``|u x v|`` (twice its area) and the dot
    products at corners ``j`` and ``k`` (numerators of their cotangents)."""
    w0 = v0 - u0
    w1 = v1 - u1
    w2 = v2 - u2
    uu = u0 * u0 + u1 * u1 + u2 * u2
    vv = v0 * v0 + v1 * v1 + v2 * v2
    ww = w0 * w0 + w1 * w1 + w2 * w2
    x = u1 * v2 - u2 * v1
    y = u2 * v0 - u0 * v2
    z = u0 * v1 - u1 * v0
    cross = math.sqrt(x * x + y * y + z * z)
    dot_j = -(w0 * u0 + w1 * u1 + w2 * u2)  # (p_k - p_j) . (p_r - p_j)
    dot_k = v0 * w0 + v1 * w1 + v2 * w2  # (p_r - p_k) . (p_j - p_k)
    return uu, vv, ww, cross, dot_j, dot_k


@serial_kernel(inline="always")
def triangle_at(P, r, j, k):
    """Cotangents at corners ``j`` and ``k`` of the triangle ``(r, j, k)``, with its squared
    edge lengths ``|rj|^2, |rk|^2, |jk|^2`` and ``|(p_j - p_r) x (p_k - p_r)|`` (twice its
    area).

    The cotangent at a corner is ``dot / max(|cross|, 1e-8 * scale)``, ``scale`` the larger
    squared length of the corner's two edges, and 0 when that is 0: the guard of
    :func:`meshsmooth.operators.corner_cotangents` (one cross product serves both corners).
    """
    uu, vv, ww, cross, dot_j, dot_k = edge_products(
        P[j, 0] - P[r, 0], P[j, 1] - P[r, 1], P[j, 2] - P[r, 2],
        P[k, 0] - P[r, 0], P[k, 1] - P[r, 1], P[k, 2] - P[r, 2])
    if cross > 0 and cross >= _COT_FLOOR * max(uu, vv, ww):
        inv = 1.0 / cross
        return dot_j * inv, dot_k * inv, uu, vv, ww, cross
    den_j = max(cross, _COT_FLOOR * max(ww, uu))
    den_k = max(cross, _COT_FLOOR * max(vv, ww))
    cot_j = dot_j / den_j if den_j > 0 else 0.0
    cot_k = dot_k / den_k if den_k > 0 else 0.0
    return cot_j, cot_k, uu, vv, ww, cross


@serial_kernel(inline="always")
def corner_weights(P, r, j, k):
    """The cotangent weights ``(w_rj, w_rk)`` that the triangle ``(r, j, k)`` gives vertex
    ``r``: the edge (r, j) is opposite corner k, the edge (r, k) opposite corner j, each
    weighing half the cotangent of its opposite corner."""
    cot_j, cot_k, _, _, _, _ = triangle_at(P, r, j, k)
    return 0.5 * cot_k, 0.5 * cot_j


# -- Python entry points (internal numbering) ------------------------------------------------
def _check_weights(weights: str) -> None:
    if weights not in WEIGHTS:
        raise ValueError(f"unknown weights {weights!r}; valid: {', '.join(WEIGHTS)}")


def mean_edge_length(P: np.ndarray, topo: CompactTopology) -> float:
    """Mean length of the unique edges at positions ``P`` (n, 3), internal numbering.

    Each edge is measured once, at its end of smaller original index; the lengths are summed
    per vertex and then over the vertices in their original order by fixed blocks: the value
    does not depend on the thread count nor on the internal numbering.
    """
    sums = np.empty(topo.n_vertices)
    with launch(topo.n_vertices):
        _row_length_sums(topo.indptr, topo.indices, topo.upper_neighbours, P, sums)
        total = _ordered_sum(sums, topo.rank, BLOCK)
    n_edges = len(topo.indices) // 2
    return total / n_edges if n_edges else 0.0


def laplacian_pass(Y, topo: CompactTopology, weights: str, lam: float, *, P=None, base=None,
                   out=None, parts=None) -> np.ndarray:
    """``base + lam * L(P) Y`` (or ``lam * L(P) Y`` without ``base``), internal numbering.

    Parameters
    ----------
    Y : (n, 3) float64 C-contiguous array
        Values the operator is applied to.
    topo : CompactTopology
    weights : {"uniform", "inverse-distance", "cotangent"}
    lam : float
    P : (n, 3) float64 array or FrozenWeights, optional
        Positions the weights are computed from (default ``Y``), or the coefficients
        computed once from them (:class:`~meshsmooth.kernels.frozen.FrozenWeights`, frozen
        weights: one coefficient read per entry).
    base : (n, 3) float64 array, optional
    out : (n, 3) float64 array, optional
        Where to write (must not be ``Y``, ``P`` or ``base``); a new array by default.
    parts : (blocks, 7) float64 array, optional
        Receives the per-block bounding boxes of the result, for the divergence check
        (:func:`~meshsmooth.kernels.bounds.block_parts` makes one,
        :func:`~meshsmooth.kernels.bounds.merge` reads it): computed by the pass itself on
        the rows it has just written for uniform and frozen weights, by a pass of their own
        for the others.

    Returns
    -------
    (n, 3) float64 array
        Rows of fixed and unreferenced vertices are ``base`` (or zero).
    """
    _check_weights(weights)
    if weights != "uniform" and P is not None and not isinstance(P, np.ndarray):
        from .frozen import frozen_pass

        return frozen_pass(Y, topo, P, lam, base=base, out=out, parts=parts)
    if weights != "uniform":
        out = _weighted_pass(Y, topo, weights, lam, P, base, out)
        if parts is not None:
            box_blocks(out, parts)
        return out
    if out is None:
        out = np.empty_like(Y)
    lam = float(lam)
    parts = _NO_PARTS if parts is None else parts
    with launch(topo.n_vertices):
        if base is Y:
            _uniform_step(topo.indptr, topo.indices, topo.inverse_degree, Y, lam, out, parts)
        else:
            _uniform_pass(topo.indptr, topo.indices, topo.inverse_degree, Y, lam,
                          Y if base is None else base, base is not None, out, parts)
    return out


def _weighted_pass(Y, topo: CompactTopology, weights: str, lam: float, P, base, out):
    """:func:`laplacian_pass` for inverse-distance and cotangent weights evaluated from
    positions ``P``."""
    P = Y if P is None else P
    use_base = base is not None
    b = base if use_base else Y
    if out is None:
        out = np.empty_like(Y)
    lam = float(lam)
    if weights == "inverse-distance":
        h = mean_edge_length(P, topo)
        floor = _LENGTH_FLOOR * max(h, np.finfo(float).tiny)
        with launch(topo.n_vertices):
            _inverse_distance_pass(topo.indptr, topo.indices, topo.movable, P, Y, lam, floor,
                                   b, use_base, out)
    else:
        from .cotangent import cotangent_pass

        with launch(topo.n_vertices):
            cotangent_pass(Y, topo, P, lam, b, use_base, out)
    return out


def averaging_step(X, topo: CompactTopology, weights: str, lam: float, *, weights_at=None,
                   out=None, parts=None):
    """One explicit step ``X + lam * L X``, internal numbering.

    ``L`` takes its weights from ``weights_at`` (n, 3) when given (frozen weights), else from
    ``X``; ``parts``: as :func:`laplacian_pass`, the boxes of the result.
    """
    return laplacian_pass(X, topo, weights, lam, P=weights_at, base=X, out=out, parts=parts)


def taubin_iteration(X, topo: CompactTopology, weights: str, lam: float, mu: float, *,
                     weights_at=None, work=None, out=None, parts=None):
    """One lambda|mu iteration: a ``lam`` step then a ``mu`` step, weights recomputed from
    the current positions before each (or taken from ``weights_at``); internal numbering.

    ``work`` and ``out`` are optional (n, 3) buffers, distinct from each other and from
    ``weights_at``; ``work`` must not be ``X``, ``out`` may be (the mu step reads only the
    lambda step's output). ``parts``: as :func:`laplacian_pass`, the boxes of the result.
    """
    Y = averaging_step(X, topo, weights, lam, weights_at=weights_at, out=work)
    return averaging_step(Y, topo, weights, mu, weights_at=weights_at, out=out, parts=parts)


def bilaplacian_step(X, topo: CompactTopology, weights: str, lam: float, *, weights_at=None,
                     work=None, out=None, parts=None):
    """One bilaplacian step ``X - lam * L (L X)``, ``L`` from the weights at ``X`` (or at
    ``weights_at``); the inner ``L X`` is zero at fixed vertices; internal numbering.
    ``parts``: as :func:`laplacian_pass`, the boxes of the result."""
    P = X if weights_at is None else weights_at
    D = laplacian_pass(X, topo, weights, 1.0, P=P, out=work)
    return laplacian_pass(D, topo, weights, -lam, P=P, base=X, out=out, parts=parts)


# -- references (original numbering) -----------------------------------------------------------
def reference_apply(V, topology, weights: str, *, fixed=None, P=None) -> np.ndarray:
    """``L(P) V`` with scipy: the reference of :func:`laplacian_pass` without base."""
    L = averaging_laplacian(V if P is None else P, topology, weights, fixed=fixed)
    return L @ V


def reference_step(V, topology, weights: str, lam: float, *, fixed=None) -> np.ndarray:
    """``V + lam * L(V) V`` with scipy: the reference of :func:`averaging_step`."""
    return V + lam * reference_apply(V, topology, weights, fixed=fixed)
