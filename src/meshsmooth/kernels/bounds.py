"""Bounding boxes of positions, with their finiteness, in one compiled pass.

The divergence check of every smoothing run (:mod:`meshsmooth.methods.stability`) needs the
bounding box of the positions and whether they are all finite. :func:`box` computes both in
one parallel pass; the copies and gathers of
:class:`~meshsmooth.kernels.connectivity.CompactTopology` that map positions into and out of
the kernels' numbering, and the automatic stop's discrepancy pass, compute the same
per-block values on the way (:func:`box_rows` on each block just read or written,
:func:`merge`), so that the states a run passes over anyway are checked without a pass of
their own.

Minima and maxima do not depend on the order in which they are taken: the result is the
same on any number of threads and in any vertex numbering.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange

from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["Box", "box", "merge", "box_rows", "block_parts", "box_blocks"]


class Box(NamedTuple):
    """The bounding box of positions (n, 3) and whether every coordinate is finite.

    ``lo``, ``hi``: (3,) float64 corners, meaningful where ``finite`` (bool) holds.
    """

    lo: np.ndarray
    hi: np.ndarray
    finite: bool

    @property
    def diagonal(self) -> float:
        """Length of the box diagonal, in Python floats (no overflow warning: ``inf``)."""
        return math.hypot(*(float(h) - float(l) for l, h in zip(self.lo, self.hi)))


@serial_kernel
def box_rows(X, start, stop, out, b):
    """Per-axis minima and maxima of ``X[start:stop]`` into ``out[b, :6]``, and in
    ``out[b, 6]`` a sum that is 0 exactly when all those values are finite.

    Branch-free, on scalars held in registers: ``x * 0`` is 0 for a finite ``x`` and NaN
    for an infinite or NaN one.
    """
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    zero = 0.0
    for i in range(start, stop):
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        lo0, hi0 = min(lo0, x), max(hi0, x)
        lo1, hi1 = min(lo1, y), max(hi1, y)
        lo2, hi2 = min(lo2, z), max(hi2, z)
        zero += x * 0.0 + y * 0.0 + z * 0.0
    out[b, 0], out[b, 1], out[b, 2] = lo0, lo1, lo2
    out[b, 3], out[b, 4], out[b, 5] = hi0, hi1, hi2
    out[b, 6] = zero


@kernel
def _box_blocks(X, block, out):
    n = X.shape[0]
    for b in prange(out.shape[0]):
        box_rows(X, b * block, min(n, (b + 1) * block), out, b)


def merge(parts: np.ndarray) -> Box:
    """The :class:`Box` of per-block bounds ``parts`` (k, 7) (:func:`box_rows`); that of
    no rows is the point at the origin."""
    if len(parts) == 0:
        return Box(np.zeros(3), np.zeros(3), True)
    # a NaN coordinate makes its block's sum NaN; min/max of the blocks skip nothing else
    return Box(parts[:, :3].min(axis=0), parts[:, 3:6].max(axis=0),
               bool((parts[:, 6] == 0).all()))


def block_parts(n_rows: int) -> np.ndarray:
    """An uninitialized (blocks, 7) array for the per-block bounds of ``n_rows`` positions in
    blocks of :data:`~meshsmooth.kernels.jit.BLOCK` rows, the blocks of the parallel passes
    (which fill it on the way, :func:`box_rows`); no rows: no blocks (:func:`merge` then
    gives the origin, as :func:`box` does)."""
    return np.empty((-(-int(n_rows) // BLOCK), 7))


def box_blocks(X: np.ndarray, parts: np.ndarray) -> None:
    """Fill ``parts`` (:func:`block_parts` of ``len(X)``) with the per-block bounds of the
    C-contiguous float64 positions ``X`` (n, 3), in a pass of their own."""
    with launch(len(X)):
        _box_blocks(X, BLOCK, parts)


def box(X: np.ndarray) -> Box:
    """The :class:`Box` of positions ``X`` (n, 3), in one parallel pass.

    Examples
    --------
    >>> import numpy as np
    >>> box(np.array([[0.0, 1.0, 2.0], [3.0, -1.0, 5.0]]))
    Box(lo=array([ 0., -1.,  2.]), hi=array([3., 1., 5.]), finite=True)
    >>> box(np.array([[0.0, np.nan, 2.0]])).finite
    False
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    parts = block_parts(len(X))
    box_blocks(X, parts)
    return merge(parts)
