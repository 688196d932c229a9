"""Kernels of the automatic stop (:mod:`meshsmooth.autostop`): its set-up and its D(t).

The stop steers runs of a few iterations, so its fixed cost must stay below theirs: its
set-up is one pass over the faces and one over the adjacency, and each D one pass over the
vertices:

* :func:`vertex_frame` — area-weighted unit vertex normals and vertex areas of the noisy
  mesh, one scatter of the face cross products over the corners, the faces split into
  :data:`FRAME_RUNS` fixed runs, each summed in face order into its own accumulators (one
  per thread), the runs then added in order (the same bits on any number of threads); the
  reference is ``meshsmooth.autostop._vertex_frame`` (``np.bincount`` in face order, equal
  to rounding). A parallel gather over each vertex's faces cost more CPU time (at 139k
  vertices 11 ms with the cross products stored per face, 17 ms recomputed per corner,
  against 8 ms for one serial scatter, the vertex-face lists not counted: 7.5 ms more where
  they are not built; on a sample, where most faces have one sampled corner, the gather is
  the cheaper, below);
* :func:`umbrella_pass` — in one pass over the vertex adjacency (CSR), the normal
  component ``(x_i - mean_{j ~ i} x_j) . n_i`` of the umbrella residual (each row summed in
  its order by the averaging passes' neighbour sum, as the sparse product ``A @ V`` does;
  the reference is ``meshsmooth.autostop._normal_residual``) and the mean length of the
  unique edges, each undirected edge taken once from the adjacency row of its smaller
  vertex (no edge list built; the reference is :attr:`meshsmooth.mesh.Mesh.mean_edge_length`);
  :func:`normal_residual` and :func:`mean_edge_length` are its two halves;
* :func:`stop_frame` — the set-up of the stop: the face pass of :func:`vertex_frame`, whose
  normalization is then done in :func:`umbrella_pass`'s pass (the same values, one pass
  fewer); :func:`weighted_normals` folds D's weights into the normals in one more;
* :func:`normal_rms` — ``sqrt(sum_i ((x_i - x0_i) . m_i)^2)``, the discrepancy D(t) with the
  weights folded into ``m``; the reference is a numpy ``einsum``;
* :func:`sampled_stop_frame` and :func:`sampled_normal_rms` — the same on a sample of rows
  (the stop of a large mesh, :data:`meshsmooth.autostop.SAMPLE_SIZE`), in one pass over the
  sampled vertices: each sums its own faces (:func:`~meshsmooth.kernels.incidence.faces_at`,
  found once and kept by the stop for the next run) in the runs and order of the pass over
  every face, then reads its neighbours, the same few rows of the positions; so the
  sample's normals, areas and residuals are those of :func:`stop_frame` at its rows, bit for
  bit. D then reads the sampled rows alone.

The reductions over the mesh sum blocks of :data:`~meshsmooth.kernels.jit.BLOCK` vertices,
then the blocks in order: results do not depend on the number of threads, and agree with
the numpy references to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .averaging import _neighbour_sum
from .bounds import box_rows, merge
from .incidence import FacesAt, faces_at
from .jit import BLOCK, kernel, launch, n_blocks, serial_kernel
from ..numerics.sums import block_sums
from .normals import _cross_at, store_unit

__all__ = ["vertex_frame", "umbrella_pass", "stop_frame", "weighted_normals",
           "normal_residual", "mean_edge_length", "normal_rms", "sampled_stop_frame",
           "sampled_normal_rms", "FRAME_RUNS"]


#: The faces of the frame pass are split into this many fixed runs, each summed in face order
#: into accumulators of its own, and the runs' sums are then added in run order: one run per
#: thread on two cores, the same bits on any number of threads.
FRAME_RUNS = 2


@kernel(contract=False)
def _scatter_frame(F, V, acc):
    """``acc[h, v, :3] += (p1 - p0) x (p2 - p0)`` and ``acc[h, v, 3] +=`` its length over
    the corners ``v`` of each face of run ``h``, in face order."""
    R = acc.shape[0]
    m = F.shape[0]
    for h in prange(R):
        for f in range(m * h // R, m * (h + 1) // R):
            a = F[f, 0]
            b = F[f, 1]
            c = F[f, 2]
            x, y, z, d = _face_terms(V, a, b, c)
            for k in (a, b, c):
                acc[h, k, 0] += x
                acc[h, k, 1] += y
                acc[h, k, 2] += z
                acc[h, k, 3] += d


@serial_kernel(contract=False, inline="always")
def _face_terms(V, a, b, c):
    """The cross product ``(p_b - p_a) x (p_c - p_a)`` of face ``(a, b, c)`` and its
    length: what the face adds at each of its corners."""
    x, y, z = _cross_at(V, a, b, c)
    return x, y, z, math.sqrt(x * x + y * y + z * z)


@serial_kernel(contract=False, inline="always")
def _finish_frame(acc, i, normals, areas):
    """``normals[i]``, the unit sum of the runs' cross products at ``i``, and ``areas[i]``,
    half the sum of their lengths (the runs added in order)."""
    x = y = z = d = 0.0
    for h in range(acc.shape[0]):
        x += acc[h, i, 0]
        y += acc[h, i, 1]
        z += acc[h, i, 2]
        d += acc[h, i, 3]
    store_unit(normals, i, x, y, z)
    areas[i] = 0.5 * d


@kernel(contract=False)
def _normalize_rows(acc, normals, areas):
    for v in prange(acc.shape[1]):
        _finish_frame(acc, v, normals, areas)


def _frame_sums(V, F) -> np.ndarray:
    """The face pass of the vertex frame: (FRAME_RUNS, n, 4) sums per run."""
    acc = np.zeros((FRAME_RUNS, len(V), 4))
    with launch(len(F)):
        _scatter_frame(F, V, acc)
    return acc


def vertex_frame(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted unit vertex normals and vertex areas, from one pass over the faces.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    normals : (n, 3) float64 array
        Zero at a vertex whose summed normal vanishes (an unreferenced vertex).
    areas : (n,) float64 array
        ``sum_{T ∋ i} A(T)``, the areas of the faces at each vertex (A(P) of eq. (4) of
        the paper, :func:`meshsmooth.geometry.vertex_areas`).
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    n = len(V)
    acc = _frame_sums(V, F)
    normals, areas = np.empty((n, 3)), np.empty(n)
    with launch(n):
        _normalize_rows(acc, normals, areas)
    return normals, areas


@serial_kernel(contract=False, inline="always")
def _umbrella_residual(indices, a, e, V, i, normals, k):
    """``(x_i - mean(x_j for j in indices[a:e])) . normals[k]`` (``x_i . normals[k]``
    without neighbours), the neighbours summed in their order."""
    s0, s1, s2 = _neighbour_sum(indices, a, e, V)
    d = float(max(e - a, 1))
    return ((V[i, 0] - s0 / d) * normals[k, 0] + (V[i, 1] - s1 / d) * normals[k, 1]
            + (V[i, 2] - s2 / d) * normals[k, 2])


@kernel(contract=False)
def _umbrella_blocks(indptr, indices, V, normals, acc, areas, block, out, sums):
    """By blocks of ``block`` vertices: ``out[i]``, the normal component of the umbrella
    residual at ``i`` (skipped when ``out`` is empty), and ``sums[b]``, the lengths of the
    edges ``(i, j > i)`` of block ``b``: one pass over the adjacency for both. Where
    ``areas`` is not empty, the vertex frame of :func:`vertex_frame` is finished first, in
    the same pass, from the face pass's sums ``acc`` (:func:`_finish_frame`)."""
    n = len(indptr) - 1
    residual = len(out) > 0
    frame = len(areas) > 0
    for b in prange(len(sums)):
        total = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            if frame:
                _finish_frame(acc, i, normals, areas)
            a = indptr[i]
            e = indptr[i + 1]
            if residual:
                out[i] = _umbrella_residual(indices, a, e, V, i, normals, i)
            for k in range(a, e):
                j = indices[k]
                if j > i:
                    d0 = V[i, 0] - V[j, 0]
                    d1 = V[i, 1] - V[j, 1]
                    d2 = V[i, 2] - V[j, 2]
                    total += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        sums[b] = total


