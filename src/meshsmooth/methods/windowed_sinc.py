"""Windowed sinc smoothing (Taubin, Zhang and Golub 1996), as VTK's
``vtkWindowedSincPolyDataFilter``.

The filter is a polynomial of degree ``d`` in the operator ``K = I - W`` (``W`` the mean of
each vertex's stencil neighbours, ``K = -L`` for the uniform Laplacian), written in the
Chebyshev basis of ``theta`` with ``k = 2 (1 - cos theta)``:

    p(k) = sum_{j=0..d} c_j T_j(1 - k / 2),
    c_0 = w_0 (theta_pb + sigma) / pi,   c_j = 2 w_j sin(j (theta_pb + sigma)) / (j pi),

the truncated Fourier series of the ideal low-pass filter with cut-off ``theta_pb =
arccos(1 - k_pb / 2)`` (``k_pb`` the pass band), multiplied by a window ``w_j``. ``sigma``
shifts the cut-off so that ``p(k_pb) = 1`` (a Newton iteration, to within 1e-3, as VTK).
:func:`sinc_coefficients` computes the ``c_j`` exactly as VTK 9.x does; the filter is
evaluated by the recurrence of :mod:`meshsmooth.kernels.chebyshev` (``d`` passes over the
mesh). One iteration of this method is one application of the whole filter: with the
defaults (``degree = 20``, ``pass_band = 0.1``, Nuttall window), one iteration is VTK's
default run.

Windows (``w_j``, ``t = j pi / (d + 1)``): Nuttall ``0.355768 + 0.487396 cos t + 0.144232
cos 2t + 0.012604 cos 3t`` (VTK's default, which replaced Hamming's: that one changed the
size of the mesh by up to 1 %), Blackman ``0.42 + 0.5 cos t + 0.08 cos 2t``, Hanning
``0.5 + 0.5 cos t``, Hamming ``0.54 + 0.46 cos t``.

Stencil and fixed vertices (VTK's ``BoundarySmoothing``, ``NonManifoldSmoothing`` off,
``FeatureEdgeSmoothing`` off):

* an interior vertex averages all its neighbours;
* with ``fix_boundary=True`` (VTK: ``BoundarySmoothingOff``) boundary vertices never move;
  with ``fix_boundary=False`` (VTK's default ``BoundarySmoothingOn``) a vertex on exactly two
  boundary edges averages its two boundary neighbours (it slides along the boundary) unless
  the boundary turns there by more than ``edge_angle`` degrees (a corner, which is fixed);
  a vertex on more boundary edges is fixed;
* vertices on a non-manifold edge never move (VTK's default ``NonManifoldSmoothingOff``).

``normalize=True`` (VTK: ``NormalizeCoordinatesOn``) filters the coordinates relative to the
centre of the bounding box of all vertices: ``p(0)``, the filter's gain on a constant, is
not exactly 1 (``1 + 2e-6`` with the defaults), so the result depends on the origin, and the
box centre makes it translation-invariant. (VTK also divides by the box diagonal: the filter
is linear, so that changes only round-off.) VTK leaves it off by default; meshsmooth turns it
on (docs/choices.md). Unlike VTK, which multiplies the positions of its fixed vertices by
``p(0)`` too (about the centre), meshsmooth leaves them where they are.

References
----------
G. Taubin, T. Zhang and G. Golub, "Optimal surface smoothing as filter design", ECCV 1996
(IBM research report RC-20404). A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing
Methods", Sec. 4 (Taubin's signal-processing view of smoothing).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dataclasses
import math
import warnings

import numpy as np

from ..kernels.chebyshev import chebyshev_filter, compact_stencil
from .base import FIX_BOUNDARY, Param, ParameterError, Smoother
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["WINDOWS", "sinc_coefficients", "sinc_stencil", "windowed_sinc_filter",
           "WindowedSincSmoother"]

#: Window functions of ``t = j pi / (d + 1)``, as VTK's ``WindowFunction`` options.
WINDOWS = {
    "nuttall": lambda t: (0.355768 + 0.487396 * math.cos(t) + 0.144232 * math.cos(2.0 * t)
                          + 0.012604 * math.cos(3.0 * t)),
    "blackman": lambda t: 0.42 + 0.5 * math.cos(t) + 0.08 * math.cos(2.0 * t),
    "hanning": lambda t: 0.5 + 0.5 * math.cos(t),
    "hamming": lambda t: 0.54 + 0.46 * math.cos(t),
}

#: Newton's tolerance on ``|p(k_pb) - 1|`` and its iteration limit (VTK's).
_TOLERANCE = 1e-3
_NEWTON_STEPS = 500


def sinc_coefficients(degree: int, pass_band: float, window: str = "nuttall") -> np.ndarray:
    """Chebyshev coefficients ``c_0 ... c_d`` of the windowed sinc filter.

    The cut-off offset ``sigma`` is found by Newton's method on ``p(k_pb) = 1`` from
    ``sigma = 0``, stopping within 1e-3 (VTK's loop: same evaluation of ``p`` and ``p'``,
    ``p'`` by the Chebyshev series of the derivative; degree 1 keeps ``sigma = 0``).

    Parameters
    ----------
    degree : int
        ``d >= 1``, the number of passes over the mesh (VTK's NumberOfIterations).
    pass_band : float
        ``k_pb`` in ``(0, 2]``.
    window : {"nuttall", "blackman", "hanning", "hamming"}

    Returns
    -------
    (d + 1,) float64 array

    Warns
    -----
    RuntimeWarning
        When Newton's method does not reach the tolerance (VTK prints the same complaint and
        goes on with the last coefficients).
    """
    d = int(degree)
    w = [WINDOWS[window](j * math.pi / (d + 1)) for j in range(d + 1)]
    theta_pb = math.acos(1.0 - 0.5 * pass_band)
    x = 1.0 - 0.5 * pass_band
    c = [0.0] * (d + 1)
    sigma = 0.0
    f = 0.0
    for _ in range(_NEWTON_STEPS):
        theta = theta_pb + sigma
        c[0] = w[0] * theta / math.pi
        for j in range(1, d + 1):
            c[j] = 2.0 * w[j] * math.sin(j * theta) / (j * math.pi)
        # coefficients of p' in the same basis, by the downward recurrence
        cp = [0.0] * (d + 1)
        if d > 1:
            cp[d - 2] = 2.0 * (d - 1) * c[d - 1]
        for j in range(d - 3, -1, -1):
            cp[j] = cp[j + 2] + 2.0 * (j + 1) * c[j + 1]
        f, fp = c[0], cp[0]
        for j in range(1, d + 1):
            t = x if j == 1 else math.cos(j * math.acos(x))
            f += c[j] * t
            fp += cp[j] * t
        if d == 1 or abs(f - 1.0) < _TOLERANCE:
            break
        sigma -= (f - 1.0) / fp
    out = np.array(c)
    if not np.isfinite(out).all():
        raise ParameterError(f"windowed-sinc: no finite filter for degree={d}, "
                             f"pass_band={pass_band!r}")
    if d > 1 and not abs(f - 1.0) < _TOLERANCE:
        warnings.warn(f"windowed-sinc: the filter's gain at the pass band is {f:.6g}, not 1 "
                      f"(degree={d}, pass_band={pass_band!r})", RuntimeWarning, stacklevel=2)
    return out


def sinc_stencil(mesh, *, fix_boundary: bool = True, edge_angle: float = 15.0):
    """Stencil neighbours of every vertex and the vertices without a stencil (module notes).

    Parameters
    ----------
    mesh : Mesh
        Its positions decide the boundary corners (the turn at each boundary vertex).
    fix_boundary : bool
    edge_angle : float
        Largest turn, in degrees, of the boundary at a vertex that slides along it.

    Returns
    -------
    S : (n, n) scipy.sparse CSR matrix
        Ones at the stencil neighbours of each vertex that moves (sorted indices).
    still : (n,) bool array
        Vertices that never move (empty rows of ``S``).
    """
    import scipy.sparse as sp

    topo = mesh.topology
    n = topo.n_vertices
    edges, counts = topo.edges, topo.edge_face_counts
    still = ~topo.referenced_vertices
    still[edges[counts > 2].ravel()] = True
    boundary = edges[counts == 1]
    n_boundary = np.bincount(boundary.ravel(), minlength=n)
    A = topo.vertex_adjacency
    if fix_boundary:
        still |= n_boundary > 0
        return _rows(A, ~still), still
    still |= (n_boundary > 0) & (n_boundary != 2)
    rows = np.concatenate([boundary[:, 0], boundary[:, 1]])
    cols = np.concatenate([boundary[:, 1], boundary[:, 0]])
    B = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    B.sort_indices()
    slide = (n_boundary == 2) & ~still
    v = np.flatnonzero(slide)
    ends = np.stack([B.indices[B.indptr[v]], B.indices[B.indptr[v] + 1]], axis=1)
    P = mesh.V
    before = P[v] - P[ends[:, 0]]
    after = P[ends[:, 1]] - P[v]
    la = np.linalg.norm(before, axis=1)
    lb = np.linalg.norm(after, axis=1)
    ok = (la > 0) & (lb > 0)
    cosine = np.zeros(len(v))
    cosine[ok] = (before[ok] * after[ok]).sum(axis=1) / (la[ok] * lb[ok])
    corner = v[cosine < math.cos(math.radians(edge_angle))]
    still[corner] = True
    slide[corner] = False
    return (_rows(A, ~still & ~slide) + _rows(B, slide)).tocsr(), still


def _rows(M, keep):
    """``M`` with the rows outside ``keep`` emptied (CSR, sorted indices)."""
    import scipy.sparse as sp

    out = sp.diags(keep.astype(float)) @ M
    out = sp.csr_matrix(out)
    out.eliminate_zeros()
    out.sort_indices()
    return out


def windowed_sinc_filter(V, S, still, coefficients, *, normalize: bool = True) -> np.ndarray:
    """The filter with numpy and scipy.sparse (the reference of the kernels), as VTK writes it.

    Parameters
    ----------
    V : (n, 3) float array
    S : (n, n) sparse matrix
        Stencil (:func:`sinc_stencil`).
    still : (n,) bool array
    coefficients : (d + 1,) array
    normalize : bool
        Filter ``(V - centre) / diagonal`` of the bounding box and map back.

    Returns
    -------
    (n, 3) float64 array
        Rows of ``still`` are those of ``V``.
    """
    import scipy.sparse as sp

    V = np.asarray(V, dtype=np.float64)
    counts = np.asarray(S.sum(axis=1)).ravel()
    W = sp.diags(np.divide(1.0, counts, out=np.zeros_like(counts), where=counts > 0)) @ S
    lo, hi = V.min(axis=0), V.max(axis=0)
    center, length = ((lo + hi) / 2, float(np.linalg.norm(hi - lo))) if normalize else (0.0, 1.0)
    length = length or 1.0
    moving = ~np.asarray(still)

    def K(x):  # (I - W) x on the rows that move, 0 elsewhere
        out = x - W @ x
        out[~moving] = 0.0
        return out

    x0 = (V - center) / length
    x1 = x0 - 0.5 * K(x0)
    total = coefficients[0] * x0 + coefficients[1] * x1
    for cj in coefficients[2:]:
        x0, x1 = x1, 2.0 * x1 - x0 - K(x1)
        total = total + cj * x1
    out = total * length + center
    out[~moving] = V[~moving]
    return out


_PEER_FIX_BOUNDARY = dataclasses.replace(
    FIX_BOUNDARY, peer="VTK: BoundarySmoothing off (VTK's default, on, is fix_boundary=False)")


class WindowedSincSmoother(Smoother):
    """Windowed sinc low-pass filter: one iteration applies the whole degree-``d`` filter."""

    name = "windowed-sinc"
    auto_stop_factor = 1.2  # the automatic stop's c (meshsmooth.autostop), measured
    summary = "windowed sinc low-pass filter of degree d (VTK's vtkWindowedSincPolyDataFilter)"
    reference = ("G. Taubin, T. Zhang and G. Golub, \"Optimal surface smoothing as filter "
                 "design\", ECCV 1996")
    parameters = (
        Param("degree", 20, "degree d of the filter polynomial: passes over the mesh per "
              "iteration", kind="int", check=lambda d: 1 <= d <= 1000,
              requirement="in [1, 1000]", peer="VTK: NumberOfIterations"),
        Param("pass_band", 0.1, "pass-band frequency k_pb (eigenvalue of I - W) the filter "
              "keeps", check=lambda k: 0 < k <= 2, requirement="in (0, 2]",
              peer="VTK: PassBand"),
        Param("window", "nuttall", "window of the sinc series", kind="choice",
              choices=tuple(WINDOWS), peer="VTK: WindowFunction (SetWindowFunctionToNuttall, "
              "...ToBlackman, ...oHanning, ...ToHamming)"),
        Param("normalize", True, "filter the coordinates relative to the bounding-box centre "
              "(translation-invariant)", kind="bool",
              peer="VTK: NormalizeCoordinates (VTK's default: off)"),
        Param("edge_angle", 15.0, "with fix_boundary=false, boundary vertices where the "
              "boundary turns by more than this (degrees) stay fixed",
              check=lambda a: 0 <= a <= 180, requirement="in [0, 180]",
              peer="VTK: EdgeAngle"),
        _PEER_FIX_BOUNDARY,
    )
    style = PlotStyle("D", "\u25c7", "windowed sinc", "#17becf")
    takes_feature_angle = True

    def _setup(self) -> None:
        from ..kernels.connectivity import CompactTopology

        p = self.params
        self.coefficients = sinc_coefficients(p["degree"], p["pass_band"], p["window"])
        self.stencil, self.still = sinc_stencil(
            self.mesh, fix_boundary=p["fix_boundary"], edge_angle=p["edge_angle"])
        self.still = self.still | self.fixed  # and the selections (fixed=, only=, ...)
        self._topo = CompactTopology(self.mesh.topology, fixed=self.still,
                                     reorder="rcm-degree")
        sliding = p["fix_boundary"] is False and self.mesh.topology.boundary_vertices.any()
        self._stencil = compact_stencil(self._topo, self.stencil if sliding else None)

    def _center(self, X: np.ndarray) -> np.ndarray:
        if not self.params["normalize"]:
            return np.zeros(3)
        return (X.min(axis=0) + X.max(axis=0)) / 2

    def _kernel_step(self, X, out, work):
        return chebyshev_filter(X, self._stencil, self.coefficients, self._center(X),
                                work=work, out=out)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        return windowed_sinc_filter(V, self.stencil, self.still, self.coefficients,
                                    normalize=self.params["normalize"])
