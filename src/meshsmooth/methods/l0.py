"""Mesh denoising via L0 minimization (He and Schaefer 2013).

The denoised positions ``p`` minimize

    |p - p*|^2 + alpha |R p|^2 + beta |D p - delta|^2 + lambda |delta|_0

over ``p`` and the auxiliary per-edge vectors ``delta`` (``p*`` the input positions), with
``beta`` increasing from ``beta0`` by a factor ``kappa`` per step up to ``beta_max`` while
``alpha`` decays by ``alpha_decay`` per step: an alternating minimisation that tends to the
L0 problem ``min |p - p*|^2 + lambda |D p|_0`` (few edges with a nonzero ``D``, i.e. a
piecewise flat surface).

The area-based edge operator (Sec. 3.2)
    For an edge ``(p1, p3)`` with the two faces ``(p1, p2, p3)`` and ``(p1, p3, p4)`` of
    areas ``S123`` and ``S134``, ``D(e) p = X - proj(X)``: ``X = (S134 p2 + S123 p4) /
    (S123 + S134)`` and ``proj(X)`` its orthogonal projection onto the line ``p1 p3``. In a
    flat configuration ``X`` is where the segment ``p2 p4`` crosses the line, so ``D(e) p =
    0``; across a dihedral angle ``D(e) p`` grows with the angle. Its four coefficients
    (``t - 1``, ``S134 / S``, ``-t``, ``S123 / S`` for ``p1 .. p4``, ``t`` the position of
    ``X`` along the edge) are evaluated at the current positions at every step, making the
    ``p`` subproblem linear. Boundary and non-manifold edges have no operator; an edge whose
    faces have zero area or zero length gets a zero row.
The regularizer (Sec. 3.3)
    ``R(e) p = p1 - p2 + p3 - p4`` per edge, against the slivers the operator alone admits;
    ``alpha`` halves at every step, so it acts at the start only.

One iteration
-------------
One ``beta`` step: ``delta_e = D(e) p`` where ``|D(e) p|^2 >= lambda / beta``, else 0; then
``p`` from the sparse symmetric positive definite system

    (I + alpha R^T R + beta D^T D) p = p* + beta D^T delta,

fixed vertices as Dirichlet conditions. Within a run, the Cholesky factor of an earlier
step's system preconditions conjugate gradients on this one, from the current positions, and
is refactored when they slow down (:class:`meshsmooth.numerics.pcg.FactorReuse`; each solve
passes the residual test of the direct solves); :meth:`L0Smoother.solve_step` without a
solver factors the system and solves it directly (sparse Cholesky with a residual check and
a sparse LU fallback, :func:`meshsmooth.methods.mcf.fast_factor`), the reference. Step ``k`` (0-based) of
a run uses ``beta = min(beta0 kappa^k, beta_max)`` and ``alpha = alpha0 gamma alpha_decay^k``;
``p*`` is the start of the run (:meth:`L0Smoother.iterate`; :meth:`~L0Smoother.step` given
the last result of a run continues it, given other positions starts a run there). The article's schedule (the default run) is the steps with
``beta0 kappa^k < beta_max``: 40 with the defaults. There the article's algorithm ends:
further steps leave the positions as they are (the study's curves show the end of the run
as a plateau).

Parameters and units
--------------------
``alpha0 = 0.1 gamma``, ``beta0 = 1e-3``, ``beta_max = 1e3``, ``kappa = sqrt(2)`` and
``alpha`` halved per step, as in the article, and ``lambda = 0.2 h^2 gamma``, with ``h`` the
mean edge length and ``gamma`` the mean dihedral angle (radians, over the interior edges) of
the input mesh; ``lam`` and ``alpha`` are given in these units, so the method is
scale-invariant. ``lam = 0.2`` is the value of the common C++ denoising benchmark program;
with ``0.02`` the threshold ``lambda / beta`` keeps almost every edge, and on Fandisk0.3 the
best E_n of the run is 0.366 (noisy: 0.551; with 0.2: 0.064).

References
----------
L. He, S. Schaefer, "Mesh denoising via L0 minimization", ACM Transactions on Graphics 32(4)
(SIGGRAPH 2013), Secs. 3-4.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Iterator

import numpy as np

from ..geometry import face_areas, unit_face_normals
from ..numerics.pcg import FactorReuse
from ..numerics.sparse import SingularSystemError
from ..autoparam import AutoParameter
from .base import FIX_BOUNDARY, Param, SmoothingError, Smoother, positive
from .l0_system import L0System
from .mcf import fast_factor
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["edge_quads", "edge_operator", "edge_coefficients", "regularizer",
           "mean_dihedral_angle", "L0Smoother"]


def edge_quads(F: np.ndarray, topology) -> tuple[np.ndarray, np.ndarray]:
    """The four vertices ``(p1, p2, p3, p4)`` and two faces of every interior edge.

    Parameters
    ----------
    F : (m, 3) int array
    topology : Topology

    Returns
    -------
    quads : (k2, 4) int64 array
        ``p1, p3`` the edge's ends, ``p2`` the opposite corner in the second face, ``p4`` in
        the first.
    faces : (k2, 2) int64 array
        The faces ``(p1, p3, p4)`` and ``(p1, p2, p3)``.
    """
    _, pairs = topology.interior_edges
    f1, c1 = pairs[:, 0] // 3, pairs[:, 0] % 3
    f2, c2 = pairs[:, 1] // 3, pairs[:, 1] % 3
    quads = np.stack([F[f1, c1], F[f2, (c2 + 2) % 3], F[f1, (c1 + 1) % 3],
                      F[f1, (c1 + 2) % 3]], axis=1)
    return quads.astype(np.int64), np.stack([f1, f2], axis=1)


def edge_operator(V: np.ndarray, F: np.ndarray, quads: np.ndarray, faces: np.ndarray,
                  ) -> sp.csr_matrix:
    """The area-based edge operator ``D`` at positions ``V`` (module notes).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    quads, faces : arrays
        From :func:`edge_quads`.

    Returns
    -------
    (k2, n) scipy.sparse.csr_matrix
        Row ``e`` maps positions to ``D(e) p`` (rows of zero sum).
    """
    import scipy.sparse as sp

    coef = edge_coefficients(V, F, quads, faces)
    rows = np.repeat(np.arange(len(quads)), 4)
    return sp.csr_matrix((coef.ravel(), (rows, quads.ravel())), shape=(len(quads), len(V)))


def edge_coefficients(V: np.ndarray, F: np.ndarray, quads: np.ndarray,
                      faces: np.ndarray) -> np.ndarray:
    """(k2, 4) coefficients of ``D(e)`` on the vertices ``quads[e]`` (:func:`edge_operator`)."""
    area = face_areas(V, F)
    s134, s123 = area[faces[:, 0]], area[faces[:, 1]]
    total = s123 + s134
    p1, p2, p3, p4 = (V[quads[:, c]] for c in range(4))
    e = p3 - p1
    l2 = np.einsum("ij,ij->i", e, e)
    ok = (total > 0) & (l2 > 0)
    w2 = np.divide(s134, total, out=np.zeros_like(total), where=ok)
    w4 = np.divide(s123, total, out=np.zeros_like(total), where=ok)
    X = w2[:, None] * (p2 - p1) + w4[:, None] * (p4 - p1)
    t = np.divide(np.einsum("ij,ij->i", X, e), l2, out=np.zeros_like(l2), where=ok)
    return np.stack([np.where(ok, t - 1.0, 0.0), w2, -t, w4], axis=1)


def regularizer(quads: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(k2, n) sparse ``R``: ``R(e) p = p1 - p2 + p3 - p4``."""
    import scipy.sparse as sp

    rows = np.repeat(np.arange(len(quads)), 4)
    vals = np.tile([1.0, -1.0, 1.0, -1.0], len(quads))
    return sp.csr_matrix((vals, (rows, quads.ravel())), shape=(len(quads), n_vertices))


