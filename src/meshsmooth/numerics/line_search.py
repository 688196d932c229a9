"""The safeguarded Newton line search of the conjugate gradient fits."""

from __future__ import annotations

import numpy as np

from .tolerances import LINE_MAX_ITER, LINE_TOL

__all__ = ["line_search", "line_search_start", "line_search_next"]

# the fields of a line search's state (a float64 array, so that the compiled fits can share
# the steps below: :mod:`meshsmooth.kernels.normal_fit`)
_STAGE, _G0, _H0, _T_MAX, _LO, _HI, _T, _COUNT = range(8)


def line_search(derivatives, t_max: float) -> float:
    """A local minimizer in ``[0, t_max]`` of a function ``phi`` along a descent line.

    Newton's iteration on ``phi'``, safeguarded by bisection of a sign-change bracket (the
    steps: :func:`line_search_next`).

    Parameters
    ----------
    derivatives : callable
        ``derivatives(t) -> (phi'(t), phi''(t))`` along the line.
    t_max : float

    Returns
    -------
    float
        0 when ``phi`` does not decrease at 0; ``t_max`` when it still decreases there.

    Examples
    --------
    >>> line_search(lambda t: (2 * (t - 0.3), 2.0), 1.0)     # phi = (t - 0.3)^2
    0.3
    >>> line_search(lambda t: (-1.0, 0.0), 2.0)               # still decreasing at t_max
    2.0
    """
    state = line_search_start(t_max)
    t, done = 0.0, False
    while not done:
        g, h = derivatives(t)
        t, done = line_search_next(state, g, h)
    return float(t)


def line_search_start(t_max: float) -> np.ndarray:
    """The state (8,) of a line search on ``[0, t_max]``; its first point is ``t = 0``."""
    state = np.zeros(8)
    state[_T_MAX] = t_max
    return state


def line_search_next(state: np.ndarray, g: float, h: float):
    """One step of :func:`line_search`: given ``phi'`` and ``phi''`` at the point the last
    step asked for (``t = 0`` first), update ``state`` and return ``(t, done)``: the next
    point to evaluate, or, when ``done``, the search's answer.

    Written for Python and numba alike (the compiled fits call it compiled).
    """
    t_max = state[_T_MAX]
    if state[_STAGE] == 0.0:  # at t = 0
        if not g < 0:
            return 0.0, True
        state[_G0], state[_H0], state[_STAGE] = g, h, 1.0
        return t_max, False
    if state[_STAGE] == 1.0:  # at t_max: a sign change brackets the minimum
        if g <= 0:
            return t_max, True
        g0, h0 = state[_G0], state[_H0]
        t = -g0 / h0 if h0 > 0 else 0.5 * t_max
        if not 0.0 < t < t_max:
            t = 0.5 * t_max
        state[_LO], state[_HI], state[_T], state[_STAGE] = 0.0, t_max, t, 2.0
        return t, LINE_MAX_ITER == 0
    t, lo, hi = state[_T], state[_LO], state[_HI]
    if g < 0:
        lo = t
    else:
        hi = t
    if abs(g) <= LINE_TOL * abs(state[_G0]) or hi - lo <= LINE_TOL * t_max:
        return t, True
    t_new = t - g / h if (np.isfinite(h) and h > 0) else np.nan
    t = t_new if lo < t_new < hi else 0.5 * (lo + hi)
    state[_LO], state[_HI], state[_T] = lo, hi, t
    state[_COUNT] += 1.0
    return t, state[_COUNT] >= LINE_MAX_ITER
