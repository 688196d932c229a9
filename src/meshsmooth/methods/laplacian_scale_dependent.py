"""Scale-dependent Laplacian smoothing: Desbrun's scale-dependent umbrella with step delta.

One iteration moves every movable vertex by

    x_i <- x_i + D * sum_j c_ij (x_j - x_i) / |e_ij|  /  sum_j c_ij |e_ij|

with ``c_ij`` the number of faces that share the edge ``ij`` (2 inside a manifold mesh, 1 on
a boundary): the umbrella with inverse edge-length weights of Fujiwara (1995), normalized by
the summed edge lengths, as Desbrun et al. (1999) define the scale-dependent umbrella (up to
their factor 2). It is PyMeshLab's ``apply_coord_laplacian_smoothing_scale_dependent``
(vcglib ``VertexCoordScaleDependentLaplacian_Fujiwara``, with its border flags cleared, so
that boundary vertices move like the others and an edge counts once per face).

The step ``D`` is an absolute squared length there (PyMeshLab takes ``delta`` as a length,
by default 1 % of the bounding-box diagonal, which is not scale free and far from stable on
a fine mesh: 300 mean edge lengths of motion per step on the Stanford bunny). meshsmooth's
``delta`` is relative: ``D = delta * h^2`` with ``h`` the mean edge length of the input, so
that on a regular mesh one step is a uniform Laplacian step ``x + delta (avg - x)``; the
default 0.1 stays stable where edges are up to three times shorter than the mean. With all
edges of the mean length the step is the Laplacian step with weights ``c_ij``, stable for
``0 < delta <= 1`` (the declared range; larger values are refused unless
``allow_unstable=True``).
PyMeshLab computes in double but passes ``D`` through a float32: ``delta`` reproduces it to
round-off when ``D`` is rounded to float32 first. Zero-length edges (coincident vertices)
contribute their zero length and no direction (MeshLab divides by the zero length: NaN).

References
----------
M. Desbrun, M. Meyer, P. Schröder and A. H. Barr, "Implicit fairing of irregular meshes using
diffusion and curvature flow", SIGGRAPH 1999, Sec. 5.1 (scale-dependent umbrella).
K. Fujiwara, "Eigenvalues of Laplacians on a closed Riemannian manifold and its nets",
Proc. AMS 123, 1995.
"""

from __future__ import annotations

import numpy as np

from ..kernels.peer_filters import edge_face_counts, scale_dependent_step
from ..operators import _LENGTH_FLOOR
from . import stability
from .base import FIX_BOUNDARY, Param, positive
from .laplacian import UnweightedExplicitSmoother
from .style import PlotStyle

__all__ = ["scale_dependent_umbrella_step", "ScaleDependentLaplacianSmoother"]


def scale_dependent_umbrella_step(V: np.ndarray, F: np.ndarray, D: float, floor: float,
                                  movable: np.ndarray) -> np.ndarray:
    """One scale-dependent umbrella step (numpy reference of the kernel).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    D : float
        Absolute step (a squared length).
    floor : float
        Lengths below it divide the edge directions as ``floor`` does.
    movable : (n,) bool array

    Returns
    -------
    (n, 3) float array
    """
    s = np.zeros_like(V)
    length = np.zeros(len(V))
    for c in range(3):
        i = F[:, c]
        for j in (F[:, (c + 1) % 3], F[:, (c + 2) % 3]):
            e = V[j] - V[i]
            d = np.linalg.norm(e, axis=1)
            np.add.at(s, i, e / np.maximum(d, floor)[:, None])
            np.add.at(length, i, d)
    move = movable & (length > 0)
    out = V.copy()
    out[move] += D * s[move] / length[move, None]
    return out


class ScaleDependentLaplacianSmoother(UnweightedExplicitSmoother):
    """Scale-dependent umbrella (Desbrun et al. 1999) with a step relative to the mean edge
    length (module notes)."""

    name = "laplacian-scale-dependent"
    summary = "scale-dependent umbrella (Desbrun et al. 1999): inverse edge-length weights"
    reference = ("M. Desbrun, M. Meyer, P. Schröder and A. H. Barr, Implicit fairing of "
                 "irregular meshes using diffusion and curvature flow, SIGGRAPH 1999")
    parameters = (
        Param("delta", 0.1, "step in squared mean edge lengths of the input (absolute step "
              "delta * h^2)", check=positive, requirement="> 0",
              stable=stability.StableRange(0.0, 1.0, condition="where edges are as long as "
                                           "the mean; k times shorter edges need delta <= "
                                           "1/k^2"),
              peer="PyMeshLab: delta (absolute, as PureValue(delta * h^2)); "
                   "iterations: stepsmoothnum"),
        FIX_BOUNDARY,
    )

    style = PlotStyle("p", "\u2b20", "scale-dependent Laplacian", "#bcbd22")

    def _setup(self) -> None:
        super()._setup()
        h = self.mesh.mean_edge_length
        self.step_size = self.params["delta"] * h * h
        self._floor = _LENGTH_FLOOR * max(h, np.finfo(float).tiny)

    def _numbered(self, topo) -> None:
        self._counts = edge_face_counts(topo)

    # the kernels of kernels.peer_filters copy fixed rows and only read their input
    kernel_keeps_fixed = kernel_keeps_input = True

    def _kernel_step(self, X, out, work):
        return scale_dependent_step(X, self._topo, self._counts, self.step_size, self._floor,
                                    out=out)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        return scale_dependent_umbrella_step(V, self.mesh.F, self.step_size, self._floor,
                                             self.free & self.mesh.topology.referenced_vertices)