def mean_dihedral_angle(V: np.ndarray, F: np.ndarray, topology) -> float:
    """Mean angle (radians) between the normals of the two faces of the interior edges.

    Two faces that use their common edge in the same direction (inconsistent orientation)
    have one normal flipped first. 0 for a mesh without interior edges.
    """
    _, pairs = topology.interior_edges
    if len(pairs) == 0:
        return 0.0
    N, _ = unit_face_normals(V, F)
    f1, c1 = pairs[:, 0] // 3, pairs[:, 0] % 3
    f2, c2 = pairs[:, 1] // 3, pairs[:, 1] % 3
    same_direction = F[f1, c1] == F[f2, c2]
    cos = np.einsum("ij,ij->i", N[f1], N[f2]) * np.where(same_direction, -1.0, 1.0)
    nonzero = (np.abs(N[f1]).sum(axis=1) > 0) & (np.abs(N[f2]).sum(axis=1) > 0)
    angles = np.arccos(np.clip(cos, -1.0, 1.0))
    return float(np.where(nonzero, angles, 0.0).mean())


class L0Smoother(Smoother):
    """L0 minimization of the area-based edge operator: one iteration is one step of the
    alternating minimisation (a threshold on the edges, then one sparse solve)."""

    family = "global minimisation"

    name = "l0"
    #: the automatic stop is the article's schedule (the default run): the displacement of
    #: l0's first steps says nothing of how far its schedule has gone
    auto_stop_factor = None
    summary = ("L0 minimization of the area-based edge operator, alternating with beta "
               "increasing (He and Schaefer 2013)")
    reference = ("L. He, S. Schaefer, \"Mesh denoising via L0 minimization\", ACM "
                 "Transactions on Graphics 32(4), SIGGRAPH 2013")
    style = PlotStyle("h", "\u2b21", "L0 minimization", "#bcbd22")
    #: the article's schedule with the default parameters (beta0 kappa^k < beta_max)
    default_iterations = 40
    #: iterations="auto" chooses lambda among these (docs/choices.md)
    auto_parameter = AutoParameter("lam", (0.1, 0.2, 0.5))
    parameters = (
        Param("lam", 0.2, "L0 weight lambda, in units of h^2 gamma (h the mean edge length, "
              "gamma the mean dihedral angle of the input mesh)", check=positive,
              requirement="> 0", peer="article: lambda (in units of h^2 gamma)"),
        Param("alpha", 0.1, "initial weight of the regularizer, in units of gamma",
              check=lambda x: x >= 0, requirement=">= 0", peer="article: alpha = 0.1 gamma"),
        Param("alpha_decay", 0.5, "factor of alpha per step", check=lambda x: 0 <= x <= 1,
              requirement="in [0, 1]"),
        Param("beta0", 1e-3, "initial beta", check=positive, requirement="> 0",
              peer="article: beta0"),
        Param("beta_max", 1e3, "largest beta (the end of the schedule)", check=positive,
              requirement="> 0", peer="article: beta_max"),
        Param("kappa", math.sqrt(2.0), "factor of beta per step", check=lambda x: x > 1,
              requirement="> 1", peer="article: kappa"),
        FIX_BOUNDARY,
    )

    def _setup(self) -> None:
        mesh = self.mesh
        self.quads, self.quad_faces = edge_quads(mesh.F, mesh.topology)
        self.R = regularizer(self.quads, mesh.n_vertices)
        self.RtR = (self.R.T @ self.R).tocsr()
        self.gamma = mean_dihedral_angle(mesh.V, mesh.F, mesh.topology)
        self.lam = self.params["lam"] * mesh.mean_edge_length**2 * self.gamma
        p = self.params
        self.schedule_steps = max(1, math.ceil(
            math.log(p["beta_max"] / p["beta0"]) / math.log(p["kappa"]) - 1e-12))
        self._free_idx = np.flatnonzero(self.free)
        self._system = L0System(self.quads, self.free)
        #: (last result, start p*, next step index) of the current run
        self._run = None

    @property
    def run_solver(self) -> FactorReuse | None:
        """The sparse solver of the current run (its factorization and iteration counts),
        None before the first step."""
        return None if self._run is None else self._run[3]

    def schedule(self, k: int) -> tuple[float, float]:
        """``(alpha, beta)`` of step ``k`` (0-based) of a run (absolute alpha; beta capped at
        ``beta_max``)."""
        p = self.params
        beta = min(p["beta0"] * p["kappa"] ** k, p["beta_max"])
        return p["alpha"] * self.gamma * p["alpha_decay"] ** k, beta

    def solve_step(self, V: np.ndarray, start: np.ndarray, k: int, *,
                   reuse: FactorReuse | None = None) -> np.ndarray:
        """Step ``k`` of a run from ``start`` (``p*``), at positions ``V``; both (n, 3).

        Parameters
        ----------
        V, start : (n, 3) float arrays
        k : int
        reuse : FactorReuse, optional
            The run's solver: the factor of an earlier step preconditions the conjugate
            gradient solve of this one, from ``V`` (:mod:`meshsmooth.numerics.pcg`).
            Without it, the system is factored and solved directly (the reference).

        Returns
        -------
        (n, 3) float array
            New positions (fixed vertices at their positions in ``V``).
        """
        import scipy.sparse as sp

        if k >= self.schedule_steps:
            return V.copy()
        alpha, beta = self.schedule(k)
        if reuse is not None:
            return self._solve_on_pattern(V, start, k, alpha, beta, reuse)
        D = edge_operator(V, self.mesh.F, self.quads, self.quad_faces)
        DV = D @ V
        keep = np.einsum("ij,ij->i", DV, DV) >= self.lam / beta
        delta = np.where(keep[:, None], DV, 0.0)
        n = len(V)
        M = (sp.identity(n, format="csr") + alpha * self.RtR + beta * (D.T @ D)).tocsr()
        rhs = start + beta * (D.T @ delta)
        out = V.copy()
        free = self._free_idx
        if len(free) == 0:
            return out
        fixed_part = V.copy()
        fixed_part[free] = 0.0
        rhs = rhs - M @ fixed_part
        out[free] = fast_factor(M[free][:, free])(rhs[free])
        return out

    def _solve_on_pattern(self, V, start, k, alpha, beta, reuse: FactorReuse) -> np.ndarray:
        """:meth:`solve_step` with a run's solver, the system summed on its fixed pattern
        (:class:`~meshsmooth.methods.l0_system.L0System`)."""
        out = V.copy()
        system = self._system
        if len(system.free_index) == 0:
            return out
        coef = edge_coefficients(V, self.mesh.F, self.quads, self.quad_faces)
        DV = np.einsum("ek,ekj->ej", coef, V[self.quads])
        keep = np.einsum("ij,ij->i", DV, DV) >= self.lam / beta
        delta = np.where(keep[:, None], DV, 0.0)
        A = system.matrix(coef, alpha, beta)
        rhs = system.right_hand_side(start, V, coef, delta, alpha, beta)
        free = system.free_index
        try:
            out[free] = reuse.solve(A, rhs, V[free])
        except SingularSystemError as exc:
            raise SmoothingError(f"l0: the system of step {k} is singular ({exc})") from None
        return out

    def _step(self, V: np.ndarray) -> np.ndarray:
        """The first step of a run from ``V``."""
        return self.solve_step(V, V, 0)

    def _advance(self, X: np.ndarray, start: np.ndarray, k: int,
                 reuse: FactorReuse) -> np.ndarray:
        """Step ``k`` of the run from ``start`` at ``X`` with the run's solver: fixed
        vertices put back, checked finite, remembered as the run's last result."""
        Y = self.solve_step(X, start, k, reuse=reuse)
        Y[self.fixed] = X[self.fixed]
        finite = np.isfinite(Y).all(axis=1)
        if not finite.all():
            raise self._unstable(int(np.flatnonzero(~finite)[0]))
        self._run = (Y.copy(), start, k + 1, reuse)
        return Y

    def _states(self, X: np.ndarray, *, guard=None, unchecked=None) -> Iterator[np.ndarray]:
        """The steps of a new run from ``X`` (which is ``p*``); each checked finite (the
        run's ``guard`` and ``unchecked`` change nothing)."""
        start = X.copy()
        reuse = FactorReuse()
        for k in itertools.count():
            X = self._advance(X, start, k, reuse)
            yield X

    def step(self, V=None) -> np.ndarray:
        """One step: the next step of the run whose last result is ``V`` (bit for bit), else
        the first step of a new run from ``V``; so that repeated calls ``step(step(V))``
        are the run :meth:`iterate` yields.

        Parameters
        ----------
        V : (n, 3) array_like, optional
            Positions (default: those of the smoother's mesh); not modified.

        Returns
        -------
        (n, 3) float64 array
        """
        X = self.check_positions(V)
        run = self._run
        if run is not None and np.array_equal(X, run[0]):
            return self._advance(X, run[1], run[2], run[3])
        return self._advance(X, X.copy(), 0, FactorReuse())
