"""One method's error curve on one noisy mesh, and the optimal iteration count τ.

Given a reference mesh M and a noisy mesh, a smoothing method is applied t = 1, 2, ...
times, and after every iteration the error metrics E_v(M, M_t) and E_n(M, M_t) (eqs. 4 and
5 of the paper) are evaluated against one prebuilt :class:`~meshsmooth.metrics.Reference`.
The optimal number of iterations (eq. 6) is

    τ = (argmin_t E_v(M, M_t) + argmin_t E_n(M, M_t)) / 2.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4, eq. (6).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..autostop import DiscrepancyMonitor, NormalChange

from ..tau import ARGMIN_RTOL, curve_argmin, iteration_at, optimal_iterations

__all__ = [
    "ARGMIN_RTOL",
    "MIN_ITERATIONS",
    "STEADY_STATE_RTOL",
    "PLATEAU_RTOL",
    "tail_estimate",
    "curve_argmin",
    "optimal_iterations",
    "iteration_at",
    "CurveResult",
    "variant_label",
    "run_curve",
    "states_at",
    "shown_iterations",
    "KEEP_STATES_BYTES",
]

#: A curve is always run for at least this many iterations.
MIN_ITERATIONS = 10

#: A run is in a steady state once the mean vertex move of one iteration falls below this
#: fraction of the mean edge length (:attr:`CurveResult.steady_state`).
STEADY_STATE_RTOL = 1e-4

#: A curve still falling at its last iteration has reached its minimum "for certain" when
#: :func:`tail_estimate` puts the rest of its fall below this fraction of its last value.
PLATEAU_RTOL = 1e-3

#: Iterations whose decrements :func:`tail_estimate` fits.
TAIL_WINDOW = 20

#: A run asked for its states (``run_curve(states=...)``) keeps its iterates while they take
#: at most this many bytes, so that the meshes at τ and 5τ need no second run.
KEEP_STATES_BYTES = 256 * 2**20


def tail_estimate(values, window: int = TAIL_WINDOW) -> float:
    """How much further a curve still falling at its end would fall, if it went on forever.

    The decrements d_t = E(t-1) - E(t) of the last ``window`` iterations are fitted by a
    geometric sequence d_t ~ rho^t (the ratio of the sums of the window's second and first
    halves), the way a linear flow near a fixed point converges; the rest of the fall is then
    d_T rho / (1 - rho).

    Parameters
    ----------
    values : (T,) array_like
        A curve E(t), t = 0 first.
    window : int
        Even number of trailing iterations to fit.

    Returns
    -------
    float
        0 when the curve is not falling at its end (its minimum lies behind), ``inf`` when the
        decrements do not shrink (or the curve is shorter than the window).

    Examples
    --------
    >>> E = [1.0 + 0.9 ** t for t in range(30)]   # falls towards 1
    >>> round(tail_estimate(E), 9) == round(E[-1] - 1.0, 9)  # the rest of the fall
    True
    >>> tail_estimate([3.0, 2.0, 1.0, 2.0])
    0.0
    """
    v = np.asarray(values, dtype=float)
    if curve_argmin(v) < len(v) - 1:
        return 0.0
    if len(v) <= window:
        return math.inf
    d = -np.diff(v[-window - 1:])
    first, second = d[: window // 2].sum(), d[window // 2:].sum()
    if not (first > 0 and second > 0 and d[-1] > 0) or second >= first:
        return math.inf
    rho = (second / first) ** (1.0 / (window // 2))
    return float(d[-1] * rho / (1.0 - rho))


def _on_plateau(values, rtol: float = PLATEAU_RTOL) -> bool:
    """Whether the minimum of a curve is behind it or certain to within ``rtol``."""
    v = values[-1]
    return tail_estimate(values) <= rtol * abs(v)


def variant_label(method: str, weights: str | None = None, params: dict | None = None) -> str:
    """How a variant is named in tables and legends: ``"taubin (cotangent)"``, and the
    parameters given explicitly in brackets, ``"mcf (cotangent) [preserve_volume]"``."""
    label = method if weights is None else f"{method} ({weights})"
    if params:
        label += " [" + ", ".join(k if v is True else f"{k}={v}" for k, v in params.items()) + "]"
    return label


@dataclass
class CurveResult:
    """E_v and E_n of one method over the iterations t = 0, 1, ..., and what follows from them.

    Attributes
    ----------
    method, weights : str
    params : dict
        Effective parameters of the smoother.
    E_v, E_n : list of float
        Curves indexed by t (t = 0 is the noisy mesh).
    tau : float
        Eq. (6).
    argmin_E_v, argmin_E_n : int
    E_v_at_tau, E_n_at_tau, E_v_at_5tau, E_n_at_5tau : float
        Values at t = round(τ) and round(5τ).
    seconds_per_iteration : float
        Median wall time of one smoothing step (metrics excluded); the median keeps a
        one-off cost of the first step (loading compiled kernels) out of it.
    minimum_reached : bool
        False when the curves end (at the iteration limit, or by a collapse or divergence)
        with a curve still falling at its last iteration, beyond :data:`PLATEAU_RTOL` by
        :func:`tail_estimate` (so its true minimum lies further and may be lower).
    cpu_seconds_per_iteration : float
        Median CPU time of the process for one smoothing step: in a single-threaded worker,
        the cost of a serial run, whatever the load of the machine.
    ended : {None, "collapse", "divergence"}
        Why the curves stopped early: the mesh lost all its area (``"collapse"``, e.g. a
        shrinking flow reaching a point), or a step gave a non-finite position or an
        overflowing area (``"divergence"``). None: the run went on normally.
    ended_at : int or None
        The last iteration with values when ``ended`` is set (the curves stop there).
    steady_state : int or None
        The first iteration whose mean vertex move is below :data:`STEADY_STATE_RTOL`
        mean edge lengths (None if none of the recorded ones).
    auto_iterations : int or None
        The iteration the automatic stop (:mod:`meshsmooth.autostop`) chooses without the
        reference, None when it lies beyond the recorded curves.
    auto_criterion : str or None
        ``"discrepancy"`` or ``"plateau"`` (see :class:`~meshsmooth.autostop.AutoStop`).
    E_v_at_auto, E_n_at_auto : float or None
        The errors at ``auto_iterations``.
    auto_noise : float or None
        The automatic stop's noise estimate sigma_hat, in mean edge lengths.
    discrepancy : list of float
        D(t) of the automatic stop (:class:`~meshsmooth.autostop.DiscrepancyMonitor`) at every
        iteration of the curves, t = 0 first, in mean edge lengths.
    normal_change : list of float
        The per-iteration change of the face normals
        (:func:`~meshsmooth.autostop.normal_change`), t = 0 first (0).
    """

    method: str
    weights: str | None
    params: dict
    E_v: list
    E_n: list
    tau: float
    argmin_E_v: int
    argmin_E_n: int
    E_v_at_tau: float
    E_n_at_tau: float
    E_v_at_5tau: float | None
    E_n_at_5tau: float | None
    seconds_per_iteration: float
    minimum_reached: bool = True
    label: str = field(default="")
    cpu_seconds_per_iteration: float = 0.0
    ended: str | None = None
    ended_at: int | None = None
    steady_state: int | None = None
    auto_iterations: int | None = None
    auto_criterion: str | None = None
    E_v_at_auto: float | None = None
    E_n_at_auto: float | None = None
    auto_noise: float | None = None
    discrepancy: list = field(default_factory=list)
    normal_change: list = field(default_factory=list)

    @property
    def at_5tau_valid(self) -> bool:
        """False when 5τ lies beyond the end of a collapsed or diverged run: the values at
        5τ are then None (no mesh exists there), never the last values standing in."""
        return self.E_n_at_5tau is not None

    @property
    def iterations(self) -> int:
        return len(self.E_v) - 1

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_curves(cls, method, weights, params, E_v, E_n, seconds_per_iteration,
                    *, label="", max_iterations=None, ended=None,
                    cpu_seconds_per_iteration=0.0, steady_state=None,
                    auto=None, auto_noise=None, discrepancy=(),
                    normal_change=(), auto_errors=None) -> "CurveResult":
        """Derive τ and the values at τ and 5τ from two curves.

        The curves were cut (by ``max_iterations``, or by ``ended``) when their last index
        is ``max_iterations`` or ``ended`` is set; a cut curve still falling at its end has
        not reached its minimum. Values at 5τ beyond the last iteration are clipped to it
        for a curve cut by the limit, and None for one that ``ended``. ``auto`` is the
        automatic stop's ``(iteration, criterion)``, if it was reached, and ``auto_errors``
        its ``(E_v, E_n)`` when they are not on the curves (a ``"partial"`` first step).
        """
        tau = optimal_iterations(E_v, E_n)
        last = len(E_v) - 1
        at = lambda k: min(iteration_at(k, tau), last)  # noqa: E731
        cut = ended is not None or (max_iterations is not None and last >= max_iterations)
        reached = not cut or (_on_plateau(E_v) and _on_plateau(E_n))
        beyond = ended is not None and iteration_at(5, tau) > last
        return cls(
            method=method, weights=weights, params=dict(params),
            E_v=[float(x) for x in E_v], E_n=[float(x) for x in E_n],
            tau=tau, argmin_E_v=curve_argmin(E_v), argmin_E_n=curve_argmin(E_n),
            E_v_at_tau=float(E_v[at(1)]), E_n_at_tau=float(E_n[at(1)]),
            E_v_at_5tau=None if beyond else float(E_v[at(5)]),
            E_n_at_5tau=None if beyond else float(E_n[at(5)]),
            seconds_per_iteration=float(seconds_per_iteration),
            minimum_reached=bool(reached),
            label=label or variant_label(method, weights),
            cpu_seconds_per_iteration=float(cpu_seconds_per_iteration),
            ended=ended, ended_at=last if ended is not None else None,
            steady_state=steady_state,
            auto_iterations=None if auto is None else int(auto[0]),
            auto_criterion=None if auto is None else str(auto[1]),
            E_v_at_auto=None if auto is None else float(
                E_v[auto[0]] if auto_errors is None else auto_errors[0]),
            E_n_at_auto=None if auto is None else float(
                E_n[auto[0]] if auto_errors is None else auto_errors[1]),
            auto_noise=None if auto_noise is None else float(auto_noise),
            discrepancy=[float(x) for x in discrepancy],
            normal_change=[float(x) for x in normal_change],
        )


def shown_iterations(result: CurveResult) -> tuple[int, int]:
    """The iterations whose meshes stand for τ and 5τ: round(τ) and round(5τ), clipped to
    the last iteration of the curve (as the values of :class:`CurveResult` are)."""
    return tuple(min(iteration_at(k, result.tau), result.iterations) for k in (1, 5))


def run_curve(reference, noisy, method: str, *, weights=None, params=None,
              max_iterations: int = 300, min_iterations: int = MIN_ITERATIONS,
              extend_to: int | None = None, label: str = "", progress=None,
              states: dict | None = None) -> CurveResult:
    """Smooth ``noisy`` iteration by iteration and record E_v and E_n after each iteration.

    Iteration stops at the first t with t >= max(5τ, ``min_iterations``), τ computed from the
    curves so far (so both minima lie at least 2.5 argmin iterations behind), or at
    ``max_iterations``. With ``extend_to``, a curve still falling at ``max_iterations`` (its
    minimum not certain, see :attr:`CurveResult.minimum_reached`) goes on until it is, or
    until ``extend_to``. A method whose article prescribes a run length (its class attribute
    ``default_iterations``, e.g. the 40 beta steps of ``l0``'s schedule) runs at least that
    many iterations, so that its curve covers its whole default run. The automatic stop of :mod:`meshsmooth.autostop` is followed along
    (it sees only the noisy mesh and the iterates); a curve goes on, up to twice its own
    length, until it is reached, so that its errors can be read on the curve.

    A mesh that collapses (zero total area: E_v and E_n are undefined) or diverges (a
    non-finite position, an overflowing area) ends the curves at the last iteration that has
    values; the result says so in :attr:`CurveResult.ended`, and the run of the other
    methods goes on.

    Parameters
    ----------
    reference : meshsmooth.metrics.Reference
        Built once from the reference mesh M.
    noisy : Mesh
        The starting mesh M_0.
    method : str or Smoother subclass
        A name of the method registry, or a method class.
    weights : str, optional
    params : dict, optional
        Parameters of the method (defaults from the registry).
    max_iterations, min_iterations : int
    extend_to : int, optional
        Hard limit of the extension beyond ``max_iterations`` (default: none).
    label : str
    progress : callable, optional
        Called as ``progress(t)`` after each iteration.
    states : dict, optional
        Receives ``{t: (n, 3) array}`` for the iterations of :func:`shown_iterations`, when
        the iterates fit in :data:`KEEP_STATES_BYTES` (left empty otherwise: rerun with
        :func:`states_at`).

    Returns
    -------
    CurveResult

    Notes
    -----
    The errors after each iteration are measured with a
    :class:`~meshsmooth.metrics.Tracker` of ``reference``: each closest-point query starts
    from the previous iteration's answer, with the same values as
    :meth:`~meshsmooth.metrics.Reference.metrics`.
    """
    from ..errors import MeshValidationError
    from ..methods import smoother as make_smoother
    from ..methods.base import SmoothingError

    params = dict(params or {})
    sm = make_smoother(noisy, method, weights=weights, **params)
    min_iterations = max(min_iterations, sm.default_iterations or 0)
    track = reference.tracker()
    first = track.metrics(noisy)
    E_v, E_n = [first["E_v"]], [first["E_n"]]
    V = noisy.V
    limit = max(max_iterations, extend_to or 0)
    still = STEADY_STATE_RTOL * noisy.mean_edge_length
    wall, cpu = [], []
    t, ended, steady = 0, None, None
    factor = sm.auto_stop_factor
    schedule = sm.default_iterations if factor is None else None
    monitor = DiscrepancyMonitor(noisy, factor or 1.0, fixed=sm.fixed, plateau=sm.auto_plateau,
                                 partial=sm.auto_partial_step)
    auto, auto_errors = None, None
    D, dN, normals = [0.0], [0.0], NormalChange(noisy)
    kept = [noisy.V] if states is not None else None  # kept[t] is the mesh after t steps
    while t < limit:
        start, start_cpu = time.perf_counter(), time.process_time()
        try:
            W = sm.step(V)
        except SmoothingError:
            ended = "divergence"
            break
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        try:
            m = track.metrics(noisy.with_vertices(W))
        except MeshValidationError:
            ended = _ending(W, noisy.F)
            if ended is None:
                raise
            break
        if steady is None and np.linalg.norm(W - V, axis=1).mean() < still:
            steady = t + 1
        V, t = W, t + 1
        if kept is not None:
            kept.append(W)
            if len(kept) * W.nbytes > KEEP_STATES_BYTES:
                kept = None
        E_v.append(m["E_v"])
        E_n.append(m["E_n"])
        if auto is None and schedule is None:
            if monitor.update(W) is not None:
                auto = monitor.stop
                if auto[1] == "partial":  # the stop lies between the noisy mesh and W
                    part = reference.metrics(noisy.with_vertices(
                        noisy.V + monitor.fraction * (W - noisy.V)))
                    auto_errors = (part["E_v"], part["E_n"])
            D.append(monitor.last)
        else:
            D.append(monitor.displacement(W))
            if auto is None and schedule is not None and t >= schedule:
                auto = (t, "schedule")
        dN.append(normals.update(W, track.normals))  # the normals the metrics computed
        if progress is not None:
            progress(t)
        enough = max(5 * optimal_iterations(E_v, E_n), min_iterations)
        if t >= enough and (auto is not None or t >= 2 * enough):
            break
        if t >= max_iterations and (_on_plateau(E_v) and _on_plateau(E_n)):
            break
    result = CurveResult.from_curves(
        sm.name, sm.weights, sm.params, E_v, E_n,
        float(np.median(wall)) if wall else 0.0, label=label,
        max_iterations=limit if t >= limit else None,
        ended=ended, cpu_seconds_per_iteration=float(np.median(cpu)) if cpu else 0.0,
        steady_state=steady, auto=auto, auto_noise=monitor.noise, discrepancy=D,
        normal_change=dN, auto_errors=auto_errors,
    )
    if kept is not None:
        states.update({k: kept[k] for k in shown_iterations(result)})
    return result


def _ending(V: np.ndarray, F: np.ndarray) -> str | None:
    """``"collapse"`` for positions of zero total area, ``"divergence"`` for non-finite
    positions or area, None otherwise (another error, to be raised)."""
    from ..geometry import face_areas

    with np.errstate(all="ignore"):
        if not np.isfinite(V).all():
            return "divergence"
        total = float(face_areas(V, F).sum())
    if not np.isfinite(total):
        return "divergence"
    return "collapse" if total == 0.0 else None


def states_at(noisy, method: str, iterations, *, weights=None, params=None) -> dict:
    """Vertex positions after each of the given iteration counts, by rerunning the method.

    Parameters
    ----------
    noisy : Mesh
    method : str
    iterations : iterable of int

    Returns
    -------
    dict
        ``{t: (n, 3) array}`` for every requested t (t = 0 gives the noisy positions).
    """
    from ..methods import smoother as make_smoother

    wanted = sorted(set(int(t) for t in iterations))
    out = {0: noisy.V.copy()} if 0 in wanted else {}
    if not wanted or wanted[-1] == 0:
        return out
    sm = make_smoother(noisy, method, weights=weights, **dict(params or {}))
    for t, V in enumerate(sm.iterate(noisy.V, wanted[-1]), start=1):
        if t in wanted:
            out[t] = V
    return out
