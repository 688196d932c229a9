"""Kernels of the guided mesh normal filter (Zhang et al. 2015): the per-face passes of one
normal-filter iteration.

Faces are in the mesh's own numbering; rings and neighbourhoods are CSR pairs whose rows
list faces by increasing index (:attr:`meshsmooth.topology.Topology.face_rings`). Each pass
writes every output row from one loop iteration only, so results do not depend on the
thread count. The references are the numpy functions of
:mod:`meshsmooth.methods.guided_normal` (``patch_consistency``, ``guidance_normals``,
``joint_bilateral``), which compute the same quantities with sparse products.

References
----------
W. Zhang, B. Deng, J. Zhang, S. Bouaziz, L. Liu, "Guided mesh normal filtering", Computer
Graphics Forum 34(7) (Pacific Graphics 2015), Sec. 4, eqs. (2)-(4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import BLOCK, kernel, launch, serial_kernel
from .normals import store_unit

__all__ = ["CONSISTENCY_EPS", "GuidedKernels", "ball_neighbourhoods", "opposite_faces"]

#: epsilon of the relative-TV factor R(P) = max_tv / (eps + sum_tv) of the consistency measure
CONSISTENCY_EPS = 1e-9


@serial_kernel(inline="always")
def _dist2(X, a, b):
    """``|X[a] - X[b]|^2`` for rows of an (k, 3) array."""
    d0 = X[a, 0] - X[b, 0]
    d1 = X[a, 1] - X[b, 1]
    d2 = X[a, 2] - X[b, 2]
    return d0 * d0 + d1 * d1 + d2 * d2


@serial_kernel
def _consistency_block(lo, hi, ring_indptr, ring, opposite, N, A, eps, H, G):
    """Faces ``lo .. hi - 1`` of :func:`_patch_consistency`."""
    inside = np.full(len(ring_indptr) - 1, -1, dtype=np.int64)  # inside[a] == j: a in P_j
    for j in range(lo, hi):
        start = ring_indptr[j]
        end = ring_indptr[j + 1]
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        top = 0.0
        for p in range(start, end):
            a = ring[p]
            inside[a] = j
            s0 += A[a] * N[a, 0]
            s1 += A[a] * N[a, 1]
            s2 += A[a] * N[a, 2]
            for q in range(p + 1, end):
                top = max(top, _dist2(N, a, ring[q]))
        store_unit(G, j, s0, s1, s2)
        # the edges of the patch: both faces in the ring, counted from the smaller face
        tv_sum = 0.0
        tv_max = 0.0
        for p in range(start, end):
            a = ring[p]
            for c in range(3):
                b = opposite[3 * a + c]
                if b > a and inside[b] == j:
                    tv = math.sqrt(_dist2(N, a, b))
                    tv_sum += tv
                    tv_max = max(tv_max, tv)
        H[j] = math.sqrt(top) * tv_max / (eps + tv_sum)


@kernel
def _patch_consistency(ring_indptr, ring, opposite, N, A, eps, H, G, block):
    """Per face ``j``: the consistency ``H(P_j) = D(P_j) R(P_j)`` of its patch (the faces of
    its ring) and the normalized area-weighted mean normal ``G[j]`` of that patch; by blocks
    of ``block`` faces."""
    m = len(ring_indptr) - 1
    for b in prange((m + block - 1) // block):
        _consistency_block(b * block, min(m, (b + 1) * block), ring_indptr, ring, opposite,
                           N, A, eps, H, G)


@kernel
def _guidance(ring_indptr, ring, H, G, out):
    """Per face: the mean normal of the most consistent patch containing it (the first of
    smallest ``H`` in ring order)."""
    for i in prange(len(ring_indptr) - 1):
        best = ring[ring_indptr[i]]
        for p in range(ring_indptr[i] + 1, ring_indptr[i + 1]):
            j = ring[p]
            if H[j] < H[best]:
                best = j
        out[i, 0] = G[best, 0]
        out[i, 1] = G[best, 1]
        out[i, 2] = G[best, 2]


@kernel
def _joint_bilateral(nb_indptr, nb, C, N, A, guide, inv_2ss, inv_2sr, out):
    """Per face ``i``: normalized ``sum_j A_j K_s(|c_i - c_j|) K_r(|g_i - g_j|) n_j`` over its
    neighbourhood, Gaussian kernels ``exp(-d^2 / (2 sigma^2))``."""
    for i in prange(len(nb_indptr) - 1):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for p in range(nb_indptr[i], nb_indptr[i + 1]):
            j = nb[p]
            w = A[j] * math.exp(-(_dist2(C, i, j) * inv_2ss + _dist2(guide, i, j) * inv_2sr))
            s0 += w * N[j, 0]
            s1 += w * N[j, 1]
            s2 += w * N[j, 2]
        store_unit(out, i, s0, s1, s2)


@serial_kernel
def _balls(lo, hi, ring_indptr, ring, C, r2, counts, out_indptr, out, fill):
    """Faces ``lo .. hi - 1``: the faces reachable from ``i`` through ring-adjacent faces whose
    centroids lie within ``sqrt(r2)`` of ``c_i`` (a breadth-first search), by increasing
    index; their number into ``counts`` or, with ``fill``, the faces into ``out``."""
    m = len(ring_indptr) - 1
    seen = np.full(m, -1, dtype=np.int64)  # seen[g] == i: g already found for face i
    found = np.empty(64, dtype=np.int64)
    for i in range(lo, hi):
        found[0] = i
        seen[i] = i
        size = 1
        head = 0
        while head < size:
            f = found[head]
            head += 1
            for p in range(ring_indptr[f], ring_indptr[f + 1]):
                g = ring[p]
                if seen[g] == i or _dist2(C, g, i) > r2:
                    continue
                seen[g] = i
                if size == len(found):
                    bigger = np.empty(2 * size, dtype=np.int64)
                    bigger[:size] = found
                    found = bigger
                found[size] = g
                size += 1
        if not fill:
            counts[i] = size
            continue
        start = out_indptr[i]
        for q in range(size):  # insertion sort into the output row
            g = found[q]
            r = start + q
            while r > start and out[r - 1] > g:
                out[r] = out[r - 1]
                r -= 1
            out[r] = g


@kernel
def _ball_search(ring_indptr, ring, C, r2, counts, out_indptr, out, fill, block):
    m = len(ring_indptr) - 1
    for b in prange((m + block - 1) // block):
        _balls(b * block, min(m, (b + 1) * block), ring_indptr, ring, C, r2, counts,
               out_indptr, out, fill)


def ball_neighbourhoods(topology, C: np.ndarray, radius: float):
    """CSR pair ``(indptr (m+1,), faces)`` of the geometric neighbourhoods (the reference is
    :func:`meshsmooth.methods.guided_normal.geometric_neighbourhoods`)."""
    ring_indptr, ring = topology.face_rings
    m = topology.n_faces
    C = np.ascontiguousarray(C, dtype=np.float64)
    counts = np.zeros(m, dtype=np.int64)
    indptr = np.zeros(m + 1, dtype=np.int64)
    with launch(m):
        _ball_search(ring_indptr, ring, C, radius * radius, counts, indptr,
                     np.empty(0, dtype=np.int64), False, BLOCK)
        np.cumsum(counts, out=indptr[1:])
        out = np.empty(indptr[-1], dtype=np.int64)
        _ball_search(ring_indptr, ring, C, radius * radius, counts, indptr, out, True, BLOCK)
    return indptr, out


class GuidedKernels:
    """The per-face passes of the guided filter for one connectivity.

    Parameters
    ----------
    topology : Topology
    neighbourhood : tuple of two arrays
        CSR pair ``(indptr (m+1,), faces)``: the faces filtered into each face (rows by
        increasing index).
    """

    def __init__(self, topology, neighbourhood):
        self.ring_indptr, self.ring = topology.face_rings
        self.nb_indptr = np.ascontiguousarray(neighbourhood[0], dtype=np.int64)
        self.nb = np.ascontiguousarray(neighbourhood[1], dtype=np.int64)
        self.opposite = opposite_faces(topology)
        self.n_faces = topology.n_faces

    def consistency(self, N: np.ndarray, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H (m,), G (m, 3))``: consistency and mean normal of every face's patch."""
        H = np.empty(self.n_faces)
        G = np.empty((self.n_faces, 3))
        with launch(self.n_faces):
            _patch_consistency(self.ring_indptr, self.ring, self.opposite, N, A,
                               CONSISTENCY_EPS, H, G, BLOCK)
        return H, G

    def guidance(self, H: np.ndarray, G: np.ndarray) -> np.ndarray:
        """(m, 3) guidance normals."""
        out = np.empty((self.n_faces, 3))
        with launch(self.n_faces):
            _guidance(self.ring_indptr, self.ring, H, G, out)
        return out

    def filter(self, C, N, A, guide, sigma_s: float, sigma_r: float) -> np.ndarray:
        """(m, 3) joint bilateral filtered normals (``sigma_s`` absolute)."""
        out = np.empty((self.n_faces, 3))
        with launch(self.n_faces):
            _joint_bilateral(self.nb_indptr, self.nb, C, N, A, guide,
                             0.5 / sigma_s**2, 0.5 / sigma_r**2, out)
        return out


def opposite_faces(topology) -> np.ndarray:
    """(3m,) int64: the face across each half-edge, -1 on boundary and non-manifold edges."""
    _, pairs = topology.interior_edges
    out = np.full(3 * topology.n_faces, -1, dtype=np.int64)
    out[pairs[:, 0]] = pairs[:, 1] // 3
    out[pairs[:, 1]] = pairs[:, 0] // 3
    return out
