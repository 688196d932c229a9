"""Choosing the number of iterations without the noise-free mesh: a discrepancy principle.

The paper's optimal iteration count τ (eq. 6) needs the clean reference mesh, which a user
never has; the paper names choosing the stopping time automatically as future work. meshsmooth
stops where the smoothed mesh has moved away from the noisy one by about as much as the noise
displaced it (Morozov's discrepancy principle):

1. **Noise level.** The normal component of the umbrella residual of every interior vertex,
   ``r_i = (x_i - mean_{j ~ i} x_j) . n_i`` (``n_i`` the area-weighted vertex normal of the
   noisy mesh), is ``e_i - mean_j e_j`` plus a curvature term when the vertices are displaced by
   independent noise ``e`` along the normals; its variance is ``sigma^2 (1 + 1/k_i)``. The
   estimate is robust to sharp features and to a few outliers:

       sigma_hat = 1.4826 MAD(r) / sqrt(median(1 + 1/k_i)).

2. **Discrepancy.** After iteration ``t`` the area-weighted RMS of the normal component of the
   total displacement,

       D(t) = sqrt( sum_i A_i ((x_i(t) - x_i(0)) . n_i)^2 / sum_i A_i ),

   (areas ``A_i`` and normals ``n_i`` of the noisy mesh, fixed, so that one evaluation is one
   pass over the vertices) grows from 0 towards the size of the removed noise. The automatic
   stop is the ``t`` around the first crossing ``D(t) >= c sigma_hat`` whose ``D`` is
   closest to ``c sigma_hat`` (the crossing iteration or the one before it), ``c`` a
   constant of the method family (:attr:`Smoother.auto_stop_factor`: 1.0 for the linear
   filters; 1.4 for the paper's normal filter and 1.2 for the two-stage denoisers, whose
   fits move the vertices less along the normals for the same removal of noise; ``l0``,
   whose first steps say nothing of how far its β schedule has gone, stops at the end of
   its schedule). If ``D`` levels off below the target (a method whose fixed
   point is close to the input), the run stops where ``D`` grows by less than
   :data:`PLATEAU` times its first increment. A first iteration that alone crosses the
   target (by at most :data:`FIRST_STEP_OVERSHOOT`) is taken in part by the methods that
   move the vertices themselves (:attr:`Smoother.auto_partial_step`): the result is
   ``x(0) + s (x(1) - x(0))``, ``s = c sigma_hat / D(1)``, where D meets the target.

The denoisers' main parameter is chosen by :mod:`meshsmooth.autoparam`, each candidate
with this stop.

The constants were measured against τ over the shared pairs and a test mesh noised at
σ ∈ {0.1, 0.2, 0.3, 0.5} mean edge lengths, normal and random directions (AUTOSTOP.md, made
by a sweep of ``examples/sweep-autostop.toml``, and docs/choices.md); :func:`decide` is the
stopping rule on a recorded D(t), the one :class:`DiscrepancyMonitor` applies as it goes.
The set-up (normals, areas, noise level, mean edge length) and each D are single passes of
:mod:`meshsmooth.kernels.discrepancy`, so that the stop costs less than the iterations it
steers. On a mesh where more than :data:`SAMPLED_ABOVE` vertices move, the medians and D run
over :data:`SAMPLE_SIZE` of them, evenly spaced (each sampled vertex sums its own faces, found
once and kept with the rest of what the set-up reads of the connectivity alone on the mesh's
topology, :func:`stop_sample`, for the next run): their relative errors are then about 1 %,
and their cost no longer grows with the mesh (docs/autostop-sampling.md).

References
----------
V. A. Morozov, "On the solution of functional equations by the method of regularization",
Soviet Math. Dokl. 7 (1966) (the discrepancy principle). A. Belyaev and Y. Ohtake, "A
Comparison of Mesh Smoothing Methods", Sec. 5 (automatic stopping as future work).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .geometry import face_cross_products, unit_face_normals

if TYPE_CHECKING:  # annotations only: the kernels (and numba) are imported where they run
    from .kernels.incidence import FacesAt

__all__ = [
    "AutoStop",
    "estimate_noise",
    "DiscrepancyMonitor",
    "NormalChange",
    "MAX_AUTO_ITERATIONS",
    "PLATEAU",
    "PLATEAU_WINDOW",
    "FIRST_STEP_OVERSHOOT",
    "SAMPLE_SIZE",
    "SAMPLED_ABOVE",
    "sample_rows",
    "stop_sample",
    "StopSample",
    "decide",
]

#: The automatic stop never runs more iterations than this.
MAX_AUTO_ITERATIONS = 500

#: A displacement curve is taken as levelled off when it grows, per iteration over the last
#: :data:`PLATEAU_WINDOW` iterations, by less than this fraction of its first increment
#: (the default of :attr:`Smoother.auto_plateau`; the normal filters use 0.005).
PLATEAU = 0.01

#: When the first iteration alone moves the mesh by more than this times the target, the
#: noise is finer than the method's smallest step and the automatic stop does not smooth
#: (measured on the sweep of AUTOSTOP.md: at σ = 0.1 with random directions the normal
#: filter and the windowed sinc filter overshoot by 1.4 and their E_n(1) exceeds E_n(0))
FIRST_STEP_OVERSHOOT = 1.3

#: Iterations over which the levelling off is measured (one iteration whose D falls back,
#: as a normal filter's second fit can, is not a plateau).
PLATEAU_WINDOW = 3

#: Vertices the stop of a mesh on which more than :data:`SAMPLED_ABOVE` vertices move
#: measures its noise and D(t) at (evenly spaced among them in the mesh's numbering): the
#: estimates' relative standard errors are then about 1 % (the MAD's, 1.17 / sqrt(16384);
#: D's, a mean of squares, about as much), and only the face pass still reads the whole
#: mesh (docs/choices.md, "Stopping without the clean mesh").
SAMPLE_SIZE = 16384

#: Meshes on which up to this many vertices move, those of AUTOSTOP.md among them, are
#: measured at every vertex.
SAMPLED_ABOVE = 4 * SAMPLE_SIZE

_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class AutoStop:
    """What the automatic stop chose.

    Attributes
    ----------
    iterations : int
        The iteration count chosen.
    criterion : str
        ``"discrepancy"`` (the target was reached) or ``"plateau"`` (the displacement levelled
        off first) or ``"cap"`` (neither within :data:`MAX_AUTO_ITERATIONS`), or
        ``"schedule"`` (a method whose article prescribes its run, such as ``l0``'s β
        schedule: the default run), or ``"partial"`` (the first iteration alone crossed the
        target: the result is ``x(0) + fraction (x(1) - x(0))``, where D meets it).
    noise : float
        Estimated noise level sigma_hat, in mean edge lengths of the input.
    displacement : float
        D at the chosen iteration, in mean edge lengths.
    target : float
        ``c * sigma_hat``, in mean edge lengths.
    parameters : dict
        The method parameters chosen among candidates (:mod:`meshsmooth.autoparam`), name to
        value; empty when none was searched (a method without a declared main parameter, or
        one given explicitly).
    selection : str or None
        The criterion that chose them (``"whiteness"``), None when none was searched.
    score : float or None
        That criterion's value for the chosen candidate (``rho``, the residual's neighbour
        correlation: 0 for white noise).
    bound : float or None
        The largest ``rho`` taken for white noise on this mesh
        (:func:`meshsmooth.autoparam.white_bound`).
    candidates : tuple of dict
        Every candidate tried: ``{"value", "iterations", "criterion", "score"}``.
    fraction : float
        The share of the last iteration taken: ``target / D(1)`` for ``"partial"``, else 1.
    """

    iterations: int
    criterion: str
    noise: float
    displacement: float
    target: float
    parameters: dict = field(default_factory=dict)
    selection: str | None = None
    score: float | None = None
    bound: float | None = None
    candidates: tuple = ()
    fraction: float = 1.0

    @property
    def value(self) -> float:
        """The criterion's value: D / target at the chosen iteration."""
        return self.displacement / self.target if self.target > 0 else float("inf")

    def to_dict(self) -> dict:
        out = {"iterations": self.iterations, "criterion": self.criterion,
               "noise": self.noise, "displacement": self.displacement,
               "target": self.target, "value": self.value, "fraction": self.fraction}
        if self.selection is not None:
            out.update(parameters=dict(self.parameters), selection=self.selection,
                       score=self.score, bound=self.bound,
                       candidates=[dict(c) for c in self.candidates])
        return out

    def __str__(self) -> str:
        count = (f"{self.iterations} iterations" if self.fraction == 1.0 else
                 f"{self.fraction:.3g} of {self.iterations} iteration")
        text = (f"{count} ({self.criterion}: displacement "
                f"{self.displacement:.4g} of target {self.target:.4g} mean edge lengths, "
                f"estimated noise {self.noise:.4g})")
        if self.selection is not None:
            chosen = ", ".join(f"{k}={_number(v)}" for k, v in self.parameters.items())
            tried = ", ".join(f"{_number(c['value'])}: {c['score']:+.3f}"
                              for c in self.candidates)
            text += (f"; {chosen} chosen by {self.selection} (residual correlation "
                     f"{self.score:+.3f}, white up to {self.bound:.3f}; candidates {tried})")
        return text


