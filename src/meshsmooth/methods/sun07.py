"""Fast and effective feature-preserving mesh denoising (Sun, Rosin, Martin, Langbein 2007).

One iteration (see :mod:`meshsmooth.methods.two_stage`) is

1. the thresholded normal filter: for every face ``T``,

       m_T = normalize( sum_{S in N(T)} f(n_T . n_S) n_S ),
       f(x) = (x - T)^2 if x > T else 0,

   over the faces ``N(T)`` sharing a vertex with ``T`` (``T`` included), the article's
   vertex-based neighbourhood: faces whose normals differ from ``n_T`` by more than
   ``arccos T`` do not contribute, so that the average does not cross a sharp edge;
2. ``vertex_steps`` steps of the vertex update of the article's Sec. 3.2 (eq. (9)),
   :class:`~meshsmooth.methods.vertex_update.VertexUpdate`.

Parameters and defaults
-----------------------
The article leaves the threshold ``T`` and the iteration counts (``n1`` normal passes, ``n2``
vertex steps) to the user, with ``T`` between 0 and 1 (larger: sharper features kept, less
smoothing). The defaults here, ``threshold = 0.5``, ``vertex_steps = 10`` and 10 iterations
for a default run, are choices; ``benchmarks/quality.py`` documents the grid searched on the
shared pairs and QUALITY.md its best settings. The weights depend on normals only: the method is
scale-invariant.

References
----------
X. Sun, P. L. Rosin, R. R. Martin, F. C. Langbein, "Fast and effective feature-preserving
mesh denoising", IEEE Transactions on Visualization and Computer Graphics 13(5), 925-938,
2007.
"""

from __future__ import annotations

import numpy as np

from ..geometry import face_normals
from ..autoparam import AutoParameter
from .base import Param
from .style import PlotStyle
from .two_stage import VERTEX_STEPS, TwoStageSmoother, ring_pairs, weighted_ring_mean

__all__ = ["sun_weights", "sun_filter", "Sun07Smoother"]


def sun_weights(normals: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                threshold: float) -> np.ndarray:
    """``f(n_T . n_S)`` of every ring pair ``(T, S)`` (module notes), shape (k,)."""
    dot = np.einsum("ij,ij->i", normals[rows], normals[cols])
    return np.where(dot > threshold, (dot - threshold) ** 2, 0.0)


def sun_filter(normals: np.ndarray, rows: np.ndarray, cols: np.ndarray,
               threshold: float) -> np.ndarray:
    """Sun et al.'s normal filter in numpy.

    Parameters
    ----------
    normals : (m, 3) float array
        Unit face normals.
    rows, cols : (k,) int arrays
        The pairs ``(T, S in N(T))`` (:func:`~meshsmooth.methods.two_stage.ring_pairs`).
    threshold : float

    Returns
    -------
    (m, 3) float array
    """
    return weighted_ring_mean(normals, rows, cols, sun_weights(normals, rows, cols, threshold))


def _threshold_ok(x) -> bool:
    return -1.0 <= x < 1.0


class Sun07Smoother(TwoStageSmoother):
    """Thresholded mean filter of face normals, then the vertex update (Sun et al. 2007)."""

    name = "sun07"
    auto_stop_factor = 1.2  # the automatic stop's c for the normal-field filters (autostop)
    summary = ("thresholded averaging of face normals over N(T), then the vertex update "
               "(Sun et al. 2007)")
    reference = ("X. Sun, P. L. Rosin, R. R. Martin, F. C. Langbein, \"Fast and effective "
                 "feature-preserving mesh denoising\", IEEE TVCG 13(5), 2007")
    style = PlotStyle("D", "\u25c7", "Sun et al. 2007", "#8c564b")
    default_iterations = 10
    #: iterations="auto" chooses the threshold T among these, the strictest feature test
    #: (the largest T) first (docs/choices.md)
    auto_parameter = AutoParameter("threshold", (0.85, 0.7, 0.5, 0.3))
    parameters = (
        Param("threshold", 0.5, "T: neighbour normals with n_T.n_S <= T get no weight",
              check=_threshold_ok, requirement="in [-1, 1)"),
        VERTEX_STEPS(10),
    )

    def _setup_filter(self) -> None:
        self._rings = self.mesh.topology.face_rings
        self._pairs = None

    def filter_normals(self, V: np.ndarray) -> np.ndarray:
        from ..kernels.normal_fields import SUN, ring_filter

        return ring_filter(self.face_data(V)[0], self._rings, kind=SUN,
                           threshold=self.params["threshold"])

    def reference_filter_normals(self, V: np.ndarray) -> np.ndarray:
        if self._pairs is None:
            self._pairs = ring_pairs(self._rings)
        return sun_filter(face_normals(V, self.mesh.F), *self._pairs, self.params["threshold"])
