"""Mutable diffusion Laplacian smoothing (Barroqueiro et al. 2021): per-vertex step sizes.

One iteration, with ``q = avg(x)`` the uniform average over the neighbours and ``n`` the
vertex normals of the input mesh (the sum of the unit normals of the incident faces,
normalized):

    a_i   = 1 / max(floor, |n_i . (x_i - q_i)|)
    lam_i = max(0.2 lam, min(1, lam a_i / mean(a)))
    x_i  <- x_i + lam_i (q_i - x_i)

so that vertices that stick out along their normal diffuse slowly and flat noise fast; the
mean runs over the movable vertices. With ``volume_constraint=True`` (the default, as in
trimesh) the movable vertices then move along ``n`` by ``slope * (V_0 - V)`` back towards
the input's volume (:class:`meshsmooth.methods.volume.NormalVolumeConstraint`).

This is trimesh's ``filter_mut_dif_laplacian`` iteration (defaults ``lamb = 0.5``,
``volume_constraint = True`` there and here): trimesh also computes the normals once, from
the input (its loop asks the unchanged mesh object), and takes the slope at the first step.
Where they differ (docs/choices.md): ``floor`` is ``rate_floor`` (1e-12) times the
bounding-box diagonal of the input instead of an absolute ``1e-12`` (scale free; the same on
a mesh of unit diagonal). It matters: a vertex whose neighbourhood is exactly flat has
``|n . (x - q)|`` at round-off, its speed ``1 / floor`` dominates the mean, and every other
vertex then diffuses at ``0.2 lam`` (two such vertices of the Stanford bunny do this). The
mean leaves out fixed and unreferenced vertices (in trimesh a pinned or
unreferenced vertex has ``x = q``, ``a = 1e12``, and drags every other speed down to
``0.2 lam``); the volume is that of :mod:`meshsmooth.methods.volume` (the same on a closed
mesh).

References
----------
B. Barroqueiro, A. Andrade-Campos, J. Dias-de-Oliveira and R. Valente, "Bridging between
topology optimization and additive manufacturing via Laplacian smoothing", Journal of
Mechanical Design 143(9), 2021.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..geometry import face_cross_products
from ..kernels.peer_filters import mutable_diffusion_step
from ..operators import averaging_laplacian
from . import stability
from .base import FIX_BOUNDARY, Param, positive
from .laplacian import UnweightedExplicitSmoother
from .style import PlotStyle
from .volume import VOLUME_CONSTRAINT, NormalVolumeConstraint, check_encloses_volume

__all__ = ["vertex_normals", "mutable_diffusion", "MutableDiffusionSmoother"]

#: Default ``floor`` in units of the bounding-box diagonal of the input.
RATE_FLOOR = 1e-12


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(n, 3) unit vertex normals: the normalized sum of the unit normals of the incident
    faces (degenerate faces contribute nothing; zero where the sum vanishes)."""
    C = face_cross_products(V, F)
    norm = np.linalg.norm(C, axis=1, keepdims=True)
    U = np.divide(C, norm, out=np.zeros_like(C), where=norm > 0)
    S = np.zeros_like(V, dtype=np.float64)
    for c in range(3):
        np.add.at(S, F[:, c], U)
    length = np.linalg.norm(S, axis=1, keepdims=True)
    return np.divide(S, length, out=np.zeros_like(S), where=length > 0)


def mutable_diffusion(V: np.ndarray, L, N: np.ndarray, lam: float, floor: float,
                      movable: np.ndarray) -> np.ndarray:
    """One mutable-diffusion step without volume constraint (scipy reference).

    Parameters
    ----------
    V : (n, 3) float array
    L : (n, n) sparse matrix
        Uniform averaging Laplacian ``D^-1 A - I``.
    N : (n, 3) float array
        Vertex normals.
    lam, floor : float
    movable : (n,) bool array
        Vertices that move (and enter the mean); must have neighbours.
    """
    Q = V + L @ V
    a = np.abs(np.einsum("ij,ij->i", N, V - Q))
    rate = 1.0 / np.maximum(floor, a[movable])
    lam_i = np.maximum(0.2 * lam, np.minimum(1.0, lam * rate / rate.mean()))
    out = V.copy()
    out[movable] += lam_i[:, None] * (Q[movable] - V[movable])
    return out


