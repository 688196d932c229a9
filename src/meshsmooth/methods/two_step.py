"""Two-step smoothing with a feature threshold, as MeshLab's "TwoStep Smooth" (PyMeshLab's
``apply_coord_two_steps_smoothing``).

Belyaev and Ohtake's two-step scheme (paper Sec. 2): first the face normals are filtered,
then the vertices are moved to fit the filtered normals. MeshLab's variant, which this
method follows, replaces the mean of Step 1 by a thresholded weighted mean and the fit of
Step 2 by a projection scheme. One iteration:

1. unit face normals ``n(T)`` of the current positions;
2. ``normal_steps`` times, for every face at once: ``n(T) <- normalize(sum_{S in N(T)} w_TS
   n(S))`` with ``w_TS = (c - s)^2`` where ``c = n(S) . n(T)`` (clamped to ``[1e-4, 1]``) is at
   least ``s = max(cos(normal_threshold), 0)``, and 0 otherwise: faces whose normals differ
   by more than the threshold angle do not mix, so creases survive; ``N(T)`` is the set of
   faces sharing a vertex with ``T`` (``T`` included), as in the paper;
3. ``fit_steps`` times, for every vertex at once: ``p <- p + (1/|F(p)|) sum_{T in F(p)} n(T)
   (n(T) . (b(T) - p))`` (``F(p)`` the faces at ``p``, ``b(T)`` the barycentre of ``T``): the
   mean of the projections of ``p`` onto the planes through the barycentres of its faces with
   the filtered normals.

A face whose ring sum vanishes (``normal_threshold = 0``, a zero-area face) gets a zero normal
and pulls no vertex. With ``fix_boundary=True`` (the default) boundary vertices stay; MeshLab
moves them like the others (``fix_boundary=False``). Unreferenced vertices never move (MeshLab
deletes them).

``ring="meshlab"`` reproduces MeshLab exactly: its loop over ``N(T)`` walks each vertex's face
list starting at ``T`` itself, and the lists run by decreasing face index, so that ``T`` sees
only the faces of ``N(T)`` with an index not larger than its own: the result depends on the
order of the faces, and the first face of a mesh keeps its normal. meshsmooth's default,
``ring="full"``, is the whole ``N(T)`` (docs/choices.md).

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 2. P. Cignoni et
al., MeshLab and VCGLib (``vcg::tri::Smooth::VertexCoordPasoDoble``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..autoparam import AutoParameter
from .base import FIX_BOUNDARY, Param, Smoother
from .style import PlotStyle

__all__ = ["RINGS", "face_rings", "threshold_sigma", "two_step_iteration", "TwoStepSmoother"]

#: The face neighbourhoods of Step 1.
RINGS = ("full", "meshlab")

_CLAMP = 1e-4


def face_rings(topology, ring: str = "full") -> tuple[np.ndarray, np.ndarray]:
    """The ring of each face as a CSR pair ``(indptr (m+1,), faces)``, by increasing index.

    ``"full"``: ``N(T)``, the faces sharing a vertex with ``T``; ``"meshlab"``: those of them
    with an index not larger than ``T``'s.
    """
    indptr, indices = topology.face_rings
    if ring == "full":
        return indptr, indices
    rows = np.repeat(np.arange(topology.n_faces), np.diff(indptr))
    keep = indices <= rows
    out = np.zeros_like(indptr)
    np.cumsum(np.bincount(rows[keep], minlength=topology.n_faces), out=out[1:])
    return out, indices[keep]


def threshold_sigma(normal_threshold: float) -> float:
    """``s = max(cos(angle), 0)``, the cosine threshold of an angle in degrees."""
    return max(math.cos(math.radians(normal_threshold)), 0.0)


def _unit_rows(C: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(C, axis=1, keepdims=True)
    return np.divide(C, norm, out=np.zeros_like(C), where=norm > 0)


def two_step_iteration(V, F, rings, free, *, sigma: float, normal_steps: int,
                       fit_steps: int) -> np.ndarray:
    """One iteration with numpy (the reference of :mod:`meshsmooth.kernels.two_step`).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    rings : CSR pair (indptr (m+1,), faces)
        The ring of each face (:func:`face_rings`).
    free : (n,) bool array
        Vertices the fit moves.
    sigma : float
        Cosine threshold (:func:`threshold_sigma`).
    normal_steps, fit_steps : int

    Returns
    -------
    (n, 3) float64 array
    """
    V = np.array(V, dtype=np.float64)
    indptr, faces = rings
    rows = np.repeat(np.arange(len(F)), np.diff(indptr))
    N = _unit_rows(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]))
    for _ in range(normal_steps):
        c = np.clip(np.einsum("ij,ij->i", N[rows], N[faces]), _CLAMP, 1.0)
        w = np.where(c >= sigma, (c - sigma) ** 2, 0.0)
        M = np.zeros_like(N)
        np.add.at(M, rows, w[:, None] * N[faces])
        N = _unit_rows(M)
    count = np.bincount(F.ravel(), minlength=len(V)).astype(float)
    scale = np.divide(1.0, count, out=np.zeros_like(count), where=(count > 0) & free)
    for _ in range(fit_steps):
        b = V[F].mean(axis=1)
        S = np.zeros_like(V)
        for k in range(3):
            d = np.einsum("ij,ij->i", N, b - V[F[:, k]])
            np.add.at(S, F[:, k], N * d[:, None])
        V = V + S * scale[:, None]
    return V


_PEER_FIX_BOUNDARY = dataclasses.replace(
    FIX_BOUNDARY, peer="PyMeshLab: no parameter; it moves boundary vertices (fix_boundary=false)")


class TwoStepSmoother(Smoother):
    """Two-step smoothing: thresholded normal filtering, then a fit of the vertices."""

    family = "normal filters"
    auto_plateau = 0.005  # their D levels off while E_n still falls (AUTOSTOP.md)
    auto_partial_step = False  # a fraction of a fit to filtered normals is no filter

    name = "two-step"
    summary = ("two-step smoothing: thresholded mean of the face normals, then a fit of the "
               "vertices (MeshLab's TwoStep Smooth)")
    reference = ("A. Belyaev and Y. Ohtake, \"A Comparison of Mesh Smoothing Methods\", "
                 "Israel-Korea Bi-National Conference on Geometric Modeling and Computer "
                 "Graphics, 2003, Sec. 2")
    #: iterations="auto" chooses the feature threshold among these (docs/choices.md)
    auto_parameter = AutoParameter("normal_threshold", (30.0, 45.0, 60.0, 90.0))
    parameters = (
        Param("normal_threshold", 60.0, "faces whose normals differ by more than this angle "
              "(degrees) do not average their normals", check=lambda a: 0 <= a <= 180,
              requirement="in [0, 180]", peer="PyMeshLab: normalthr"),
        Param("normal_steps", 20, "passes of the normal filter per iteration", kind="int",
              check=lambda k: k >= 0, requirement=">= 0", peer="PyMeshLab: stepnormalnum"),
        Param("fit_steps", 20, "passes of the vertex fit per iteration", kind="int",
              check=lambda k: k >= 0, requirement=">= 0", peer="PyMeshLab: stepfitnum"),
        Param("ring", "full", "faces averaged with a face: all faces sharing a vertex with "
              "it (full), or those of them of lower index too (meshlab, MeshLab's results)",
              kind="choice", choices=RINGS,
              peer="PyMeshLab: no parameter; its results are ring=meshlab"),
        _PEER_FIX_BOUNDARY,
    )
    style = PlotStyle("p", "\u2b20", "two-step (feature threshold)", "#b8860b")

    def _setup(self) -> None:
        from ..kernels.connectivity import CompactTopology
        from ..kernels.two_step import TwoStepKernels

        p = self.params
        self.sigma = threshold_sigma(p["normal_threshold"])
        self.rings = face_rings(self.mesh.topology, p["ring"])
        self._topo = CompactTopology(self.mesh.topology, fixed=self.fixed, reorder="rcm")
        self._kernels = TwoStepKernels(self._topo, *self.rings)

    def _options(self) -> dict:
        p = self.params
        return {"sigma": self.sigma, "normal_steps": p["normal_steps"],
                "fit_steps": p["fit_steps"]}

    def _kernel_step(self, X, out, work):
        return self._kernels.iteration(X, out, **self._options())

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration with :func:`two_step_iteration` (numpy)."""
        return two_step_iteration(V, self.mesh.F, self.rings, self.free, **self._options())