def _umbrella(rings, V, normals, out, frame=None) -> float:
    """Run :func:`_umbrella_blocks`; ``frame``: ``(acc, areas)``, the face pass's sums to
    finish (``normals`` and ``areas`` are then written); returns the mean edge length."""
    indptr, indices = rings
    n = len(indptr) - 1
    acc, areas = frame or (np.empty((0, 0, 4)), np.empty(0))
    sums = np.empty(n_blocks(n))
    with launch(n):
        _umbrella_blocks(indptr, indices, V, normals, acc, areas, BLOCK, out, sums)
    k = len(indices) // 2
    return float(block_sums(sums[:, None])[0] / k) if k else float("nan")


def umbrella_pass(rings: tuple[np.ndarray, np.ndarray], V: np.ndarray,
                  normals: np.ndarray | None = None) -> tuple[np.ndarray | None, float]:
    """The normal component of the umbrella residual at every vertex and the mean length of
    the unique edges, in one pass over the adjacency.

    Parameters
    ----------
    rings : (indptr (n + 1,), indices) int arrays
        A symmetric vertex adjacency (:attr:`meshsmooth.topology.Topology.vertex_rings`).
    V : (n, 3) float array
    normals : (n, 3) float array, optional
        The vertex normals ``n_i`` of the residual; None: the mean edge length alone.

    Returns
    -------
    residual : (n,) float64 array or None
        ``(x_i - mean_{j ~ i} x_j) . n_i`` (``x_i . n_i`` where ``i`` has no neighbour);
        None without ``normals``.
    mean_edge_length : float
        NaN without edges (as the mean of an empty array).
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    if normals is None:
        return None, _umbrella(rings, V, np.empty((0, 3)), np.empty(0))
    out = np.empty(len(rings[0]) - 1)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    return out, _umbrella(rings, V, normals, out)


def stop_frame(rings: tuple[np.ndarray, np.ndarray], V: np.ndarray, F: np.ndarray):
    """:func:`vertex_frame` and :func:`umbrella_pass` at its normals, from one pass over the
    faces and one over the adjacency (the frame is finished in the second).

    Parameters
    ----------
    rings : (indptr (n + 1,), indices) int arrays
        The vertex adjacency of the faces ``F``.
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    normals : (n, 3) float64 array
    areas : (n,) float64 array
    residual : (n,) float64 array
    mean_edge_length : float
        As :func:`vertex_frame` and :func:`umbrella_pass` give them, bit for bit.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    n = len(V)
    normals, areas, out = np.empty((n, 3)), np.empty(n), np.empty(n)
    length = _umbrella(rings, V, normals, out, (_frame_sums(V, F), areas))
    return normals, areas, out, length


