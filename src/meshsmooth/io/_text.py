"""Reading and writing line-structured text formats with numpy.

Readers index the lines of a file once (:class:`Lines`), parse whole blocks of lines with
:func:`numpy.loadtxt` (C speed) and fall back to a line-by-line parse only when a block is
not a clean table; the line-by-line parse is also what names the offending line in errors.
Writers format whole blocks of rows with one ``%`` operation; coordinates use ``%.17g``, which
round-trips every float64 exactly.
"""

from __future__ import annotations

import io
import warnings

import numpy as np

from ..errors import MeshFormatError
from ..kernels import KERNELS_FROM

__all__ = [
    "Lines",
    "read_table",
    "float_tokens",
    "as_integers",
    "polygons_from_rows",
    "write_rows",
    "COORD",
]

COORD = "%.17g"  # shortest printf format that round-trips every float64

_INT_LIMIT = 2.0**62


class Lines:
    """The lines of a byte string, located with numpy.

    Parameters
    ----------
    data : bytes
    first_line : int
        Number of the first line of ``data`` in its file (1-based).

    Attributes
    ----------
    starts, ends : (k,) int arrays
        Byte offset of the first character of each line and of its ``\\n`` (end exclusive).
    """

    def __init__(self, data: bytes, *, first_line: int = 1):
        self.data = data
        self.first_line = first_line
        d = np.frombuffer(data, dtype=np.uint8)
        newlines = np.flatnonzero(d == 10)
        starts = np.concatenate([[0], newlines + 1])
        ends = np.concatenate([newlines, [len(d)]])
        if starts[-1] == len(d):  # nothing after the last newline
            starts, ends = starts[:-1], ends[:-1]
        self.starts, self.ends = starts, ends

    def __len__(self) -> int:
        return len(self.starts)

    def number(self, i: int) -> int:
        """File line number of line ``i``."""
        return self.first_line + int(i)

    def text(self, i: int) -> str:
        """Line ``i`` without its line break (bytes that are not UTF-8, which readers accept
        in comments only, as lone surrogates)."""
        data = self.data[self.starts[i] : self.ends[i]]
        return data.decode("utf-8", errors="surrogateescape").rstrip("\r")

    def first_bytes(self) -> np.ndarray:
        """First byte of each line (10, a newline, for empty lines)."""
        d = np.frombuffer(self.data, dtype=np.uint8)
        first = np.full(len(self), 10, dtype=np.uint8)
        nonempty = self.starts < self.ends
        first[nonempty] = d[self.starts[nonempty]]
        return first

    def content(self, comment: str | None = None) -> np.ndarray:
        """Indices of the lines that hold something other than white space or a comment."""
        first = self.first_bytes()
        keep = first > 32
        if comment is not None:
            keep &= first != ord(comment)
        for i in np.flatnonzero((first <= 32) & (self.starts < self.ends)):
            s = self.text(i).strip()
            keep[i] = bool(s) and not (comment is not None and s.startswith(comment))
        return np.flatnonzero(keep)

    def block(self, i0: int, i1: int) -> bytes:
        """The bytes of lines ``i0`` to ``i1 - 1``."""
        return self.data[self.starts[i0] : self.ends[i1 - 1]]

    def tokens(self, i: int, comment: str | None = None) -> list[str]:
        """White-space separated words of line ``i``, up to a comment."""
        s = self.text(i)
        if comment is not None:
            s = s.split(comment, 1)[0]
        return s.split()


