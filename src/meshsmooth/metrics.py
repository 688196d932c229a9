"""Mesh-to-mesh error metrics E_v and E_n (eqs. 4 and 5 of the paper) and their error fields.

A :class:`Reference` is built once from the reference mesh M: it holds a spatial index
(libigl's ``igl.AABB``) over the triangles of M and their unit normals. It is then evaluated
against any number of test meshes M' without being rebuilt; each evaluation costs one
closest-point query per vertex (E_v) and one per face centroid (E_n) of M', plus a few
vectorized array operations. M and M' may have different connectivity and vertex counts.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Section 3, eqs. (4)-(5).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .errors import MeshsmoothError, MeshValidationError
from .geometry import unit_face_normals
from .kernels.jit import kernel, launch
from .mesh import as_mesh
from .topology import Topology

__all__ = ["Reference", "Tracker", "error_metrics", "TIES", "CLEARANCE_CAP"]

#: Rules for choosing among triangles of M equally close to the centroid of T' (E_n).
TIES = ("best", "first")

#: Clearances (:mod:`meshsmooth.kernels.proximity`) are looked for up to this many mean edge
#: lengths of the reference.
CLEARANCE_CAP = 1.0

# a barycentric coordinate of the closest point below this puts it on an edge or a vertex
_ON_FEATURE = 1e-10


def _test_arrays(test) -> tuple[np.ndarray, np.ndarray]:
    """Vertex and face arrays of a test mesh given as a Mesh or a ``(V, F)`` pair."""
    mesh = as_mesh(test, "test mesh")
    return mesh.V, mesh.F


class Reference:
    """A reference mesh M prepared for measuring how far test meshes M' deviate from it.

    Parameters
    ----------
    mesh : Mesh, tuple (V, F) or another library's mesh (:func:`meshsmooth.peers.as_mesh`)
        The reference (ideal) mesh M; ``V`` of shape (n, 3), ``F`` of shape (m, 3).
    ties : {"best", "first"}
        Which triangle of M is paired with T' in E_n when several are equally close to the
        centroid of T' (see Notes). ``"best"`` (default): the one whose normal is closest to
        n(T'). ``"first"``: the one the spatial index happens to return; slightly faster,
        but arbitrary, so E_n can then change (by 1e-3 to 3e-3 relative on meshes with sharp
        edges) under a rigid motion or a reordering of the faces.

    Attributes
    ----------
    mesh : Mesh
        The reference mesh.
    area : float
        Total area of M.
    ties : str
        The tie rule in use.

    Raises
    ------
    MeshValidationError
        If M is not a valid mesh, or all its faces are degenerate (zero area), so that it
        has neither a surface to measure distances to nor normals.
    MeshsmoothError
        On an unknown ``ties`` rule.

    Notes
    -----
    * ``dist(P', M)`` is the exact Euclidean distance from P' to the closest point of the
      triangles of M (libigl's AABB tree, exact point-triangle distance).
    * For E_n, the triangle T of M "closest to" T' is a triangle of M that contains the
      point of M closest to the centroid of T'. Pairing faces of equal index instead (the
      same-connectivity shortcut) does not reproduce the reference values of the shared test
      pairs; the centroid rule does.
    * When that closest point lies on an edge or a vertex of M (which happens for a
      positive fraction of centroids, e.g. outside a convex edge), all triangles sharing
      it are equally close. With ``ties="best"`` the deviation is then the smallest one,
      ``min_T |n(T) - n(T')|``, just as ``dist(P', M)`` is a minimum over triangles; the
      result does not depend on the orientation, position or face order of the meshes.
      A closest point counts as on an edge when a barycentric coordinate is below 1e-10.
    * Degenerate faces of M (see :meth:`Mesh.degenerate_faces`) have no normal and are left
      out of the index. In a mesh without isolated faces their points lie on the edges of
      neighbouring faces, so distances are unchanged.
    * Unreferenced vertices of M' have zero area weight in E_v; their distance is still
      reported by :meth:`vertex_distances`.
    * A test mesh given as a :class:`Mesh` (e.g. ``mesh.with_vertices(V_t)`` after each
      smoothing iteration) is used as is; a ``(V, F)`` pair is validated on every call.
    * A Reference can be pickled (e.g. to be sent to worker processes); the index is
      rebuilt on unpickling.

    References
    ----------
    A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", eqs. (4) and (5).

    Examples
    --------
    >>> from meshsmooth import models
    >>> sphere = models.icosphere(2)
    >>> ref = Reference(sphere)
    >>> round(ref.metrics(sphere.with_vertices(1.01 * sphere.V))["E_v"], 12)
    0.01
    """

    def __init__(self, mesh, *, ties: str = "best"):
        if ties not in TIES:
            raise MeshsmoothError(f"unknown ties rule {ties!r}; choose one of {TIES}")
        self.ties = ties
        self.mesh = mesh = as_mesh(mesh, "reference mesh")
        self._build()

    def _build(self) -> None:
        import igl

        mesh = self.mesh
        keep = np.ones(mesh.n_faces, dtype=bool)
        keep[mesh.degenerate_faces()] = False
        if not keep.any():
            raise MeshValidationError(
                f"reference mesh: all {mesh.n_faces} faces are degenerate (zero area)"
            )
        self._V = np.ascontiguousarray(mesh.V)
        self._F = np.ascontiguousarray(mesh.F[keep])
        self._topology = mesh.topology if keep.all() else Topology(self._F, len(self._V))
        self._normals, double_area, _ = _face_geometry(self._V, self._F)
        self.area = 0.5 * float(double_area.sum())
        if not np.isfinite(self.area):
            raise MeshValidationError("reference mesh: its area overflows; coordinates too large")
        self._tree = igl.AABB()
        self._tree.init(self._V, self._F)
        self._local = None  # rings and clearances, built on the first warm-started query

    def __getstate__(self):
        return {"mesh": self.mesh, "ties": self.ties}

    def __setstate__(self, state):
        self.mesh, self.ties = state["mesh"], state["ties"]
        self._build()

    def __repr__(self) -> str:
        return f"Reference({self.mesh!r})"

    # -- queries -------------------------------------------------------------------------
    def tracker(self) -> "Tracker":
        """A :class:`Tracker`: E_v and E_n of a sequence of test meshes, each query started
        from the answer for the previous mesh (same values, faster when they move little)."""
        return Tracker(self)

    def _squared_distances(self, points: np.ndarray, guess=None):
        """Squared distance to M and index (into the indexed faces) of the closest face."""
        return self._query(points, guess)[:2]

    def _local_index(self):
        """Packed faces, rings N(T) and clearances of the local search, built on first use."""
        from .kernels import proximity

        if self._local is None:
            edges = self._V[self._F] - self._V[np.roll(self._F, 1, axis=1)]
            h = float(np.linalg.norm(edges, axis=2).mean())
            rings = self._topology.face_rings
            # one grid of the faces, cells of about an edge, for the clearances and the search
            grid = proximity.face_grid(self._V, self._F, h)
            self._local = {"grid": grid, "index": (
                proximity.pack_faces(self._V, self._F, self._normals), rings,
                proximity.clearances(self._V, self._F, rings, cap=CLEARANCE_CAP * h,
                                     grid=grid))}
        return self._local["index"]

    def _face_grid(self):
        """The faces of M binned in cubes of about one mean edge length, built on first use."""
        self._local_index()
        return self._local["grid"]

    def _face_clusters(self):
        """The faces of M in clusters along a Morton curve, built on first use."""
        from .kernels.block_queries import face_clusters

        index = self._local_index()
        local = self._local  # one read: another thread may build the index meanwhile
        clusters = local.get("clusters")
        if clusters is None:
            clusters = local["clusters"] = face_clusters(index[0])
        return clusters

    def _query(self, points: np.ndarray, guess=None):
        """Squared distances (k,), closest faces (k,) and closest points (k, 3) of M.

        With ``guess`` (a face near each point, or -1), every answer the local search of
        :mod:`meshsmooth.kernels.proximity` certifies is taken from it (over the rings
        N(T)); the rest are searched in a grid of the faces within the distance of the face
        the local search ended at; those too far for that (a mesh that shrinks or
        collapses) are searched in blocks of nearby points from the same face
        (:mod:`meshsmooth.kernels.block_queries`) when they fill at least one block, and
        left to the tree otherwise: the result is the tree's, to rounding, either way.
        """
        if guess is None or len(guess) != len(points):
            d2, face, closest = self._tree.squared_distance(self._V, self._F, points)
            return np.maximum(d2, 0.0), face.astype(np.int64, copy=False), closest
        from .kernels.block_queries import QUERY_BLOCK, block_closest_points
        from .kernels.proximity import warm_closest_points

        index = self._local_index()  # packed faces, rings, clearances
        # the rings first, then the grid where they cannot certify, in one pass
        d2, face, closest, ok = warm_closest_points(points, guess, *index,
                                                    grid=self._face_grid())
        rest = np.flatnonzero(~ok)
        started = (face[rest] >= 0) & np.isfinite(points[rest]).all(axis=1)
        if np.count_nonzero(started) >= QUERY_BLOCK:
            blocked, rest = rest[started], rest[~started]
            d2[blocked], face[blocked], closest[blocked] = block_closest_points(
                points[blocked], face[blocked], self._face_clusters())
        if len(rest):
            d2r, fr, cr = self._tree.squared_distance(self._V, self._F, points[rest])
            d2[rest], face[rest], closest[rest] = np.maximum(d2r, 0.0), fr, cr
        return d2, face, closest

    def _closest_faces(self, centroids: np.ndarray, n_test: np.ndarray, guess=None,
                       found=None) -> np.ndarray:
        """Face of M closest to each centroid; ties resolved by :attr:`ties`, shape (m',).

        ``found``, if given, is a dict that receives the closest faces before tie
        resolution (``"faces"``), the guesses of the next query."""
        _, face, closest = self._query(centroids, guess)
        if found is not None:
            found["faces"] = face
        if self.ties == "first":
            return face
        # the closest point lies on an edge or a vertex of its face when a barycentric
        # coordinate vanishes: every face sharing that edge or vertex is equally close
        return _best_of_ties(closest, self._V, self._F, face, self._topology.vertex_faces,
                             self._normals, n_test)

    def _evaluate(self, test, *, vertices: bool, normals: bool, guesses=None) -> dict:
        """The per-vertex and per-face terms of E_v and E_n; ``guesses`` (a dict, keys
        ``"vertices"`` and ``"centroids"``) seeds the queries and receives their answers."""
        V, F = _test_arrays(test)
        n_test, double_area, centroids = _face_geometry(V, F)
        total = 0.5 * float(double_area.sum())
        if not np.isfinite(total):
            raise MeshValidationError("test mesh: its area overflows; coordinates are too large")
        if not total > 0.0:
            raise MeshValidationError(
                f"test mesh has zero total area ({len(F)} faces): E_v and E_n are undefined"
            )
        out = {"area": total, "double_area": double_area, "normals": n_test}
        g = {} if guesses is None else guesses
        if vertices:
            out["d2"], g["vertices"] = self._squared_distances(V, g.get("vertices"))
        if normals:
            found = {}
            face = self._closest_faces(centroids, n_test, g.get("centroids"), found)
            g["centroids"] = found["faces"]
            # |n(T) - n(T')|^2, zero for a face of no area (no normal, and zero weight)
            out["dev2"] = _normal_deviations(self._normals, face, n_test, double_area)
        out["F"] = F
        return out

    @staticmethod
    def _E_v(ev: dict) -> float:
        # sum_P A(P) d(P)^2 = sum_T A(T) (d0^2 + d1^2 + d2^2): each face once per corner
        # (the corners added in order, as .sum(axis=1) does)
        per_face = _corner_sums(ev["d2"], ev["F"])
        return _finite_sqrt(0.5 * (ev["double_area"] @ per_face) / (3.0 * ev["area"]), "E_v")

    @staticmethod
    def _E_n(ev: dict) -> float:
        return _finite_sqrt(0.5 * (ev["double_area"] @ ev["dev2"]) / ev["area"], "E_n")

    # -- public API ----------------------------------------------------------------------
    def E_v(self, test) -> float:
        """Vertex-based L2 error (eq. 4) of the test mesh M' against M.

        ``sqrt( sum_{P'} A(P') dist(P', M)^2 / (3 A(M')) )``, with A(P') the area of the
        faces of M' incident with P' and A(M') the area of M'.

        Parameters
        ----------
        test : Mesh or tuple (V, F)
            The test mesh M'; (n', 3) vertices, (m', 3) faces.

        Returns
        -------
        float
            In the length unit of the meshes.

        Raises
        ------
        MeshValidationError
            If the test mesh is invalid (non-finite coordinates, empty) or has zero area.
        """
        return self._E_v(self._evaluate(test, vertices=True, normals=False))

    def E_n(self, test) -> float:
        """Normal-based L2 error (eq. 5) of the test mesh M' against M.

        ``sqrt( sum_{T'} A(T') |n(T) - n(T')|^2 / A(M') )``, with T the face of M closest
        to the centroid of T' and unit orientation normals; scale-independent, in [0, 2].

        Parameters
        ----------
        test : Mesh or tuple (V, F)

        Returns
        -------
        float

        Raises
        ------
        MeshValidationError
            As :meth:`E_v`.
        """
        return self._E_n(self._evaluate(test, vertices=False, normals=True))

    def metrics(self, test) -> dict[str, float]:
        """Both errors of the test mesh in one pass: ``{"E_v": float, "E_n": float}``.

        Parameters
        ----------
        test : Mesh or tuple (V, F)

        Returns
        -------
        dict
            Keys ``"E_v"`` (eq. 4) and ``"E_n"`` (eq. 5).
        """
        ev = self._evaluate(test, vertices=True, normals=True)
        return {"E_v": self._E_v(ev), "E_n": self._E_n(ev)}

    def vertex_distances(self, test) -> np.ndarray:
        """Distance ``dist(P', M)`` of every vertex of the test mesh, shape (n',).

        The per-vertex field behind E_v, for colouring M' (the paper's Fig. 2).
        """
        V, _ = _test_arrays(test)
        return np.sqrt(self._squared_distances(V)[0])

    def face_normal_deviations(self, test) -> np.ndarray:
        """``|n(T) - n(T')|`` for every face T' of the test mesh, shape (m',).

        The per-face field behind E_n, in [0, 2], for colouring M' (the paper's Fig. 2).
        A zero-area face of M' has no normal and gets 0. Raises as :meth:`E_n`.
        """
        ev = self._evaluate(test, vertices=False, normals=True)
        return np.sqrt(ev["dev2"])


class Tracker:
    """E_v and E_n of a sequence of test meshes against one :class:`Reference`, fast when
    each mesh is close to the previous one (the iterates of a smoothing run).

    Every closest-point query starts from the face of M found for the same vertex or face
    centroid in the previous mesh, and keeps the answer of the local search only where
    the clearances of the reference certify it (:mod:`meshsmooth.kernels.proximity`); a
    search in a grid of its faces, or the tree, answers the rest. The values are those of
    :meth:`Reference.metrics`, to rounding. The first mesh, and a mesh whose vertex or face
    count differs from the previous one, is measured with the tree alone.

    Parameters
    ----------
    reference : Reference

    Examples
    --------
    >>> from meshsmooth import models
    >>> sphere = models.icosphere(2)
    >>> track = Reference(sphere).tracker()
    >>> [round(track.metrics(sphere.with_vertices(s * sphere.V))["E_v"], 12)
    ...  for s in (1.02, 1.01)]
    [0.02, 0.01]
    """

    def __init__(self, reference: Reference):
        self.reference = reference
        self._guesses: dict = {}
        self._shape = None
        #: Unit face normals (m', 3) of the last test mesh measured (zero for zero-area
        #: faces; those of :func:`meshsmooth.geometry.unit_face_normals`, bit for bit), or
        #: None before the first.
        self.normals = None

    def metrics(self, test) -> dict[str, float]:
        """``{"E_v": float, "E_n": float}`` of the next test mesh (see
        :meth:`Reference.metrics`)."""
        mesh = as_mesh(test, "test mesh")
        shape = (mesh.n_vertices, mesh.n_faces)
        if shape != self._shape:
            self._guesses, self._shape = {}, shape
        guesses = dict(self._guesses)
        ev = self.reference._evaluate(mesh, vertices=True, normals=True, guesses=guesses)
        self._guesses, self.normals = guesses, ev["normals"]
        return {"E_v": self.reference._E_v(ev), "E_n": self.reference._E_n(ev)}


# -- per-face kernels: numba loops, each with the plain numpy version it must agree with ----
def _face_geometry_numpy(V: np.ndarray, F: np.ndarray):
    """Unit normals (m, 3; zero for zero-area faces), twice the areas (m,), centroids (m, 3)."""
    normals, areas = unit_face_normals(V, F)
    return normals, 2.0 * areas, (V[F[:, 0]] + V[F[:, 1]] + V[F[:, 2]]) / 3.0


def _on_feature_numpy(points: np.ndarray, V: np.ndarray, F: np.ndarray, face: np.ndarray):
    """Which barycentric coordinates of ``points`` in their faces ``F[face]`` are below
    ``_ON_FEATURE``, shape (k, 3): the point lies on the edge opposite such a corner."""
    tri = V[F[face]]
    a = tri[:, 0]
    e1, e2, ep = tri[:, 1] - a, tri[:, 2] - a, points - a
    d11 = np.einsum("ij,ij->i", e1, e1)
    d12 = np.einsum("ij,ij->i", e1, e2)
    d22 = np.einsum("ij,ij->i", e2, e2)
    dp1 = np.einsum("ij,ij->i", ep, e1)
    dp2 = np.einsum("ij,ij->i", ep, e2)
    denom = d11 * d22 - d12 * d12  # > 0: degenerate faces are not indexed
    v = (d22 * dp1 - d12 * dp2) / denom
    w = (d11 * dp2 - d12 * dp1) / denom
    return np.stack([1.0 - v - w, v, w], axis=1) < _ON_FEATURE


@kernel(contract=False)
def _face_geometry_rows(V, F, normals, double_area, centroids):  # pragma: no cover - compiled
    for f in prange(F.shape[0]):
        i, j, k = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = V[i, 0], V[i, 1], V[i, 2]
        ux, uy, uz = V[j, 0] - ax, V[j, 1] - ay, V[j, 2] - az
        vx, vy, vz = V[k, 0] - ax, V[k, 1] - ay, V[k, 2] - az
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        d = np.sqrt(cx * cx + cy * cy + cz * cz)
        double_area[f] = d
        if d > 0.0:
            normals[f, 0], normals[f, 1], normals[f, 2] = cx / d, cy / d, cz / d
        else:
            normals[f, 0] = normals[f, 1] = normals[f, 2] = 0.0
        centroids[f, 0] = (ax + V[j, 0] + V[k, 0]) / 3.0
        centroids[f, 1] = (ay + V[j, 1] + V[k, 1]) / 3.0
        centroids[f, 2] = (az + V[j, 2] + V[k, 2]) / 3.0


def _face_geometry(V: np.ndarray, F: np.ndarray):
    """:func:`_face_geometry_numpy` in one parallel pass over the faces (the same values,
    each face computed alone)."""
    m = len(F)
    normals, double_area, centroids = np.empty((m, 3)), np.empty(m), np.empty((m, 3))
    with launch(m):
        _face_geometry_rows(V, F, normals, double_area, centroids)
    return normals, double_area, centroids


@kernel(contract=False, parallel=False, inline="always")
def _kept_corners(points, q, V, F, f):  # pragma: no cover - compiled
    """Whether each barycentric coordinate of ``points[q]`` in face ``f`` is at least
    ``_ON_FEATURE`` (the negation of one row of :func:`_on_feature_numpy`, its sums taken
    in order)."""
    a, b, c = F[f, 0], F[f, 1], F[f, 2]
    d11 = d12 = d22 = dp1 = dp2 = 0.0
    for x in range(3):
        e1 = V[b, x] - V[a, x]
        e2 = V[c, x] - V[a, x]
        ep = points[q, x] - V[a, x]
        d11 += e1 * e1
        d12 += e1 * e2
        d22 += e2 * e2
        dp1 += ep * e1
        dp2 += ep * e2
    denom = d11 * d22 - d12 * d12
    v = (d22 * dp1 - d12 * dp2) / denom
    w = (d11 * dp2 - d12 * dp1) / denom
    return not (1.0 - v - w < _ON_FEATURE), not (v < _ON_FEATURE), not (w < _ON_FEATURE)


def _best_of_ties_numpy(points, V, F, face, vertex_faces, normals, n_test):
    """The faces ``face`` (k,) of M with every tie resolved (``ties="best"``): where the
    closest point ``points`` (k, 3) lies on an edge or a vertex of its face
    (:func:`_on_feature_numpy`), the face sharing that feature whose normal is closest to
    ``n_test`` (k, 3), the first in the order of ``vertex_faces`` among equals."""
    on = _on_feature_numpy(points, V, F, face)
    tied = np.flatnonzero(on[:, 0] | on[:, 1] | on[:, 2])  # (a tenth of on.any(axis=1))
    if len(tied) == 0:
        return face
    corners = F[face[tied]]  # (t, 3)
    keep_corner = ~on[tied]
    # the feature: an edge (two corners kept) or a vertex (one kept)
    u = np.where(keep_corner[:, 0], corners[:, 0],
                 np.where(keep_corner[:, 1], corners[:, 1], corners[:, 2]))
    w = np.where(keep_corner.sum(axis=1) == 2,
                 np.where(keep_corner[:, 2], corners[:, 2], corners[:, 1]), -1)
    # candidates: the faces around u that also contain w (edge uw) or all of them (w = -1)
    indptr, vf = vertex_faces
    start, count = indptr[u], indptr[u + 1] - indptr[u]
    owner = np.repeat(np.arange(len(tied)), count)
    cand = vf[np.repeat(start - np.cumsum(count) + count, count) + np.arange(count.sum())]
    shares = (w[owner] < 0) | (F[cand] == w[owner, None]).any(axis=1)
    owner, cand = owner[shares], cand[shares]
    a, b = normals[cand], n_test[tied[owner]]
    score = (a[:, 0] * b[:, 0] + a[:, 2] * b[:, 2]) + a[:, 1] * b[:, 1]  # as _dot3 sums
    order = np.lexsort((-score, owner))  # best score first within each tied centroid
    first_of_owner = np.flatnonzero(np.r_[True, np.diff(owner[order]) != 0])
    out = face.copy()
    out[tied] = cand[order[first_of_owner]]
    return out


@kernel(contract=False, parallel=False, inline="always")
def _dot3(a, i, b, j):  # pragma: no cover - compiled
    """``a[i] . b[j]`` summed as ``(a0 b0 + a2 b2) + a1 b1``: the order in which numpy's
    ``einsum("ij,ij->i")`` sums a row of three on x86 (its two-lane loop adds the first and
    the third product, then the second; on aarch64 it fuses them), which E_n used before."""
    return (a[i, 0] * b[j, 0] + a[i, 2] * b[j, 2]) + a[i, 1] * b[j, 1]


@kernel(contract=False)
def _tie_rows(points, V, F, face, vf_indptr, vf, normals, n_test,
              out):  # pragma: no cover - compiled; see _best_of_ties_numpy
    for q in prange(points.shape[0]):
        f = face[q]
        out[q] = f
        keep0, keep1, keep2 = _kept_corners(points, q, V, F, f)
        kept = int(keep0) + int(keep1) + int(keep2)
        if kept == 3:
            continue
        c0, c1, c2 = F[f, 0], F[f, 1], F[f, 2]
        u = c0 if keep0 else (c1 if keep1 else c2)
        w = (c2 if keep2 else c1) if kept == 2 else -1
        best = -np.inf
        chosen = -1
        for t in range(vf_indptr[u], vf_indptr[u + 1]):
            g = vf[t]
            if w >= 0 and F[g, 0] != w and F[g, 1] != w and F[g, 2] != w:
                continue
            score = _dot3(normals, g, n_test, q)
            # the largest score, the first of equals; a NaN only where all are (as lexsort)
            if chosen < 0 or score > best or (best != best and score == score):
                best = score
                chosen = g
        out[q] = chosen if chosen >= 0 else f  # (f itself is always a candidate)


def _best_of_ties(points, V, F, face, vertex_faces, normals, n_test):
    """:func:`_best_of_ties_numpy` in one parallel pass over the points: the same faces."""
    out = np.empty(len(face), dtype=np.int64)
    with launch(len(points)):
        _tie_rows(points, V, F, face, vertex_faces[0], vertex_faces[1], normals, n_test, out)
    return out


@kernel(contract=False)
def _deviation_rows(normals, face, n_test, double_area, out):  # pragma: no cover - compiled
    for q in prange(face.shape[0]):
        if double_area[q] == 0.0:
            out[q] = 0.0
            continue
        d0 = normals[face[q], 0] - n_test[q, 0]
        d1 = normals[face[q], 1] - n_test[q, 1]
        d2 = normals[face[q], 2] - n_test[q, 2]
        out[q] = (d0 * d0 + d2 * d2) + d1 * d1  # the order of _dot3


def _normal_deviations(normals, face, n_test, double_area):
    """``|normals[face] - n_test|^2`` (k,), 0 where ``double_area`` is 0, in one parallel
    pass (summed as :func:`_dot3`: numpy's einsum of the differences with itself on x86, to
    the bit)."""
    out = np.empty(len(face))
    with launch(len(face)):
        _deviation_rows(normals, face, n_test, double_area, out)
    return out


@kernel
def _corner_sum_rows(values, F, out):  # pragma: no cover - compiled
    for f in prange(F.shape[0]):
        out[f] = (values[F[f, 0]] + values[F[f, 1]]) + values[F[f, 2]]


def _corner_sums(values, F):
    """``values[F[:, 0]] + values[F[:, 1]] + values[F[:, 2]]`` (m,) in one parallel pass (sums
    only: the same bits)."""
    out = np.empty(len(F))
    with launch(len(F)):
        _corner_sum_rows(values, F, out)
    return out


def _finite_sqrt(value: float, name: str) -> float:
    if not np.isfinite(value):
        raise MeshValidationError(f"{name} overflows: coordinates of the meshes are too large")
    return float(np.sqrt(value))


def error_metrics(reference, test) -> dict[str, float]:
    """E_v and E_n of ``test`` against ``reference``, in one call.

    Parameters
    ----------
    reference : Mesh, tuple (V, F), another library's mesh or Reference
        The reference mesh M (any object :func:`meshsmooth.peers.as_mesh` accepts). Build a :class:`Reference` once instead when comparing many
        test meshes with the same reference.
    test : Mesh, tuple (V, F) or another library's mesh
        The test mesh M'.

    Returns
    -------
    dict
        ``{"E_v": float, "E_n": float}``, eqs. (4) and (5) of the paper.

    Examples
    --------
    >>> from meshsmooth import models
    >>> m = models.icosphere(1)
    >>> error_metrics(m, m)
    {'E_v': 0.0, 'E_n': 0.0}
    """
    ref = reference if isinstance(reference, Reference) else Reference(reference)
    return ref.metrics(test)
