"""The averaging pass with cotangent weights recomputed from the current positions.

For every movable vertex ``i`` the pass walks the faces incident with ``i`` (the CSR pair
:attr:`~meshsmooth.kernels.connectivity.CompactTopology.vertex_corners`) and sums, per face
``(i, j, k)``, ``w_ij y_j + w_ik y_k`` with ``w_ij = cot(angle at k) / 2`` and
``w_ik = cot(angle at j) / 2``:

    out_i = base_i + lam * (sum w y / sum w - y_i)

with the guards of :mod:`meshsmooth.operators` (the floored corner cotangent, a uniform row
where the weight sum is not above ``1e-8`` times the sum of the absolute contributions).

How it is computed
------------------
Each (vertex, face) pair costs a square root and a division, which a scalar loop issues one
after the other (the divider's throughput bounds it: about 8 cycles a pair on current x86,
several times what a uniform pass spends on a neighbour). The pass therefore works on
chunks of a few hundred pairs, in three loops:

1. gather the two edge vectors ``p_j - p_i``, ``p_k - p_i`` of each pair of the chunk into
   six contiguous arrays;
2. compute the two half cotangents of each pair, ``dot / |cross|`` with one division by
   ``|cross|``, in a loop without indirection or branch, which the compiler vectorizes
   (four pairs per square root and division instruction);
3. per vertex, sum the weighted neighbours in face order, as before.

Loop 2 flags the pairs whose triangle is degenerate (``|cross|`` below ``1e-8`` times
its largest squared edge length, or zero); loop 3 recomputes those with the guarded scalar
formula (:func:`~meshsmooth.kernels.averaging.corner_weights`). Every number is computed by
the same operations as that scalar formula, so the result is bit for bit the one of a plain
per-pair loop, independent of the chunking, the thread count and the numbering.

References
----------
M. Desbrun et al., "Implicit fairing of irregular meshes", SIGGRAPH 1999 (cotangent weights).
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..operators import _COT_FLOOR, _ROW_SUM_FLOOR
from .averaging import _finish_row, _neighbour_sum, corner_weights, edge_products
from .jit import BLOCK, kernel, serial_kernel

__all__ = ["cotangent_pass", "CHUNK_PAIRS"]

#: (vertex, face) pairs per chunk of the staged loops (module notes): the chunk's vectors,
#: weights and the positions they were read from stay in the first-level cache.
CHUNK_PAIRS = 256

# rows of the chunk buffer
_UX, _UY, _UZ, _VX, _VY, _VZ, _WJ, _WK, _BAD = range(9)


@serial_kernel(inline="always")
def _gather_edges(r0, r1, t0, vf_indptr, corners, P, buf):
    """Loop 1: ``buf[0:3]`` = ``p_j - p_r``, ``buf[3:6]`` = ``p_k - p_r`` for the pairs of rows
    ``r0:r1`` (pair ``t`` at column ``t - t0``)."""
    for r in range(r0, r1):
        p0 = P[r, 0]
        p1 = P[r, 1]
        p2 = P[r, 2]
        for t in range(vf_indptr[r], vf_indptr[r + np.uint64(1)]):
            j = corners[t, 0]
            k = corners[t, 1]
            c = t - t0
            buf[_UX, c] = P[j, 0] - p0
            buf[_UY, c] = P[j, 1] - p1
            buf[_UZ, c] = P[j, 2] - p2
            buf[_VX, c] = P[k, 0] - p0
            buf[_VY, c] = P[k, 1] - p1
            buf[_VZ, c] = P[k, 2] - p2


@serial_kernel(inline="always")
def _half_cotangents(n_pairs, buf):
    """Loop 2: ``buf[_WJ]``, ``buf[_WK]`` = the weights ``(w_rj, w_rk)`` of each pair by one
    division by ``|cross|``, and ``buf[_BAD]`` = 1 where the triangle needs the guarded
    formula (the operations of :func:`~meshsmooth.kernels.averaging.triangle_at`)."""
    ux, uy, uz = buf[_UX], buf[_UY], buf[_UZ]
    vx, vy, vz = buf[_VX], buf[_VY], buf[_VZ]
    wj_out, wk_out, bad = buf[_WJ], buf[_WK], buf[_BAD]
    for c in range(n_pairs):
        u0 = ux[c]
        u1 = uy[c]
        u2 = uz[c]
        v0 = vx[c]
        v1 = vy[c]
        v2 = vz[c]
        uu, vv, ww, cross, dot_j, dot_k = edge_products(u0, u1, u2, v0, v1, v2)
        inv = 1.0 / cross
        wj_out[c] = 0.5 * (dot_k * inv)
        wk_out[c] = 0.5 * (dot_j * inv)
        ok = (cross > 0) & (cross >= _COT_FLOOR * max(uu, vv, ww))
        bad[c] = 0.0 if ok else 1.0


@serial_kernel(inline="always")
def _sum_rows(r0, r1, t0, vf_indptr, corners, indptr, indices, movable, P, Y, lam, base,
              use_base, buf, out):
    """Loop 3: the rows ``r0:r1`` from the chunk's weights (degenerate pairs recomputed)."""
    for r in range(r0, r1):
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            was = 0.0
            for t in range(vf_indptr[r], vf_indptr[r + np.uint64(1)]):
                j = corners[t, 0]
                k = corners[t, 1]
                c = t - t0
                if buf[_BAD, c] != 0.0:
                    wj, wk = corner_weights(P, r, j, k)
                else:
                    wj = buf[_WJ, c]
                    wk = buf[_WK, c]
                s0 += wj * Y[j, 0] + wk * Y[k, 0]
                s1 += wj * Y[j, 1] + wk * Y[k, 1]
                s2 += wj * Y[j, 2] + wk * Y[k, 2]
                ws += wj + wk
                was += abs(wj) + abs(wk)
            if was > 0 and ws <= _ROW_SUM_FLOOR * was:
                # uniform fallback over the adjacency row
                s0, s1, s2 = _neighbour_sum(indices, indptr[r], indptr[r + np.uint64(1)], Y)
                ws = float(indptr[r + np.uint64(1)] - indptr[r])
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


