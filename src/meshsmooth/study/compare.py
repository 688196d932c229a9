"""``meshsmooth compare``: every method's error curves on one noisy mesh, τ, and the results
at τ and 5τ (the comparison protocol of Sec. 4 of the paper)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from ..progress import Progress
from .protocol import CurveResult, run_curve, variant_label

__all__ = ["Comparison", "compare", "best_weightings", "best_taubin", "improvement_score",
           "DEFAULT_MAX_ITERATIONS"]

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
            description=None, progress: bool = False) -> Comparison:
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
        Report on stderr the methods finished (and the iterations of the one under way),
        as a bar on a terminal, else one line per method (:mod:`meshsmooth.progress`).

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
    ref = Reference(reference)
    variants = list(variants or default_variants())
    out, kept = [], []
    bar = Progress(len(variants), desc="compare", unit="method",
                   lines_on_terminal=True) if progress else None
    try:
        for variant in variants:
            method, weights, params = (tuple(variant) + ({},))[:3]
            label = variant_label(method, weights, params)
            start = time.perf_counter()
            states: dict = {}
            r = run_curve(ref, noisy, method, weights=weights, params=params,
                          max_iterations=max_iterations, label=label,
                          progress=(lambda t, label=label: bar.working(f"{label}: t={t}"))
                          if bar else None, states=states)
            if bar:
                bar.finished(label, f"{r.iterations} iterations, tau = {r.tau:g}, "
                                    f"{time.perf_counter() - start:.1f} s"
                                    + ("" if r.minimum_reached else ", minimum not reached"))
            out.append(r)
            kept.append(states)
    finally:
        if bar:
            bar.close()
    return Comparison(reference, noisy, out, dict(description or {}), states=kept)