@kernel(contract=False)
def _scaled_rows(normals, w, total, out):
    for i in prange(len(w)):
        c = math.sqrt(w[i] / total) if total > 0 else math.sqrt(w[i])
        out[i, 0] = normals[i, 0] * c
        out[i, 1] = normals[i, 1] * c
        out[i, 2] = normals[i, 2] * c


def weighted_normals(normals: np.ndarray, w: np.ndarray, total: float) -> np.ndarray:
    """``normals * sqrt(w / total)`` (``sqrt(w)`` where ``total <= 0``) as a new (n, 3)
    array, in one pass: the weights of D folded into the normals.

    Parameters
    ----------
    normals : (n, 3) float array
    w : (n,) float array, non-negative
    total : float
    """
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    out = np.empty(normals.shape)
    with launch(len(w)):
        _scaled_rows(normals, w, float(total), out)
    return out


def normal_residual(rings: tuple[np.ndarray, np.ndarray], V: np.ndarray,
                    normals: np.ndarray) -> np.ndarray:
    """``(x_i - mean_{j ~ i} x_j) . n_i`` for every vertex, (n,) (:func:`umbrella_pass`)."""
    return umbrella_pass(rings, V, normals)[0]


def mean_edge_length(rings: tuple[np.ndarray, np.ndarray], V: np.ndarray) -> float:
    """Mean length of the unique edges of the adjacency ``rings`` (:func:`umbrella_pass`)."""
    return umbrella_pass(rings, V)[1]


