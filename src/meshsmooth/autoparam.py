"""Choosing a denoiser's main parameter without the clean mesh: residual whiteness.

Under ``iterations="auto"`` a method that declares its main parameter
(:attr:`Smoother.auto_parameter <meshsmooth.methods.base.Smoother.auto_parameter>`, an
:class:`AutoParameter`: the parameter's name and a small grid of candidates, ordered from the
most feature-preserving to the strongest smoothing) runs once per candidate, each with the
automatic stop of :mod:`meshsmooth.autostop`, and keeps the strongest candidate whose
*residual* is still white noise.

The residual of a run is the normal component of what it removed,
``r_i = (x_i(0) - x_i) . n_i`` (``n_i`` the unit vertex normals of the noisy mesh, as in the
discrepancy D). Independent noise is uncorrelated across the edges of the mesh; a run that
also removes part of the shape (rounds an edge, flattens a corner) leaves a residual that is
correlated along what it removed. The whiteness of the residual is measured by its
normalized neighbour correlation over the edges ``E`` between free vertices,

    rho = 2 sum_{(i,j) in E} r_i r_j / sum_{(i,j) in E} (r_i^2 + r_j^2),

which lies in [-1, 1] (Cauchy-Schwarz), is 0 in expectation for independent noise, with a
standard deviation of about ``1 / sqrt(|E|)``, and near 1 for a smooth removed shape (the
test of a regression's residuals for serial correlation, Durbin-Watson's or Moran's I, on
the mesh graph). The rule, a discrepancy principle for the parameter: of the candidates
whose automatic stop smooths at all (a stop at 0 iterations removes nothing and proves
nothing), the *strongest* whose residual is white at two standard errors,
``rho <= WHITE_Z / sqrt(|E|)``, is chosen; if none is, the one of smallest ``rho``.
Smoothing more than that removes shape; smoothing less leaves noise behind a feature test
that was too strict.

The alternatives measured against the oracle (the E_n of each candidate's result against
the clean mesh) are in docs/choices.md ("Stopping without the clean mesh"); the figures are
made by ``python -m benchmarks.autoparam``.

References
----------
J. Durbin, G. S. Watson, "Testing for serial correlation in least squares regression",
Biometrika 37 (1950). P. A. P. Moran, "Notes on continuous stochastic phenomena",
Biometrika 37 (1950). V. A. Morozov, "On the solution of functional equations by the method
of regularization", Soviet Math. Dokl. 7 (1966). A. Belyaev and Y. Ohtake, "A Comparison of
Mesh Smoothing Methods", Sec. 5 (choosing the parameters automatically as future work).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AutoParameter", "residual_correlation", "white_bound", "choose", "search",
           "SELECTION", "WHITE_Z"]

#: The name of the criterion that chooses among the candidates (reported by
#: :class:`~meshsmooth.autostop.AutoStop`).
SELECTION = "whiteness"

#: A residual is white when its neighbour correlation is at most this many standard errors
#: (``1 / sqrt(|E|)``) of a white residual's.
WHITE_Z = 2.0


@dataclass(frozen=True)
class AutoParameter:
    """A method's main parameter and the candidates ``iterations="auto"`` tries.

    Parameters
    ----------
    name : str
        A parameter of the method (:attr:`Smoother.parameters`).
    grid : tuple
        The candidate values, in the parameter's own units, ordered from the most
        feature-preserving to the strongest smoothing (2 to 6 distinct values: each one
        costs one automatic run).

    Examples
    --------
    >>> AutoParameter("sigma_s", (0.2, 0.35, 0.5)).grid
    (0.2, 0.35, 0.5)
    >>> AutoParameter("sigma_s", (0.2,))
    Traceback (most recent call last):
    ...
    ValueError: AutoParameter 'sigma_s': 2 to 6 distinct candidates, got (0.2,)
    """

    name: str
    grid: tuple

    def __post_init__(self):
        grid = tuple(self.grid)
        if not 2 <= len(grid) <= 6 or len(set(grid)) != len(grid):
            raise ValueError(f"AutoParameter {self.name!r}: 2 to 6 distinct candidates, "
                             f"got {grid!r}")
        object.__setattr__(self, "grid", grid)


def residual_correlation(mesh, V, *, normals=None, free=None) -> float:
    """The neighbour correlation ``rho`` of the normal residual of positions ``V``.

    Parameters
    ----------
    mesh : Mesh
        The noisy mesh the run started from (its positions are ``x(0)``).
    V : (n, 3) array_like
        The positions after the run.
    normals : (n, 3) array, optional
        Unit vertex normals of the noisy mesh (default: area-weighted, computed here).
    free : (n,) bool array, optional
        The vertices the run could move (default: all); edges with a fixed end are left out.

    Returns
    -------
    float
        ``rho`` in [-1, 1]; 0 when the residual vanishes on every edge.

    Examples
    --------
    A residual that is one smooth bump is correlated, one of independent values is not:

    >>> import numpy as np, meshsmooth as ms
    >>> mesh = ms.models.icosphere(3)
    >>> n = mesh.V / np.linalg.norm(mesh.V, axis=1, keepdims=True)
    >>> bump = mesh.V - 0.05 * np.exp(-4 * ((n - [0, 0, 1]) ** 2).sum(1))[:, None] * n
    >>> bool(residual_correlation(mesh, bump, normals=n) > 0.9)
    True
    >>> e = np.random.default_rng(0).normal(size=len(n))
    >>> bool(abs(residual_correlation(mesh, mesh.V - 0.05 * e[:, None] * n, normals=n)) < 0.05)
    True
    """
    from .autostop import _vertex_frame

    V0 = mesh.V
    X = np.asarray(V, dtype=np.float64)
    if X.shape != V0.shape:
        raise ValueError(f"positions must have shape {V0.shape}, got {X.shape}")
    if normals is None:
        normals = _vertex_frame(V0, mesh.F)[0]
    r = np.einsum("ij,ij->i", V0 - X, normals)
    A = mesh.topology.vertex_adjacency
    if free is not None:
        keep = np.asarray(free, dtype=bool).astype(np.float64)
        r = r * keep
        k = A @ keep * keep  # free neighbours of each free vertex
    else:
        k = np.diff(A.indptr).astype(np.float64)
    den = float(k @ (r * r))
    return float(r @ (A @ r)) / den if den > 0 else 0.0


def white_bound(mesh, free=None) -> float:
    """``WHITE_Z / sqrt(|E|)``, ``|E|`` the edges between free vertices: the largest
    neighbour correlation :func:`choose` takes for white noise.

    Parameters
    ----------
    mesh : Mesh
    free : (n,) bool array, optional
        The vertices a run can move (default: all).
    """
    A = mesh.topology.vertex_adjacency
    if free is None:
        edges = A.nnz / 2
    else:
        keep = np.asarray(free, dtype=np.float64)
        edges = float(keep @ (A @ keep)) / 2
    return WHITE_Z / np.sqrt(edges) if edges > 0 else float("inf")


def choose(candidates, bound: float) -> int:
    """The index of the chosen candidate.

    Parameters
    ----------
    candidates : sequence of dict
        In grid order (the most feature-preserving first), each with ``"iterations"`` (its
        automatic stop) and ``"score"`` (its ``rho``).
    bound : float
        :func:`white_bound`.

    Returns
    -------
    int
        The last candidate that smooths (``iterations > 0``) with ``score <= bound``; if
        none, the one of smallest score among those that smooth (among all if none does).

    Examples
    --------
    >>> c = [{"iterations": 9, "score": -0.01}, {"iterations": 4, "score": 0.01},
    ...      {"iterations": 2, "score": 0.2}, {"iterations": 0, "score": 0.0}]
    >>> choose(c, 0.02)
    1
    >>> choose(c[2:], 0.02)     # none white: the least correlated that smooths
    0
    """
    moved = [i for i, c in enumerate(candidates) if c["iterations"] > 0]
    moved = moved or list(range(len(candidates)))
    white = [i for i in moved if candidates[i]["score"] <= bound]
    if white:
        return white[-1]
    return min(moved, key=lambda i: candidates[i]["score"])


def search(smoother, start, *, max_iterations: int | None = None):
    """Run ``smoother``'s automatic stop once per candidate of its main parameter and keep
    the one :func:`choose` picks.

    Parameters
    ----------
    smoother : Smoother
        A smoother whose class declares :attr:`~meshsmooth.methods.base.Smoother.auto_parameter`;
        its other parameters, weighting and fixed vertices are kept for every candidate.
    start : Mesh
        The noisy mesh (the smoother's topology, the start positions).
    max_iterations : int, optional
        Cap of each candidate's automatic stop.

    Returns
    -------
    V : (n, 3) float64 array
        The chosen candidate's result.
    auto : AutoStop
        Its automatic stop, with ``parameters``, ``selection``, ``score``, ``bound`` and
        ``candidates``.
    """
    from dataclasses import replace

    from .autostop import _vertex_frame

    spec = type(smoother).auto_parameter
    normals = _vertex_frame(start.V, start.F)[0]
    runs, tried = [], []
    for value in spec.grid:
        params = {**smoother.params, spec.name: value}
        sm = type(smoother)(smoother.mesh, weights=smoother.weights,
                            allow_unstable=smoother.allow_unstable, fixed=smoother.fixed,
                            **params)
        X = sm.run_auto(start.V, max_iterations=max_iterations)
        rho = residual_correlation(start, X, normals=normals, free=smoother.free)
        runs.append((X, sm.auto_stop))
        tried.append({"value": value, "iterations": sm.auto_stop.iterations,
                      "criterion": sm.auto_stop.criterion, "score": rho})
    bound = white_bound(start, smoother.free)
    k = choose(tried, bound)
    X, auto = runs[k]
    return X, replace(auto, parameters={spec.name: spec.grid[k]}, selection=SELECTION,
                      score=tried[k]["score"], bound=bound, candidates=tuple(tried))