def _number(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _vertex_frame(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted unit vertex normals (n, 3) and vertex areas (n,) (as
    :func:`~meshsmooth.geometry.vertex_normals` and :func:`~meshsmooth.geometry.vertex_areas`)
    from one evaluation of the face cross products: the numpy reference of
    :func:`meshsmooth.kernels.discrepancy.vertex_frame`, which the stop uses."""
    cross = face_cross_products(V, F)  # 2 A(T) n(T)
    idx, n = F.ravel(), len(V)
    s = np.stack([np.bincount(idx, weights=np.repeat(cross[:, k], 3), minlength=n)
                  for k in range(3)], axis=1)
    length = np.sqrt(np.einsum("ij,ij->i", s, s))
    normals = np.zeros_like(s)
    nz = length > 0.0
    normals[nz] = s[nz] / length[nz, None]
    double_area = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    areas = 0.5 * np.bincount(idx, weights=np.repeat(double_area, 3), minlength=n)
    return normals, areas


def estimate_noise(mesh, *, normals=None) -> float:
    """Robust estimate of the standard deviation of normal noise, in absolute units.

    Parameters
    ----------
    mesh : Mesh
    normals : (n, 3) array, optional
        The mesh's area-weighted unit vertex normals, if already computed.

    Returns
    -------
    float
        ``sigma_hat`` (0 for a mesh without interior vertices).

    Examples
    --------
    >>> import meshsmooth as ms
    >>> mesh = ms.models.get("blob")
    >>> noisy = ms.add_noise(mesh, sigma=0.2, seed=4)
    >>> s = estimate_noise(noisy) / mesh.mean_edge_length
    >>> bool(0.15 < s < 0.25)
    True
    """
    from .kernels.discrepancy import umbrella_pass, vertex_frame

    if normals is None:
        normals = vertex_frame(mesh.V, mesh.F)[0]
    every = stop_sample(mesh, sample=None)
    return _noise(umbrella_pass(mesh.topology.vertex_rings, mesh.V, normals)[0], every.inner,
                  every.spread)


def sample_rows(n: int, size: int | None = SAMPLE_SIZE, *,
                above: int = SAMPLED_ABOVE) -> np.ndarray | None:
    """The vertices the stop of a mesh of ``n`` vertices measures at: ``size`` evenly spaced
    indices ``floor(k n / size)`` where ``n > max(above, size)``, else None (every vertex).

    Examples
    --------
    >>> sample_rows(100) is None, sample_rows(10, 3, above=5).tolist()
    (True, [0, 3, 6])
    """
    if size is None or n <= max(above, size):
        return None
    return np.arange(size, dtype=np.int64) * n // size


def _sample_size(sample) -> tuple[int, int] | None:
    """``(size, above)`` of :func:`sample_rows` for a monitor's ``sample``; None: every
    vertex."""
    if sample is None:
        return None
    if isinstance(sample, str) and sample == "auto":
        return SAMPLE_SIZE, SAMPLED_ABOVE
    if isinstance(sample, (int, np.integer)) and not isinstance(sample, bool) and sample >= 1:
        return int(sample), 0
    raise ValueError(f"sample must be 'auto', an int >= 1 or None, got {sample!r}")


def _sampled_vertices(mesh, fixed, size) -> np.ndarray | None:
    """The rows of a :class:`DiscrepancyMonitor` on ``mesh`` for ``size`` (from
    :func:`_sample_size`; None: every vertex): evenly spaced among the vertices that move, so
    that a mesh whose few free vertices (a selection, say) lie together is not sampled where
    nothing moves."""
    if size is None:
        return None
    moving = mesh.topology.referenced_vertices  # those with an edge (kept on the topology)
    if fixed is not None:
        moving = moving & ~fixed
    picks = sample_rows(int(np.count_nonzero(moving)), size[0], above=size[1])
    return None if picks is None else np.flatnonzero(moving)[picks]


class StopSample(NamedTuple):
    """What the set-up of a :class:`DiscrepancyMonitor` reads of the connectivity alone (no
    position): the same for every run on a mesh with the same fixed vertices, and kept on
    the mesh's topology (:meth:`~meshsmooth.topology.Topology.keep`).

    Attributes
    ----------
    rows : (s,) int64 array or None
        The sampled vertices, None where every vertex counts.
    faces : FacesAt or None
        The faces at each of ``rows``, in the runs of the stop's face pass
        (:func:`~meshsmooth.kernels.incidence.faces_at`).
    ends : int or None
        The adjacency entries of ``rows`` (their edges, each once per sampled end).
    inner : (s,) or (n,) bool array
        The vertices of the noise medians: with an edge, not on the boundary.
    spread : float or None
        ``median(1 + 1/k_i)`` over ``inner`` (``k_i`` the degrees); None where it is empty.
    """

    rows: np.ndarray | None
    faces: FacesAt | None
    ends: int | None
    inner: np.ndarray
    spread: float | None


def stop_sample(mesh, fixed=None, sample: int | str | None = "auto") -> StopSample:
    """The :class:`StopSample` of a :class:`DiscrepancyMonitor` of ``mesh`` with ``fixed``
    (n,) bool (or None) and ``sample`` (as the monitor's), built once per mesh topology and
    those arguments (the topology keeps the last few asked,
    :meth:`~meshsmooth.topology.Topology.keep`)."""
    from .kernels.discrepancy import FRAME_RUNS
    from .kernels.incidence import faces_at
    from .numerics.medians import median_of_decreasing

    size = _sample_size(sample)
    fixed = None if fixed is None else np.asarray(fixed, dtype=bool)
    topo = mesh.topology

    def build() -> StopSample:
        rows = _sampled_vertices(mesh, fixed, size)
        indptr = topo.vertex_rings[0]
        if rows is None:
            degree, boundary = np.diff(indptr), topo.boundary_vertices
            faces = ends = None
        else:
            degree, boundary = indptr[rows + 1] - indptr[rows], topo.boundary_vertices[rows]
            faces = faces_at(mesh.F, mesh.n_vertices, rows, FRAME_RUNS)
            ends = int(degree.sum())
        inner = (degree > 0) & ~boundary
        spread = (median_of_decreasing(degree[inner], lambda k: 1.0 + 1.0 / k)
                  if inner.any() else None)
        return StopSample(rows, faces, ends, inner, spread)

    return topo.keep("stop sample", (fixed, size), build)


def _noise(r: np.ndarray, inner: np.ndarray, spread: float | None) -> float:
    """sigma_hat from the normal residuals ``r`` (of the vertices of a :class:`StopSample`),
    its medians over the ``inner`` ones, each from one selection."""
    from .numerics.medians import median

    if spread is None:
        return 0.0
    r = r[inner]  # a new array: selected in place below
    center = median(r, overwrite=True)
    mad = median(np.abs(r - center, out=r), overwrite=True)
    return float(_MAD_TO_SIGMA * mad / np.sqrt(spread))


def _normal_residual(mesh, normals) -> np.ndarray:
    """``(x_i - mean_{j ~ i} x_j) . n_i`` (n,) with scipy: the numpy reference of
    :func:`meshsmooth.kernels.discrepancy.normal_residual`."""
    A = mesh.topology.vertex_adjacency
    neighbour_mean = (A @ mesh.V) / np.maximum(np.diff(A.indptr), 1)[:, None]
    return np.einsum("ij,ij->i", mesh.V - neighbour_mean, normals)


def decide(D, target: float, *, plateau: float = PLATEAU, window: int = PLATEAU_WINDOW,
           partial: bool = False) -> tuple[int, str] | None:
    """The automatic stop on a discrepancy curve, if it is reached within it.

    Parameters
    ----------
    D : (T + 1,) array_like
        D(0) = 0, D(1), ..., D(T) in mean edge lengths (:meth:`DiscrepancyMonitor.displacement`).
    target : float
        ``c * sigma_hat``.
    partial : bool
        Whether a first iteration that crosses the target (by at most
        :data:`FIRST_STEP_OVERSHOOT`) is taken in part (``"partial"``: the fraction
        ``target / D(1)`` of it, :attr:`Smoother.auto_partial_step`).
    plateau : float
        The curve has levelled off at ``t`` when it grew by less than ``plateau`` times its
        first increment per iteration over the last ``window`` iterations.
    window : int
        Iterations over which the growth is measured (>= 1).

    Returns
    -------
    (int, str) or None
        The iteration and the criterion (``"discrepancy"``, ``"plateau"`` or ``"partial"``)
        at the first ``t`` where one is met, the discrepancy's stop moved back to ``t - 1``
        when D was closer to the target there, and to 0 (no iteration) when the first
        iteration alone overshoots the target by more than :data:`FIRST_STEP_OVERSHOOT`;
        with ``partial``, a first iteration that reaches the target without overshooting it
        so far is ``(1, "partial")``; None when neither is met by ``T``.

    Examples
    --------
    >>> decide([0.0, 0.1, 0.25, 0.32], 0.3)
    (3, 'discrepancy')
    >>> decide([0.0, 0.1, 0.29, 0.4], 0.3)
    (2, 'discrepancy')
    >>> decide([0.0, 0.2, 0.2, 0.2, 0.2, 0.2], 0.3, window=3)
    (4, 'plateau')
    >>> decide([0.0, 0.4, 0.5], 0.3)      # the smallest step removes more than the noise
    (0, 'discrepancy')
    >>> decide([0.0, 0.33, 0.5], 0.3, partial=True)   # 0.3 / 0.33 of the first iteration
    (1, 'partial')
    """
    for t in range(1, len(D)):
        found = _decide_at(D, t, target, plateau, window, partial)
        if found is not None:
            return found
    return None


def _decide_at(D, t: int, target: float, plateau: float, window: int,
               partial: bool = False):
    """:func:`decide` at iteration ``t`` alone (``D`` known up to ``t`` at least)."""
    if t == 1 and D[1] > FIRST_STEP_OVERSHOOT * target:
        return 0, "discrepancy"
    if t == 1 and partial and D[1] >= target > 0:
        return 1, "partial"
    if D[t] >= target:
        return (t - 1, "discrepancy") if abs(D[t - 1] - target) < abs(D[t] - target) else \
            (t, "discrepancy")
    if t > window and D[t] - D[t - window] < window * plateau * (D[1] - D[0]):
        return t, "plateau"
    return None


class DiscrepancyMonitor:
    """Tracks D(t) of a run from the noisy positions and says when to stop.

    Parameters
    ----------
    mesh : Mesh
        The noisy mesh the run starts from (its normals and areas are used throughout).
    factor : float
        ``c``: the target is ``c * sigma_hat``.
    fixed : (n,) bool array, optional
        Vertices that do not move (left out of D).
    plateau : float
        The plateau test's fraction (:func:`decide`).
    partial : bool
        Take a first iteration that crosses the target in part (:func:`decide`).
    sample : "auto", int or None
        Measure the noise and D at a sample of the vertices that move (with an edge, not
        ``fixed``), evenly spaced among them (:func:`sample_rows`): ``"auto"``,
        :data:`SAMPLE_SIZE` of them where more than :data:`SAMPLED_ABOVE` move; an int >= 1,
        that many where more move; None: at every vertex. The sampled vertices are then
        :attr:`rows`, and the mean edge length :attr:`scale` is that of their edges.
    """

    def __init__(self, mesh, factor: float, *, fixed=None, plateau: float = PLATEAU,
                 partial: bool = False, sample: int | str | None = "auto"):
        self.plateau = plateau
        self.partial = partial
        from .kernels.discrepancy import sampled_stop_frame, stop_frame, weighted_normals

        V = mesh.V
        rings = mesh.topology.vertex_rings
        at = stop_sample(mesh, fixed, sample)
        #: The sampled vertices (s,) in the mesh's numbering, None where every vertex counts.
        self.rows = at.rows
        # scale: Mesh.mean_edge_length, or that of the sample's edges
        if self.rows is None:
            normals, w, r, self.scale = stop_frame(rings, V, mesh.F)
            X0 = None
            if fixed is not None:
                w = np.where(fixed, 0.0, w)
        else:  # no sampled vertex is fixed
            normals, w, r, self.scale, X0 = sampled_stop_frame(
                rings, V, mesh.F, self.rows, at.faces, at.ends)
        self.noise = _noise(r, at.inner, at.spread) / self.scale
        self.target = factor * self.noise
        self._V0 = V
        # the sample's rows in the numbering of update() and their start positions
        self._rows, self._X0 = self.rows, X0
        # D(t)^2 = sum_i w_i ((x_i - x0_i) . n_i)^2 with w normalized and folded into n
        self._n = weighted_normals(normals, w, w.sum())
        self._history = [0.0]
        self.stop = None
        #: The bounding box of the positions of the last update, taken by the pass of D over
        #: every vertex (for the run's divergence check); None for a sampled monitor.
        self.bounds = None

    @property
    def history(self) -> list[float]:
        """D(0) = 0, D(1), ... as recorded so far."""
        return list(self._history)

    @property
    def start(self) -> np.ndarray:
        """The start positions (n, 3), in the numbering of :meth:`update` (read-only)."""
        return self._V0

    @property
    def last(self) -> float:
        """The last D recorded."""
        return self._history[-1]

    def renumber(self, topo) -> None:
        """Follow a renumbering of the vertices: ``topo`` (a
        :class:`~meshsmooth.kernels.connectivity.CompactTopology`) maps an (n, 3) array in
        the mesh's numbering to the numbering of the positions given to :meth:`update`
        (``to_internal``) and a vertex to its new index (``rank``)."""
        self._V0 = topo.to_internal(self._V0)
        if self.rows is None:
            self._n = topo.to_internal(self._n)
        else:
            self._rows = np.ascontiguousarray(topo.rank[self.rows], dtype=np.int64)

    def _rms(self, V, *, bounds: bool = False):
        from .kernels.discrepancy import normal_rms, sampled_normal_rms

        if self.rows is not None:
            return (sampled_normal_rms(V, self._rows, self._X0, self._n), None) if bounds \
                else sampled_normal_rms(V, self._rows, self._X0, self._n)
        return normal_rms(V, self._V0, self._n, bounds=bounds)

    def displacement(self, V) -> float:
        """D at positions ``V`` (n, 3), in mean edge lengths."""
        return self._rms(V) / self.scale

    def update(self, V) -> str | None:
        """Record D after one more iteration; the criterion met, if any (the stop, which may
        be the iteration before, is then :attr:`stop`). Unless the monitor is sampled, the
        bounding box of ``V``, taken in the same pass, is then :attr:`bounds` (for the run's
        divergence check)."""
        rms, self.bounds = self._rms(V, bounds=True)
        self._history.append(rms / self.scale)
        self.stop = _decide_at(self._history, len(self._history) - 1, self.target,
                               self.plateau, PLATEAU_WINDOW, self.partial)
        return None if self.stop is None else self.stop[1]

    def near(self) -> bool:
        """Whether the next iteration may cross the target: D plus twice its last increment
        reaches it (then the caller keeps the current state, in case the stop falls back
        on it)."""
        h = self._history
        return len(h) < 2 or h[-1] + 2.0 * max(h[-1] - h[-2], 0.0) >= self.target

    def result(self, criterion: str | None = None) -> AutoStop:
        """The stop (:attr:`stop`, or the last recorded iteration with ``criterion``)."""
        t, criterion = self.stop if self.stop is not None else (len(self._history) - 1,
                                                                criterion or "cap")
        if criterion == "partial":  # D is homogeneous: the fraction s of a step moves s D
            return AutoStop(iterations=t, criterion=criterion, noise=self.noise,
                            displacement=self.target, target=self.target,
                            fraction=self.fraction)
        return AutoStop(iterations=t, criterion=criterion, noise=self.noise,
                        displacement=self._history[t], target=self.target)

    @property
    def fraction(self) -> float:
        """The share of the last iteration the stop takes (1 unless ``"partial"``)."""
        if self.stop is not None and self.stop[1] == "partial":
            return self.target / self._history[self.stop[0]]
        return 1.0


class NormalChange:
    """The change of the face-normal field from one iteration to the next.

    ``dN(t) = sqrt( sum_T a_T |n_T(t) - n_T(t-1)|^2 / sum_T a_T )``, ``a_T`` the face areas
    of the noisy mesh (fixed) and ``n_T`` the unit face normals: one pass over the faces.

    Parameters
    ----------
    mesh : Mesh
        The noisy mesh the run starts from.
    """

    def __init__(self, mesh):
        self.F = mesh.F
        n, a = unit_face_normals(mesh.V, mesh.F)
        total = a.sum()
        self._w = a / total if total > 0 else a
        self._n = n

    def update(self, V, normals=None) -> float:
        """dN between the last positions given (the mesh's at first) and ``V`` (n, 3);
        ``normals`` (m, 3), the unit face normals at ``V`` if already computed (as
        :func:`~meshsmooth.geometry.unit_face_normals` gives them, e.g.
        :attr:`meshsmooth.metrics.Tracker.normals`), spares computing them again."""
        n = unit_face_normals(V, self.F)[0] if normals is None else normals
        d = n - self._n
        self._n = n
        return float(np.sqrt(self._w @ np.einsum("ij,ij->i", d, d)))
