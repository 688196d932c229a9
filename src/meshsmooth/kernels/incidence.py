"""Mesh connectivity built by counting sorts over the vertices, in linear time.

:class:`~meshsmooth.topology.Topology` gets its edges, vertex adjacency and vertex and face
rings from here. Every structure is the one a sort of packed integer keys would give (the
edges in lexicographic order, each adjacency row and each ring by increasing index), but it is
built by bucketing the items by vertex (a counting sort: one pass to count, a prefix sum, one
pass to scatter, stable) and then sorting each bucket, whose length is a vertex degree, by
insertion (the vertex rings of a vertex of degree six by a sorting network). On the
556k-vertex bunny this takes about a tenth of the time of ``np.unique`` on the 3.3M edge
keys, and much less memory.

Functions
---------
:func:`edge_structure` — unique edges, the edge of each half-edge, the faces per edge, and the
vertex adjacency in CSR form with the edge of each entry;
:func:`vertex_rings` — the vertex adjacency and the boundary vertices alone, in 32-bit arrays
(all a vertex filter needs: no edge numbering);
:func:`vertex_face_csr` — the faces at each vertex;
:func:`face_ring_csr` — the faces sharing a vertex with each face;
:func:`faces_at` — the faces at each of some vertices, in runs of consecutive faces;
:func:`referenced_vertices` — the vertices that are a corner of some face;
:func:`chunk_slots` and :func:`chunk_starts` — the slots and the prefix sum of a counting
sort done in chunks of faces, one per thread (stable: the chunks in order).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import prange

from .jit import kernel, launch, serial_kernel

__all__ = ["edge_structure", "vertex_rings", "vertex_face_csr", "face_ring_csr", "faces_at",
           "referenced_vertices",
           "FacesAt", "chunk_slots", "chunk_starts", "MAX_HALFEDGES"]


@serial_kernel
def _bucket_halfedges(F, n):
    """Half-edges bucketed by their smaller vertex (stable): row pointers, and per item the
    larger vertex and the half-edge id packed as ``hi << 32 | id``."""
    m = F.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    for f in range(m):
        a = F[f, 0]
        b = F[f, 1]
        c = F[f, 2]
        start[min(a, b) + 1] += 1
        start[min(b, c) + 1] += 1
        start[min(c, a) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    pos = start[:-1].copy()
    key = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        h = 3 * f
        for c in range(3):
            a = F[f, c]
            b = F[f, c + 1 if c < 2 else 0]
            lo = min(a, b)
            p = pos[lo]
            key[p] = (max(a, b) << 32) | (h + c)
            pos[lo] = p + 1
    return start, key


@serial_kernel(inline="always")
def _insertion_sort(x, a, b, step):
    """Sort ``x[a], x[a + step], ...`` below ``b`` in place (stable; fast for the few items
    of a vertex's bucket), leaving the items between alone."""
    for i in range(a + step, b, step):
        y = x[i]
        j = i - step
        while j >= a and x[j] > y:
            x[j + step] = x[j]
            j -= step
        x[j + step] = y


@kernel
def _sort_buckets(start, key, n_unique):
    """Sort each bucket by larger vertex, then half-edge id (insertion sort: buckets hold a
    vertex degree's worth of items); count the distinct edges of each bucket."""
    for v in prange(len(start) - 1):
        a = start[v]
        b = start[v + 1]
        _insertion_sort(key, a, b, 1)
        count = 0
        for i in range(a, b):
            if i == a or (key[i] >> 32) != (key[i - 1] >> 32):
                count += 1
        n_unique[v] = count


@kernel
def _number_edges(start, key, first_edge, edges, counts, he_edge):
    """Edge ids of every bucket item; the edges (lo, hi) and their half-edge counts."""
    low = (1 << 32) - 1
    for v in prange(len(start) - 1):
        e = first_edge[v] - 1
        for i in range(start[v], start[v + 1]):
            hi = key[i] >> 32
            if i == start[v] or hi != (key[i - 1] >> 32):
                e += 1
                edges[e, 0] = v
                edges[e, 1] = hi
                counts[e] = 0
            counts[e] += 1
            he_edge[key[i] & low] = e


@serial_kernel
def _adjacency(edges, first_edge, n, indptr, indices, entry_edge):
    """Vertex adjacency rows (sorted): the smaller neighbours (edges ending at the vertex, in
    edge order, hence by increasing vertex), then the larger ones (edges starting there)."""
    k = edges.shape[0]
    fill = np.zeros(n, dtype=np.int64)
    for e in range(k):
        fill[edges[e, 1]] += 1
    indptr[0] = 0
    for v in range(n):
        lower = fill[v]
        fill[v] = indptr[v]
        indptr[v + 1] = indptr[v] + lower + (first_edge[v + 1] - first_edge[v])
    for e in range(k):
        a = edges[e, 0]
        b = edges[e, 1]
        p = fill[b]
        indices[p] = a
        entry_edge[p] = e
        fill[b] = p + 1
        q = indptr[a + 1] - (first_edge[a + 1] - e)
        indices[q] = b
        entry_edge[q] = e


#: The kernels pack a vertex and a half-edge id in one int64 and index the adjacency with
#: int32 (as scipy.sparse does): meshes must have fewer half-edges than this.
MAX_HALFEDGES = 2**31 - 1


def edge_structure(faces: np.ndarray, n_vertices: int):
    """Unique edges and the vertex adjacency of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int64 array
        Vertex indices in ``[0, n_vertices)``.
    n_vertices : int

    Returns
    -------
    edges : (k, 2) int64 array
        Unique undirected edges ``(i, j)``, ``i < j``, in lexicographic order.
    halfedge_edge : (3m,) int64 array
        Edge of half-edge ``3 f + c`` (corner ``c`` to ``c + 1`` of face ``f``).
    counts : (k,) int64 array
        Half-edges (faces) on each edge.
    indptr : (n + 1,) int32 array
    indices : (2k,) int32 array
        Vertex adjacency in CSR form, each row by increasing neighbour.
    entry_edge : (2k,) int64 array
        Edge of each adjacency entry.
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    n = int(n_vertices)
    if 3 * len(F) > MAX_HALFEDGES or n > MAX_HALFEDGES:
        raise ValueError(f"mesh too large for the connectivity kernels ({len(F)} faces)")
    with launch(n):
        start, key = _bucket_halfedges(F, n)
        n_unique = np.empty(n, dtype=np.int64)
        _sort_buckets(start, key, n_unique)
        first_edge = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(n_unique, out=first_edge[1:])
        k = int(first_edge[-1])
        edges = np.empty((k, 2), dtype=np.int64)
        counts = np.empty(k, dtype=np.int64)
        he_edge = np.empty(3 * len(F), dtype=np.int64)
        _number_edges(start, key, first_edge, edges, counts, he_edge)
        del start, key
        indptr = np.empty(n + 1, dtype=np.int32)
        indices = np.empty(2 * k, dtype=np.int32)
        entry_edge = np.empty(2 * k, dtype=np.int64)
        _adjacency(edges, first_edge, n, indptr, indices, entry_edge)
    return edges, he_edge, counts, indptr, indices, entry_edge


@kernel
def _count_corners(F, counts, items):
    """``counts[t, v + 1]``: ``items`` times the corners at vertex ``v`` among the faces of
    chunk ``t`` (the chunks split the faces into ``len(counts)`` consecutive runs)."""
    P = counts.shape[0]
    m = F.shape[0]
    for t in prange(P):
        for f in range(m * t // P, m * (t + 1) // P):
            counts[t, F[f, 0] + 1] += items
            counts[t, F[f, 1] + 1] += items
            counts[t, F[f, 2] + 1] += items


@serial_kernel
def chunk_starts(counts, start):
    """The prefix sum of a counting sort done in chunks.

    Parameters
    ----------
    counts : (P, n + 1) int array
        ``counts[t, v + 1]``: the items of chunk ``t`` in bucket ``v`` (column 0 unused);
        overwritten with the first slot of chunk ``t`` in bucket ``v`` (the chunks in order
        within each bucket: the sort is stable).
    start : (n + 1,) int array
        Receives the bucket pointers.
    """
    P = counts.shape[0]
    n = counts.shape[1] - 1
    start[0] = 0
    acc = 0
    for v in range(n):
        for t in range(P):
            c = counts[t, v + 1]
            counts[t, v + 1] = acc
            acc += c
        start[v + 1] = acc


def chunk_slots(m: int, n: int, items: int) -> np.ndarray:
    """Zeroed slot counters of a counting sort of ``m`` faces into ``n`` buckets in chunks,
    ``(P, n + 1)``: one chunk per thread of the launch, at most ``8 m / (n + 1)`` of them
    (each chunk has a row of ``n + 1`` counters to zero and sum: on a machine of many cores
    a chunk of fewer than ``n / 8`` faces would spend more on its row than on its faces);
    int32 where ``items`` (the largest slot) fits."""
    P = max(1, min(numba.get_num_threads(), 8 * m // (n + 1)))
    return np.zeros((P, n + 1), dtype=np.int32 if items < 2**31 else np.int64)


@kernel
def _scatter_corners(F, pos, items):
    """For every corner, the other two vertices of its face into its vertex's bucket, from
    the slots ``pos[t, v + 1]`` of chunk ``t``."""
    P = pos.shape[0]
    m = F.shape[0]
    for t in prange(P):
        for f in range(m * t // P, m * (t + 1) // P):
            a = F[f, 0]
            b = F[f, 1]
            c = F[f, 2]
            p = pos[t, a + 1]
            items[p] = b
            items[p + 1] = c
            pos[t, a + 1] = p + 2
            p = pos[t, b + 1]
            items[p] = c
            items[p + 1] = a
            pos[t, b + 1] = p + 2
            p = pos[t, c + 1]
            items[p] = a
            items[p + 1] = b
            pos[t, c + 1] = p + 2


@serial_kernel(inline="always")
def _sort_six_every_other(x, a):
    """Sort ``x[a], x[a + 2], ..., x[a + 10]`` by a sorting network of 12 comparators
    (branch-free: a vertex of degree six, the common one, costs no mispredicted branch)."""
    v0, v1, v2, v3, v4, v5 = x[a], x[a + 2], x[a + 4], x[a + 6], x[a + 8], x[a + 10]
    v0, v5 = min(v0, v5), max(v0, v5)
    v1, v3 = min(v1, v3), max(v1, v3)
    v2, v4 = min(v2, v4), max(v2, v4)
    v1, v2 = min(v1, v2), max(v1, v2)
    v3, v4 = min(v3, v4), max(v3, v4)
    v0, v3 = min(v0, v3), max(v0, v3)
    v2, v5 = min(v2, v5), max(v2, v5)
    v0, v1 = min(v0, v1), max(v0, v1)
    v2, v3 = min(v2, v3), max(v2, v3)
    v4, v5 = min(v4, v5), max(v4, v5)
    v1, v2 = min(v1, v2), max(v1, v2)
    v3, v4 = min(v3, v4), max(v3, v4)
    x[a], x[a + 2], x[a + 4], x[a + 6], x[a + 8], x[a + 10] = v0, v1, v2, v3, v4, v5


@kernel
def _unique_buckets(start, items, degree, boundary):
    """Sort each bucket and keep its distinct vertices at its front; ``degree`` their
    count, ``boundary`` whether one of them occurs once (an edge with one face).

    A bucket holds a pair per corner: the vertex after it in its face, then the one before.
    Around an interior vertex of an oriented manifold the vertices after are its
    neighbours, each once, and so are the vertices before: the two halves are sorted apart
    (a sorting network for six) and, when they are equal and hold no repeat, the first is
    the row. Any other bucket is sorted whole (insertion sort) and made unique."""
    for v in prange(len(start) - 1):
        a = start[v]
        b = start[v + 1]
        if b - a == 12:
            _sort_six_every_other(items, a)
            _sort_six_every_other(items, a + 1)
        else:
            _insertion_sort(items, a, b, 2)
            _insertion_sort(items, a + 1, b, 2)
        regular = True
        last = -1
        for i in range(a, b, 2):
            x = items[i]
            if x != items[i + 1] or x == last:
                regular = False
                break
            last = x
        if regular:
            h = (b - a) >> 1
            for i in range(1, h):
                items[a + i] = items[a + 2 * i]
            degree[v] = h
            boundary[v] = False
            continue
        _insertion_sort(items, a, b, 1)
        w = a
        alone = False
        i = a
        while i < b:
            x = items[i]
            k = i + 1
            while k < b and items[k] == x:
                k += 1
            if k - i == 1:
                alone = True
            items[w] = x
            w += 1
            i = k
        degree[v] = w - a
        boundary[v] = alone


@kernel
def _compact_buckets(start, items, indptr, indices):
    for v in prange(len(start) - 1):
        a = start[v]
        o = indptr[v]
        for k in range(indptr[v + 1] - o):
            indices[o + k] = items[a + k]


def vertex_rings(faces: np.ndarray, n_vertices: int):
    """The vertex adjacency and the boundary vertices, without numbering the edges.

    Every corner contributes the other two vertices of its face to its vertex's bucket (a
    counting sort by vertex); each bucket, sorted and made unique, is the vertex's row of
    the adjacency, and a neighbour met once marks an edge with a single face. The result
    equals the adjacency and :attr:`~meshsmooth.topology.Topology.boundary_vertices` derived
    from :func:`edge_structure` (``test_incidence.py`` checks both), at about half its cost
    and memory: what a vertex filter needs before its first iteration.

    Parameters
    ----------
    faces : (m, 3) int64 array
        Vertex indices in ``[0, n_vertices)``, no face repeating a vertex.
    n_vertices : int

    Returns
    -------
    indptr : (n + 1,) int32 array
    indices : (2k,) int32 array
        Row ``v`` lists the neighbours of ``v`` by increasing index (``k`` unique edges).
    boundary : (n,) bool array
        The vertices on an edge with exactly one incident face.
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    n = int(n_vertices)
    if 6 * len(F) > MAX_HALFEDGES or n > MAX_HALFEDGES:
        raise ValueError(f"mesh too large for the connectivity kernels ({len(F)} faces)")
    start = np.empty(n + 1, dtype=np.int32)
    items = np.empty(6 * len(F), dtype=np.int32)
    degree = np.empty(n, dtype=np.int32)
    boundary = np.empty(n, dtype=np.bool_)
    with launch(n):
        # the counting sort in one chunk of faces per thread, each with its own slots
        pos = chunk_slots(len(F), n, 6 * len(F))
        _count_corners(F, pos, 2)
        chunk_starts(pos, start)
        _scatter_corners(F, pos, items)
        del pos
        _unique_buckets(start, items, degree, boundary)
        indptr = np.empty(n + 1, dtype=np.int32)
        indptr[0] = 0
        np.cumsum(degree, out=indptr[1:])
        indices = np.empty(int(indptr[-1]), dtype=np.int32)
        _compact_buckets(start, items, indptr, indices)
    return indptr, indices, boundary


