"""Iterative mean filtering on mesh normals (Sec. 2 of the paper).

One iteration is two steps.

Step 1 (averaging normals)
    ``m(T) = sum_{S in N(T)} A(S) n(S)``, normalized, where ``N(T)`` holds the faces that
    share an edge or a vertex with ``T`` (``T`` included). Since ``A(S) n(S)`` is half the
    cross product of ``S``, ``m`` is the normalized sum of the cross products over the ring.
Step 2 (fitting the mesh to the averaged normals)
    With ``m`` held fixed, the vertices move to decrease

        E_fit = sum_T A(T) |n(T) - m(T)|^2 = sum_T 2 A(T) (1 - n(T).m(T))
              = sum_T |c(T)| - c(T).m(T),

    ``c(T) = (p_j - p_i) x (p_k - p_i)`` the cross product of ``T = (p_i, p_j, p_k)``
    (counter-clockwise). Its gradient with respect to ``p_i`` is
    ``(n(T) - m(T)) x (p_k - p_j)``, zero when ``n = m``: a planar mesh is a fixed point.

Step 2 runs a nonlinear conjugate gradient method (Polak–Ribière with restarts, ``beta =
max(0, PR)``) on the sum over the whole mesh, starting from steepest descent at each
iteration (``m`` has changed). Each line search minimizes ``E_fit`` along the direction
with a safeguarded Newton iteration on its derivative; the energy and its first two
derivatives along the line cost one pass over the faces. The step is bounded so that no vertex moves
more than ``max_step`` mean edge lengths per CG step (a guard against folding triangles
that is rarely active), and CG stops early when every gradient is below ``1e-10`` mean edge
lengths. Both bounds are relative to the mean edge length of the input mesh, so the method
is scale-independent.

Number of CG steps per iteration
--------------------------------
``cg_steps`` = 50 CG steps (line searches) per iteration by default. ``m`` is recomputed at
the next iteration, so the fit need not be exact, but how complete it is decides how fast
the whole process settles: ``E_fit`` is ill-conditioned (its low-frequency modes behave like
a Laplacian's) and CG reduces those modes slowly. Measured on the two Fandisk meshes
(Fandisk0.3 noisy / clean fandisk), iterations until the mean vertex move per iteration falls
below 1e-4 mean edge lengths:

========  ==========  ============  ==================  =================
cg_steps  steady at   min E_n       faces < 1 deg @ 50  seconds/iteration
========  ==========  ============  ==================  =================
5         66 / 79     0.197 (t=2)   43                  0.07
10        98 / >100   0.188 (t=2)   76                  0.13
20        58 / 85     0.164 (t=4)   126                 0.27
50        47 / 40     0.137 (t=6)   243                 0.2–0.6
100       35 / 26     0.126 (t=6)   340                 1.0
========  ==========  ============  ==================  =================

(This table's E_n compares each face with the same face of the original, the two meshes
having one connectivity; it is not eq. 5, which the protocol uses. The noisy mesh has 0.550.) 50 is the
smallest of these for which the process reaches the steady state the paper reports ("30–50
iterations") on both meshes. Two costs of a thorough fit, inherent in ``E_fit``: it can be
lowered by shrinking a face whose normal disagrees with its ring mean, so faces along sharp
edges become slivers over the iterations (2 % of Fandisk's faces have an angle below 1
degree after 50 iterations); and the fit is nonconvex, so the iteration amplifies round-off
(runs that differ by round-off agree to 1e-9 for the first iterations only, then
statistically). The line search itself is exact: along ``V + t D`` every cross product is
a quadratic polynomial in ``t``, so ``|c|^2`` is a quartic per face.

Step 2 by the vertex update
---------------------------
``fit="vertex-update"`` replaces the CG fit by ``vertex_steps`` steps of the vertex update
of the later two-stage denoisers (:class:`~meshsmooth.methods.vertex_update.VertexUpdate`:
each face pulls its vertices onto the plane through its centroid orthogonal to ``m(T)``),
so that the study can show what the choice of Step 2 does to the paper's method; Step 1 is
the same. The update minimizes ``sum_T sum_{i in T} (m_T . (x_i - c_T))^2``, which, unlike
``E_fit``, cannot be lowered by shrinking a face.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 2, eqs. (1)–(3).
Y. Ohtake, A. Belyaev, I. Bogaevski, "Mesh regularization and adaptive smoothing",
Computer-Aided Design 33 (2001) (the fitting energy).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry import face_cross_products
from ..numerics.cg import nonlinear_cg
from ..numerics.line_search import line_search
from ..numerics.tolerances import GRADIENT_TOL
from .base import Param, Smoother, positive
from .style import PlotStyle
from .two_stage import VERTEX_STEPS
from .vertex_update import VertexUpdate

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = [
    "face_ring_matrix",
    "EdgeOperators",
    "mean_face_normals",
    "fit_energy",
    "fit_gradient",
    "line_minimum",
    "line_search",
    "fit_to_normals",
    "NormalMeanSmoother",
]



def face_ring_matrix(topology) -> sp.csr_matrix:
    """Binary (m, m) matrix with a one where face S is in the ring N(T) of face T."""
    import scipy.sparse as sp

    indptr, indices = topology.face_rings
    m = topology.n_faces
    return sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(m, m))


class EdgeOperators:
    """Sparse maps from vertex positions to the two edge vectors of every face.

    For faces ``(p0, p1, p2)``: ``e1 = S1 @ V = p1 - p0`` and ``e2 = S2 @ V = p2 - p0``,
    each (m, 3); the transposes scatter per-face vectors back onto the vertices.

    Parameters
    ----------
    F : (m, 3) int array
    n_vertices : int
    """

    def __init__(self, F: np.ndarray, n_vertices: int):
        import scipy.sparse as sp

        m = len(F)
        rows = np.repeat(np.arange(m), 2)
        ones = np.tile([1.0, -1.0], m)
        shape = (m, n_vertices)
        self.S1 = sp.csr_matrix((ones, (rows, F[:, [1, 0]].ravel())), shape=shape)
        self.S2 = sp.csr_matrix((ones, (rows, F[:, [2, 0]].ravel())), shape=shape)
        self.S1T = self.S1.T.tocsr()
        self.S2T = self.S2.T.tocsr()

    def edges(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p1 - p0, p2 - p0)`` of every face, two (m, 3) arrays."""
        return self.S1 @ V, self.S2 @ V


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (k, 3) arrays (as ``np.cross``, with less overhead)."""
    out = np.empty_like(a)
    np.multiply(a[:, 1], b[:, 2], out=out[:, 0])
    out[:, 0] -= a[:, 2] * b[:, 1]
    np.multiply(a[:, 2], b[:, 0], out=out[:, 1])
    out[:, 1] -= a[:, 0] * b[:, 2]
    np.multiply(a[:, 0], b[:, 1], out=out[:, 2])
    out[:, 2] -= a[:, 1] * b[:, 0]
    return out


def _unit(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``c`` normalized (zero rows stay zero), and their norms."""
    norm = np.sqrt(np.einsum("ij,ij->i", c, c))
    inv = np.divide(1.0, norm, out=np.zeros_like(norm), where=norm > 0)
    return c * inv[:, None], norm