class MutableDiffusionSmoother(UnweightedExplicitSmoother):
    """Mutable diffusion Laplacian (module notes)."""

    name = "mutable-diffusion"
    summary = ("mutable diffusion Laplacian (Barroqueiro et al. 2021): per-vertex speeds, "
               "volume kept")
    reference = ("B. Barroqueiro, A. Andrade-Campos, J. Dias-de-Oliveira and R. Valente, "
                 "Bridging between topology optimization and additive manufacturing via "
                 "Laplacian smoothing, J. Mech. Des. 143(9), 2021")
    parameters = (
        Param("lam", 0.5, "diffusion speed; per-vertex speeds lie in [0.2 lam, 1]",
              check=positive, requirement="> 0", peer="trimesh: lamb",
              stable=stability.StableRange(0.0, 5.0, condition="every speed is then at most "
                                           "1: a convex combination")),
        replace(VOLUME_CONSTRAINT, default=True),
        Param("rate_floor", RATE_FLOOR, "smallest |n . (x - q)| of the speeds, in bounding-box "
              "diagonals of the input", check=positive, requirement="> 0",
              peer="trimesh: a fixed absolute 1e-12, i.e. rate_floor = 1e-12 / diagonal"),
        FIX_BOUNDARY,
    )

    style = PlotStyle("v", "\u25bd", "mutable diffusion", "#e377c2")
    #: The mean rate is a sum over the vertices in the kernels' order: one numbering for
    #: every call, so that a result does not depend on the length of the first call.
    numbering = "rcm-degree"

    def _setup(self) -> None:
        super()._setup()
        mesh = self.mesh
        self._normals_ext = vertex_normals(mesh.V, mesh.F)
        self._floor = self.params["rate_floor"] * mesh.bbox_diagonal
        if self.params["volume_constraint"]:
            check_encloses_volume(self)  # now, not at the first iteration

    def _numbered(self, topo) -> None:
        mesh = self.mesh
        self._normals = topo.to_internal(self._normals_ext)
        self._volume = None
        if self.params["volume_constraint"]:
            first = self._diffuse(topo.to_internal(mesh.V), None, None)
            areas = 0.5 * np.linalg.norm(face_cross_products(mesh.V, mesh.F), axis=1)
            eps = 0.01 * float(np.sqrt(areas.max())) if len(areas) else 0.0
            self._volume = NormalVolumeConstraint(self, self._normals, first, eps)

    def _diffuse(self, X, out, work):
        return mutable_diffusion_step(X, self._topo, self._normals, self.params["lam"],
                                      self._floor, work=work, out=out)

    # the kernels of kernels.peer_filters copy fixed rows and only read their input; the
    # promise is about _diffuse too, which _kernel_step calls
    kernel_keeps_fixed = kernel_keeps_input = True
    kernel_hooks = ("_kernel_step", "_diffuse")

    def _kernel_step(self, X, out, work):
        Y = self._diffuse(X, out, work)
        return Y if self._volume is None else self._volume.apply(Y)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        topology = self.mesh.topology
        movable = self.free & topology.referenced_vertices
        L = averaging_laplacian(self.mesh.V, topology, "uniform", fixed=~movable)
        Y = mutable_diffusion(V, L, self._normals_ext, self.params["lam"], self._floor,
                              movable)
        if not self.params["volume_constraint"]:
            return Y
        self._plan(1)  # the constraint's slope is taken on the kernels' first step
        return self._volume.reference(Y, self.mesh.F, movable, self._normals_ext)
