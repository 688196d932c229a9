"""Rows of integers printed as decimal text in one compiled pass.

The face lines of the text formats (OBJ ``f 1 2 3``, ``f 1//1 2//2 3//3``, OFF and ASCII PLY
``3 0 1 2``) are integers between fixed pieces of text; Python's ``%`` formatting takes about
0.2 us per integer, this pass a few nanoseconds. The bytes are those of ``row_format %
tuple(row)`` for each row, which is the reference the tests hold it to.
"""

from __future__ import annotations

import numpy as np

from .jit import serial_kernel

__all__ = ["format_rows", "row_bytes_bound"]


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