def mean_face_normals(V: np.ndarray, F: np.ndarray, ring: sp.spmatrix) -> np.ndarray:
    """Step 1: area-weighted mean of the normals over each face's ring, normalized.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    ring : (m, m) sparse
        :func:`face_ring_matrix`.

    Returns
    -------
    (m, 3) float array
        Unit vectors ``m(T)``; where the ring's weighted sum vanishes, the face's own unit
        normal (zero for a zero-area face), so that such a face exerts no force.
    """
    c = face_cross_products(V, F)
    m, norm = _unit(ring @ c)
    own, _ = _unit(c)
    lost = norm == 0
    m[lost] = own[lost]
    return m


def fit_energy(V: np.ndarray, F: np.ndarray, m: np.ndarray) -> float:
    """``E_fit = sum_T A(T) |n(T) - m(T)|^2 = sum_T |c(T)| - c(T).m(T)`` for unit ``m``."""
    c = face_cross_products(V, F)
    return float(np.sqrt(np.einsum("ij,ij->i", c, c)).sum() - np.einsum("ij,ij->", c, m))


def fit_gradient(V: np.ndarray, m: np.ndarray, ops: EdgeOperators) -> np.ndarray:
    """Gradient of :func:`fit_energy` with respect to the vertex positions.

    For ``T = (p_i, p_j, p_k)`` the contribution to vertex ``p_i`` is
    ``(n(T) - m(T)) x (p_k - p_j)`` (``n = 0`` for a zero-area face). With ``q = n - m``,
    ``e1 = p1 - p0`` and ``e2 = p2 - p0`` the three corners receive ``q x (e2 - e1)``,
    ``-q x e2`` and ``q x e1``, i.e. ``G = S2^T (q x e1) - S1^T (q x e2)``.

    Parameters
    ----------
    V : (n, 3) float array
    m : (m, 3) float array
    ops : EdgeOperators

    Returns
    -------
    (n, 3) float array
    """
    e1, e2 = ops.edges(V)
    n, _ = _unit(_cross(e1, e2))
    q = n - m
    return ops.S2T @ _cross(q, e1) - ops.S1T @ _cross(q, e2)


