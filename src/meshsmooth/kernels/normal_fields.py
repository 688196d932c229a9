"""Kernels of the two-stage denoisers: weighted ring means of face normals (Step 1) and the
vertex update towards target normals (Step 2).

The loops run in the mesh's own numbering (no renumbering) over CSR pairs of
:class:`~meshsmooth.topology.Topology`:

* :func:`vertex_fit` — one update of every movable vertex ``i``,

      x_i <- x_i + 1/|F_i| sum_{T in F_i} m_T (m_T . (c_T - x_i)),

  ``F_i`` the faces around ``i`` (``Topology.vertex_faces``) and ``c_T`` the centroid of
  ``T``, in one pass over the vertices that reads the two other corners of each face
  (:func:`~meshsmooth.kernels.connectivity.next_corners`, computed once per mesh); also the
  fit of the two-step filter of :mod:`meshsmooth.kernels.two_step`;
  the reference is ``VertexUpdate.reference_step`` of
  :mod:`meshsmooth.methods.vertex_update`;
* :func:`face_geometry` — unit normals, areas and centroids of the faces in one pass;
* :func:`ring_filter` — ``m_T = normalize(sum_{S in N(T)} w(T, S) n_S)`` over the face ring
  ``N(T)`` (``Topology.face_rings``), with the weights of Sun et al. 2007
  (``w = max(0, n_T . n_S - T)^2``, :data:`SUN`) or of the bilateral normal filter of Zheng
  et al. 2011 (``w = A_S exp(-|c_T - c_S|^2 / 2 sigma_c^2) exp(-|n_T - n_S|^2 / 2
  sigma_s^2)``, :data:`BILATERAL`) or of MeshLab's two-step smoothing (``w = max(0,
  clamp(n_T . n_S, c, 1) - s)^2``, :data:`CLAMPED`; the reference is
  :func:`meshsmooth.methods.two_step.two_step_iteration`). Where the weighted sum vanishes,
  the face keeps its own normal (with :data:`CLAMPED`: gets a zero normal). The references are the numpy filters of :mod:`meshsmooth.methods.sun07` and
  :mod:`meshsmooth.methods.bilateral_normal`.

Every output element is written by one loop iteration and sums run in CSR order, so results
do not depend on the number of threads.

References
----------
G. Taubin, "Linear anisotropic mesh filtering", IBM Research Report RC22213, 2001.
X. Sun, P. L. Rosin, R. R. Martin, F. C. Langbein, "Fast and effective feature-preserving
mesh denoising", IEEE TVCG 13(5), 2007.
Y. Zheng, H. Fu, O. K.-C. Au, C.-L. Tai, "Bilateral normal filtering for mesh denoising",
IEEE TVCG 17(10), 2011.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import BLOCK, kernel, launch, serial_kernel
from .normals import _cross3, _edges

__all__ = ["SUN", "BILATERAL", "CLAMPED", "vertex_fit", "ring_filter",
           "face_geometry"]

#: a face with |e1 x e2| <= this * |e1| |e2| gets a zero normal in :func:`face_geometry`
_DEGENERATE = 1e-14

_NO_ROWS, _NO_AREAS = np.zeros((1, 3)), np.zeros(1)  # centroids and areas, unused

#: weight kind of :func:`ring_filter`: Sun et al.'s thresholded cosine
SUN = 0
#: weight kind of :func:`ring_filter`: Zheng et al.'s bilateral weight
BILATERAL = 1
#: weight kind of :func:`ring_filter`: MeshLab's clamped threshold (the two-step filter)
CLAMPED = 2


@serial_kernel
def _fit_rows(start, stop, vf_indptr, vf_faces, corners, movable, X, M, out):
    """Rows ``start:stop`` of :func:`_vertex_fit`."""
    third = 1.0 / 3.0
    for r in range(np.uint64(start), np.uint64(stop)):
        x0 = X[r, 0]
        x1 = X[r, 1]
        x2 = X[r, 2]
        a = vf_indptr[r]
        b = vf_indptr[r + np.uint64(1)]
        if movable[r] and b > a:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for t in range(a, b):
                f = vf_faces[t]
                j = corners[t, 0]
                k = corners[t, 1]
                m0 = M[f, 0]
                m1 = M[f, 1]
                m2 = M[f, 2]
                # m . (c_T - x_r), with c_T - x_r = (x_j + x_k - 2 x_r) / 3
                d = third * (m0 * (X[j, 0] + X[k, 0] - 2.0 * x0)
                             + m1 * (X[j, 1] + X[k, 1] - 2.0 * x1)
                             + m2 * (X[j, 2] + X[k, 2] - 2.0 * x2))
                s0 += m0 * d
                s1 += m1 * d
                s2 += m2 * d
            inv = 1.0 / (b - a)
            x0 += s0 * inv
            x1 += s1 * inv
            x2 += s2 * inv
        out[r, 0] = x0
        out[r, 1] = x1
        out[r, 2] = x2


@kernel
def _vertex_fit(vf_indptr, vf_faces, corners, movable, X, M, out):
    """``x_r += 1/|F_r| sum_T m_T (m_T . (c_T - x_r))`` for the movable vertices, by blocks
    of rows (``corners[t]``: the two other corners of the face ``vf_faces[t]``)."""
    n = len(vf_indptr) - 1
    for k in prange((n + BLOCK - 1) // BLOCK):
        _fit_rows(k * BLOCK, min(n, (k + 1) * BLOCK), vf_indptr, vf_faces, corners, movable,
                  X, M, out)


def vertex_fit(X, targets, vertex_faces, corners, movable, *, out) -> np.ndarray:
    """One vertex update (module notes) into ``out`` (n, 3), distinct from ``X``.

    ``vertex_faces`` is the CSR pair of the faces at each vertex and ``corners`` (3m, 2) the
    two other corners of each of those faces, in the same order
    (:func:`~meshsmooth.kernels.connectivity.next_corners`); every row sums its faces in
    that order.
    """
    indptr, vf = vertex_faces
    with launch(len(X)):
        _vertex_fit(indptr, vf, corners, movable, X, targets, out)
    return out


@kernel
def _face_geometry(faces, X, N, A, C):
    for f in prange(len(faces)):
        i = faces[f, 0]
        j = faces[f, 1]
        k = faces[f, 2]
        e0, e1, e2, g0, g1, g2 = _edges(X, i, j, k)
        c0, c1, c2 = _cross3(e0, e1, e2, g0, g1, g2)
        norm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        # a face whose corner angle has a sine below round-off is degenerate: zero normal
        # (the fused products of the kernel leave ~1e-17 where numpy's cross gives 0)
        sides = math.sqrt((e0 * e0 + e1 * e1 + e2 * e2) * (g0 * g0 + g1 * g1 + g2 * g2))
        inv = 1.0 / norm if norm > _DEGENERATE * sides else 0.0
        N[f, 0] = c0 * inv
        N[f, 1] = c1 * inv
        N[f, 2] = c2 * inv
        A[f] = 0.5 * norm
        C[f, 0] = (X[i, 0] + X[j, 0] + X[k, 0]) / 3.0
        C[f, 1] = (X[i, 1] + X[j, 1] + X[k, 1]) / 3.0
        C[f, 2] = (X[i, 2] + X[j, 2] + X[k, 2]) / 3.0


def face_geometry(X: np.ndarray, faces: np.ndarray):
    """Unit normals (m, 3; zero for a face of zero area or with a corner angle whose sine
    is below 1e-14), areas (m,) and centroids (m, 3) of the faces, in one pass; the reference is :func:`meshsmooth.geometry.unit_face_normals`
    with :func:`meshsmooth.geometry.face_centroids`."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    m = len(faces)
    N, A, C = np.empty((m, 3)), np.empty(m), np.empty((m, 3))
    with launch(m):
        _face_geometry(faces, X, N, A, C)
    return N, A, C


