"""Connectivity of a triangle mesh, computed once and cached.

Topology depends only on the faces and the vertex count; it never changes while a mesh is
smoothed, so every smoothing iteration reuses it and touches only vertex positions.

The edges, the vertex adjacency and the vertex and face rings are built by the counting-sort
kernels of :mod:`meshsmooth.kernels.incidence` (linear in the mesh size; the kernels are
imported, with numba, on first access only). The vertex adjacency and the boundary vertices,
all a vertex filter needs, come from a kernel of their own that does not number the edges:
the edges are built only for what asks for them.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["Topology", "KEPT_KEYS"]

#: Values :meth:`Topology.keep` keeps per name (the most recently asked): a few, for callers
#: that alternate between keys (the automatic stop of smoothers with other fixed vertices,
#: or measured at every vertex and at a sample, on one mesh).
KEPT_KEYS = 4


class Topology:
    """Cached connectivity of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int64 array
        Validated faces (indices in ``[0, n_vertices)``).
    n_vertices : int
        Number of vertices, referenced or not.

    Notes
    -----
    All attributes are computed lazily on first access and cached. Sparse structures are in
    compressed-row form: for a CSR pair ``(indptr, indices)`` the items of row ``i`` are
    ``indices[indptr[i]:indptr[i + 1]]``.
    """

    def __init__(self, faces: np.ndarray, n_vertices: int):
        self.faces = faces
        self.n_vertices = int(n_vertices)
        self.n_faces = len(faces)

    # -- edges ---------------------------------------------------------------------------
    @cached_property
    def halfedges(self) -> np.ndarray:
        """Directed edges ``(i, j)`` of every face corner, shape (3m, 2).

        Row ``3 * f + c`` is the edge from corner ``c`` to corner ``c + 1`` of face ``f``.
        """
        F = self.faces
        return np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)

    @cached_property
    def _edge_data(self) -> tuple[np.ndarray, ...]:
        from .kernels.incidence import edge_structure

        return edge_structure(self.faces, self.n_vertices)

    @property
    def edges(self) -> np.ndarray:
        """Unique undirected edges ``(i, j)`` with ``i < j``, shape (k, 2)."""
        return self._edge_data[0]

    @property
    def halfedge_to_edge(self) -> np.ndarray:
        """Index into :attr:`edges` of each half-edge, shape (3m,)."""
        return self._edge_data[1]

    @property
    def edge_face_counts(self) -> np.ndarray:
        """Number of faces incident with each edge, shape (k,)."""
        return self._edge_data[2]

    @cached_property
    def interior_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The edges with exactly two faces, and the two half-edges of each.

        Returns
        -------
        edges : (k2,) int64 array
            Indices into :attr:`edges`, increasing.
        halfedges : (k2, 2) int64 array
            The two half-edges (rows of :attr:`halfedges`: half-edge ``3 f + c`` goes from
            corner ``c`` to corner ``c + 1`` of face ``f``, opposite corner ``c + 2``) of each
            edge, in increasing order.
        """
        counts = self.edge_face_counts
        order = np.argsort(self.halfedge_to_edge, kind="stable")
        starts = np.zeros(len(counts), dtype=np.int64)
        np.cumsum(counts[:-1], out=starts[1:])
        two = np.flatnonzero(counts == 2).astype(np.int64)
        pairs = np.stack([order[starts[two]], order[starts[two] + 1]], axis=1)
        return two, pairs.astype(np.int64)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """Edges with exactly one incident face, shape (b, 2)."""
        return self.edges[self.edge_face_counts == 1]

    @cached_property
    def non_manifold_edges(self) -> np.ndarray:
        """Edges with more than two incident faces, shape (q, 2)."""
        return self.edges[self.edge_face_counts > 2]

    @cached_property
    def boundary_vertices(self) -> np.ndarray:
        """Boolean mask of the vertices on a boundary edge, shape (n,)."""
        if "_edge_data" not in self.__dict__:  # no edges built: the rings know it too
            return self._vertex_rings[2]
        mask = np.zeros(self.n_vertices, dtype=bool)
        mask[self.boundary_edges.ravel()] = True
        return mask

    @cached_property
    def referenced_vertices(self) -> np.ndarray:
        """Boolean mask of the vertices used by at least one face, shape (n,)."""
        if "_vertex_rings" in self.__dict__:  # a used vertex has neighbours
            indptr = self._vertex_rings[0]
            return indptr[1:] > indptr[:-1]
        from .kernels.incidence import referenced_vertices

        return referenced_vertices(self.faces, self.n_vertices)

    # -- adjacency -----------------------------------------------------------------------
    @cached_property
    def _vertex_rings(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from .kernels.incidence import vertex_rings

        return vertex_rings(self.faces, self.n_vertices)

    @property
    def vertex_rings(self) -> tuple[np.ndarray, np.ndarray]:
        """The neighbours of each vertex as a CSR pair ``(indptr (n + 1,), indices)`` (int32),
        each row by increasing vertex: the structure of :attr:`vertex_adjacency`, without
        building the edges or the matrix."""
        if "_vertex_rings" not in self.__dict__ and "_edge_data" in self.__dict__:
            return self._edge_data[3], self._edge_data[4]
        return self._vertex_rings[:2]

    @cached_property
    def vertex_adjacency(self) -> sp.csr_matrix:
        """Symmetric vertex adjacency, (n, n) CSR with ones at edges, sorted indices."""
        import scipy.sparse as sp

        indptr, indices = self.vertex_rings
        n = self.n_vertices
        A = sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(n, n))
        A.has_sorted_indices = True
        return A

    @property
    def adjacency_edge_index(self) -> np.ndarray:
        """Index into :attr:`edges` of each stored entry of :attr:`vertex_adjacency`."""
        return self._edge_data[5]

    @cached_property
    def adjacency_rows(self) -> np.ndarray:
        """Row index of each stored entry of :attr:`vertex_adjacency`."""
        indptr = self.vertex_rings[0]
        return np.repeat(np.arange(self.n_vertices, dtype=np.int64), np.diff(indptr))

    @cached_property
    def vertex_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """Faces incident with each vertex as a CSR pair ``(indptr, face_indices)`` (int64),
        each row by increasing face index."""
        from .kernels.incidence import vertex_face_csr

        return vertex_face_csr(self.faces, self.n_vertices)

    def keep(self, name: str, key, build):
        """A value derived from this connectivity and ``key``, kept for the last
        :data:`KEPT_KEYS` keys asked under ``name``.

        Parameters
        ----------
        name : str
            What the value is.
        key : array, tuple of keys, or a hashable
            What the value depends on besides the connectivity; compared by value (arrays
            by dtype, shape and items) with the keys of the kept values, so that a caller
            may change its arrays after the call. A copy is kept.
        build : callable
            Computes the value (no argument) where no kept key is equal.

        Returns
        -------
        The kept value or the new one; shared between callers that ask with equal keys:
        read it, do not change it.
        """
        kept = self.__dict__.setdefault("_kept", {}).setdefault(name, [])
        for i, (k, value) in enumerate(kept):
            if _same_key(k, key):
                kept.insert(0, kept.pop(i))  # the most recent first
                return value
        value = build()
        kept.insert(0, (_copied_key(key), value))
        del kept[KEPT_KEYS:]
        return value

    @cached_property
    def face_vertex_incidence(self) -> sp.csr_matrix:
        """(m, n) CSR matrix with a one where face ``f`` uses vertex ``v``."""
        import scipy.sparse as sp

        m = self.n_faces
        rows = np.repeat(np.arange(m), 3)
        return sp.csr_matrix(
            (np.ones(3 * m), (rows, self.faces.ravel())), shape=(m, self.n_vertices)
        )

    @cached_property
    def face_rings(self) -> tuple[np.ndarray, np.ndarray]:
        """The neighbourhood N(T) of each face as a CSR pair ``(indptr, face_indices)`` (int64),
        each row by increasing face index.

        N(T) is the set of faces sharing an edge or a vertex with T, T included (Sec. 2 of
        the paper).
        """
        from .kernels.incidence import face_ring_csr

        return face_ring_csr(self.faces, self.vertex_faces)

    @cached_property
    def n_components(self) -> int:
        """Number of connected components formed by the faces (unreferenced vertices excluded)."""
        from scipy.sparse.csgraph import connected_components

        ref = self.referenced_vertices
        n_all, _ = connected_components(self.vertex_adjacency, directed=False)
        return int(n_all - np.count_nonzero(~ref))


def _same_key(a, b) -> bool:
    """Whether two keys of :meth:`Topology.keep` are equal (arrays by dtype and value)."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return (isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b)
                and all(map(_same_key, a, b)))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.dtype == b.dtype and np.array_equal(a, b))
    return type(a) is type(b) and a == b


def _copied_key(key):
    """``key`` with its arrays copied (the caller's may change after the call)."""
    if isinstance(key, tuple):
        return tuple(map(_copied_key, key))
    return key.copy() if isinstance(key, np.ndarray) else key