def read_table(lines: Lines, rec: np.ndarray, *, comment: str | None = None):
    """The numbers on the lines ``rec``.

    Returns
    -------
    (len(rec), c) float64 array
        When every line holds ``c`` numbers (parsed at C speed by :func:`numpy.loadtxt`).
    list of list of str
        Otherwise: the words of each line, for a careful line-by-line parse.
    """
    if len(rec) == 0:
        return np.empty((0, 0))
    block = lines.block(rec[0], rec[-1] + 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = np.loadtxt(io.BytesIO(block), dtype=np.float64, comments=comment, ndmin=2)
        if len(table) == len(rec):
            return table
    except ValueError:
        pass
    return [lines.tokens(i, comment) for i in rec]


def float_tokens(path, words: list[str], line: int | None) -> list[float]:
    """``words`` as floats; a word that is not a number is an error naming it and the line.

    Python's digit separators (``1_0``) are refused, as by :func:`numpy.loadtxt`.
    """
    try:
        values = [float(w) for w in words]
        if not any("_" in w for w in words):
            return values
    except ValueError:
        pass
    for w in words:
        try:
            if "_" in w:
                raise ValueError(w)
            float(w)
        except ValueError:
            raise MeshFormatError(path, f"cannot read {w[:40]!r} as a number", line=line) from None
    raise AssertionError("unreachable")  # pragma: no cover


def as_integers(path, values, line, what, label="vertex index") -> list[int]:
    """Floats that must be integers (indices, counts) as ints; an error names the culprit."""
    out = []
    for x in values:
        if not (np.isfinite(x) and abs(x) < _INT_LIMIT and x == int(x)):
            raise MeshFormatError(path, f"{what}: {label} {x!r} is not a valid integer", line=line)
        out.append(int(x))
    return out


def polygons_from_rows(path, rows, lines_of, *, trailing_ok: bool, name: str = "face"):
    """Polygons from rows ``k i_1 ... i_k [extra values]`` (OFF and ASCII PLY faces).

    Parameters
    ----------
    rows : (m, c) float array or list of list of str
        As returned by :func:`read_table`.
    lines_of : (m,) int array
        File line of each row, for messages.
    trailing_ok : bool
        Whether values after the ``k`` indices are allowed (OFF face colours).

    Returns
    -------
    counts : (m,) int64 array
    flat : (sum(counts),) int64 array
    """
    if isinstance(rows, np.ndarray) and len(rows):
        k = rows[:, 0]
        k0 = k[0]
        width = rows.shape[1]
        uniform = (k == k0).all() and k0 >= 3 and k0 == int(k0)
        if uniform and (width == 1 + k0 or (trailing_ok and width > 1 + k0)):
            idx = rows[:, 1 : 1 + int(k0)]
            if (np.abs(idx) < _INT_LIMIT).all() and (idx == np.floor(idx)).all():
                return np.full(len(rows), int(k0), dtype=np.int64), idx.astype(np.int64).ravel()
        rows = [[repr(x) for x in r] for r in rows.tolist()]
    counts, flat = [], []
    for j, words in enumerate(rows):
        line = int(lines_of[j])
        what = f"{name} {j}"
        values = float_tokens(path, words, line)
        if not values:
            raise MeshFormatError(path, f"{what} is empty", line=line)
        (k,) = as_integers(path, values[:1], line, what, "corner count")
        if k < 3:
            raise MeshFormatError(path, f"{what} has {k} corners (at least 3 needed)", line=line)
        if len(values) < 1 + k:
            raise MeshFormatError(
                path, f"{what} announces {k} corners but lists {len(values) - 1}", line=line
            )
        if len(values) > 1 + k and not trailing_ok:
            raise MeshFormatError(
                path, f"{what} announces {k} corners but lists {len(values) - 1}", line=line
            )
        counts.append(k)
        flat.extend(as_integers(path, values[1 : 1 + k], line, what))
    return np.array(counts, dtype=np.int64), np.array(flat, dtype=np.int64)


def write_rows(fh, row_format: str, values: np.ndarray, *, chunk: int = 65536) -> None:
    """Write every row of ``values`` (an (n, c) array) with ``row_format`` (c fields).

    Integer rows of a format whose only fields are ``%d`` (face lines) are printed by the
    compiled pass :func:`meshsmooth.kernels.decimal_rows.format_rows` when there are many,
    the same bytes.
    """
    values = np.asarray(values)
    pieces = row_format.split("%d")
    if (len(values) >= KERNELS_FROM and values.ndim == 2 and values.dtype.kind in "iu"
            and "%" not in "".join(pieces) and len(pieces) == values.shape[1] + 1
            # the one int64 whose negation overflows the compiled printer: Python's below
            and not (values.dtype == np.int64 and values.min() == np.iinfo(np.int64).min)):
        _write_integer_rows(fh, [p.encode("ascii") for p in pieces], values)
        return
    for s in range(0, len(values), chunk):
        block = values[s : s + chunk]
        fh.write(((row_format * len(block)) % tuple(block.ravel().tolist())).encode("ascii"))




def _write_integer_rows(fh, pieces: list[bytes], values: np.ndarray, *, block: int = 16384):
    from ..kernels.decimal_rows import format_rows, row_bytes_bound

    if values.dtype == np.uint64 and len(values) and values.max() >= 2**63:
        raise ValueError("integer rows beyond int64 cannot be printed")
    out = np.empty(min(block, len(values)) * row_bytes_bound(pieces, values.shape[1]), np.uint8)
    for s in range(0, len(values), block):
        n = format_rows(values[s : s + block], pieces, out)
        fh.write(out[:n])
