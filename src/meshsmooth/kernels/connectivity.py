"""Mesh connectivity in the compact form the kernels read, optionally renumbered for locality.

:class:`CompactTopology` holds 32-bit index arrays (half the memory traffic of int64) of

* the vertex adjacency (CSR), for the Laplacian-type steps;
* the faces and the faces incident with each vertex (CSR), for the weights that are computed
  per vertex from its incident faces (cotangent) and for the normal filter.

Renumbering
-----------
On a large mesh the order of the vertices decides how well the neighbours gathered by a pass
stay in the caches. With ``reorder="rcm"`` the kernels work on an internal numbering given by
the reverse Cuthill–McKee ordering of the adjacency (neighbours get close indices); faces are
renumbered by their smallest internal vertex. ``reorder="bfs"`` is a plain breadth-first
numbering (:func:`breadth_first`: each component from its smallest vertex, neighbours by
increasing index), built with the renumbered adjacency in one pass at about a quarter of the
cost of RCM and its renumbering (49 against 196 ms at 556k vertices, the ``setup`` benchmark); the averaging passes run as fast on it as on RCM's where the
degrees are regular. ``reorder="rcm-degree"`` also sorts the
irregular blocks of :data:`~meshsmooth.kernels.jit.BLOCK` rows by degree
(:func:`sort_blocks_by_degree`), for the loops over neighbours of the averaging passes; the
explicit smoothers take it for long runs and series of steps
(:func:`meshsmooth.methods.laplacian.reordering`; the peer filters by the same rule, mutable
diffusion and windowed sinc always). :meth:`CompactTopology.to_internal` and
:meth:`CompactTopology.to_external` map positions between the two numberings.

The renumbering never changes a result bit of the averaging passes: every row lists its
neighbours (and its incident faces) in the order of their *original* indices, so that each
sum runs in the same order as without renumbering. (The normal filter's whole-mesh
reductions run in internal order, so its nonconvex fit, which amplifies round-off, follows
the numbering: it keeps plain ``"rcm"``.)
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numba import prange

from ..validation import first_non_finite
from .bounds import Box, block_parts, box_rows, merge
from .incidence import chunk_slots, chunk_starts
from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["CompactTopology", "REORDERINGS", "breadth_first", "faces_by_smallest_vertex",
           "gather_rows", "next_corners", "sort_blocks_by_degree"]

REORDERINGS = (None, "bfs", "rcm", "rcm-degree")

#: The empty index of :func:`_gather_checked` that makes it a copy (the gathers' own dtype:
#: one compiled specialization for both).
_NO_INDEX = np.empty(0, dtype=np.uint32)


@kernel
def _gather_rows(X, index, out):
    """``out[r] = X[index[r]]`` for (n, 3) arrays."""
    for r in prange(len(index)):
        i = index[r]
        out[r, 0] = X[i, 0]
        out[r, 1] = X[i, 1]
        out[r, 2] = X[i, 2]


@kernel
def _gather_checked(X, index, out, parts, block):
    """``out[v] = X[index[v]]`` (``X[v]`` for an empty ``index``: a copy), and per block of
    ``out`` its bounds and finiteness into ``parts``
    (:func:`~meshsmooth.kernels.bounds.box_rows`, on the rows just written)."""
    n = len(out)
    copy = len(index) == 0
    for b in prange(len(parts)):
        start, stop = b * block, min(n, (b + 1) * block)
        for v in range(start, stop):
            i = v if copy else index[v]
            out[v, 0] = X[i, 0]
            out[v, 1] = X[i, 1]
            out[v, 2] = X[i, 2]
        box_rows(out, start, stop, parts, b)


def _read_only(X) -> np.ndarray:
    """A C-contiguous float64 read-only view of ``X`` (copied only if needed): the gathers
    then compile once, not once for writable and once for read-only input."""
    X = np.ascontiguousarray(X, dtype=np.float64).view()
    X.flags.writeable = False
    return X


def gather_rows(X: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``X[index]`` for an (n, 3) float64 array, as a new C-contiguous array (parallel)."""
    X = _read_only(X)
    out = np.empty((len(index), 3))
    with launch(len(index)):
        _gather_rows(X, index, out)
    return out


@kernel
def _renumber_csr(indptr, indices, order, rank, out_indptr, out_indices):
    """Rows ``order[r]`` of a CSR pair, column ids mapped through ``rank``, entries kept in
    their original order."""
    for r in prange(len(order)):
        v = order[r]
        a = indptr[v]
        o = out_indptr[r]
        for k in range(indptr[v + 1] - a):
            out_indices[o + k] = rank[indices[a + k]]


