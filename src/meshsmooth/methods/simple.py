"""Simple neighbour averaging: each vertex moves to the mean of itself and its neighbours.

One iteration is ``x_i <- (x_i + sum_j x_j) / (1 + n_i)`` over the ``n_i`` neighbours of
``i``: Open3D's ``TriangleMesh.filter_smooth_simple`` (one of its ``number_of_iterations``).
It is the uniform Laplacian step with the per-vertex step size ``n_i / (1 + n_i)`` (6/7 at
a regular vertex). Open3D moves every vertex, boundary ones included (``fix_boundary=False``
here).

References
----------
Open3D, ``TriangleMesh::FilterSmoothSimple`` (open3d/geometry/TriangleMeshSimplification
and TriangleMeshSmoothing). G. Taubin, "A signal processing approach to fair surface design",
SIGGRAPH 1995 (the umbrella operator).
"""

from __future__ import annotations

import numpy as np

from ..kernels.peer_filters import simple_inverse_count, simple_step
from .base import FIX_BOUNDARY
from .laplacian import UnweightedExplicitSmoother
from .style import PlotStyle

__all__ = ["simple_average", "SimpleSmoother"]


def simple_average(V: np.ndarray, A, movable: np.ndarray) -> np.ndarray:
    """``(V + A V) / (1 + deg)`` at the movable rows, ``V`` elsewhere (scipy reference).

    Parameters
    ----------
    V : (n, 3) float array
    A : (n, n) sparse matrix
        Vertex adjacency (ones at edges).
    movable : (n,) bool array
    """
    degree = np.asarray(A.sum(axis=1)).ravel()
    out = (V + A @ V) / (1.0 + degree)[:, None]
    return np.where((movable & (degree > 0))[:, None], out, V)


class SimpleSmoother(UnweightedExplicitSmoother):
    """Open3D's simple averaging filter (module notes)."""

    name = "simple"
    summary = "one pass of neighbour averaging x_i <- (x_i + sum_j x_j) / (1 + n_i)"
    reference = ("Open3D TriangleMesh.filter_smooth_simple; G. Taubin, A signal processing "
                 "approach to fair surface design, SIGGRAPH 1995")
    parameters = (FIX_BOUNDARY,)

    style = PlotStyle("*", "\u2217", "simple averaging", "#7f7f7f")

    def _numbered(self, topo) -> None:
        self._inverse_count = simple_inverse_count(topo)

    # the kernels of kernels.peer_filters copy fixed rows and only read their input
    kernel_keeps_fixed = kernel_keeps_input = True

    def _kernel_step(self, X, out, work):
        return simple_step(X, self._topo, self._inverse_count, out=out)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        topology = self.mesh.topology
        return simple_average(V, topology.vertex_adjacency,
                              self.free & topology.referenced_vertices)
