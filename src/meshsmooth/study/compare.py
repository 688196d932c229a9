"""``meshsmooth compare``: every method's error curves on one noisy mesh, τ, and the results
at τ and 5τ (the comparison protocol of Sec. 4 of the paper)."""

from __future__ import annotations

from dataclasses import dataclass, field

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
        Show a progress bar per method on stderr.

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
    out, kept = [], []
    for variant in (variants or default_variants()):
        method, weights, params = (tuple(variant) + ({},))[:3]
        label = variant_label(method, weights, params)
        bar = _progress_bar(label, max_iterations) if progress else None
        states: dict = {}
        try:
            r = run_curve(ref, noisy, method, weights=weights, params=params,
                          max_iterations=max_iterations, label=label,
                          progress=bar.update_to if bar else None, states=states)
        finally:
            if bar:
                bar.close()
        out.append(r)
        kept.append(states)
    return Comparison(reference, noisy, out, dict(description or {}), states=kept)


def _progress_bar(label: str, total: int):
    from tqdm.auto import tqdm

    class Bar(tqdm):
        def update_to(self, t):
            self.update(t - self.n)

    return Bar(total=total, desc=f"{label:<28}", unit="it", leave=False, disable=None)