def _line_polynomials(V, D, ops):
    """Coefficients of ``c(t) = c0 + t c1 + t^2 c2``, the cross products along ``V + t D``."""
    e1, e2 = ops.edges(V)
    d1, d2 = ops.edges(D)
    return _cross(e1, e2), _cross(e1, d2) + _cross(d1, e2), _cross(d1, d2)


def _line_derivatives(V, m, D, ops):
    """``derivatives(t) -> (phi'(t), phi''(t))`` of ``phi(t) = E_fit(V + t D)``.

    The energy along the line is ``phi(t) = sum |c(t)| - c(t).m`` with ``c`` quadratic in
    ``t``, so ``|c(t)|^2`` is a quartic per face: its coefficients are computed once.
    """
    c0, c1, c2 = _line_polynomials(V, D, ops)
    a1 = np.einsum("ij,ij->", c1, m)
    a2 = np.einsum("ij,ij->", c2, m)
    # |c(t)|^2 = q0 + q1 t + q2 t^2 + q3 t^3 + q4 t^4 per face
    q0 = np.einsum("ij,ij->i", c0, c0)
    q1 = 2.0 * np.einsum("ij,ij->i", c0, c1)
    q2 = np.einsum("ij,ij->i", c1, c1) + 2.0 * np.einsum("ij,ij->i", c0, c2)
    q3 = 2.0 * np.einsum("ij,ij->i", c1, c2)
    q4 = np.einsum("ij,ij->i", c2, c2)
    scale = np.sqrt(q0).mean()
    tiny = 1e-14 * scale if scale > 0 else np.finfo(float).tiny

    def derivatives(t):
        q = q0 + t * (q1 + t * (q2 + t * (q3 + t * q4)))
        dq = q1 + t * (2.0 * q2 + t * (3.0 * q3 + 4.0 * t * q4))
        ddq = 2.0 * q2 + t * (6.0 * q3 + 12.0 * t * q4)
        norm = np.sqrt(np.maximum(q, 0.0))
        inv = np.divide(1.0, norm, out=np.zeros_like(norm), where=norm > tiny)
        slope = 0.5 * dq * inv  # d|c|/dt
        d1 = slope.sum() - (a1 + 2.0 * a2 * t)
        d2 = ((0.5 * ddq - slope**2) * inv).sum() - 2.0 * a2
        return d1, d2

    return derivatives


def line_minimum(V, m, D, ops, t_max: float) -> float:
    """Minimizer ``t`` in ``[0, t_max]`` of ``E_fit(V + t D)`` (``D`` a descent direction):
    :func:`~meshsmooth.numerics.line_search.line_search` on :func:`_line_derivatives`.

    Parameters
    ----------
    V, D : (n, 3) float arrays
        Positions and direction.
    m : (m, 3) float array
    ops : EdgeOperators
    t_max : float

    Returns
    -------
    float
    """
    return line_search(_line_derivatives(V, m, D, ops), t_max)


def fit_to_normals(V, m, free, ops, *, steps: int, max_move: float, gtol: float):
    """Step 2: nonlinear conjugate gradient on ``E_fit`` with ``m`` held fixed.

    Parameters
    ----------
    V : (n, 3) float array
        Start positions (not modified).
    m : (m, 3) float array
        Target unit normals.
    free : (n,) bool array
        Vertices allowed to move.
    ops : EdgeOperators
    steps : int
        Number of CG steps (line searches).
    max_move : float
        Largest displacement of a vertex in one CG step (absolute length).
    gtol : float
        Stop when no free vertex has a gradient longer than this.

    Returns
    -------
    (n, 3) float array
    """
    return nonlinear_cg(V.copy(), _FitProblem(m, ~free, ops), steps=steps, max_move=max_move,
                        gtol=gtol)


