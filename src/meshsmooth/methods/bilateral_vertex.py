"""Bilateral mesh denoising (Fleishman, Drori, Cohen-Or 2003).

One iteration moves every free vertex ``v`` along its normal ``n`` (the area-weighted mean of
the normals of its faces):

    v <- v + n * sum_q W_c(|v - q|) W_s(h_q) h_q / sum_q W_c(|v - q|) W_s(h_q),
    h_q = n . (q - v),   W(x) = exp(-x^2 / (2 sigma^2)),

over the vertices ``q`` within distance ``2 sigma_c`` of ``v`` (the article's neighbourhood
radius ``rho = 2 sigma_c``) among those at most ``rings`` edges away. The offsets ``h_q`` are
the heights of the neighbours over the tangent plane of ``v``: the filter smooths them with
a spatial Gaussian (``sigma_c``) and a range Gaussian (``sigma_s``) that gives little weight
to neighbours across a sharp edge. As in the article, ``sigma_s`` is by default the standard
deviation of the offsets in the neighbourhood of each vertex (``sigma_s = 0``); a positive
value fixes it (in mean edge lengths).

Every move is along the vertex normal, and a vertex whose neighbours all lie in its tangent
plane does not move: a plane is a fixed point.

Defaults (choices; the article leaves ``sigma_c`` and the number of passes to the user):
``sigma_c`` = 1 mean edge length of the input mesh, ``rings`` = 2, 5 iterations for a default
run (the article applies the filter a few times, each pass with the normals of the last). All widths are relative to the mean edge length: the method is scale-invariant. This
method runs in numpy (one vectorized pass over the neighbour pairs per iteration); it has no
compiled kernel.

References
----------
S. Fleishman, I. Drori, D. Cohen-Or, "Bilateral mesh denoising", ACM Transactions on Graphics
22(3) (SIGGRAPH 2003), 950-953.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..geometry import face_cross_products
from ..autoparam import AutoParameter
from .base import Param, Smoother, positive
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["vertex_normals", "neighbour_pairs", "bilateral_vertex_step",
           "BilateralVertexSmoother"]

_SIGMA_FLOOR = 1e-8  # in mean edge lengths


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (n, 3); zero where the faces' sum vanishes."""
    c = face_cross_products(V, F)
    s = np.zeros((len(V), 3))
    for k in range(3):
        np.add.at(s, F[:, k], c)
    norm = np.sqrt(np.einsum("ij,ij->i", s, s))
    return np.divide(s, norm[:, None], out=np.zeros_like(s), where=norm[:, None] > 0)


def neighbour_pairs(topology, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(v, q)``, ``q != v`` at most ``rings`` edges from ``v``, sorted by ``v``."""
    import scipy.sparse as sp

    A = topology.vertex_adjacency
    R = A.copy()
    for _ in range(rings - 1):
        R = R + R @ A
    R = sp.csr_matrix(R)
    R.setdiag(0)
    R.eliminate_zeros()
    R.sort_indices()
    rows = np.repeat(np.arange(R.shape[0]), np.diff(R.indptr))
    return rows, R.indices.astype(np.int64)


def bilateral_vertex_step(V, F, rows, cols, movable, *, sigma_c: float, sigma_s: float,
                          sigma_floor: float) -> np.ndarray:
    """One pass of the filter (module notes).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    rows, cols : (k,) int arrays
        :func:`neighbour_pairs`.
    movable : (n,) bool array
    sigma_c : float
        Absolute spatial width (neighbours beyond ``2 sigma_c`` are ignored).
    sigma_s : float
        Absolute range width; 0 for the per-vertex standard deviation of the offsets.
    sigma_floor : float
        Smallest range width (absolute): below it, a vertex does not move.

    Returns
    -------
    (n, 3) float array
    """
    n = len(V)
    normals = vertex_normals(V, F)
    d = V[cols] - V[rows]
    t2 = np.einsum("ij,ij->i", d, d)
    h = np.einsum("ij,ij->i", normals[rows], d)
    inside = t2 <= (2.0 * sigma_c) ** 2
    r, h, t2 = rows[inside], h[inside], t2[inside]
    if sigma_s > 0:
        s = np.full(n, float(sigma_s))
    else:
        count = np.bincount(r, minlength=n)
        safe = np.maximum(count, 1)
        mean = np.bincount(r, weights=h, minlength=n) / safe
        var = np.bincount(r, weights=h * h, minlength=n) / safe - mean**2
        s = np.sqrt(np.maximum(var, 0.0))
    ok = s > sigma_floor
    s_pair = np.where(ok, s, 1.0)[r]
    w = np.exp(-t2 * (0.5 / sigma_c**2) - h * h * (0.5 / s_pair**2)) * ok[r]
    num = np.bincount(r, weights=w * h, minlength=n)
    den = np.bincount(r, weights=w, minlength=n)
    move = np.divide(num, den, out=np.zeros(n), where=den > 0)
    move[~movable] = 0.0
    return V + move[:, None] * normals


class BilateralVertexSmoother(Smoother):
    """Bilateral filtering of the vertex heights over their tangent planes (Fleishman et al.
    2003): one iteration is one pass over all vertices."""

    family = "vertex denoisers"

    name = "bilateral-vertex"
    auto_stop_factor = 1.2  # the automatic stop's c for the normal-field filters (autostop)
    summary = ("bilateral filter of each vertex's neighbour heights over its tangent plane, "
               "moving it along its normal (Fleishman et al. 2003)")
    reference = ("S. Fleishman, I. Drori, D. Cohen-Or, \"Bilateral mesh denoising\", ACM TOG "
                 "22(3) (SIGGRAPH 2003)")
    style = PlotStyle("*", "\u2606", "bilateral vertex filter", "#7f7f7f")
    #: iterations of a default run
    default_iterations: ClassVar[int] = 5
    #: iterations="auto" chooses the spatial width among these (docs/choices.md)
    auto_parameter = AutoParameter("sigma_c", (0.5, 1.0, 1.5))
    parameters = (
        Param("sigma_c", 1.0, "spatial width in mean edge lengths (neighbourhood radius "
              "2 sigma_c)", check=positive, requirement="> 0"),
        Param("sigma_s", 0.0, "range width in mean edge lengths; 0: the standard deviation "
              "of the offsets around each vertex", check=lambda x: x >= 0,
              requirement=">= 0"),
        Param("rings", 2, "neighbours searched up to this many edges away", kind="int",
              check=positive, requirement=">= 1"),
    )

    def _setup(self) -> None:
        mesh = self.mesh
        h = mesh.mean_edge_length if mesh.mean_edge_length > 0 else 1.0
        self._pairs = neighbour_pairs(mesh.topology, self.params["rings"])
        self._widths = dict(sigma_c=self.params["sigma_c"] * h,
                            sigma_s=self.params["sigma_s"] * h, sigma_floor=_SIGMA_FLOOR * h)

    def _step(self, V: np.ndarray) -> np.ndarray:
        return bilateral_vertex_step(V, self.mesh.F, *self._pairs, self.free, **self._widths)
