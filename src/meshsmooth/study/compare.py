"""``meshsmooth compare``: every method's error curves on one noisy mesh, τ, and the results
at τ and 5τ (the comparison protocol of Sec. 4 of the paper)."""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass, field

from ..progress import Progress
from .protocol import CurveResult, run_curve, variant_label

__all__ = ["Comparison", "compare", "best_weightings", "best_taubin", "improvement_score",
           "submission_order", "DEFAULT_MAX_ITERATIONS"]

DEFAULT_MAX_ITERATIONS = 300


@dataclass
class Comparison:
    """The curves of several methods on one noisy mesh against one reference.

    Attributes
    ----------
    reference, noisy : Mesh
    results : list of CurveResult
    description : dict
        Where the meshes came from (paths or model names, noise settings, seed, version).
    states : list of dict
        Beside each result (when kept by the run), its meshes at the iterations of
        :func:`~meshsmooth.study.protocol.shown_iterations`, ``{t: (n, 3) array}``; not
        part of the saved results.
    """

    reference: object
    noisy: object
    results: list
    description: dict = field(default_factory=dict)
    states: list = field(default_factory=list, repr=False)

    def result(self, method: str, weights: str | None = None) -> CurveResult:
        """The result of one method (and weighting, for methods that have several)."""
        for r in self.results:
            if r.method == method and (weights is None or r.weights == weights):
                return r
        from ..errors import UnknownNameError

        raise UnknownNameError(f"no result for method {method!r} with weights {weights!r}")


def improvement_score(r: CurveResult) -> float:
    """Product of the relative errors at τ, E_v(τ)/E_v(0) · E_n(τ)/E_n(0): lower is better.

    Used to pick the best Taubin weighting of a test, as the paper does ("for each test, we
    choose the weights producing the best result"); the product weighs both metrics equally
    whatever their scales.
    """
    ev0, en0 = r.E_v[0], r.E_n[0]
    return (r.E_v_at_tau / ev0 if ev0 > 0 else 1.0) * (r.E_n_at_tau / en0 if en0 > 0 else 1.0)


def best_weightings(results) -> dict:
    """Method -> its result with the lowest :func:`improvement_score`, for every method run
    with more than one weighting (the paper's rule for Taubin's weights, for any method)."""
    by_method: dict = {}
    for r in results:
        by_method.setdefault(r.method, []).append(r)
    return {m: min(rs, key=improvement_score) for m, rs in by_method.items()
            if len({r.weights for r in rs}) > 1}


def best_taubin(results) -> CurveResult | None:
    """The Taubin result with the lowest :func:`improvement_score`, or None (the paper's
    choice of Taubin's weights, read by the reproduction of its findings)."""
    taubin = [r for r in results if r.method == "taubin"]
    return min(taubin, key=improvement_score) if taubin else None


