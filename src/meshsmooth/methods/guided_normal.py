"""Guided mesh normal filtering (Zhang, Deng, Zhang, Bouaziz and Liu 2015).

One iteration is one normal-filter pass followed by the vertex update.

Patches and their consistency (Sec. 4.1)
    The patch ``P_j`` of face ``j`` is its ring: the faces sharing a vertex with ``j``, ``j``
    included (:attr:`~meshsmooth.topology.Topology.face_rings`). Its consistency is

        H(P) = D(P) R(P),   D(P) = max_{a, b in P} |n_a - n_b|,
        R(P) = max_{e in E_P} phi(e) / (eps + sum_{e in E_P} phi(e)),

    ``E_P`` the edges of the mesh whose two faces are both in ``P``, ``phi(e) = |n_a - n_b|``
    the normal jump across ``e`` and ``eps = 1e-9``: a patch is consistent (small ``H``)
    when its normals vary little (small ``D``) or vary through many small jumps rather than
    one sharp edge (small ``R``). A perfectly flat patch has ``H = 0``.
Guidance normals (Sec. 4.1)
    The guidance ``g_i`` of face ``i`` is the normalized area-weighted mean normal of the most
    consistent patch among those containing ``i`` (the patches of the faces of ``i``'s ring;
    ties go to the face of smallest index): near a sharp edge it comes from a patch on the
    face's own side of the edge.
Joint bilateral filter (Sec. 4.2, eq. (4))
    ``n_i <- normalize( sum_{j in Omega_i} A_j K_s(|c_i - c_j|) K_r(|g_i - g_j|) n_j )``,
    ``K(d) = exp(-d^2 / (2 sigma^2))``, ``c`` the centroids, ``A`` the areas and ``n`` the
    normals at the current positions. ``Omega_i`` (computed once, on the input mesh) is the
    geometric neighbourhood: the faces reachable from ``i`` through ring-adjacent faces whose
    centroids all lie within ``radius`` of ``c_i`` (``i`` included); or, with
    ``neighbourhood="topological"``, the ring of ``i``.
Vertex update
    ``vertex_steps`` steps of the shared update (:mod:`.vertex_update`) towards the
    filtered normals.

Defaults and units
------------------
The article's program measures ``sigma_s`` and the radius in mean distances between the
centroids of edge-adjacent faces (``sigma_s`` = 1, radius = 2 of them), takes ``sigma_r =
0.35``, 20 normal iterations ("the default run") and 10 vertex iterations per normal
iteration. meshsmooth measures lengths in mean edge lengths ``h`` of the input mesh (so that
the method is scale-invariant like the others); on an equilateral mesh the centroid distance
is ``h / sqrt(3)``, hence the defaults ``sigma_s = 0.5774`` and ``radius = 1.1547``.

References
----------
W. Zhang, B. Deng, J. Zhang, S. Bouaziz, L. Liu, "Guided mesh normal filtering", Computer
Graphics Forum 34(7) (Pacific Graphics 2015), eqs. (2)-(4).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry import face_centroids, unit_face_normals
from ..autoparam import AutoParameter
from .base import FIX_BOUNDARY, Param, Smoother, positive
from .normal_filter import face_ring_matrix
from .vertex_update import VertexUpdate
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = [
    "geometric_neighbourhoods",
    "patch_consistency",
    "guidance_normals",
    "joint_bilateral",
    "GuidedNormalSmoother",
]


def _unit_rows(X: np.ndarray) -> np.ndarray:
    norm = np.sqrt(np.einsum("ij,ij->i", X, X))
    inv = np.divide(1.0, norm, out=np.zeros_like(norm), where=norm > 0)
    return X * inv[:, None]


def geometric_neighbourhoods(topology, C: np.ndarray, radius: float):
    """The geometric neighbourhood of every face, as a CSR pair ``(indptr, faces)``.

    Face ``j`` is in the neighbourhood of ``i`` when a chain of ring-adjacent faces leads from
    ``i`` to ``j`` with every centroid within ``radius`` of ``c_i`` (``i`` itself included):
    a breadth-first search from ``i`` that stops at faces outside the ball.

    Parameters
    ----------
    topology : Topology
    C : (m, 3) float array
        Face centroids.
    radius : float
        Absolute radius.

    Returns
    -------
    indptr : (m + 1,) int64 array
    faces : (nnz,) int64 array
        Rows by increasing face index.
    """
    import scipy.sparse as sp

    m = topology.n_faces
    R = face_ring_matrix(topology)
    reached = sp.identity(m, format="csr")
    while True:
        grown = (reached @ R).tocoo()
        rows, cols = grown.row, grown.col
        d = C[rows] - C[cols]
        keep = np.einsum("ij,ij->i", d, d) <= radius * radius
        nxt = sp.csr_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(m, m))
        if nxt.nnz == reached.nnz:
            break
        reached = nxt
    reached.sort_indices()
    return reached.indptr.astype(np.int64), reached.indices.astype(np.int64)


def patch_consistency(N: np.ndarray, A: np.ndarray, topology, *, eps: float = 1e-9):
    """Consistency ``H(P_j)`` and mean normal of the patch (ring) of every face.

    Parameters
    ----------
    N : (m, 3) float array
        Unit face normals (zero for zero-area faces).
    A : (m,) float array
        Face areas.
    topology : Topology
    eps : float

    Returns
    -------
    H : (m,) float array
        ``D(P) R(P)`` (module notes).
    G : (m, 3) float array
        Normalized ``sum_{a in P} A_a n_a``.
    """
    ring = face_ring_matrix(topology)
    G = _unit_rows(ring @ (A[:, None] * N))
    indptr, faces = topology.face_rings
    spread = np.zeros(len(N))
    for j in range(len(N)):
        P = N[faces[indptr[j]:indptr[j + 1]]]
        diff = P[:, None, :] - P[None, :, :]
        spread[j] = np.sqrt((diff**2).sum(axis=2).max())
    _, pairs = topology.interior_edges
    f, g = pairs[:, 0] // 3, pairs[:, 1] // 3
    tv = np.linalg.norm(N[f] - N[g], axis=1)
    inner = ring[:, f].multiply(ring[:, g]).tocsr()      # (m, k2): edge e inside patch j
    tv_sum = inner @ tv
    tv_max = inner.multiply(tv[None, :]).tocsr().max(axis=1).toarray().ravel()
    return spread * tv_max / (eps + tv_sum), G


def guidance_normals(H: np.ndarray, G: np.ndarray, topology) -> np.ndarray:
    """(m, 3): for each face, the mean normal ``G[j]`` of the patch of smallest ``H`` among
    the patches containing it (``j`` in its ring; the smallest index on ties)."""
    indptr, faces = topology.face_rings
    out = np.empty_like(G)
    for i in range(len(G)):
        candidates = faces[indptr[i]:indptr[i + 1]]
        out[i] = G[candidates[np.argmin(H[candidates])]]
    return out


def joint_bilateral(C, N, A, guide, neighbourhood, sigma_s: float, sigma_r: float):
    """Joint bilateral filter of the face normals guided by ``guide`` (eq. (4)).

    Parameters
    ----------
    C, N, guide : (m, 3) float arrays
        Centroids, unit normals and guidance normals.
    A : (m,) float array
        Areas.
    neighbourhood : tuple
        CSR pair ``(indptr, faces)`` of the faces filtered into each face.
    sigma_s, sigma_r : float
        Absolute spatial and range widths.

    Returns
    -------
    (m, 3) float array
        Unit filtered normals (zero where every weight vanishes).
    """
    indptr, cols = neighbourhood
    rows = np.repeat(np.arange(len(N)), np.diff(indptr))
    dc = C[rows] - C[cols]
    dg = guide[rows] - guide[cols]
    w = A[cols] * np.exp(-(np.einsum("ij,ij->i", dc, dc) * (0.5 / sigma_s**2)
                           + np.einsum("ij,ij->i", dg, dg) * (0.5 / sigma_r**2)))
    out = np.stack([np.bincount(rows, weights=w * N[cols, k], minlength=len(N))
                    for k in range(3)], axis=1)
    return _unit_rows(out)


class GuidedNormalSmoother(Smoother):
    """Guided mesh normal filtering: one iteration is one guided joint bilateral pass over
    the face normals and ``vertex_steps`` vertex updates."""

    family = "normal filters"
    auto_plateau = 0.005  # their D levels off while E_n still falls (AUTOSTOP.md)
    auto_partial_step = False  # a fraction of a fit to filtered normals is no filter

    name = "guided-normal"
    auto_stop_factor = 1.2  # the automatic stop's c for the normal-field filters (autostop)
    summary = ("guided normal filtering: joint bilateral filter of the face normals guided "
               "by the most consistent patch, then vertex update (Zhang et al. 2015)")
    reference = ("W. Zhang, B. Deng, J. Zhang, S. Bouaziz, L. Liu, \"Guided mesh normal "
                 "filtering\", Computer Graphics Forum 34(7), Pacific Graphics 2015")
    style = PlotStyle("p", "\u2b20", "guided normal filter", "#17becf")
    #: the article's number of normal iterations
    default_iterations = 20
    #: iterations="auto" chooses the range width among these (docs/choices.md)
    auto_parameter = AutoParameter("sigma_r", (0.2, 0.35, 0.5, 0.7))
    parameters = (
        Param("sigma_s", 0.5774, "width of the spatial Gaussian, in mean edge lengths of the "
              "input mesh", check=positive, requirement="> 0",
              peer="article: 1 mean distance of adjacent face centroids"),
        Param("sigma_r", 0.35, "width of the range Gaussian on guidance normal differences",
              check=positive, requirement="> 0", peer="article: sigma_r"),
        Param("radius", 1.1547, "radius of the geometric neighbourhood, in mean edge lengths "
              "of the input mesh", check=positive, requirement="> 0",
              peer="article: 2 mean distances of adjacent face centroids"),
        Param("neighbourhood", "geometric", "faces filtered into a face: within the radius "
              "(geometric) or its ring (topological)", kind="choice",
              choices=("geometric", "topological")),
        Param("vertex_steps", 10, "vertex updates per iteration", kind="int",
              check=positive, requirement="> 0", peer="article: vertex iteration number"),
        FIX_BOUNDARY,
    )

    def _setup(self) -> None:
        from ..kernels.guided import GuidedKernels, ball_neighbourhoods

        mesh = self.mesh
        h = mesh.mean_edge_length
        self.sigma_s = self.params["sigma_s"] * h
        if self.params["neighbourhood"] == "geometric":
            self.neighbourhood = ball_neighbourhoods(
                mesh.topology, face_centroids(mesh.V, mesh.F), self.params["radius"] * h)
        else:
            self.neighbourhood = mesh.topology.face_rings
        self._kernels = GuidedKernels(mesh.topology, self.neighbourhood)
        self._update = VertexUpdate(mesh.F, mesh.n_vertices, self.fixed)

    def filtered_normals(self, V: np.ndarray) -> np.ndarray:
        """(m, 3) filtered face normals at positions ``V`` (n, 3), on the kernels."""
        from ..kernels.normal_fields import face_geometry

        N, A, C = face_geometry(V, self.mesh.F)
        k = self._kernels
        guide = k.guidance(*k.consistency(N, A))
        return k.filter(C, N, A, guide, self.sigma_s, self.params["sigma_r"])

    def reference_filtered_normals(self, V: np.ndarray) -> np.ndarray:
        """:meth:`filtered_normals` with the numpy functions of this module."""
        F, topo = self.mesh.F, self.mesh.topology
        N, A = unit_face_normals(V, F)
        guide = guidance_normals(*patch_consistency(N, A, topo), topo)
        return joint_bilateral(face_centroids(V, F), N, A, guide, self.neighbourhood,
                               self.sigma_s, self.params["sigma_r"])

    def _step(self, V: np.ndarray) -> np.ndarray:
        return self._update.run(V, self.filtered_normals(V), self.params["vertex_steps"])

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration with the numpy reference of the normal filter (fixed rows not yet
        put back)."""
        return self._update.run(V, self.reference_filtered_normals(V),
                                self.params["vertex_steps"])