@kernel
def _ring_filter(ring_indptr, ring, N, C, A, kind, p0, p1, out):
    for f in prange(len(ring_indptr) - 1):
        n0 = N[f, 0]
        n1 = N[f, 1]
        n2 = N[f, 2]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for q in range(ring_indptr[f], ring_indptr[f + 1]):
            g = ring[q]
            dot = n0 * N[g, 0] + n1 * N[g, 1] + n2 * N[g, 2]
            if kind == 0:
                w = dot - p0
                w = w * w if w > 0.0 else 0.0
            elif kind == 2:
                w = max(min(max(dot, p1), 1.0) - p0, 0.0)
                w = w * w
            else:
                c0 = C[f, 0] - C[g, 0]
                c1 = C[f, 1] - C[g, 1]
                c2 = C[f, 2] - C[g, 2]
                e0 = n0 - N[g, 0]
                e1 = n1 - N[g, 1]
                e2 = n2 - N[g, 2]
                w = A[g] * math.exp(-(c0 * c0 + c1 * c1 + c2 * c2) * p0
                                    - (e0 * e0 + e1 * e1 + e2 * e2) * p1)
            s0 += w * N[g, 0]
            s1 += w * N[g, 1]
            s2 += w * N[g, 2]
        norm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if norm > 0.0:
            out[f, 0] = s0 / norm
            out[f, 1] = s1 / norm
            out[f, 2] = s2 / norm
        elif kind == 2:
            out[f, 0] = 0.0
            out[f, 1] = 0.0
            out[f, 2] = 0.0
        else:
            out[f, 0] = n0
            out[f, 1] = n1
            out[f, 2] = n2


