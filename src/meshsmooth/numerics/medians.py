"""Medians that cost one selection: the robust statistics of the automatic stop.

``np.median`` of an even count partitions at both middle ranks at once, which numpy's
selection does several times slower than at one rank (at 139k values about 1.1 ms against
0.2 ms). :func:`median` selects the upper middle value and takes the lower one as the
maximum of the part below it: the same two order statistics, averaged as ``np.median``
averages them, so the value is ``np.median``'s bit for bit. :func:`median_of_decreasing`
is the median of ``f(k)`` over small non-negative integers ``k`` (vertex degrees) for a
decreasing ``f``, from their counts: no array of ``f`` values and no selection.
"""

from __future__ import annotations

import numpy as np

__all__ = ["median", "median_of_decreasing"]


def median(x: np.ndarray, *, overwrite: bool = False) -> float:
    """``np.median(x)`` of a non-empty 1-d array, from one partition.

    Parameters
    ----------
    x : (n,) float array
        Non-empty; a NaN anywhere gives NaN, as in ``np.median``.
    overwrite : bool
        Partition ``x`` itself (its order is lost) instead of a copy.

    Returns
    -------
    float

    Examples
    --------
    >>> median(np.array([3.0, 1.0, 4.0, 1.5]))
    2.25
    >>> median(np.array([3.0, 1.0, 4.0]))
    3.0
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError(f"median of a non-empty 1-d array, got shape {x.shape}")
    part = x if overwrite else x.copy()
    k = len(part) // 2
    part.partition(k)
    if np.isnan(part).any():  # one cheap pass; np.median's answer for a NaN
        return float("nan")
    if len(part) % 2:
        return float(part[k])
    return float((part[:k].max() + part[k]) / 2)  # np.median: the mean of the two


def median_of_decreasing(k: np.ndarray, f) -> float:
    """``np.median(f(k))`` for non-negative integers ``k`` and a strictly decreasing ``f``.

    Parameters
    ----------
    k : (n,) non-negative int array
        Non-empty; small values (a :func:`numpy.bincount` of them is taken).
    f : callable
        Maps a float64 array to a float64 array, elementwise and strictly decreasing, as
        ``np.median`` would evaluate it (e.g. ``lambda k: 1.0 + 1.0 / k``).

    Returns
    -------
    float
        The middle value of the sorted ``f(k)`` (the mean of the two middle ones for an
        even count), as ``np.median(f(k))`` gives it.

    Examples
    --------
    >>> k = np.array([6, 5, 6, 7, 4, 6])
    >>> f = lambda d: 1.0 + 1.0 / d
    >>> bool(median_of_decreasing(k, f) == np.median(f(k.astype(float))))
    True
    """
    k = np.asarray(k)
    if k.ndim != 1 or len(k) == 0:
        raise ValueError(f"median of a non-empty 1-d array, got shape {k.shape}")
    below = np.cumsum(np.bincount(k)[::-1])  # counts of the values from the largest k down
    top = len(below) - 1
    n = len(k)

    def ranked(r: int) -> float:  # the r-th smallest f(k): the r-th largest k
        return float(f(np.array([float(top - np.searchsorted(below, r, side="right"))]))[0])

    if n % 2:
        return ranked(n // 2)
    return float((ranked(n // 2 - 1) + ranked(n // 2)) / 2)
