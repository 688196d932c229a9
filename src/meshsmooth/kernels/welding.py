"""Merging exactly equal points in one pass: the vertex welding of STL triangle soups.

A binary STL of a 556k-vertex mesh lists 3.3M corners; sorting them (``np.unique`` of hashed
keys) takes several times as long as reading the file. :func:`weld_rows` instead inserts
each row once into an open-addressing hash table (linear probing, at most 70 % full) keyed by
a 64-bit hash of its words, then checks every row against the first row of its group bit for
bit, so that no two different points are ever merged: should two differ (a hash collision),
the grouping is redone by sorting. Rows are numbered in order of first appearance, as the
reference does.

The rows are given as their bit patterns (``uint32`` words: three per ``float32`` point, six
per ``float64`` point), after ``-0.0`` has been replaced by ``0.0`` (adding ``0.0`` does
that), so that bit equality is the equality of the coordinates.

The reference is :func:`meshsmooth.io.stl.group_sorted` (a lexicographic sort).
"""

from __future__ import annotations

import numpy as np

from .jit import serial_kernel

__all__ = ["weld_rows"]

@serial_kernel(inline="always")
def _hash_row(words, r):
    h = np.uint64(0x243F6A8885A308D3)
    for j in range(words.shape[1]):
        h = (h ^ np.uint64(words[r, j])) * np.uint64(0x9E3779B97F4A7C15)
        h = h ^ (h >> np.uint64(29))
    h = h * np.uint64(0xBF58476D1CE4E5B9)
    return h ^ (h >> np.uint64(32))


@serial_kernel(inline="always")
def _same_rows(words, a, b):
    for j in range(words.shape[1]):
        if words[a, j] != words[b, j]:
            return False
    return True


_ID_BITS = np.uint64(31)
_ID_MASK = np.uint64((1 << 31) - 1)


@serial_kernel
def _weld(words, table_bits, max_points):
    """Hash pass: each row takes the number of the first row with the same 64-bit hash
    (its upper 32 bits in the table, its lower ones in the slot); then one pass checks every row
    against the first row of its point bit for bit. Returns ``ok = False`` when a check fails
    (a hash collision) and ``n = -1`` when more than ``max_points`` distinct rows fill the
    table."""
    k = words.shape[0]
    size = 1 << table_bits
    mask = np.uint64(size - 1)
    table = np.zeros(size, dtype=np.uint64)  # 0: empty; else tag << 31 | point number + 1
    first = np.empty(max_points, dtype=np.int64)  # point number -> row of first appearance
    inverse = np.empty(k, dtype=np.int64)
    n = 0
    for r in range(k):
        h = _hash_row(words, r)
        slot = h & mask
        tag = (h >> np.uint64(32)) | (np.uint64(1) << np.uint64(32))  # 33 bits, never zero
        while True:
            entry = table[slot]
            if entry == 0:
                if n == max_points:
                    return inverse, first[:0].copy(), -1, False
                first[n] = r
                inverse[r] = n
                n += 1
                table[slot] = (tag << _ID_BITS) | np.uint64(n)
                break
            if (entry >> _ID_BITS) == tag:
                inverse[r] = np.int64(entry & _ID_MASK) - 1
                break
            slot = (slot + np.uint64(1)) & mask
    ok = True
    for r in range(k):  # independent loads: the check overlaps its cache misses
        if not _same_rows(words, first[inverse[r]], r):
            ok = False
            break
    return inverse, first[:n].copy(), n, ok


def weld_rows(words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``words``, numbered in order of first appearance.

    Parameters
    ----------
    words : (k, w) uint32 array
        Bit patterns of ``k`` points (``w`` words each), ``-0.0`` already made ``0.0``.

    Returns
    -------
    inverse : (k,) int64 array
        Point number of each row; ``words[first][inverse] == words``.
    first : (n,) int64 array
        Row of the first appearance of each of the ``n`` distinct points, increasing.

    Examples
    --------
    >>> import numpy as np
    >>> P = np.array([[1, 0, 0], [0, 0, 0], [1, 0, 0]], dtype=np.float32)
    >>> inverse, first = weld_rows(P.view(np.uint32))
    >>> inverse.tolist(), first.tolist()
    ([0, 1, 0], [0, 1])
    """
    words = np.ascontiguousarray(words, dtype=np.uint32)
    if words.ndim != 2:
        raise ValueError(f"words must be a (k, w) array, got shape {words.shape}")
    k = len(words)
    if k >= 2**31 - 1:
        raise ValueError(f"{k} rows: at most 2**31 - 2 can be welded")
    # a closed triangle soup has about k / 6 distinct corners: start with k / 2 slots (a third
    # full), and grow the table when the points fill more than 70 % of it
    bits = max(4, int(max(1, k // 2) - 1).bit_length())
    while True:
        inverse, first, n, ok = _weld(words, bits, min(k, int(0.7 * (1 << bits))))
        if n >= 0:
            break
        bits += 2
    if not ok:  # two different rows share a 64-bit hash (never seen; kept exact anyway)
        return _group_by_sorting(words)
    return inverse, first


def _group_by_sorting(words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grouping of :func:`weld_rows` by a lexicographic sort of the words."""
    order = np.lexsort(words.T[::-1])
    S = words[order]
    new = np.ones(len(words), dtype=bool)
    new[1:] = (S[1:] != S[:-1]).any(axis=1)
    group = np.cumsum(new) - 1
    first = np.minimum.reduceat(order, np.flatnonzero(new))
    by_first = np.argsort(first, kind="stable")
    rank = np.empty(len(first), dtype=np.int64)
    rank[by_first] = np.arange(len(first))
    inverse = np.empty(len(words), dtype=np.int64)
    inverse[order] = rank[group]
    return inverse, first[by_first].astype(np.int64)