def ring_filter(normals: np.ndarray, face_rings, *, kind: int, threshold: float = 0.0,
                clamp: float = 0.0, centroids: np.ndarray | None = None,
                areas: np.ndarray | None = None, sigma_c: float = 1.0, sigma_s: float = 1.0,
                out: np.ndarray | None = None) -> np.ndarray:
    """Weighted, normalized ring means of the face normals (module notes).

    Parameters
    ----------
    normals : (m, 3) float64 array
        Unit face normals (zero rows for zero-area faces).
    face_rings : tuple of (m + 1,) and (k,) int arrays
        ``N(T)`` of each face, CSR.
    kind : {SUN, BILATERAL, CLAMPED}
    threshold : float
        Sun et al.'s ``T`` (kind ``SUN``), the cosine threshold ``s`` (kind ``CLAMPED``).
    clamp : float
        Lower clamp ``c`` of the cosine (kind ``CLAMPED``).
    centroids : (m, 3) float64 array
        Face centroids (kind ``BILATERAL``).
    areas : (m,) float64 array
        Face areas (kind ``BILATERAL``).
    sigma_c, sigma_s : float
        Absolute widths of the spatial and the normal Gaussian (kind ``BILATERAL``).

    out : (m, 3) float64 array, optional
        Where to write the result (not ``normals``).

    Returns
    -------
    (m, 3) float64 array
    """
    N = np.ascontiguousarray(normals, dtype=np.float64)
    m = len(N)
    if kind in (SUN, CLAMPED):
        C, A, p0, p1 = _NO_ROWS, _NO_AREAS, float(threshold), float(clamp)
    elif kind == BILATERAL:
        C = np.ascontiguousarray(centroids, dtype=np.float64)
        A = np.ascontiguousarray(areas, dtype=np.float64)
        p0, p1 = 0.5 / sigma_c**2, 0.5 / sigma_s**2
    else:
        raise ValueError(f"unknown weight kind {kind!r}")
    out = np.empty_like(N) if out is None else out
    indptr, ring = face_rings
    with launch(m):
        _ring_filter(indptr, ring, N, C, A, int(kind), p0, p1, out)
    return out