class _FitProblem:
    """The operations of :func:`~meshsmooth.numerics.cg.nonlinear_cg` on ``E_fit``, numpy."""

    def __init__(self, m, fixed, ops):
        self.m, self.fixed, self.ops = m, fixed, ops

    def gradient(self, X, G_old):
        G = fit_gradient(X, self.m, self.ops)
        G[self.fixed] = 0.0
        gg = np.einsum("ij,ij->", G, G)
        pr = np.einsum("ij,ij->", G, G - G_old) if G_old is not None else 0.0
        return G, gg, pr, np.einsum("ij,ij->i", G, G).max()

    def line_derivatives(self, X, D):
        return _line_derivatives(X, self.m, D, self.ops)

    def move(self, X, t, D):
        return X + t * D

    def direction(self, D, G, beta):
        D = -G + beta * D
        return D, np.einsum("ij,ij->", D, G), np.einsum("ij,ij->i", D, D).max()


class NormalMeanSmoother(Smoother):
    """Iterative mean filtering on mesh normals: Step 1 (average) + Step 2 (fit by CG, or by
    the vertex update)."""

    family = "normal filters"
    auto_plateau = 0.005  # their D levels off while E_n still falls (AUTOSTOP.md)
    auto_partial_step = False  # a fraction of a fit to filtered normals is no filter

    name = "normal-mean"
    summary = "mean filtering of face normals over N(T), then fitting the vertices by CG (paper Sec. 2)"
    reference = ("A. Belyaev and Y. Ohtake, \"A Comparison of Mesh Smoothing Methods\", Sec. 2; "
                 "Y. Ohtake, A. Belyaev, I. Bogaevski, \"Mesh regularization and adaptive "
                 "smoothing\", Computer-Aided Design 33, 2001")
    style = PlotStyle("+", "+", "normal mean filter", "#9467bd")
    auto_stop_factor = 1.4  # see meshsmooth.autostop
    parameters = (
        Param("cg_steps", 50, "conjugate gradient steps (line searches) per iteration",
              kind="int", check=positive, requirement=">= 1"),
        Param("max_step", 0.5, "largest vertex move per CG step, in mean edge lengths",
              check=positive, requirement="> 0"),
        Param("fit", "cg", "Step 2: conjugate gradients on E_fit (the paper), or the vertex "
              "update of the two-stage denoisers", kind="choice",
              choices=("cg", "vertex-update")),
        VERTEX_STEPS(20),
    )

    def _setup(self) -> None:
        from ..kernels.connectivity import CompactTopology
        from ..kernels.normals import NormalFilterKernels

        mesh = self.mesh
        self._ring = None  # scipy operators of the reference path, built on first use
        self._ops = None
        self._h = mesh.mean_edge_length
        self._topo = CompactTopology(mesh.topology, fixed=self.fixed, reorder="rcm")
        self._kernels = NormalFilterKernels(self._topo)
        self._update = self._reference_update = None
        if self.params["fit"] == "vertex-update":
            # on the internal faces and vertices of the kernels, and on the input numbering
            # for the reference
            topo = self._topo
            self._update = VertexUpdate(topo.faces.astype(np.int64), topo.n_vertices,
                                        topo.movable == 0)
            self._reference_update = VertexUpdate(mesh.F, mesh.n_vertices, self.fixed)

    def _fit_options(self) -> dict:
        return {"steps": self.params["cg_steps"], "max_move": self.params["max_step"] * self._h,
                "gtol": GRADIENT_TOL * self._h}

    def _kernel_step(self, X, out, work):
        # Step 1 and Step 2 on the kernels, in their internal numbering
        kern = self._kernels
        m = kern.mean_face_normals(X)
        if self._update is not None:
            return self._update.run(X, m, self.params["vertex_steps"])
        return kern.fit_to_normals(X, m, **self._fit_options())

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration with the numpy/scipy functions of this module, the reference of the
        kernel path (fixed vertices not yet put back)."""
        mesh = self.mesh
        if self._ring is None:
            self._ring = face_ring_matrix(mesh.topology)
            self._ops = EdgeOperators(mesh.F, mesh.n_vertices)
        m = mean_face_normals(V, mesh.F, self._ring)
        if self._reference_update is not None:
            return self._reference_update.run(V, m, self.params["vertex_steps"],
                                              reference=True)
        return fit_to_normals(V, m, self.free, self._ops, **self._fit_options())