@kernel
def _scatter_faces(F, pos, out):
    """Every face into the buckets of its three vertices, from the slots ``pos[t, v + 1]``
    of chunk ``t``."""
    P = pos.shape[0]
    m = F.shape[0]
    for t in prange(P):
        for f in range(m * t // P, m * (t + 1) // P):
            for c in range(3):
                v = F[f, c]
                out[pos[t, v + 1]] = f
                pos[t, v + 1] += 1


def vertex_face_csr(faces: np.ndarray, n_vertices: int):
    """Faces at each vertex (counting sort of the corners by vertex, one chunk of faces per
    thread).

    Parameters
    ----------
    faces : (m, 3) int64 array
    n_vertices : int

    Returns
    -------
    indptr : (n + 1,) int64 array
    face_indices : (3m,) int64 array
        Row ``v`` lists the faces with a corner at ``v`` by increasing index (a face that
        used ``v`` twice would be listed twice; validated faces never do).
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    n = int(n_vertices)
    indptr = np.empty(n + 1, dtype=np.int64)
    out = np.empty(F.size, dtype=np.int64)
    with launch(n):  # the counting sort of vertex_rings, one face per corner
        pos = chunk_slots(len(F), n, 3 * len(F))
        _count_corners(F, pos, 1)
        chunk_starts(pos, indptr)
        _scatter_faces(F, pos, out)
    return indptr, out


@serial_kernel
def _merge_rings(F, vf_indptr, vf, f, out, write):
    """The sorted union of the face lists of the corners of face ``f`` (three sorted lists),
    written to ``out`` when ``write``; returns its length."""
    a0 = vf_indptr[F[f, 0]]
    a1 = vf_indptr[F[f, 1]]
    a2 = vf_indptr[F[f, 2]]
    b0 = vf_indptr[F[f, 0] + 1]
    b1 = vf_indptr[F[f, 1] + 1]
    b2 = vf_indptr[F[f, 2] + 1]
    big = np.iinfo(np.int64).max
    count = 0
    while a0 < b0 or a1 < b1 or a2 < b2:
        x0 = vf[a0] if a0 < b0 else big
        x1 = vf[a1] if a1 < b1 else big
        x2 = vf[a2] if a2 < b2 else big
        x = min(x0, min(x1, x2))
        if write:
            out[count] = x
        count += 1
        if x0 == x:
            a0 += 1
        if x1 == x:
            a1 += 1
        if x2 == x:
            a2 += 1
    return count


@kernel
def _ring_sizes(F, vf_indptr, vf, sizes):
    scratch = np.empty(0, dtype=np.int64)
    for f in prange(F.shape[0]):
        sizes[f] = _merge_rings(F, vf_indptr, vf, f, scratch, False)


@kernel
def _ring_fill(F, vf_indptr, vf, indptr, indices):
    for f in prange(F.shape[0]):
        _merge_rings(F, vf_indptr, vf, f, indices[indptr[f]:indptr[f + 1]], True)


def face_ring_csr(faces: np.ndarray, vertex_faces: tuple[np.ndarray, np.ndarray]):
    """Faces sharing at least one vertex with each face, the face itself included.

    Parameters
    ----------
    faces : (m, 3) int64 array
    vertex_faces : (indptr (n + 1,), face_indices (3m,)) int64 arrays
        From :func:`vertex_face_csr`.

    Returns
    -------
    indptr : (m + 1,) int64 array
    indices : int64 array
        Row ``f`` lists the faces of the ring of ``f`` by increasing index.
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    vf_indptr, vf = vertex_faces
    m = len(F)
    sizes = np.empty(m, dtype=np.int64)
    with launch(m):
        _ring_sizes(F, vf_indptr, vf, sizes)
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(sizes, out=indptr[1:])
        indices = np.empty(int(indptr[-1]), dtype=np.int64)
        _ring_fill(F, vf_indptr, vf, indptr, indices)
    return indptr, indices


@kernel
def _mark_corners(F, used):
    for f in prange(F.shape[0]):  # threads may store True at one vertex together: same byte
        used[F[f, 0]] = True
        used[F[f, 1]] = True
        used[F[f, 2]] = True


def referenced_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Boolean mask (n,) of the vertices that are a corner of some face: one parallel pass
    over the faces (numpy's ``mask[faces.ravel()] = True`` is the reference).

    Examples
    --------
    >>> referenced_vertices(np.array([[0, 2, 3]]), 5).tolist()
    [True, False, True, True, False]
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    used = np.zeros(int(n_vertices), dtype=np.bool_)
    with launch(len(F)):
        _mark_corners(F, used)
    return used


class FacesAt(NamedTuple):
    """The faces at each of some vertices ``rows`` (s,), in ``R`` runs of consecutive faces
    (:func:`faces_at`): the faces at ``rows[k]`` in run ``h`` (the faces
    ``m h // R <= f < m (h + 1) // R``), in face order, are the rows
    ``cells[k R + h]:cells[k R + h + 1]`` of ``corners``."""

    #: (s R + 1,) int64: where each vertex's faces of each run start in ``corners``.
    cells: np.ndarray
    #: (e, 3) int64: the corners of those faces; a face at several of ``rows`` is there
    #: once for each.
    corners: np.ndarray


@kernel
def _cell_pass(F, slot, R, cells, out):
    """The two passes of the counting sort of :func:`faces_at`, one thread per run ``h`` of
    faces (whose cells ``k R + h`` are its own): with ``out`` empty, ``cells[k R + h + 1]``
    counts the faces of run ``h`` at the vertex of place ``k`` (``slot[v] = k``, -1 at a
    vertex not among them); else each face is written at the next row ``cells[k R + h]`` of
    the cell of each of its corners, in face order."""
    m = F.shape[0]
    counting = out.shape[0] == 0
    for h in prange(R):
        for f in range(m * h // R, m * (h + 1) // R):
            for c in range(3):
                k = slot[F[f, c]]
                if k >= 0:
                    cell = k * R + h
                    if counting:
                        cells[cell + 1] += 1
                    else:
                        p = cells[cell]
                        out[p, 0] = F[f, 0]
                        out[p, 1] = F[f, 1]
                        out[p, 2] = F[f, 2]
                        cells[cell] = p + 1


def faces_at(faces: np.ndarray, n_vertices: int, rows: np.ndarray, runs: int = 1) -> FacesAt:
    """The faces at each of the vertices ``rows``, split into ``runs`` runs of consecutive
    faces, each in face order: a counting sort of (vertex, run) cells, two passes over the
    faces, one thread per run.

    Parameters
    ----------
    faces : (m, 3) int64 array
    n_vertices : int
    rows : (s,) int array
        Distinct vertex indices, ``s < 2**31``.
    runs : int
        ``R``: the faces ``m h // R <= f < m (h + 1) // R`` are run ``h`` (the runs of a
        face pass summed in that order, :data:`meshsmooth.kernels.discrepancy.FRAME_RUNS`).

    Returns
    -------
    FacesAt

    Examples
    --------
    >>> F = np.array([[0, 1, 2], [1, 3, 2], [3, 4, 2]])
    >>> at = faces_at(F, 5, np.array([2, 0]), runs=2)  # runs: face 0, faces 1 and 2
    >>> at.cells.tolist(), at.corners.tolist()
    ([0, 1, 3, 4, 4], [[0, 1, 2], [1, 3, 2], [3, 4, 2], [0, 1, 2]])
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    rows = np.asarray(rows, dtype=np.int64)
    R = int(runs)
    slot = np.full(int(n_vertices), -1, dtype=np.int32)
    slot[rows] = np.arange(len(rows), dtype=np.int32)
    cells = np.zeros(len(rows) * R + 1, dtype=np.int64)
    with launch(len(F)):
        _cell_pass(F, slot, R, cells, np.empty((0, 3), dtype=np.int64))
        np.cumsum(cells, out=cells)
        corners = np.empty((int(cells[-1]), 3), dtype=np.int64)
        if len(corners):
            _cell_pass(F, slot, R, cells[:-1].copy(), corners)
    return FacesAt(cells, corners)