@serial_kernel
def _cotangent_rows(start, stop, vf_indptr, corners, indptr, indices, movable, P, Y, lam,
                    base, use_base, out):
    """Rows ``start:stop`` in chunks of about :data:`CHUNK_PAIRS` pairs (whole rows)."""
    start = np.uint64(start)
    stop = np.uint64(stop)
    widest = np.int64(CHUNK_PAIRS)
    for r in range(start, stop):
        widest = max(widest, np.int64(vf_indptr[r + np.uint64(1)]) - np.int64(vf_indptr[r]))
    buf = np.empty((9, widest))
    r0 = start
    while r0 < stop:
        t0 = vf_indptr[r0]
        r1 = r0 + np.uint64(1)  # a chunk holds at least one row (widest >= its pairs)
        while r1 < stop and np.int64(vf_indptr[r1 + np.uint64(1)]) - np.int64(t0) <= widest:
            r1 += np.uint64(1)
        n_pairs = vf_indptr[r1] - t0
        _gather_edges(r0, r1, t0, vf_indptr, corners, P, buf)
        _half_cotangents(n_pairs, buf)
        _sum_rows(r0, r1, t0, vf_indptr, corners, indptr, indices, movable, P, Y, lam, base,
                  use_base, buf, out)
        r0 = r1


@kernel
def _cotangent_pass(vf_indptr, corners, indptr, indices, movable, P, Y, lam, base, use_base,
                    out):
    n = len(indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        _cotangent_rows(b * BLOCK, min(n, (b + 1) * BLOCK), vf_indptr, corners, indptr,
                        indices, movable, P, Y, lam, base, use_base, out)


def cotangent_pass(Y, topo, P, lam: float, base, use_base: bool, out) -> np.ndarray:
    """``base + lam * L(P) Y`` (``lam * L(P) Y`` without base) with cotangent weights at
    ``P``; internal numbering, called by :func:`~meshsmooth.kernels.averaging.laplacian_pass`
    inside a launch.

    Parameters
    ----------
    Y, P, base, out : (n, 3) float64 C-contiguous arrays
        ``out`` distinct from the others; ``base`` is read only where ``use_base``.
    topo : CompactTopology
    lam : float

    Returns
    -------
    (n, 3) float64 array
        ``out``.
    """
    vf_indptr, corners = topo.vertex_corners
    _cotangent_pass(vf_indptr, corners, topo.indptr, topo.indices, topo.movable, P, Y,
                    float(lam), base, use_base, out)
    return out
