"""Implicit mean curvature flow (Desbrun, Meyer, Schroeder and Barr 1999).

One iteration solves

    (M - dt K) x_new = M x_old

where ``K`` is the cotangent stiffness matrix (``igl.cotmatrix`` convention: negative
semi-definite, zero row sums) and ``M`` the lumped mass matrix, both evaluated at ``x_old``
(recomputed every iteration), so that ``M^-1 K x`` approximates the Laplace–Beltrami
operator and the iteration is a backward-Euler step of ``dx/dt = Δx`` (mean curvature flow:
a sphere of radius r obeys ``r(t)^2 = r0^2 - 4t``). Fixed vertices enter as Dirichlet
conditions. The system is assembled on a fixed sparsity pattern by the kernels of
:mod:`meshsmooth.kernels.implicit` and solved by a sparse LDL^T factorization (qdldl, its
ordering and symbolic analysis kept from step to step) below
:data:`~meshsmooth.numerics.sparse.LDL_BELOW` unknowns, by sparse Cholesky (CHOLMOD,
cholespy) above, with SuperLU (:func:`factor`) where those fail
(:class:`~meshsmooth.numerics.sparse.PatternFactor`); :func:`mcf_operators`,
:func:`mcf_system` and :func:`mcf_step` are the scipy.sparse reference of that path
(``MeanCurvatureFlowSmoother.reference_step``).

Time step
---------
``dt`` is given in units of ``h^2``, ``h`` the mean edge length of the mesh the smoother is
built for, so that the same setting gives the same (scaled) result on a scaled mesh: the
absolute time step is ``dt * h^2``. The default ``dt = 1/8`` advances the flow by the same
time as one explicit uniform Laplacian step with ``lam = 0.5`` on a regular mesh (where the
umbrella operator approximates ``h^2 Δ / 4``), so that the two flows need similar numbers of
iterations; unlike the explicit step, the implicit one is stable for any ``dt``.

Options: ``preserve_volume`` rescales the mesh about the centroid of its solid after each
iteration so that the enclosed volume stays as before the iteration (closed meshes only);
``freeze_operator`` builds ``K`` and ``M`` once from the input mesh and factors the system
once (the linearized flow).

References
----------
M. Desbrun, M. Meyer, P. Schroeder, A. H. Barr, "Implicit fairing of irregular meshes using
diffusion and curvature flow", SIGGRAPH 1999. A. Belyaev and Y. Ohtake, "A Comparison of Mesh
Smoothing Methods", Sec. 4.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry import enclosed_volume
from ..numerics import sparse
from ..numerics.tolerances import MASS_FLOOR
from ..operators import cotangent_stiffness, mass_matrix
from .base import Param, ParameterError, Smoother, SmoothingError, positive
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = [
    "mcf_operators",
    "mcf_system",
    "mcf_step",
    "factor",
    "fast_factor",
    "solid_centroid",
    "rescale_to_volume",
    "MeanCurvatureFlowSmoother",
]


def mcf_operators(V: np.ndarray, F: np.ndarray, *, mass: str = "voronoi"):
    """Cotangent stiffness and lumped mass at positions ``V``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    mass : {"voronoi", "barycentric"}

    Returns
    -------
    K : (n, n) scipy.sparse.csr_matrix
        As ``igl.cotmatrix``.
    M : (n,) float array
        Diagonal of the mass matrix, floored at ``1e-10`` times its mean so that a vertex
        whose faces all have zero area still gets a regular row.
    """
    K = cotangent_stiffness(V, F, len(V))
    M = mass_matrix(V, F, mass, len(V)).diagonal()
    positive_mass = M[M > 0]
    floor = MASS_FLOOR * (positive_mass.mean() if len(positive_mass) else 1.0)
    return K, np.maximum(M, floor)


def mcf_system(K: sp.spmatrix, M: np.ndarray, dt: float, free: np.ndarray) -> sp.csc_matrix:
    """The matrix of one implicit step with the fixed rows and columns made the identity.

    Parameters
    ----------
    K : (n, n) sparse stiffness
    M : (n,) mass diagonal
    dt : float
        Absolute time step.
    free : (n,) bool array

    Returns
    -------
    (n, n) scipy.sparse.csc_matrix
        ``A = M - dt K`` restricted to the free vertices, identity on the fixed ones.
    """
    import scipy.sparse as sp

    Df = sp.diags(free.astype(float))
    A = sp.diags(M) - dt * K
    return (Df @ A @ Df + sp.diags((~free).astype(float))).tocsc()


def mcf_step(V, K, M, dt, free, solve=None) -> np.ndarray:
    """One backward-Euler step ``(M - dt K) x = M V`` with the fixed vertices held.

    Parameters
    ----------
    V : (n, 3) float array
    K : (n, n) sparse stiffness
    M : (n,) mass diagonal
    dt : float
        Absolute time step.
    free : (n,) bool array
    solve : callable, optional
        ``solve(rhs)`` for a prefactored :func:`mcf_system`; factored here when omitted.

    Returns
    -------
    (n, 3) float array

    Raises
    ------
    SmoothingError
        When the system is singular.
    """
    fixed = ~free
    if solve is None:
        solve = factor(mcf_system(K, M, dt, free))
    Vb = np.where(fixed[:, None], V, 0.0)
    # free rows: M_i V_i + dt sum_{j fixed} K_ij V_j; fixed rows: V_i
    rhs = np.where(free[:, None], M[:, None] * V + dt * (K @ Vb), V)
    return solve(rhs)


def factor(A: sp.csc_matrix):
    """``solve(rhs)`` for ``A x = rhs`` by SuperLU, symmetric mode first, partial pivoting
    where that solve is not at round-off (:func:`meshsmooth.numerics.sparse.factor`).

    Raises
    ------
    SmoothingError
        When ``A`` is singular.
    """
    return _singular_as_smoothing_error(sparse.factor(A))


def fast_factor(A: sp.spmatrix):
    """``solve(rhs)`` for ``A x = rhs`` by sparse Cholesky (CHOLMOD via cholespy), residual
    checked, falling back on :func:`factor` (:func:`meshsmooth.numerics.sparse.fast_factor`).

    Raises
    ------
    SmoothingError
        When ``A`` is singular.
    """
    return _singular_as_smoothing_error(sparse.fast_factor(A))


def _singular_as_smoothing_error(solve):
    def checked(rhs):
        try:
            return solve(rhs)
        except sparse.SingularSystemError as exc:
            raise SmoothingError(f"mcf: the implicit system is singular ({exc})") from None

    return checked


def solid_centroid(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Centroid of the solid enclosed by a closed mesh (vertex centroid if the volume is 0)."""
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    vol = np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0
    total = vol.sum()
    if total == 0:
        return V[np.unique(F)].mean(axis=0)
    return (vol[:, None] * (p0 + p1 + p2)).sum(axis=0) / (4.0 * total)


