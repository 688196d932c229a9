"""Rows of integers as decimal text, printed and parsed in one compiled pass.

The face lines of the text formats (OBJ ``f 1 2 3``, ``f 1//1 2//2 3//3``, OFF and ASCII PLY
``3 0 1 2``) are integers between fixed pieces of text; Python's ``%`` formatting takes about
0.2 us per integer, this pass a few nanoseconds. The bytes are those of ``row_format %
tuple(row)`` for each row, which is the reference the tests hold it to.

:func:`parse_rows` reads such rows back (white-space separated integers, one row per line,
comments after ``#``) about ten times faster than ``np.loadtxt``, with the same values, or
gives up (``None``) on anything ``np.loadtxt(dtype=np.int64)`` would not read as it does, so
that the caller's careful parser can name the line.
"""

from __future__ import annotations

import numpy as np

from .jit import serial_kernel

__all__ = ["format_rows", "row_bytes_bound", "parse_rows"]


@serial_kernel
def _format_rows(values, text, starts, out):
    k = values.shape[1]
    pos = 0
    for r in range(values.shape[0]):
        for j in range(k + 1):
            for b in range(starts[j], starts[j + 1]):
                out[pos] = text[b]
                pos += 1
            if j == k:
                break
            v = values[r, j]
            if v < 0:
                out[pos] = 45  # "-"
                pos += 1
                v = -v
            digits, rest = 1, v // 10
            while rest > 0:
                digits += 1
                rest //= 10
            for d in range(digits - 1, -1, -1):
                out[pos + d] = 48 + v % 10
                v //= 10
            pos += digits
    return pos


def row_bytes_bound(pieces: list[bytes], n_values: int) -> int:
    """Most bytes one row can take: the pieces and ``n_values`` integers of 20 characters
    (a sign and 19 digits)."""
    return sum(len(p) for p in pieces) + 20 * n_values


def format_rows(values: np.ndarray, pieces: list[bytes], out: np.ndarray) -> int:
    """Print ``pieces[0] v0 pieces[1] v1 ... pieces[k]`` for each row ``v`` of ``values``.

    Parameters
    ----------
    values : (m, k) int64 array
        Values above ``-2**63``.
    pieces : list of k + 1 bytes
        The text before, between and after the values (``[b"f ", b" ", b" ", b"\\n"]``).
    out : (s,) uint8 array
        At least ``m * row_bytes_bound(pieces, k)`` bytes; receives the text.

    Returns
    -------
    int
        Bytes written to ``out``.

    Examples
    --------
    >>> import numpy as np
    >>> out = np.empty(80, np.uint8)
    >>> n = format_rows(np.array([[1, 20, -3]]), [b"f ", b" ", b"//", b"\\n"], out)
    >>> out[:n].tobytes()
    b'f 1 20//-3\\n'
    """
    values = np.ascontiguousarray(values, dtype=np.int64)
    if values.ndim != 2 or len(pieces) != values.shape[1] + 1:
        raise ValueError(f"{len(pieces)} pieces of text do not frame rows of shape "
                         f"{values.shape}")
    if len(out) < len(values) * row_bytes_bound(pieces, values.shape[1]):
        raise ValueError(f"an output of {len(out)} bytes may not hold {len(values)} rows")
    text = np.frombuffer(b"".join(pieces), dtype=np.uint8)
    starts = np.cumsum([0] + [len(p) for p in pieces]).astype(np.int64)
    return int(_format_rows(values, text, starts, out))


@serial_kernel
def _row_width(text):
    """Words on the first line of ``text`` that holds any before a ``#`` (0 for none)."""
    width, blank, comment = 0, True, False
    for c in text:
        if c == 10:
            if width > 0:
                return width
            blank, comment = True, False
        elif comment:
            continue
        elif c == 35:
            comment = True
        elif c == 32 or c == 9 or c == 13:  # (a lone "\r" is refused by the parse)
            blank = True
        elif blank:
            width += 1
            blank = False
    return width


@serial_kernel
def _parse_rows(text, out):
    """The rows of ``text`` into ``out`` (m, k); the count of rows, or -1 when the text is
    not m rows or fewer of k decimal int64 values (a word that is not an integer, a row of
    another width, a value of more than 18 digits, more than m rows)."""
    m, k = out.shape
    n = len(text)
    r = j = i = 0
    while i < n:
        c = text[i]
        if c == 10:
            if j > 0:  # lines without values (white space, a comment) hold no row
                if j != k:
                    return -1
                r += 1
                j = 0
            i += 1
            continue
        if c == 13 and i + 1 < n and text[i + 1] != 10:
            return -1  # a carriage return inside a line: loadtxt refuses it
        if c == 32 or c == 9 or c == 13:
            i += 1
            continue
        if c == 35:  # a comment, to the end of the line
            while i < n and text[i] != 10:
                i += 1
            continue
        negative = c == 45
        if c == 45 or c == 43:
            i += 1
        value, digits = 0, 0
        while i < n and 48 <= text[i] <= 57:
            value = value * 10 + (text[i] - 48)
            digits += 1
            i += 1
        if digits == 0 or digits > 18 or j >= k or r >= m:
            return -1
        if i < n and not (text[i] == 32 or text[i] == 9 or text[i] == 13 or text[i] == 10
                          or text[i] == 35):
            return -1  # "1.5", "2a", "3/4": not an integer word (a "\r" is seen above)
        out[r, j] = -value if negative else value
        j += 1
    if j > 0:  # a last line without a line break
        if j != k:
            return -1
        r += 1
    return r


def parse_rows(text: bytes, max_rows: int) -> np.ndarray | None:
    """The integer rows of ``text`` as an (m, k) int64 array, ``m <= max_rows``; ``None``
    where the text is not such rows (module notes).

    Examples
    --------
    >>> parse_rows(b" 1 2 3\\n4\\t5 -6 # a comment\\r\\n", 10)
    array([[ 1,  2,  3],
           [ 4,  5, -6]])
    >>> parse_rows(b"1 2 3\\n4 5\\n", 10) is None  # rows of two widths
    True
    """
    data = np.frombuffer(text, dtype=np.uint8)
    width = _row_width(data)
    if width == 0:
        return None
    # no more rows than the text can hold (a word and a blank are two bytes at least): a
    # wide first row (a polygon) must not reserve max_rows rows of its width
    rows = min(max_rows, (len(data) // 2 + 1) // width + 1)
    out = np.empty((rows, width), dtype=np.int64)
    parsed = _parse_rows(data, out)
    return None if parsed < 0 else out[:parsed]
