"""Taubin's lambda|mu smoothing: a shrinking step followed by an inflating one.

One iteration is ``x <- x + lam L x`` then ``x <- x + mu L x`` with ``mu < -lam < 0``.
On an eigenvector of ``L`` with eigenvalue ``-k`` the iteration multiplies by
``f(k) = (1 - lam k)(1 - mu k)``, which is 1 at ``k = 0`` and at the pass-band frequency
``k_PB = 1/lam + 1/mu``. With the defaults ``lam = 0.6307``, ``mu = -0.6732``
(``k_PB = 0.1``, Taubin 1995) ``f`` is at most 1.0011 on the pass band ``0 < k < k_PB`` and
below 1 in magnitude for ``k_PB < k < 2.22``: low frequencies pass and high ones are damped,
so the mesh hardly shrinks. (For non-negative weights ``k <= 2``; cotangent weights can
exceed 2.22 on meshes with obtuse triangles, where a frozen cotangent operator amplifies the
highest frequency.)

Stability: ``f`` is concave in ``k`` (``lam mu < 0``), so on ``0 <= k <= 2`` its smallest
value is ``f(2)`` and its largest the pass-band peak ``1 + (lam + mu)^2 / (4 lam |mu|)``
(at ``k* = (lam + mu) / (2 lam mu)``, or at an end of the range). Parameters are *stable*
(:func:`stability_problem`) when ``f(2) >= -1`` and the peak is at most
:data:`PEAK_GAIN` ``= 1.1``: the stop band is damped and the pass band grows by at most 10 %
per iteration. For ``lam = 0.6307`` that is ``-1.175 <= mu``; the defaults have a peak of
1.0011. ``mu = -100`` (a peak of ~41) is refused; the divergence check of
:mod:`~meshsmooth.methods.stability` stops what slips through (cotangent weights, ``k > 2``).

Inverse-distance and cotangent weights are recomputed from the current positions before each
of the two half steps, unless ``freeze_weights=True``.

References
----------
G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995.
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..kernels.averaging import taubin_iteration
from ..operators import WEIGHTS
from .base import Param, negative, positive
from .laplacian import ExplicitSmoother, laplacian_step
from .style import PlotStyle

__all__ = ["taubin_step", "TaubinSmoother", "transfer_extremes", "stability_problem",
           "PEAK_GAIN"]

#: Largest pass-band gain ``f(k)`` per iteration of stable lambda|mu parameters.
PEAK_GAIN = 1.1


def transfer_extremes(lam: float, mu: float, k_max: float = 2.0) -> tuple[float, float]:
    """Smallest and largest value of ``f(k) = (1 - lam k)(1 - mu k)`` on ``0 <= k <= k_max``.

    Examples
    --------
    >>> lo, hi = transfer_extremes(0.6307, -0.6732)
    >>> round(lo, 4), round(hi, 4)
    (-0.6133, 1.0011)
    """
    def f(k):
        return (1 - lam * k) * (1 - mu * k)

    ks = [0.0, k_max]
    if lam * mu != 0:
        k_star = (lam + mu) / (2 * lam * mu)
        if 0 < k_star < k_max:
            ks.append(k_star)
    values = [f(k) for k in ks]
    return min(values), max(values)


def stability_problem(params: dict) -> str | None:
    """Why ``lam``, ``mu`` are unstable (see the module notes), or ``None``."""
    lo, hi = transfer_extremes(params["lam"], params["mu"])
    if lo < -1:
        return (f"lam={params['lam']!r}, mu={params['mu']!r} amplify the highest frequencies "
                f"(f(2) = {lo:.4g} < -1)")
    if hi > PEAK_GAIN:
        return (f"lam={params['lam']!r}, mu={params['mu']!r} amplify the pass band by "
                f"{hi:.4g} per iteration (at most {PEAK_GAIN:g})")
    return None


def taubin_step(V: np.ndarray, operator: Callable, lam: float, mu: float) -> np.ndarray:
    """One lambda|mu iteration.

    Parameters
    ----------
    V : (n, 3) float array
    operator : callable
        ``operator(V) -> (n, n) sparse`` averaging Laplacian at positions ``V``.
    lam, mu : float
        Shrinking (``lam > 0``) and inflating (``mu < 0``) step sizes.

    Returns
    -------
    (n, 3) float array
    """
    V = laplacian_step(V, operator(V), lam)
    return laplacian_step(V, operator(V), mu)


class TaubinSmoother(ExplicitSmoother):
    """Taubin lambda|mu: one iteration is a lambda step followed by a mu step."""

    name = "taubin"
    summary = "Taubin lambda|mu: a lambda (shrink) step then a mu (inflate) step"
    reference = ("G. Taubin, \"A signal processing approach to fair surface design\", "
                 "SIGGRAPH 1995")
    parameters = (
        Param("lam", 0.6307, "shrinking step size lambda", check=positive, requirement="> 0"),
        Param("mu", -0.6732, "inflating step size mu (pass band k_PB = 1/lam + 1/mu)",
              check=negative, requirement="< 0"),
    )
    stability_problem = staticmethod(stability_problem)
    stability_note = (f"f(2) >= -1 and a pass-band peak f(k*) <= {PEAK_GAIN:g}, "
                      "f(k) = (1 - lam k)(1 - mu k) (for lam = 0.6307: mu >= -1.175)")
    study_weightings = WEIGHTS  # the paper picks the best weighting per model
    style = PlotStyle("s", "\u25a1", "Taubin \u03bb|\u03bc", "#2ca02c")

    # the averaging passes copy fixed rows from their base and take the box of their
    # result on the way (Smoother.kernel_keeps_fixed, kernel_bounds)
    kernel_keeps_fixed = kernel_bounds = True

    def _kernel_step(self, X, out, work, parts=None):
        # the mu step reads only the lambda step's output (in ``out``): it writes over X, so
        # that an iteration touches two position arrays instead of three
        return taubin_iteration(X, self._topo, self.weights, self.params["lam"],
                                self.params["mu"], weights_at=self._weights_at, work=out,
                                out=X, parts=parts)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        return taubin_step(V, self.operator, self.params["lam"], self.params["mu"])