@kernel
def _count_smallest(F, rank, counts):
    """``counts[t, o + 1]``: the faces of chunk ``t`` whose smallest internal vertex is ``o``
    (the chunks split the faces into ``len(counts)`` consecutive runs)."""
    P = counts.shape[0]
    m = F.shape[0]
    for t in prange(P):
        for f in range(m * t // P, m * (t + 1) // P):
            counts[t, min(rank[F[f, 0]], rank[F[f, 1]], rank[F[f, 2]]) + 1] += 1


@kernel
def _scatter_by_smallest(F, rank, pos, face_order, face_rank, faces):
    """Each face to its place in the order of smallest internal vertex, from the slots
    ``pos[t, o + 1]`` of chunk ``t``: ``face_order[p]`` its original index, ``face_rank`` the
    inverse, ``faces[p]`` its internal vertex ids."""
    P = pos.shape[0]
    m = F.shape[0]
    for t in prange(P):
        for f in range(m * t // P, m * (t + 1) // P):
            a = rank[F[f, 0]]
            b = rank[F[f, 1]]
            c = rank[F[f, 2]]
            o = min(a, b, c)
            p = pos[t, o + 1]
            pos[t, o + 1] = p + 1
            face_order[p] = f
            face_rank[f] = p
            faces[p, 0] = a
            faces[p, 1] = b
            faces[p, 2] = c


def faces_by_smallest_vertex(F: np.ndarray, rank: np.ndarray):
    """The faces renumbered through ``rank`` and ordered by their smallest internal vertex,
    ties in original order: what ``np.argsort(rank[F].min(axis=1), kind="stable")`` and two
    gathers give, in one counting sort (two passes over the faces, one chunk per thread).

    Parameters
    ----------
    F : (m, 3) int array
        Faces, original vertex ids.
    rank : (n,) int64 array
        Internal index of each original vertex.

    Returns
    -------
    face_order : (m,) int64 array
        Original index of each internal face.
    face_rank : (m,) int64 array
        Internal index of each original face.
    faces : (m, 3) uint32 array
        Internal faces: internal vertex ids, original corner order.
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    m = len(F)
    face_order, face_rank = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    faces = np.empty((m, 3), dtype=np.uint32)
    with launch(m):
        pos = chunk_slots(m, len(rank), m)
        _count_smallest(F, rank, pos)
        chunk_starts(pos, np.empty(len(rank) + 1, dtype=np.int64))
        _scatter_by_smallest(F, rank, pos, face_order, face_rank, faces)
    return face_order, face_rank, faces


@kernel
def _next_corners(indptr, vf, faces, corners):
    for r in prange(len(indptr) - 1):
        for t in range(indptr[r], indptr[r + 1]):
            f = vf[t]
            if faces[f, 0] == r:
                corners[t, 0] = faces[f, 1]
                corners[t, 1] = faces[f, 2]
            elif faces[f, 1] == r:
                corners[t, 0] = faces[f, 2]
                corners[t, 1] = faces[f, 0]
            else:
                corners[t, 0] = faces[f, 0]
                corners[t, 1] = faces[f, 1]


@kernel
def _upper_starts(indptr, indices, order, out):
    """``out[r]``: first entry of row ``r`` whose neighbour has a larger original index."""
    for r in prange(len(indptr) - 1):
        k = indptr[r]
        while k < indptr[r + 1] and order[indices[k]] < order[r]:
            k += 1
        out[r] = k


#: A block of rows whose most common degree has less than this share is sorted by degree.
IRREGULAR_BLOCK = 0.9


def sort_blocks_by_degree(order: np.ndarray, degree: np.ndarray, block: int = BLOCK,
                          irregular: float = IRREGULAR_BLOCK) -> np.ndarray:
    """``order`` with the vertices of each irregular block of ``block`` consecutive rows
    sorted by degree (stable).

    The kernels loop over a row's neighbours; where consecutive rows have different degrees
    the loop's exit is guessed wrong often. A block in which no degree reaches the share
    ``irregular`` (typical of scanned meshes: a quarter of the vertices are not of degree 6)
    is sorted so that rows of equal degree follow each other: the uniform pass runs about
    20 % faster on the Stanford bunny. Rows stay within their block, so the neighbours
    stay close; regular blocks (subdivided or remeshed surfaces) are left as they are.

    Parameters
    ----------
    order : (n,) int64 array
        Original vertex of each internal row.
    degree : (n,) array
        Degree of each original vertex.

    Returns
    -------
    (n,) int64 array
    """
    order = np.array(order, dtype=np.int64)
    deg = np.asarray(degree)[order]
    for start in range(0, len(order), block):
        d = deg[start:start + block]
        if np.bincount(d).max() < irregular * len(d):
            order[start:start + block] = order[start:start + block][np.argsort(d, kind="stable")]
    return order


def next_corners(vertex_faces, faces) -> np.ndarray:
    """(3m, 2) uint32: for each entry ``t`` of the CSR pair ``vertex_faces`` (the faces at
    each vertex ``r``), the vertices at the two corners of face ``vf[t]`` that follow ``r``
    (``c + 1``, ``c + 2`` where ``r`` is corner ``c``) of ``faces`` (m, 3)."""
    indptr, vf = vertex_faces
    corners = np.empty((len(vf), 2), dtype=np.uint32)
    with launch(len(indptr) - 1):
        _next_corners(indptr, vf, faces, corners)
    return corners


@serial_kernel
def _breadth_first(indptr, indices, order, rank, out_indptr, out_indices):
    """A breadth-first numbering of the vertices and the adjacency renumbered by it, in one
    pass: ``order`` is the queue (each component from its smallest unvisited vertex,
    neighbours enqueued by increasing index), ``rank`` its inverse; a row is written as
    soon as its vertex leaves the queue, when all its neighbours have their ranks."""
    n = len(indptr) - 1
    rank[:] = -1
    head = 0
    tail = 0
    o = 0
    out_indptr[0] = 0
    seed = 0
    while head < n:
        if head == tail:  # a new component: the smallest vertex not yet numbered
            while rank[seed] >= 0:
                seed += 1
            rank[seed] = tail
            order[tail] = seed
            tail += 1
        v = order[head]
        a = indptr[v]
        b = indptr[v + 1]
        for k in range(a, b):
            j = indices[k]
            if rank[j] < 0:
                rank[j] = tail
                order[tail] = j
                tail += 1
            out_indices[o + k - a] = rank[j]
        o += b - a
        head += 1
        out_indptr[head] = o


def breadth_first(indptr: np.ndarray, indices: np.ndarray):
    """Breadth-first numbering of a symmetric adjacency and the adjacency in it.

    Parameters
    ----------
    indptr : (n + 1,) int array
    indices : (nnz,) int array
        Rows by increasing neighbour.

    Returns
    -------
    order : (n,) int64 array
        Original vertex of each internal row.
    rank : (n,) int64 array
        Inverse of ``order``.
    out_indptr : (n + 1,) uint32 array (int64 beyond 2**32 entries)
    out_indices : (nnz,) uint32 array
        Row ``r`` lists the internal ids of the neighbours of ``order[r]``, in the order of
        their original indices.
    """
    n = len(indptr) - 1
    order = np.empty(n, dtype=np.int64)
    # read at random: int32 takes half the cache lines of int64 (and holds the -1 of an
    # unvisited vertex up to 2**31 vertices; beyond, int64)
    rank = np.empty(n, dtype=np.int32 if n < 2**31 else np.int64)
    out_indptr = np.empty(n + 1, dtype=_pointer_dtype(len(indices)))
    out_indices = np.empty(len(indices), dtype=np.uint32)
    _breadth_first(indptr, indices, order, rank, out_indptr, out_indices)
    return order, rank.astype(np.int64), out_indptr, out_indices


def _pointer_dtype(nnz: int):
    """uint32 row pointers where they fit (the loops over a row run measurably faster)."""
    return np.uint32 if nnz < 2**32 else np.int64


def _renumbered(indptr, indices, order, rank):
    counts = np.diff(indptr)[order]
    out_indptr = np.zeros(len(order) + 1, dtype=_pointer_dtype(len(indices)))
    np.cumsum(counts, out=out_indptr[1:])
    out_indices = np.empty(len(indices), dtype=np.uint32)
    with launch(len(order)):
        _renumber_csr(indptr, indices, order, rank, out_indptr, out_indices)
    return out_indptr, out_indices


class CompactTopology:
    """32-bit connectivity of a mesh for the kernels, in an internal vertex numbering.

    Parameters
    ----------
    topology : Topology
    fixed : (n,) bool array, optional
        Vertices that must not move (their rows are skipped by the smoothing kernels).
        Unreferenced vertices never move whatever this says.
    reorder : {None, "bfs", "rcm", "rcm-degree"}
        Internal numbering: the original one, breadth-first, or reverse Cuthill–McKee
        (module notes).

    Attributes
    ----------
    n_vertices, n_faces : int
    order : (n,) int64 array
        ``order[r]`` is the original index of internal vertex ``r``.
    rank : (n,) int64 array
        Inverse of ``order``: internal index of each original vertex.
    indptr : (n + 1,) uint32 array (int64 beyond 2**32 entries)
    indices : (nnz,) uint32 array
        Adjacency in internal numbering; row ``r`` lists the neighbours of ``order[r]`` by
        increasing original index.
    movable : (n,) uint8 array
        1 for the vertices that move, internal numbering.
    inverse_degree : (n,) float64 array
        ``1 / degree`` of the vertices that move, 0 for the others (the uniform weights).
    """

    def __init__(self, topology, *, fixed=None, reorder: str | None = "rcm"):
        if reorder not in REORDERINGS:
            raise ValueError(f"unknown reordering {reorder!r}; valid: None, 'bfs', 'rcm', "
                             "'rcm-degree'")
        n = topology.n_vertices
        if n >= 2**32 - 1 or 3 * topology.n_faces >= 2**32 - 1:
            raise ValueError(f"mesh too large for 32-bit kernel indices ({n} vertices)")
        self.topology = topology
        self.n_vertices = n
        self.n_faces = topology.n_faces
        self.reorder = reorder
        ring_ptr, ring_idx = topology.vertex_rings  # int32, rows by increasing neighbour
        renumbered = None  # (rank, indptr, indices) where the ordering gives them too
        if reorder == "bfs":
            order, *renumbered = breadth_first(ring_ptr, ring_idx)
        elif reorder in ("rcm", "rcm-degree"):
            import scipy.sparse as sp
            from scipy.sparse.csgraph import reverse_cuthill_mckee

            # the pattern alone (one byte per entry, dropped after the ordering)
            pattern = sp.csr_matrix((np.ones(len(ring_idx), dtype=np.bool_), ring_idx,
                                     ring_ptr), shape=(n, n))
            order = reverse_cuthill_mckee(pattern, symmetric_mode=True).astype(np.int64)
            del pattern
            if reorder == "rcm-degree":
                order = sort_blocks_by_degree(order, np.diff(ring_ptr))
        else:
            order = np.arange(n, dtype=np.int64)
        self.identity = reorder is None
        if self.identity:
            rank = order
            # the topology's arrays themselves, as unsigned (same bits: they are >= 0)
            self.indptr = ring_ptr.view(np.uint32)
            self.indices = ring_idx.view(np.uint32)
        elif renumbered is not None:  # numbered and renumbered in one pass
            rank, self.indptr, self.indices = renumbered
        else:
            rank = np.empty(n, dtype=np.int64)
            rank[order] = np.arange(n, dtype=np.int64)
            self.indptr, self.indices = _renumbered(ring_ptr.astype(np.int64), ring_idx, order,
                                                    rank)
        self.order, self.rank = order, rank
        move = topology.referenced_vertices.copy()
        if fixed is not None:
            fixed = np.asarray(fixed, dtype=bool)
            if fixed.shape != (n,):
                raise ValueError(f"fixed must have shape ({n},), got {fixed.shape}")
            move &= ~fixed
        self.movable = (move if self.identity else move[order]).view(np.uint8)
        degree = np.diff(self.indptr)
        moving = (self.movable > 0) & (degree > 0)
        self.inverse_degree = np.zeros(n)
        np.divide(1.0, degree, out=self.inverse_degree, where=moving)

    @cached_property
    def _order32(self) -> np.ndarray:
        return self.order.astype(np.uint32)

    @cached_property
    def _rank32(self) -> np.ndarray:
        return self.rank.astype(np.uint32)

    @cached_property
    def upper_neighbours(self) -> np.ndarray:
        """(n,) array of the :attr:`indptr` type: where the neighbours of larger original
        index start in each row (the rows list neighbours by increasing original index)."""
        out = np.empty(self.n_vertices, dtype=self.indptr.dtype)
        with launch(self.n_vertices):
            _upper_starts(self.indptr, self.indices, self.order, out)
        return out

    # -- faces ---------------------------------------------------------------------------
    @cached_property
    def _face_data(self):
        F = self.topology.faces
        m = len(F)
        vf_indptr, vf = self.topology.vertex_faces  # faces by increasing original index
        if self.identity:
            return (np.arange(m, dtype=np.int64), np.arange(m, dtype=np.int64),
                    F.astype(np.uint32),
                    vf_indptr.astype(_pointer_dtype(len(vf))), vf.astype(np.uint32))
        face_order, face_rank, faces = faces_by_smallest_vertex(F, self.rank)
        vf_indptr, vf_faces = _renumbered(vf_indptr, vf, self.order, face_rank)
        return face_order, face_rank, faces, vf_indptr, vf_faces

    @property
    def face_order(self) -> np.ndarray:
        """(m,) int64: original index of each internal face."""
        return self._face_data[0]

    @property
    def face_rank(self) -> np.ndarray:
        """(m,) int64: internal index of each original face."""
        return self._face_data[1]

    @property
    def faces(self) -> np.ndarray:
        """(m, 3) uint32: internal faces (internal vertex ids, original corner order)."""
        return self._face_data[2]

    @cached_property
    def input_faces(self) -> np.ndarray:
        """(m, 3) uint32: the faces in their original order, with internal vertex ids: a sum
        over faces taken in this order has the same bits whatever the numbering."""
        if self.identity:
            return self.topology.faces.astype(np.uint32)
        return self.rank.astype(np.uint32)[self.topology.faces]

    @property
    def vertex_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR pair ``(indptr (n+1,) uint32, faces (3m,) uint32)`` of the internal faces at each
        internal vertex, by increasing original face index."""
        return self._face_data[3], self._face_data[4]

    @cached_property
    def vertex_corners(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR pair ``(indptr (n+1,), corners (3m, 2) uint32)``: for each incident face of
        each internal vertex (in :attr:`vertex_faces` order), the internal vertices at the
        next two corners of the face (``c + 1``, ``c + 2`` where the vertex is corner ``c``).

        The per-vertex kernels read these pairs as one sequential stream instead of looking
        the face up and finding the vertex's corner in it.
        """
        indptr, _ = self.vertex_faces
        return indptr, next_corners(self.vertex_faces, self.faces)

    @cached_property
    def face_window(self):
        """:class:`~meshsmooth.kernels.cotangent.FaceWindow`: the faces in the order of their
        smallest vertex and the ring index of every (vertex, face) pair, for the pass with
        recomputed cotangent weights."""
        from .cotangent import FaceWindow

        return FaceWindow(self)

    # -- positions -----------------------------------------------------------------------
    def to_internal(self, V: np.ndarray) -> np.ndarray:
        """Positions (n, 3) in original numbering -> a new array in internal numbering."""
        if self.identity:
            return np.array(V, dtype=np.float64, order="C")
        return gather_rows(V, self._order32)

    def to_internal_checked(self, V: np.ndarray) -> tuple[np.ndarray, Box]:
        """:meth:`to_internal` that also gives the bounding box of ``V`` and whether it is
        finite, in one pass.

        Parameters
        ----------
        V : (n, 3) array_like, original numbering

        Returns
        -------
        out : (n, 3) float64 array
            A new array, internal numbering.
        bounds : Box
            Of ``V`` (any numbering has the same); ``bounds.finite``: whether every
            coordinate of ``V`` is finite.
        """
        return self._gather_checked(V, None if self.identity else self._order32)

    def to_external(self, X: np.ndarray) -> np.ndarray:
        """Positions (n, 3) in internal numbering -> a new array in original numbering."""
        if self.identity:
            return np.array(X, dtype=np.float64, order="C")
        return gather_rows(X, self._rank32)

    def to_external_checked(self, X: np.ndarray) -> tuple[np.ndarray, int, Box]:
        """:meth:`to_external` that also finds the first non-finite row and the bounding box,
        in one pass.

        Parameters
        ----------
        X : (n, 3) float64 array, internal numbering

        Returns
        -------
        out : (n, 3) float64 array
            A new array, original numbering.
        bad : int
            The first (original) vertex index with a non-finite coordinate, or -1.
        bounds : Box
            Of ``X``.
        """
        out, bounds = self._gather_checked(X, None if self.identity else self._rank32)
        return out, -1 if bounds.finite else first_non_finite(out), bounds

    def _gather_checked(self, X, index) -> tuple[np.ndarray, Box]:
        """``X[index]`` (``X`` where ``index`` is None) as a new (n, 3) array, and its
        :class:`~meshsmooth.kernels.bounds.Box`, in one pass."""
        X = _read_only(X)
        out = np.empty((self.n_vertices, 3))
        parts = block_parts(self.n_vertices)
        with launch(self.n_vertices):
            _gather_checked(X, _NO_INDEX if index is None else index, out, parts, BLOCK)
        return out, merge(parts)

    def __repr__(self) -> str:
        return (f"CompactTopology(n_vertices={self.n_vertices}, n_faces={self.n_faces}, "
                f"reorder={self.reorder!r})")
