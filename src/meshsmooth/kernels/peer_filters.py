"""Kernels of the filters the peer libraries ship: HC Laplacian, simple averaging, the
scale-dependent umbrella, mutable diffusion, and the volume of a mesh.

All work in the internal numbering of a :class:`~meshsmooth.kernels.connectivity.
CompactTopology` and follow the conventions of :mod:`meshsmooth.kernels.averaging`: rows of
fixed and unreferenced vertices are copied bit for bit, every output row is written by one
loop iteration summing its neighbours in their original order, and whole-mesh sums run over
fixed blocks (results do not depend on the thread count).

* :func:`hc_iteration` — Vollmer, Mencl and Müller's HC step (uniform average ``p``, the
  differences ``b = p - (alpha o + (1 - alpha) q)``, then ``p - (beta b + (1 - beta) avg b)``;
  with ``meshlab=True`` the neighbours' mean difference is added, as MeshLab does);
* :func:`simple_step` — ``(x_i + sum_j x_j) / (1 + n_i)`` (Open3D ``filter_smooth_simple``);
* :func:`scale_dependent_step` — ``x_i + D sum_j (x_j - x_i)/|e_ij| / sum_j |e_ij|``, each
  edge counted once per face it borders (MeshLab's Fujiwara / Desbrun scale-dependent
  umbrella);
* :func:`mutable_diffusion_step` — the Laplacian step with per-vertex speeds of
  Barroqueiro et al. (trimesh ``filter_mut_dif_laplacian``);
* :func:`volume_moments` — the signed volume of the cones from a point ``r`` over the faces,
  and their first moment (the centre of mass of a closed mesh).

References
----------
J. Vollmer, R. Mencl and H. Müller, "Improved Laplacian smoothing of noisy surface meshes",
Computer Graphics Forum 18(3), 1999.
M. Desbrun, M. Meyer, P. Schröder and A. H. Barr, "Implicit fairing of irregular meshes
using diffusion and curvature flow", SIGGRAPH 1999 (the scale-dependent umbrella).
B. Barroqueiro, A. Andrade-Campos, J. Dias-de-Oliveira and R. Valente, "Bridging between
topology optimization and additive manufacturing via Laplacian smoothing", J. Mech. Des.
143(9), 2021.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .averaging import _distance, _row_sum, _store_row
from .connectivity import CompactTopology
from .jit import BLOCK, kernel, launch, n_blocks, serial_kernel

__all__ = [
    "hc_iteration",
    "simple_step",
    "scale_dependent_step",
    "mutable_diffusion_step",
    "volume_moments",
    "scale_rows",
    "add_along",
    "simple_inverse_count",
    "edge_face_counts",
]


# -- HC Laplacian -------------------------------------------------------------------------
# The HC passes follow the uniform passes of :mod:`~meshsmooth.kernels.averaging`: a parallel
# loop over blocks of rows, each handed to a serial function with an unsigned row index.
@serial_kernel
def _hc_first_rows(start, stop, indptr, indices, inverse_degree, X, O, alpha, p, b):
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        x0 = X[r, 0]
        x1 = X[r, 1]
        x2 = X[r, 2]
        d0 = d1 = d2 = 0.0
        if w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, X)
            x0 = s0 * w
            x1 = s1 * w
            x2 = s2 * w
            d0 = x0 - (alpha * O[r, 0] + (1.0 - alpha) * X[r, 0])
            d1 = x1 - (alpha * O[r, 1] + (1.0 - alpha) * X[r, 1])
            d2 = x2 - (alpha * O[r, 2] + (1.0 - alpha) * X[r, 2])
        _store_row(p, r, x0, x1, x2)
        _store_row(b, r, d0, d1, d2)


@serial_kernel
def _hc_second_rows(start, stop, indptr, indices, inverse_degree, p, b, beta, sign, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_degree[r]
        if w > 0:
            m0, m1, m2 = _row_sum(indptr, indices, r, b)
            g = sign * (1.0 - beta) * w
            _store_row(out, r, p[r, 0] - beta * b[r, 0] + g * m0,
                       p[r, 1] - beta * b[r, 1] + g * m1, p[r, 2] - beta * b[r, 2] + g * m2)
        else:
            _store_row(out, r, p[r, 0], p[r, 1], p[r, 2])


@kernel
def _hc_first(indptr, indices, inverse_degree, X, O, alpha, p, b):
    """``p = avg(X)`` and ``b = p - (alpha O + (1 - alpha) X)`` at movable rows; ``p = X``,
    ``b = 0`` elsewhere."""
    n = len(indptr) - 1
    for k in prange((n + BLOCK - 1) // BLOCK):
        _hc_first_rows(k * BLOCK, min(n, (k + 1) * BLOCK), indptr, indices, inverse_degree,
                       X, O, alpha, p, b)


@kernel
def _hc_second(indptr, indices, inverse_degree, p, b, beta, sign, out):
    """``out = p - beta b + sign (1 - beta) avg(b)`` at movable rows (``sign = -1``: the
    article), ``p`` elsewhere; ``out`` may be ``p``."""
    n = len(indptr) - 1
    for k in prange((n + BLOCK - 1) // BLOCK):
        _hc_second_rows(k * BLOCK, min(n, (k + 1) * BLOCK), indptr, indices, inverse_degree,
                        p, b, beta, sign, out)


def hc_iteration(X, O, topo: CompactTopology, alpha: float, beta: float, *,
                 meshlab: bool = False, work=None, out=None) -> np.ndarray:
    """One HC iteration from positions ``X`` with original positions ``O`` (both (n, 3),
    internal numbering).

    ``work`` and ``out`` are (n, 3) buffers distinct from each other, from ``X`` and ``O``.
    Fixed rows keep ``X``; their difference ``b`` is zero.
    """
    if out is None:
        out = np.empty_like(X)
    if work is None:
        work = np.empty_like(X)
    with launch(topo.n_vertices):
        _hc_first(topo.indptr, topo.indices, topo.inverse_degree, X, O, float(alpha), out,
                  work)
        _hc_second(topo.indptr, topo.indices, topo.inverse_degree, out, work, float(beta),
                   1.0 if meshlab else -1.0, out)
    return out


# -- simple averaging ---------------------------------------------------------------------
@serial_kernel
def _simple_rows(start, stop, indptr, indices, inverse_count, X, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        w = inverse_count[r]
        if w > 0:
            s0, s1, s2 = _row_sum(indptr, indices, r, X)
            _store_row(out, r, (X[r, 0] + s0) * w, (X[r, 1] + s1) * w, (X[r, 2] + s2) * w)
        else:
            _store_row(out, r, X[r, 0], X[r, 1], X[r, 2])


@kernel
def _simple_pass(indptr, indices, inverse_count, X, out):
    n = len(indptr) - 1
    for k in prange((n + BLOCK - 1) // BLOCK):
        _simple_rows(k * BLOCK, min(n, (k + 1) * BLOCK), indptr, indices, inverse_count, X,
                     out)


def simple_inverse_count(topo: CompactTopology) -> np.ndarray:
    """(n,) ``1 / (1 + degree)`` of the movable vertices, 0 for the others."""
    degree = np.diff(topo.indptr.astype(np.int64))
    out = np.zeros(topo.n_vertices)
    moving = (topo.movable > 0) & (degree > 0)
    out[moving] = 1.0 / (1.0 + degree[moving])
    return out


def simple_step(X, topo: CompactTopology, inverse_count, *, out=None) -> np.ndarray:
    """``(x_i + sum_j x_j) / (1 + n_i)`` at the rows where ``inverse_count`` (from
    :func:`simple_inverse_count`) is positive, ``x_i`` elsewhere; internal numbering."""
    if out is None:
        out = np.empty_like(X)
    with launch(topo.n_vertices):
        _simple_pass(topo.indptr, topo.indices, inverse_count, X, out)
    return out


# -- scale-dependent umbrella -------------------------------------------------------------
@serial_kernel(inline="always")
def _unit_edge(X, r, j, floor):
    """``(x_j - x_r) / max(|x_j - x_r|, floor)`` and ``|x_j - x_r|``."""
    d = _distance(X, r, j)
    inv = 1.0 / max(d, floor)
    return (X[j, 0] - X[r, 0]) * inv, (X[j, 1] - X[r, 1]) * inv, (X[j, 2] - X[r, 2]) * inv, d


@serial_kernel
def _scale_dependent_rows(start, stop, indptr, indices, counts, movable, X, D, floor, out):
    for r in range(np.uint64(start), np.uint64(stop)):
        s0 = s1 = s2 = length = 0.0
        if movable[r]:
            for k in range(indptr[r], indptr[r + np.uint64(1)]):
                c = float(counts[k])
                u0, u1, u2, d = _unit_edge(X, r, indices[k], floor)
                s0 += c * u0
                s1 += c * u1
                s2 += c * u2
                length += c * d
        if length > 0:
            g = D / length
            _store_row(out, r, X[r, 0] + g * s0, X[r, 1] + g * s1, X[r, 2] + g * s2)
        else:
            _store_row(out, r, X[r, 0], X[r, 1], X[r, 2])


@kernel
def _scale_dependent_pass(indptr, indices, counts, movable, X, D, floor, out):
    n = len(indptr) - 1
    for k in prange((n + BLOCK - 1) // BLOCK):
        _scale_dependent_rows(k * BLOCK, min(n, (k + 1) * BLOCK), indptr, indices, counts,
                              movable, X, D, floor, out)


def edge_face_counts(topo: CompactTopology) -> np.ndarray:
    """Per entry of the internal adjacency, the number of faces sharing its edge (uint8,
    saturated at 255)."""
    topology = topo.topology
    counts = topology.edge_face_counts[topology.adjacency_edge_index]
    A = topology.vertex_adjacency
    start = A.indptr[topo.order].astype(np.int64)
    length = np.diff(A.indptr)[topo.order].astype(np.int64)
    offsets = np.repeat(start - np.concatenate([[0], np.cumsum(length)[:-1]]), length)
    gather = np.arange(len(counts), dtype=np.int64) + offsets
    return np.minimum(counts[gather], 255).astype(np.uint8)


def scale_dependent_step(X, topo: CompactTopology, counts, D: float, floor: float, *,
                         out=None) -> np.ndarray:
    """One scale-dependent umbrella step at the movable rows, internal numbering:

        x_i + D * sum_j c_ij u_ij / sum_j c_ij |e_ij|

    ``c_ij`` the number of faces sharing the edge (``counts``, from
    :func:`edge_face_counts`: an edge counts once per face it borders, as a sum over the
    faces at ``i`` would), ``u_ij = (x_j - x_i) / max(|e_ij|, floor)``; a row whose edges
    all have zero length keeps ``x_i``.
    """
    if out is None:
        out = np.empty_like(X)
    with launch(topo.n_vertices):
        _scale_dependent_pass(topo.indptr, topo.indices, counts, topo.movable, X, float(D),
                              float(floor), out)
    return out


# -- mutable diffusion --------------------------------------------------------------------
@kernel
def _diffusion_rates(indptr, indices, inverse_degree, X, N, floor, Q, rate, block, partial):
    """``Q = avg(X)`` and ``rate = 1 / max(floor, |N . (X - Q)|)`` at movable rows (``rate``
    0 elsewhere); ``partial[b]`` the sum of ``rate`` over block ``b``."""
    n = len(indptr) - 1
    for bk in prange(len(partial)):
        acc = 0.0
        for r in range(bk * block, min(n, (bk + 1) * block)):
            w = inverse_degree[r]
            if w > 0:
                s0, s1, s2 = _row_sum(indptr, indices, np.uint64(r), X)
                q0 = s0 * w
                q1 = s1 * w
                q2 = s2 * w
                Q[r, 0] = q0
                Q[r, 1] = q1
                Q[r, 2] = q2
                a = abs(N[r, 0] * (X[r, 0] - q0) + N[r, 1] * (X[r, 1] - q1)
                        + N[r, 2] * (X[r, 2] - q2))
                v = 1.0 / max(floor, a)
                rate[r] = v
                acc += v
            else:
                rate[r] = 0.0
        partial[bk] = acc


@kernel
def _diffusion_update(inverse_degree, X, Q, rate, lam, scale, out):
    """``out = X + lam_i (Q - X)``, ``lam_i = max(0.2 lam, min(1, lam rate_i * scale))``."""
    for r in prange(len(inverse_degree)):
        if inverse_degree[r] > 0:
            li = max(0.2 * lam, min(1.0, lam * rate[r] * scale))
            out[r, 0] = X[r, 0] + li * (Q[r, 0] - X[r, 0])
            out[r, 1] = X[r, 1] + li * (Q[r, 1] - X[r, 1])
            out[r, 2] = X[r, 2] + li * (Q[r, 2] - X[r, 2])
        else:
            out[r, 0] = X[r, 0]
            out[r, 1] = X[r, 1]
            out[r, 2] = X[r, 2]


def mutable_diffusion_step(X, topo: CompactTopology, N, lam: float, floor: float, *,
                           work=None, out=None) -> np.ndarray:
    """One mutable-diffusion step (no volume constraint), internal numbering.

    ``q = avg(x)``; ``a_i = 1 / max(floor, |n_i . (x_i - q_i)|)`` with the vertex normals
    ``N`` (n, 3); ``lam_i = max(0.2 lam, min(1, lam a_i / mean a))``, the mean over the
    movable vertices; ``x_i + lam_i (q_i - x_i)``. ``work`` ((n, 3), distinct from ``X`` and
    ``out``) receives ``q``.
    """
    if out is None:
        out = np.empty_like(X)
    if work is None:
        work = np.empty_like(X)
    rate = np.empty(topo.n_vertices)
    partial = np.empty(n_blocks(topo.n_vertices))
    count = int(np.count_nonzero(topo.inverse_degree > 0))
    with launch(topo.n_vertices):
        _diffusion_rates(topo.indptr, topo.indices, topo.inverse_degree, X, N, float(floor),
                         work, rate, BLOCK, partial)
        total = sum(partial.tolist())  # the blocks in order
        scale = count / total if total > 0 else 0.0
        _diffusion_update(topo.inverse_degree, X, work, rate, float(lam), scale, out)
    return out


# -- volume -------------------------------------------------------------------------------
@kernel
def _volume_blocks(faces, X, r0, r1, r2, block, out):
    """Per block of faces: 6 x the cone volume from ``r`` and 24 x its first moment about
    ``r`` (columns 0 and 1..3 of ``out``)."""
    m = len(faces)
    for bk in prange(out.shape[0]):
        v = m0 = m1 = m2 = 0.0
        for f in range(bk * block, min(m, (bk + 1) * block)):
            a = faces[f, 0]
            b = faces[f, 1]
            c = faces[f, 2]
            a0 = X[a, 0] - r0
            a1 = X[a, 1] - r1
            a2 = X[a, 2] - r2
            b0 = X[b, 0] - r0
            b1 = X[b, 1] - r1
            b2 = X[b, 2] - r2
            c0 = X[c, 0] - r0
            c1 = X[c, 1] - r1
            c2 = X[c, 2] - r2
            det = (a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2)
                   + a2 * (b0 * c1 - b1 * c0))
            v += det
            m0 += det * (a0 + b0 + c0)
            m1 += det * (a1 + b1 + c1)
            m2 += det * (a2 + b2 + c2)
        out[bk, 0] = v
        out[bk, 1] = m0
        out[bk, 2] = m1
        out[bk, 3] = m2


def volume_moments(X, faces, r) -> tuple[float, np.ndarray]:
    """Signed volume of the cones from the point ``r`` (3,) over the faces ``(m, 3)`` at
    positions ``X`` (n, 3), and the centroid of that solid (``r`` when the volume is 0).

    For a closed, consistently oriented mesh the volume does not depend on ``r`` and the
    centroid is the centre of mass of the enclosed solid. Sums run over fixed blocks of
    faces, then over the blocks in order.
    """
    r = np.asarray(r, dtype=np.float64)
    parts = np.empty((n_blocks(len(faces)), 4))
    with launch(len(faces)):
        _volume_blocks(faces, X, r[0], r[1], r[2], BLOCK, parts)
    total = np.zeros(4)
    for row in parts:  # in block order
        total += row
    volume = total[0] / 6.0
    if total[0] == 0:
        return 0.0, r.copy()
    return float(volume), r + total[1:] / (4.0 * total[0])


@kernel
def _scale_rows(movable, X, c0, c1, c2, s):
    for r in prange(len(movable)):
        if movable[r]:
            X[r, 0] = c0 + s * (X[r, 0] - c0)
            X[r, 1] = c1 + s * (X[r, 1] - c1)
            X[r, 2] = c2 + s * (X[r, 2] - c2)


def scale_rows(X, movable, centre, s: float) -> np.ndarray:
    """``X[i] <- c + s (X[i] - c)`` in place at the rows where ``movable`` (uint8) is set."""
    with launch(len(movable)):
        _scale_rows(movable, X, float(centre[0]), float(centre[1]), float(centre[2]),
                    float(s))
    return X


@kernel
def _add_along(movable, X, N, t):
    for r in prange(len(movable)):
        if movable[r]:
            X[r, 0] += t * N[r, 0]
            X[r, 1] += t * N[r, 1]
            X[r, 2] += t * N[r, 2]


def add_along(X, movable, N, t: float) -> np.ndarray:
    """``X[i] <- X[i] + t N[i]`` in place at the rows where ``movable`` (uint8) is set."""
    with launch(len(movable)):
        _add_along(movable, X, N, float(t))
    return X