@kernel(contract=False)
def _normal_square_blocks(X, X0, M, block, sums, parts):
    n = X.shape[0]
    for b in prange(len(sums)):
        start, stop = b * block, min(n, (b + 1) * block)
        total = 0.0
        for i in range(start, stop):
            s = ((X[i, 0] - X0[i, 0]) * M[i, 0] + (X[i, 1] - X0[i, 1]) * M[i, 1]
                 + (X[i, 2] - X0[i, 2]) * M[i, 2])
            total += s * s
        sums[b] = total
        if len(parts):  # the block's bounds, from the rows just read
            box_rows(X, start, stop, parts, b)


def normal_rms(X: np.ndarray, X0: np.ndarray, M: np.ndarray, *, bounds: bool = False):
    """``sqrt(sum_i ((x_i - x0_i) . m_i)^2)`` for (n, 3) arrays ``X``, ``X0``, ``M``.

    ``bounds``: also return the :class:`~meshsmooth.kernels.bounds.Box` of ``X``, taken in
    the same pass (for the divergence check of the run the discrepancy follows).
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    n = len(X)
    sums = np.empty(n_blocks(n))
    parts = np.empty((len(sums) if bounds else 0, 7))
    with launch(n):
        _normal_square_blocks(X, X0, M, BLOCK, sums, parts)
    rms = math.sqrt(block_sums(sums[:, None])[0])
    return (rms, merge(parts)) if bounds else rms


# -- a sample of the vertices -------------------------------------------------------------
@kernel(contract=False)
def _sampled_frame(cells, C, indptr, indices, V, rows, normals, areas, out, lengths, at):
    """At each sampled row ``k`` (vertex ``rows[k]``): its frame, summed over its faces
    ``C`` in the cells of a :class:`~meshsmooth.kernels.incidence.FacesAt` (each run from
    zero in face order, the runs then added in order: the sums of :func:`_scatter_frame`
    and :func:`_finish_frame`), the normal component of its umbrella residual, the summed
    lengths of its edges (as :func:`_umbrella_blocks` computes them at that vertex), and its
    position ``at[k]``. A vertex's faces and neighbours are the same few rows of ``V``: read
    from memory once."""
    R = (len(cells) - 1) // max(len(rows), 1)
    for k in prange(len(rows)):
        x = y = z = d = 0.0
        for h in range(R):
            rx = ry = rz = rd = 0.0
            for e in range(cells[k * R + h], cells[k * R + h + 1]):
                fx, fy, fz, fd = _face_terms(V, C[e, 0], C[e, 1], C[e, 2])
                rx += fx
                ry += fy
                rz += fz
                rd += fd
            x += rx
            y += ry
            z += rz
            d += rd
        store_unit(normals, k, x, y, z)
        areas[k] = 0.5 * d
        i = rows[k]
        at[k, 0] = V[i, 0]
        at[k, 1] = V[i, 1]
        at[k, 2] = V[i, 2]
        a = indptr[i]
        b = indptr[i + 1]
        out[k] = _umbrella_residual(indices, a, b, V, i, normals, k)
        total = 0.0
        for t in range(a, b):
            j = indices[t]
            d0 = V[i, 0] - V[j, 0]
            d1 = V[i, 1] - V[j, 1]
            d2 = V[i, 2] - V[j, 2]
            total += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        lengths[k] = total


def sampled_stop_frame(rings: tuple[np.ndarray, np.ndarray], V: np.ndarray, F: np.ndarray,
                       rows: np.ndarray, faces: FacesAt | None = None,
                       ends: int | None = None):
    """:func:`stop_frame` at the vertices ``rows`` alone.

    Parameters
    ----------
    rings : (indptr (n + 1,), indices) int arrays
        The vertex adjacency of the faces ``F``.
    V : (n, 3) float array
    F : (m, 3) int array
    rows : (s,) int array
        Distinct vertex indices.
    faces : FacesAt, optional
        ``faces_at(F, len(V), rows, FRAME_RUNS)``
        (:func:`~meshsmooth.kernels.incidence.faces_at`, which
        :func:`meshsmooth.autostop.stop_sample` keeps); found here where not given.
    ends : int, optional
        The adjacency entries of ``rows`` (the sum of their degrees), if known.

    Returns
    -------
    normals : (s, 3) float64 array
    areas : (s,) float64 array
    residual : (s,) float64 array
        Those of :func:`stop_frame` at ``rows``, bit for bit: each vertex sums its faces in
        the runs and the order of the pass over every face.
    mean_edge_length : float
        The mean length of the edges at the sampled vertices (each edge once per sampled
        end): an estimate of the mean length of all edges; NaN where they have none.
    positions : (s, 3) float64 array
        ``V[rows]``, read in the same pass.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    if faces is None:
        faces = faces_at(F, len(V), rows, FRAME_RUNS)
    elif len(faces.cells) != len(rows) * FRAME_RUNS + 1:
        raise ValueError(f"faces must be faces_at(F, n, rows, {FRAME_RUNS}) of these "
                         f"{len(rows)} rows (runs of the face pass), got "
                         f"{len(faces.cells) - 1} cells")
    s = len(rows)
    normals, areas, out, lengths = np.empty((s, 3)), np.empty(s), np.empty(s), np.empty(s)
    at = np.empty((s, 3))
    indptr, indices = rings
    if ends is None:
        ends = int((indptr[rows + 1] - indptr[rows]).sum())
    with launch(ends + len(faces.corners)):  # gathered from anywhere: the rows' neighbours
        _sampled_frame(faces.cells, faces.corners, indptr, indices, V, rows, normals, areas,
                       out, lengths, at)
    length = float(np.sum(lengths) / ends) if ends else float("nan")
    return normals, areas, out, length, at


@kernel(contract=False)
def _sampled_square_blocks(X, rows, X0, M, block, sums):
    s = len(rows)
    for b in prange(len(sums)):
        total = 0.0
        for k in range(b * block, min(s, (b + 1) * block)):
            i = rows[k]
            d = ((X[i, 0] - X0[k, 0]) * M[k, 0] + (X[i, 1] - X0[k, 1]) * M[k, 1]
                 + (X[i, 2] - X0[k, 2]) * M[k, 2])
            total += d * d
        sums[b] = total


def sampled_normal_rms(X: np.ndarray, rows: np.ndarray, X0: np.ndarray, M: np.ndarray) -> float:
    """``sqrt(sum_k ((x_{rows[k]} - x0_k) . m_k)^2)``: :func:`normal_rms` over the rows
    ``rows`` (s,) of ``X`` (n, 3), against their start positions ``X0`` and weighted
    normals ``M`` (s, 3)."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    sums = np.empty(n_blocks(len(rows)))
    with launch(len(rows)):
        _sampled_square_blocks(X, rows, X0, M, BLOCK, sums)
    return math.sqrt(block_sums(sums[:, None])[0])