def compare(reference, noisy, *, variants=None, max_iterations: int = DEFAULT_MAX_ITERATIONS,
            description=None, progress: bool = False, executor=None) -> Comparison:
    """Run every method variant on ``noisy`` and record its curves against ``reference``.

    Parameters
    ----------
    reference : Mesh
        The noise-free mesh M.
    noisy : Mesh
        M with noise; smoothing starts from it.
    variants : list of (method, weights) or (method, weights, params), optional
        Default: :func:`meshsmooth.methods.registry.default_variants` (every method, and
        Taubin's scheme with each of its three weightings).
    max_iterations : int
        At least 1.
    description : dict, optional
        Stored with the results.
    progress : bool
        Report on stderr the methods finished (and, run here, the iterations of the one
        under way), as a bar on a terminal, else one line per method
        (:mod:`meshsmooth.progress`).
    executor : concurrent.futures executor, optional
        Run the curves there, one job per variant (e.g. a pool of local processes:
        :func:`meshsmooth.study.executors.local_executor`); each worker builds the
        reference's index once. The results are those of a run in this process (every
        method and the metrics are deterministic); only the timings differ.

    Returns
    -------
    Comparison

    Raises
    ------
    ParameterError
        If ``max_iterations`` is not a whole number >= 1.
    """
    from ..methods.base import ParameterError
    from ..methods.registry import default_variants
    from ..metrics import Reference

    if isinstance(max_iterations, bool) or not float(max_iterations).is_integer() \
            or max_iterations < 1:
        raise ParameterError(f"max_iterations must be a whole number >= 1, got {max_iterations!r}")
    variants = [(tuple(v) + ({},))[:3] for v in (variants or default_variants())]
    bar = Progress(len(variants), desc="compare", unit="method",
                   lines_on_terminal=True) if progress else None

    done: dict = {}
    token = uuid.uuid4().hex  # names this comparison's reference index in the workers

    def finished(i, found):
        # reported in the order of the variants (curves run side by side finish in any order)
        done[i] = found
        while bar and bar.done in done:
            r, _, seconds = done[bar.done]
            bar.finished(r.label, f"{r.iterations} iterations, tau = {r.tau:g}, {seconds:.1f} s"
                                  + ("" if r.minimum_reached else ", minimum not reached"))

    try:
        if executor is None:
            ref = Reference(reference)
            found = {}
            for i, (method, weights, params) in enumerate(variants):
                label = variant_label(method, weights, params)
                found[i] = _curve(ref, noisy, method, weights, params, max_iterations, label,
                                  (lambda t, label=label: bar.working(f"{label}: t={t}"))
                                  if bar else None)
                finished(i, found[i])
        else:
            from .jobs import run_jobs

            from ..methods import registry

            # the method's class, not its name: unpickling it in a worker imports the module
            # that defines (and registers) it, a plug-in's or a script's as well
            classes = [registry.get(method) for method, _, _ in variants]
            found = run_jobs([(i, _curve_job, (token, reference, noisy, classes[i], weights,
                                               params, max_iterations,
                                               variant_label(method, weights, params)), {})
                              for i, (method, weights, params) in
                              ((i, variants[i]) for i in submission_order(classes))],
                             executor, done=finished)
    finally:
        _REFERENCES.pop(token, None)  # the index built here, by a job run in this process
        if bar:
            bar.close()
    out = [found[i][0] for i in range(len(variants))]
    kept = [found[i][1] for i in range(len(variants))]
    return Comparison(reference, noisy, out, dict(description or {}), states=kept)


def submission_order(classes) -> list[int]:
    """The order in which the curves of methods ``classes`` go to an executor, as indices.

    The denoisers first (every family but the vertex filters: their curves run the most
    iterations, each the costliest), then the vertex filters, each group in its given
    order, so that a pool working through them ends on short curves rather than waiting
    for a long one started last.
    """
    return sorted(range(len(classes)), key=lambda i: classes[i].family == "vertex filters")


def _curve(ref, noisy, method, weights, params, max_iterations, label, progress=None):
    """One variant's curve, its kept meshes and its wall time."""
    start = time.perf_counter()
    states: dict = {}
    r = run_curve(ref, noisy, method, weights=weights, params=params,
                  max_iterations=max_iterations, label=label, progress=progress, states=states)
    return r, states, time.perf_counter() - start


#: References of the comparisons a worker process has run curves of, by token (the last few;
#: the calling process, which runs curves too under a DriverPool, drops its own at the end).
_REFERENCES: dict = {}
_REFERENCES_LOCK = threading.Lock()


def _curve_job(token, reference, noisy, method, weights, params, max_iterations, label):
    """:func:`_curve` in a worker: the reference's index is built once per comparison."""
    from ..metrics import Reference

    with _REFERENCES_LOCK:
        ref = _REFERENCES.get(token)
        if ref is None:
            while len(_REFERENCES) >= 2:
                _REFERENCES.pop(next(iter(_REFERENCES)))
            ref = _REFERENCES[token] = Reference(reference)
    return _curve(ref, noisy, method, weights, params, max_iterations, label)
