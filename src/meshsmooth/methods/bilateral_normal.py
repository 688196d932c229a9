"""Bilateral normal filtering for mesh denoising (Zheng, Fu, Au, Tai 2011), local and global.

One iteration (see :mod:`meshsmooth.methods.two_stage`) is one filtering of the unit face
normals ``n`` of the current mesh, then ``vertex_steps`` steps of the vertex update
(:class:`~meshsmooth.methods.vertex_update.VertexUpdate`, the article's Sec. 5). With the
bilateral weight of a pair of faces

    lambda_TS = W_c(|c_T - c_S|) W_s(|n_T - n_S|),   W(x) = exp(-x^2 / (2 sigma^2)),

``c`` the face centroids, over the faces ``N(T)`` that share a vertex with ``T``:

``variant="local"`` (the article's Sec. 4.1, eq. (5))
    ``m_T = normalize( sum_{S in N(T)} A_S lambda_TS n_S )``, ``A`` the face areas
    (``T`` included, with weight ``A_T``).
``variant="global"`` (Sec. 4.2)
    ``m`` minimizes

        E(m) = sum_T sum_{S in N(T), S != T} a_T lambda_TS |m_T - m_S|^2
               + alpha sum_T a_T |m_T - n_T|^2,

    over the faces ``S`` sharing an *edge* with ``T`` (a choice: the system then has four
    entries per row instead of the vertex ring's thirteen, and factors about three times
    faster), ``a = A / mean(A)`` (so that ``alpha`` has no unit): a sparse symmetric positive
    definite system ``(L_w + alpha diag(a)) m = alpha diag(a) n`` with
    ``w_TS = (a_T + a_S) lambda_TS``, solved once per iteration (CHOLMOD through cholespy,
    with SuperLU where that fails; the reference solves with SuperLU), then normalized.
    The weights are those of the current normals.

Settings
--------
``sigma_c`` is in units of the mean distance between the centroids of edge-adjacent faces of
the input mesh (the article's choice of ``sigma_c``), ``sigma_s`` acts on unit normals: both
are scale-free. Defaults: ``sigma_c = 1``, ``sigma_s = 0.35``, 10 vertex steps per iteration
and 20 iterations for a default run (choices; the article leaves the counts to the user);
``alpha = 0.5`` (global) was chosen on the shared pairs. ``benchmarks/quality.py`` documents
the grid searched there and QUALITY.md its best settings.

References
----------
Y. Zheng, H. Fu, O. K.-C. Au, C.-L. Tai, "Bilateral normal filtering for mesh denoising",
IEEE Transactions on Visualization and Computer Graphics 17(10), 1521-1530, 2011.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..autoparam import AutoParameter
from .base import Param, positive
from .mcf import factor, fast_factor
from .style import PlotStyle
from .two_stage import (VERTEX_STEPS, TwoStageSmoother, ring_pairs, unit_rows,
                        weighted_ring_mean)

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["bilateral_weights", "bilateral_filter", "global_system", "global_filter",
           "edge_adjacent_pairs", "mean_adjacent_centroid_distance",
           "BilateralNormalSmoother"]


def edge_adjacent_pairs(topology) -> tuple[np.ndarray, np.ndarray]:
    """Ordered pairs ``(T, S)`` of distinct faces sharing an edge (both orders), (k,) each."""
    inc = topology.face_vertex_incidence
    R = (inc @ inc.T).tocsr()
    R.sort_indices()
    R = R.tocoo()
    edge = (R.data >= 2) & (R.row != R.col)
    return R.row[edge].astype(np.int64), R.col[edge].astype(np.int64)


def mean_adjacent_centroid_distance(V: np.ndarray, F: np.ndarray, pairs) -> float:
    """Mean distance between the centroids of the face ``pairs`` (0 without pairs)."""
    from ..geometry import face_centroids

    rows, cols = pairs
    if not len(rows):
        return 0.0
    c = face_centroids(V, F)
    return float(np.linalg.norm(c[rows] - c[cols], axis=1).mean())


def bilateral_weights(normals, centroids, rows, cols, sigma_c: float, sigma_s: float):
    """``lambda_TS`` of every ring pair ``(T, S)`` (module notes), shape (k,).

    Parameters
    ----------
    normals, centroids : (m, 3) float arrays
    rows, cols : (k,) int arrays
    sigma_c, sigma_s : float
        Absolute widths.
    """
    dc = centroids[rows] - centroids[cols]
    dn = normals[rows] - normals[cols]
    return np.exp(-np.einsum("ij,ij->i", dc, dc) * (0.5 / sigma_c**2)
                  - np.einsum("ij,ij->i", dn, dn) * (0.5 / sigma_s**2))


def bilateral_filter(normals, areas, centroids, rows, cols, sigma_c, sigma_s) -> np.ndarray:
    """The local bilateral normal filter in numpy: (m, 3) unit target normals."""
    lam = bilateral_weights(normals, centroids, rows, cols, sigma_c, sigma_s)
    return weighted_ring_mean(normals, rows, cols, areas[cols] * lam)


def global_system(normals, areas, centroids, rows, cols, sigma_c, sigma_s, alpha):
    """Matrix (m, m) and right-hand side (m, 3) of the global scheme (module notes).

    ``rows, cols`` are the coupled pairs (:func:`edge_adjacent_pairs`, both orders); pairs
    with ``rows == cols`` are ignored.
    """
    import scipy.sparse as sp

    m = len(normals)
    off = rows != cols
    r, c = rows[off], cols[off]
    mean_area = areas.mean() if m else 1.0
    a = areas / mean_area if mean_area > 0 else np.ones(m)
    w = (a[r] + a[c]) * bilateral_weights(normals, centroids, r, c, sigma_c, sigma_s)
    W = sp.csr_matrix((w, (r, c)), shape=(m, m))
    # a face of zero area keeps a regular row: floor its fidelity weight
    fidelity = alpha * np.maximum(a, 1e-12)
    K = sp.diags(np.asarray(W.sum(axis=1)).ravel() + fidelity) - W
    return K.tocsc(), fidelity[:, None] * normals


def global_filter(normals, areas, centroids, rows, cols, sigma_c, sigma_s, alpha, *,
                  solver=factor) -> np.ndarray:
    """The global bilateral normal filter: the system's solution, normalized (m, 3).

    ``solver(A) -> solve(rhs)``: :func:`~meshsmooth.methods.mcf.factor` (SuperLU, the
    reference) or :func:`~meshsmooth.methods.mcf.fast_factor` (Cholesky).
    """
    K, rhs = global_system(normals, areas, centroids, rows, cols, sigma_c, sigma_s, alpha)
    return unit_rows(solver(K)(rhs), normals)


class BilateralNormalSmoother(TwoStageSmoother):
    """Bilateral filter of face normals (local or global), then the vertex update."""

    name = "bilateral-normal"
    auto_stop_factor = 1.2  # the automatic stop's c for the normal-field filters (autostop)
    summary = ("bilateral filtering of face normals, local or global (a sparse solve), then "
               "the vertex update (Zheng et al. 2011)")
    reference = ("Y. Zheng, H. Fu, O. K.-C. Au, C.-L. Tai, \"Bilateral normal filtering for "
                 "mesh denoising\", IEEE TVCG 17(10), 2011")
    style = PlotStyle("v", "\u25bd", "bilateral normal filter", "#e377c2")
    default_iterations = 20
    #: iterations="auto" chooses the range width among these (docs/choices.md)
    auto_parameter = AutoParameter("sigma_s", (0.2, 0.35, 0.5, 0.7))
    parameters = (
        Param("variant", "local", "local: weighted ring mean; global: one sparse solve of the "
              "regularized system per iteration", kind="choice", choices=("local", "global")),
        Param("sigma_c", 1.0, "spatial width, in mean distances of adjacent face centroids",
              check=positive, requirement="> 0"),
        Param("sigma_s", 0.35, "width on the normal difference |n_T - n_S|",
              check=positive, requirement="> 0"),
        Param("alpha", 0.5, "global variant: weight of the fidelity to the current normals",
              check=positive, requirement="> 0"),
        VERTEX_STEPS(10),
    )

    def _setup_filter(self) -> None:
        mesh = self.mesh
        self._rings = mesh.topology.face_rings
        self._pairs = ring_pairs(self._rings)
        self._edge_pairs = edge_adjacent_pairs(mesh.topology)
        d = mean_adjacent_centroid_distance(mesh.V, mesh.F, self._edge_pairs)
        if not d > 0:
            d = mesh.mean_edge_length if mesh.mean_edge_length > 0 else 1.0
        #: absolute spatial width
        self.sigma_c = self.params["sigma_c"] * d

    def _filter(self, V, *, reference: bool) -> np.ndarray:
        normals, areas, centroids = self.face_data(V, reference=reference)
        p = self.params
        if p["variant"] == "global":
            return global_filter(normals, areas, centroids, *self._edge_pairs, self.sigma_c,
                                 p["sigma_s"], p["alpha"],
                                 solver=factor if reference else fast_factor)
        if reference:
            return bilateral_filter(normals, areas, centroids, *self._pairs, self.sigma_c,
                                    p["sigma_s"])
        from ..kernels.normal_fields import BILATERAL, ring_filter

        return ring_filter(normals, self._rings, kind=BILATERAL, centroids=centroids,
                           areas=areas, sigma_c=self.sigma_c, sigma_s=p["sigma_s"])

    def filter_normals(self, V: np.ndarray) -> np.ndarray:
        return self._filter(V, reference=False)

    def reference_filter_normals(self, V: np.ndarray) -> np.ndarray:
        return self._filter(V, reference=True)
