"""Kernels of the two-step smoothing with a feature threshold (MeshLab's "TwoStep Smooth").

One iteration, on the internal numbering of a
:class:`~meshsmooth.kernels.connectivity.CompactTopology`:

1. unit face normals ``n(T)`` (zero for a zero-area face);
2. ``normal_steps`` Jacobi passes of the thresholded mean: ``n(T) <- normalize(sum_S w_TS
   n(S))`` over the faces ``S`` of a ring of ``T``, ``w = (c - s)^2`` where ``c = n(S).n(T)``
   clamped to ``[1e-4, 1]`` is at least the threshold ``s = max(cos(angle), 0)``, else 0;
3. ``fit_steps`` Jacobi passes of the fit: every vertex ``p`` that moves goes to
   ``p + (1/|F(p)|) sum_T n(T) (n(T) . (b(T) - p))``, ``b(T)`` the barycentre of its face
   ``T`` at the current positions: the mean of the projections of ``p`` onto the planes
   through the barycentres with the filtered normals. This is the vertex update of the
   two-stage denoisers with the targets ``n(T)`` (:func:`meshsmooth.kernels.normal_fields.
   vertex_fit`).

The reference is :func:`meshsmooth.methods.two_step.two_step_iteration`. Rings list their
faces by increasing original index and the fit sums a vertex's faces in that order too, so
the results do not depend on the internal numbering nor on the thread count.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 2 (the two-step
scheme: filter the normals, then fit the vertices to them).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .connectivity import CompactTopology, _renumbered
from .jit import kernel, launch
from .normal_fields import CLAMPED, ring_filter, vertex_fit
from .normals import _cross_at, store_unit

__all__ = ["TwoStepKernels", "CLAMP"]

#: Lower clamp of the cosine between two normals (MeshLab's: a face turned by more than
#: 90 degrees weighs almost nothing instead of a negative amount).
CLAMP = 1e-4


@kernel
def _unit_normals(faces, P, N):
    for f in prange(len(faces)):
        x, y, z = _cross_at(P, faces[f, 0], faces[f, 1], faces[f, 2])
        store_unit(N, f, x, y, z)


class TwoStepKernels:
    """The passes of one two-step iteration on a mesh's compact topology.

    Parameters
    ----------
    topo : CompactTopology
        Its ``movable`` mask gives the vertices the fit moves.
    ring_indptr, ring : CSR pair, original face numbering
        The ring of each face (each face once, by increasing index).
    """

    def __init__(self, topo: CompactTopology, ring_indptr, ring):
        self.topo = topo
        self.ring = _renumbered(np.asarray(ring_indptr, dtype=np.int64), ring,
                                topo.face_order, topo.face_rank)

    def iteration(self, X: np.ndarray, out: np.ndarray, *, sigma: float, normal_steps: int,
                  fit_steps: int) -> np.ndarray:
        """One iteration from internal positions ``X`` (n, 3).

        The fit's passes alternate between ``X`` (overwritten) and ``out``; the result is
        the one of the two written last (``X`` itself when ``fit_steps == 0``).
        """
        topo = self.topo
        _, corners = topo.vertex_corners
        m = topo.n_faces  # per call, not per pass: a smoother may serve several threads
        N, M = np.empty((m, 3)), np.empty((m, 3))
        indptr, ring = self.ring
        with launch(topo.n_faces):
            _unit_normals(topo.faces, X, N)
            for _ in range(normal_steps):
                ring_filter(N, (indptr, ring), kind=CLAMPED, threshold=sigma, clamp=CLAMP,
                            out=M)
                N, M = M, N
        P, Q = X, out
        for _ in range(fit_steps):
            vertex_fit(P, N, topo.vertex_faces, corners, topo.movable, out=Q)
            P, Q = Q, P
        return P
