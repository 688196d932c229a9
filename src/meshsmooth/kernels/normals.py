"""Kernels of the mean filter on face normals (paper Sec. 2): the ring means of Step 1, and
the gradient and exact line search of the fit of Step 2.

Faces and vertices are in the internal numbering of a
:class:`~meshsmooth.kernels.connectivity.CompactTopology`. The references are the numpy
functions of :mod:`meshsmooth.methods.normal_filter` (``mean_face_normals``,
``fit_gradient``, ``line_minimum``):

* Step 1: ``m(T)`` is the normalized sum of the cross products over the ring ``N(T)``,
  summed in the order of the original face indices as the reference's sparse product does;
* the gradient of ``E_fit`` at vertex ``p`` sums ``(n(T) - m(T)) x (p_k - p_j)`` over its
  faces ``T = (p, p_j, p_k)``, ``n(T)`` recomputed on the fly (no per-face pass);
* along ``X + t D`` every cross product is a quadratic in ``t``, so ``|c(t)|^2`` is a quartic
  per face: one pass stores its five coefficients (and the sums ``a1 = sum c1.m``,
  ``a2 = sum c2.m`` and the mean ``|c0|``), after which each evaluation of the first two
  derivatives of the energy reads five numbers per face, in a loop that vectorizes.

Sums over all faces or vertices run by fixed blocks in a fixed order, or as numpy's pairwise
sums of a per-face array: results do not depend on the thread count.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 2, eqs. (1)-(3).
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from numba import prange

from ..numerics.cg import nonlinear_cg
from ..numerics.sums import block_sums
from .connectivity import CompactTopology, _renumbered
from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["NormalFilterKernels"]


@serial_kernel(inline="always")
def _cross3(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@serial_kernel(inline="always")
def _edges(X, v0, v1, v2):
    """``p1 - p0`` and ``p2 - p0`` as six scalars."""
    return (X[v1, 0] - X[v0, 0], X[v1, 1] - X[v0, 1], X[v1, 2] - X[v0, 2],
            X[v2, 0] - X[v0, 0], X[v2, 1] - X[v0, 1], X[v2, 2] - X[v0, 2])


@serial_kernel(inline="always")
def _cross_at(P, a, b, c):
    """``(p_b - p_a) x (p_c - p_a)`` as three scalars."""
    e0, e1, e2, g0, g1, g2 = _edges(P, a, b, c)
    return _cross3(e0, e1, e2, g0, g1, g2)


@kernel
def _face_crosses(faces, P, C):
    for f in prange(len(faces)):
        x, y, z = _cross_at(P, faces[f, 0], faces[f, 1], faces[f, 2])
        C[f, 0] = x
        C[f, 1] = y
        C[f, 2] = z


@serial_kernel(inline="always")
def store_unit(out, f, x, y, z):
    """``out[f] = (x, y, z) / |(x, y, z)|``, or zero for a zero vector."""
    norm = math.sqrt(x * x + y * y + z * z)
    inv = 1.0 / norm if norm > 0 else 0.0
    out[f, 0] = x * inv
    out[f, 1] = y * inv
    out[f, 2] = z * inv


@kernel
def _ring_means(ring_indptr, ring, C, out):
    """Normalized ring sums of ``C``; a face whose sum vanishes gets its own unit normal."""
    for f in prange(len(ring_indptr) - 1):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for q in range(ring_indptr[f], ring_indptr[f + 1]):
            g = ring[q]
            s0 += C[g, 0]
            s1 += C[g, 1]
            s2 += C[g, 2]
        if s0 * s0 + s1 * s1 + s2 * s2 == 0:
            s0 = C[f, 0]
            s1 = C[f, 1]
            s2 = C[f, 2]
        store_unit(out, f, s0, s1, s2)


@kernel
def _face_residuals(faces, P, M, R):
    """``n(T) - m(T)`` of every face (``n = 0`` for a zero-area face)."""
    for f in prange(len(faces)):
        x, y, z = _cross_at(P, faces[f, 0], faces[f, 1], faces[f, 2])
        norm = math.sqrt(x * x + y * y + z * z)
        inv = 1.0 / norm if norm > 0 else 0.0
        R[f, 0] = x * inv - M[f, 0]
        R[f, 1] = y * inv - M[f, 1]
        R[f, 2] = z * inv - M[f, 2]


@kernel
def _fit_gradient(vf_indptr, vf_faces, corners, movable, P, R, G, G_old, partial, block):
    """``G = grad E_fit`` from the face residuals ``R``: vertex ``r`` sums
    ``R(T) x (p_k - p_j)`` over its faces ``T = (r, j, k)``; zero where it does not move.
    Per block: sums of ``G.G`` and ``G.(G - G_old)`` (the Polak–Ribière numerator, without
    the cancellation of ``G.G - G.G_old``) and the largest ``|G|^2``."""
    n = len(vf_indptr) - 1
    for b in prange(partial.shape[0]):
        gg = 0.0
        go = 0.0
        top = 0.0
        for r in range(b * block, min(n, (b + 1) * block)):
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            if movable[r]:
                for t in range(vf_indptr[r], vf_indptr[r + 1]):
                    f = vf_faces[t]
                    j = corners[t, 0]
                    k = corners[t, 1]
                    a, c, e = _cross3(R[f, 0], R[f, 1], R[f, 2], P[k, 0] - P[j, 0],
                                      P[k, 1] - P[j, 1], P[k, 2] - P[j, 2])
                    g0 += a
                    g1 += c
                    g2 += e
            G[r, 0] = g0
            G[r, 1] = g1
            G[r, 2] = g2
            sq = g0 * g0 + g1 * g1 + g2 * g2
            gg += sq
            go += (g0 * (g0 - G_old[r, 0]) + g1 * (g1 - G_old[r, 1])
                   + g2 * (g2 - G_old[r, 2]))
            top = max(top, sq)
        partial[b, 0] = gg
        partial[b, 1] = go
        partial[b, 2] = top


@kernel
def _move(X, t, D):
    """``X += t D``."""
    for r in prange(X.shape[0]):
        for c in range(3):
            X[r, c] += t * D[r, c]


@kernel
def _direction(D, G, beta, partial, block):
    """``D = -G + beta D``; per block: the sum of ``D.G`` and the largest ``|D|^2``."""
    n = D.shape[0]
    for b in prange(partial.shape[0]):
        dg = 0.0
        top = 0.0
        for r in range(b * block, min(n, (b + 1) * block)):
            sq = 0.0
            for c in range(3):
                d = -G[r, c] + beta * D[r, c]
                D[r, c] = d
                dg += d * G[r, c]
                sq += d * d
            top = max(top, sq)
        partial[b, 0] = dg
        partial[b, 1] = top


@kernel
def _line_setup(faces, X, D, M, Q, partial, block):
    """Quartic coefficients ``Q`` (5, m) of ``|c(t)|^2`` per face, ``c(t) = c0 + t c1 +
    t^2 c2`` the cross product along ``X + t D``; per block: sums of ``c1.m``, ``c2.m`` and
    ``|c0|``."""
    m = len(faces)
    for b in prange(partial.shape[0]):
        a1 = 0.0
        a2 = 0.0
        sc = 0.0
        for f in range(b * block, min(m, (b + 1) * block)):
            v0 = faces[f, 0]
            v1 = faces[f, 1]
            v2 = faces[f, 2]
            e0, e1, e2, h0, h1, h2 = _edges(X, v0, v1, v2)
            d0, d1, d2, k0, k1, k2 = _edges(D, v0, v1, v2)
            x0, y0, z0 = _cross3(e0, e1, e2, h0, h1, h2)
            xa, ya, za = _cross3(e0, e1, e2, k0, k1, k2)
            xb, yb, zb = _cross3(d0, d1, d2, h0, h1, h2)
            x1 = xa + xb
            y1 = ya + yb
            z1 = za + zb
            x2, y2, z2 = _cross3(d0, d1, d2, k0, k1, k2)
            q0 = x0 * x0 + y0 * y0 + z0 * z0
            Q[0, f] = q0
            Q[1, f] = 2.0 * (x0 * x1 + y0 * y1 + z0 * z1)
            Q[2, f] = (x1 * x1 + y1 * y1 + z1 * z1) + 2.0 * (x0 * x2 + y0 * y2 + z0 * z2)
            Q[3, f] = 2.0 * (x1 * x2 + y1 * y2 + z1 * z2)
            Q[4, f] = x2 * x2 + y2 * y2 + z2 * z2
            a1 += x1 * M[f, 0] + y1 * M[f, 1] + z1 * M[f, 2]
            a2 += x2 * M[f, 0] + y2 * M[f, 1] + z2 * M[f, 2]
            sc += math.sqrt(q0)
        partial[b, 0] = a1
        partial[b, 1] = a2
        partial[b, 2] = sc


@kernel
def _line_terms(Q, t, tiny, slope, curvature):
    """Per face: ``d|c|/dt`` and ``d2|c|/dt2`` at ``t`` (zero where ``|c| <= tiny``), from
    the quartic coefficients ``Q`` (5, m); branch-free, so that the loop vectorizes."""
    q0s = Q[0]
    q1s = Q[1]
    q2s = Q[2]
    q3s = Q[3]
    q4s = Q[4]
    for f in prange(Q.shape[1]):
        q0 = q0s[f]
        q1 = q1s[f]
        q2 = q2s[f]
        q3 = q3s[f]
        q4 = q4s[f]
        q = q0 + t * (q1 + t * (q2 + t * (q3 + t * q4)))
        dq = q1 + t * (2.0 * q2 + t * (3.0 * q3 + 4.0 * t * q4))
        ddq = 2.0 * q2 + t * (6.0 * q3 + 12.0 * t * q4)
        norm = math.sqrt(max(q, 0.0))
        inv = (1.0 / max(norm, tiny)) * (norm > tiny)
        s = 0.5 * dq * inv
        slope[f] = s
        curvature[f] = (0.5 * ddq - s * s) * inv


def _sums_and_max(partial: np.ndarray) -> tuple[np.ndarray, float]:
    """Block sums of all columns but the last, and the maximum of the last."""
    return block_sums(partial[:, :-1]), float(partial[:, -1].max())


class NormalFilterKernels:
    """The pieces of one normal-filter iteration on a mesh's compact topology.

    Parameters
    ----------
    topo : CompactTopology
        Its ``movable`` mask gives the vertices the fit may move.
    """

    def __init__(self, topo: CompactTopology):
        self.topo = topo
        self._n_blocks = max(1, -(-topo.n_faces // BLOCK))

    @cached_property
    def ring(self) -> tuple[np.ndarray, np.ndarray]:
        """N(T) of each internal face (CSR pair), listed by increasing original index."""
        indptr, indices = self.topo.topology.face_rings
        return _renumbered(indptr, indices, self.topo.face_order, self.topo.face_rank)

    def face_crosses(self, X: np.ndarray) -> np.ndarray:
        """Cross products ``(p1 - p0) x (p2 - p0)`` of the internal faces, (m, 3)."""
        C = np.empty((self.topo.n_faces, 3))
        with launch(self.topo.n_faces):
            _face_crosses(self.topo.faces, X, C)
        return C

    def mean_face_normals(self, X: np.ndarray) -> np.ndarray:
        """Step 1: the unit ring means ``m(T)``, (m, 3), internal faces."""
        C = self.face_crosses(X)
        out = np.empty_like(C)
        indptr, ring = self.ring
        with launch(self.topo.n_faces):
            _ring_means(indptr, ring, C, out)
        return out

    def _vertex_blocks(self) -> int:
        return max(1, -(-self.topo.n_vertices // BLOCK))

    def fit_gradient(self, X: np.ndarray, M: np.ndarray, G_old=None):
        """Gradient (n, 3) of ``E_fit`` at ``X`` for target normals ``M`` (zero at the
        vertices that do not move), with ``G.G``, ``G.(G - G_old)`` and ``max |G|^2``."""
        topo = self.topo
        vf_indptr, vf_faces = topo.vertex_faces
        _, corners = topo.vertex_corners
        R = np.empty((topo.n_faces, 3))
        G = np.empty_like(X)
        partial = np.empty((self._vertex_blocks(), 3))
        with launch(self.topo.n_faces):
            _face_residuals(topo.faces, X, M, R)
            _fit_gradient(vf_indptr, vf_faces, corners, topo.movable, X, R, G,
                          G if G_old is None else G_old, partial, BLOCK)
        (gg, go), top = _sums_and_max(partial)
        return G, gg, go, top

    def fit_to_normals(self, X: np.ndarray, M: np.ndarray, *, steps: int, max_move: float,
                       gtol: float, stepwise: bool = False) -> np.ndarray:
        """Step 2 on internal positions: the conjugate gradient loop
        (:func:`meshsmooth.numerics.cg.nonlinear_cg`, shared with the reference
        :func:`meshsmooth.methods.normal_filter.fit_to_normals`), its vector updates and
        dot products fused into the gradient and direction kernels.

        Parameters
        ----------
        X : (n, 3) float64 array
            Start positions (internal numbering; not modified).
        M : (m, 3) float64 array
            Target unit normals of the internal faces.
        steps, max_move, gtol
            As :func:`meshsmooth.numerics.cg.nonlinear_cg`.
        stepwise : bool
            False: the loop runs compiled, in one launch (:func:`.normal_fit.fit_to_normals`).
            True: in Python over the same kernels, one launch per operation: the same
            positions, bit for bit (tested; see :mod:`.normal_fit` for numpy before 2.3),
            about 1.6 times slower on the built-in models.

        Returns
        -------
        (n, 3) float64 array
        """
        if not stepwise:
            from .normal_fit import fit_to_normals

            return fit_to_normals(self, X, M, steps=steps, max_move=max_move, gtol=gtol)
        return nonlinear_cg(np.array(X), _FitKernels(self, M), steps=steps, max_move=max_move,
                            gtol=gtol)

    def line_derivatives(self, X: np.ndarray, D: np.ndarray, M: np.ndarray):
        """``derivatives(t) -> (phi'(t), phi''(t))`` of ``E_fit(X + t D)``."""
        m = self.topo.n_faces
        Q = np.empty((5, m))
        part3 = np.empty((self._n_blocks, 3))
        with launch(self.topo.n_faces):
            _line_setup(self.topo.faces, X, D, M, Q, part3, BLOCK)
        a1, a2, total = block_sums(part3)
        scale = total / max(m, 1)
        tiny = 1e-14 * scale if scale > 0 else np.finfo(float).tiny
        slope, curvature = np.empty(m), np.empty(m)

        def derivatives(t):
            with launch(self.topo.n_faces):
                _line_terms(Q, float(t), tiny, slope, curvature)
            # numpy's pairwise sums: fast, and fixed by the length alone
            return slope.sum() - (a1 + 2.0 * a2 * t), curvature.sum() - 2.0 * a2

        return derivatives


class _FitKernels:
    """The operations of :func:`~meshsmooth.numerics.cg.nonlinear_cg` on ``E_fit`` for target
    normals ``M``, on the kernels (moves and directions in place)."""

    def __init__(self, kernels: NormalFilterKernels, M: np.ndarray):
        self.kernels, self.M = kernels, M
        self.n_faces = kernels.topo.n_faces
        self.partial = np.empty((kernels._vertex_blocks(), 2))

    def gradient(self, X, G_old):
        return self.kernels.fit_gradient(X, self.M, G_old)

    def line_derivatives(self, X, D):
        return self.kernels.line_derivatives(X, D, self.M)

    def move(self, X, t, D):
        with launch(self.n_faces):
            _move(X, t, D)
        return X

    def direction(self, D, G, beta):
        with launch(self.n_faces):
            _direction(D, G, beta, self.partial, BLOCK)
        (dg,), dmax = _sums_and_max(self.partial)
        return D, dg, dmax