def rescale_to_volume(V: np.ndarray, F: np.ndarray, target: float, movable: np.ndarray):
    """Scale the ``movable`` vertices about the solid centroid so the volume becomes ``target``.

    Raises
    ------
    SmoothingError
        When the current volume is zero or of the other sign than ``target``.
    """
    current = enclosed_volume(V, F)
    if current == 0 or target / current <= 0:
        raise SmoothingError(
            f"mcf: cannot restore volume {target:.6g} from {current:.6g} by scaling"
        )
    c = solid_centroid(V, F)
    s = (target / current) ** (1.0 / 3.0)
    out = V.copy()
    out[movable] = c + s * (V[movable] - c)
    return out


class MeanCurvatureFlowSmoother(Smoother):
    """Implicit mean curvature flow: one iteration is one sparse linear solve."""

    name = "mcf"
    summary = "implicit mean curvature flow (M - dt K) x_new = M x_old (Desbrun et al. 1999)"
    reference = ("M. Desbrun, M. Meyer, P. Schroeder, A. H. Barr, \"Implicit fairing of irregular "
                 "meshes using diffusion and curvature flow\", SIGGRAPH 1999")
    weightings = ("cotangent",)
    default_weights = "cotangent"
    style = PlotStyle("x", "\u00d7", "mean curvature flow", "#ff7f0e")
    parameters = (
        Param("dt", 0.125, "time step in units of the squared mean edge length of the input mesh",
              check=positive, requirement="> 0"),
        Param("mass", "voronoi", "lumped mass matrix: mixed Voronoi areas or a third of the "
              "incident face areas", kind="choice", choices=("voronoi", "barycentric")),
        Param("preserve_volume", False, "rescale after each iteration to keep the enclosed "
              "volume (closed meshes)", kind="bool"),
        Param("freeze_operator", False, "build K and M once from the input mesh and factor "
              "the system once", kind="bool"),
    )
    stability_note = "any dt > 0 (backward Euler is unconditionally stable)"

    @property
    def box_never_grows(self) -> bool:
        """A step solves ``(M - dt K) x = M x_old``: with non-negative cotangent weights
        ``(M - dt K)^-1 M`` is non-negative with unit row sums, so the new positions lie in
        the bounding box of the old ones (the divergence check holds the flow to that, see
        :mod:`~meshsmooth.methods.stability`); not with ``preserve_volume``, whose rescaling
        enlarges the mesh again."""
        return not self.params["preserve_volume"]

    def _setup(self) -> None:
        mesh = self.mesh
        n_boundary = len(mesh.topology.boundary_edges)
        if self.params["preserve_volume"] and n_boundary:
            raise ParameterError(
                f"mcf: preserve_volume needs a closed mesh; this one has {n_boundary} "
                "boundary edges"
            )
        from ..kernels.connectivity import CompactTopology
        from ..kernels.implicit import ImplicitSystem

        self.time_step = self.params["dt"] * mesh.mean_edge_length**2
        self._topo = topo = CompactTopology(mesh.topology, fixed=self.fixed, reorder="rcm")
        self._faces = topo.faces.astype(np.int64)  # internal numbering
        self._movable = topo.movable.astype(bool)
        self._frozen = None
        self._system = None
        if self.params["freeze_operator"]:
            K, M = mcf_operators(topo.to_internal(mesh.V), self._faces, mass=self.params["mass"])
            self._frozen = (K, M, fast_factor(mcf_system(K, M, self.time_step, self._movable)))
        else:
            self._system = ImplicitSystem(topo, mass=self.params["mass"])
            # one pattern at every step: the LDL^T's symbolic analysis is kept
            self._factor = sparse.PatternFactor()

    def _kernel_step(self, X, out, work):
        # internal numbering: the system assembled by the kernels and factored, or
        # the frozen one
        if self._frozen is not None:
            K, M, solve = self._frozen
            Y = mcf_step(X, K, M, self.time_step, self._movable, solve)
        else:
            system = self._system
            system.assemble(X, self.time_step)
            Y = _singular_as_smoothing_error(self._factor(system.matrix()))(system.rhs)
        if self.params["preserve_volume"]:
            Y = rescale_to_volume(Y, self._faces, enclosed_volume(X, self._faces), self._movable)
        return Y

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration with the scipy operators and SuperLU (:func:`mcf_step`), the
        reference of the kernel path (fixed rows not yet put back)."""
        F = self.mesh.F
        P = self.mesh.V if self._frozen is not None else V
        K, M = mcf_operators(P, F, mass=self.params["mass"])
        out = mcf_step(V, K, M, self.time_step, self.free, factor(mcf_system(
            K, M, self.time_step, self.free)))
        if self.params["preserve_volume"]:
            out = rescale_to_volume(out, F, enclosed_volume(V, F), self.free)
        return out
