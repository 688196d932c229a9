"""Fixed-size binary records of mesh files, read and written in one pass.

Binary PLY faces are 13-byte records (a ``uchar`` count and three ``int`` indices) and binary
STL facets 50-byte records (twelve ``float32`` and a ``uint16``): their fields are not aligned,
and numpy's assignments and casts through unaligned structured fields run element by element.
These kernels move the bytes instead:

* :func:`integer_columns`: ``w`` integers of any PLY size, signedness and byte order at a
  fixed offset of each record, as int64 (the reference is the structured-dtype
  ``np.frombuffer`` of :mod:`meshsmooth.io.ply`);
* :func:`triangle_records`: the 13-byte ``uchar 3, int i j k`` face records of a binary PLY;
* :func:`triangle_faces`: the reverse, the faces of those records, checked in the same pass
  (every count 3, indices in range, three distinct corners; the reference is the
  structured-dtype read of :mod:`meshsmooth.io.ply` followed by the checks of
  :func:`meshsmooth.io._common.to_mesh`);
* :func:`float32_rounding`: the largest rounding of the used vertices to the float32 a binary
  STL stores;
* :func:`stl_records`: the 50-byte facet records of a binary STL from the vertices (float64 for
  the face normals, rounded to float32 as stored) and the faces (the reference is a structured
  array filled field by field).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .facets import unit_normal
from .jit import BLOCK, kernel, launch, n_blocks, serial_kernel

__all__ = ["integer_columns", "stl_records", "float32_rounding", "triangle_faces",
           "triangle_records", "FACE_BLOCK"]

#: Face records decoded per parallel block by :func:`triangle_faces`.
FACE_BLOCK = 1 << 16


@kernel
def _int32_le_columns(raw, offset, width, signed, out):
    """The common case (``int`` or ``uint`` little endian), unrolled."""
    for r in prange(raw.shape[0]):
        for j in range(width):
            s = offset + 4 * j
            value = (np.int64(raw[r, s]) | (np.int64(raw[r, s + 1]) << 8)
                     | (np.int64(raw[r, s + 2]) << 16) | (np.int64(raw[r, s + 3]) << 24))
            if signed and value >= 2147483648:
                value -= 4294967296
            out[r, j] = value


@kernel
def _integer_columns(raw, offset, width, item, signed, big, out):
    for r in prange(raw.shape[0]):
        for j in range(width):
            start = offset + j * item
            value = np.int64(0)
            for b in range(item):
                byte = np.int64(raw[r, start + (item - 1 - b if big else b)])
                value |= byte << np.int64(8 * b)
            if signed and value >= (np.int64(1) << np.int64(8 * item - 1)):
                value -= np.int64(1) << np.int64(8 * item)
            out[r, j] = value


def integer_columns(raw: np.ndarray, *, offset: int, width: int, item: int, signed: bool,
                    big_endian: bool) -> np.ndarray:
    """Integers stored at the same place in every record.

    Parameters
    ----------
    raw : (m, s) uint8 array
        The records, ``s`` bytes each.
    offset : int
        Byte offset of the first integer in a record.
    width : int
        Integers per record, one after the other.
    item : {1, 2, 4}
        Bytes per integer.
    signed, big_endian : bool

    Returns
    -------
    (m, width) int64 array

    Examples
    --------
    >>> import numpy as np
    >>> rec = np.array([(3, [1, -2, 70000])], dtype=[("n", "u1"), ("i", "<i4", (3,))])
    >>> integer_columns(rec.view(np.uint8).reshape(1, 13), offset=1, width=3, item=4,
    ...                 signed=True, big_endian=False).tolist()
    [[1, -2, 70000]]
    """
    if item not in (1, 2, 4):
        raise ValueError(f"item must be 1, 2 or 4 bytes, got {item}")
    if raw.ndim != 2 or offset < 0 or offset + width * item > raw.shape[1]:
        raise ValueError(f"{width} integers of {item} bytes at offset {offset} do not fit in "
                         f"records of shape {raw.shape}")
    out = np.empty((len(raw), width), dtype=np.int64)
    with launch(len(raw)):
        if item == 4 and not big_endian:
            _int32_le_columns(raw, offset, width, bool(signed), out)
        else:
            _integer_columns(raw, offset, width, item, bool(signed), bool(big_endian), out)
    return out


#: Facets per chunk of :func:`stl_records`: each chunk's table of twelve float32 stays in the
#: first-level cache between being filled and being copied into the records.
STL_CHUNK = 256


@kernel(contract=False)  # the inlined unit normals need exact cancellations
def _stl_records(V, F, out16):
    m = F.shape[0]
    for chunk in prange((m + STL_CHUNK - 1) // STL_CHUNK):
        lo = chunk * STL_CHUNK
        hi = min(m, lo + STL_CHUNK)
        table = np.empty((hi - lo, 12), dtype=np.float32)
        for f in range(lo, hi):
            i = f - lo
            table[i, 0], table[i, 1], table[i, 2] = unit_normal(V, F[f, 0], F[f, 1], F[f, 2])
            for c in range(3):  # the corners rounded here: the rows just read for the normal
                v = F[f, c]
                for k in range(3):
                    table[i, 3 + 3 * c + k] = np.float32(V[v, k])
        halves = table.view(np.uint16)  # the float32 bytes, two by two
        for i in range(hi - lo):
            for j in range(24):
                out16[lo + i, j] = halves[i, j]
            out16[lo + i, 24] = 0


def stl_records(V: np.ndarray, F: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """The facet records of a binary STL, little endian, attribute bytes zero.

    Parameters
    ----------
    V : (n, 3) float64 array
        Vertex positions: the unit face normals are computed from them
        (:func:`meshsmooth.kernels.facets.unit_normal`) and, like the corners, stored
        rounded to float32 (as ``V.astype(np.float32)`` rounds), both from one read of
        each face's rows.
    F : (m, 3) int array
    out : (s,) uint8 array, optional
        A buffer of at least ``50 m`` bytes to build the records in (reused by a writer
        from block to block); its first ``50 m`` bytes are returned.

    Returns
    -------
    (50 m,) uint8 array
        Per facet: the normal, the three corners (twelve ``<f4``), then a zero ``<u2``.
    """
    if np.dtype("<f4") != np.dtype("=f4"):  # pragma: no cover - big-endian hosts
        raise NotImplementedError("binary STL records are built on little-endian hosts only")
    F = np.ascontiguousarray(F, dtype=np.int64)
    V = np.ascontiguousarray(V, dtype=np.float64)
    if out is None:
        out = np.empty(50 * len(F), dtype=np.uint8)
    elif out.dtype != np.uint8 or out.ndim != 1 or len(out) < 50 * len(F):
        raise ValueError(f"out must be a uint8 buffer of at least {50 * len(F)} bytes")
    records = out[: 50 * len(F)]
    with launch(len(F)):
        _stl_records(V, F, records.view(np.uint16).reshape(len(F), 25))
    return records


@kernel
def _rounding_blocks(V, used, block, moved):
    n = V.shape[0]
    for b in prange(len(moved)):
        largest = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            if used[i]:
                for k in range(3):
                    x = V[i, k]
                    largest = max(largest, abs(np.float64(np.float32(x)) - x))
        moved[b] = largest


def float32_rounding(V: np.ndarray, used: np.ndarray) -> float:
    """How far rounding to float32, as a binary STL stores them, moves the used vertices:
    ``max |float64(float32(V[i])) - V[i]|`` over the rows ``i`` where ``used`` (0 where
    none), in one parallel pass.

    Parameters
    ----------
    V : (n, 3) float64 array
        Finite.
    used : (n,) bool array
        The vertices whose rounding counts (an STL holds only the corners of faces).
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    moved = np.zeros(n_blocks(len(V)))
    with launch(len(V)):
        _rounding_blocks(V, np.ascontiguousarray(used, dtype=np.bool_), BLOCK, moved)
    return float(moved.max())


@kernel
def _triangle_records(F, out):
    for f in prange(F.shape[0]):
        out[f, 0] = 3
        for c in range(3):
            v = F[f, c]
            for b in range(4):
                out[f, 1 + 4 * c + b] = (v >> (8 * b)) & 255


def triangle_records(F: np.ndarray) -> np.ndarray:
    """The face records of a binary little-endian PLY, ``list uchar int vertex_indices``.

    Parameters
    ----------
    F : (m, 3) int array
        Indices below ``2**32`` (stored as ``int`` below ``2**31``, else as ``uint``: the bytes
        are the same).

    Returns
    -------
    (m, 13) uint8 array
        Per face the byte 3, then the three indices as 4-byte little-endian integers.

    Examples
    --------
    >>> import numpy as np
    >>> triangle_records(np.array([[0, 1, 258]]))[0].tolist()
    [3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 1, 0, 0]
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    out = np.empty((len(F), 13), dtype=np.uint8)
    with launch(len(F)):
        _triangle_records(F, out)
    return out


@serial_kernel
def _triangle_faces(raw, n, signed, out):
    for r in range(raw.shape[0]):
        if raw[r, 0] != 3:
            return r
        for c in range(3):
            s = 1 + 4 * c
            v = (np.int64(raw[r, s]) | (np.int64(raw[r, s + 1]) << 8)
                 | (np.int64(raw[r, s + 2]) << 16) | (np.int64(raw[r, s + 3]) << 24))
            if signed and v >= 2147483648:
                v -= 4294967296
            out[r, c] = v
        a, b, c = out[r, 0], out[r, 1], out[r, 2]
        if (a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n
                or a == b or b == c or c == a):
            return r
    return -1


@kernel
def _triangle_face_blocks(raw, n, signed, out, block, first):
    m = raw.shape[0]
    for b in prange(len(first)):
        start, stop = b * block, min(m, (b + 1) * block)
        r = _triangle_faces(raw[start:stop], n, signed, out[start:stop])
        first[b] = -1 if r < 0 else start + r


def triangle_faces(raw: np.ndarray, n: int, out: np.ndarray, *, signed: bool = True) -> int:
    """Decode binary little-endian PLY face records ``list uchar int vertex_indices`` and
    check them, in parallel blocks of :data:`FACE_BLOCK` records, each of which stops at its
    first record that is not a valid triangle.

    Parameters
    ----------
    raw : (m, 13) uint8 array
        The records: a count byte, then three 4-byte little-endian indices.
    n : int
        Number of vertices: valid indices are ``0 <= i < n``.
    out : (m, 3) int64 array
        Receives the indices of the records before the first invalid one.
    signed : bool
        Indices stored as ``int`` (``True``) or ``uint``.

    Returns
    -------
    int
        The first record whose count is not 3, whose index is outside ``[0, n)`` or that
        repeats a corner; -1 when every record is a valid triangle.

    Examples
    --------
    >>> import numpy as np
    >>> rec = np.array([(3, [0, 1, 2]), (3, [2, 1, 9])], dtype=[("n", "u1"), ("i", "<i4", 3)])
    >>> out = np.empty((2, 3), dtype=np.int64)
    >>> triangle_faces(rec.view(np.uint8).reshape(2, 13), 3, out), out[0].tolist()
    (1, [0, 1, 2])
    """
    if raw.ndim != 2 or raw.shape[1] != 13 or out.shape != (len(raw), 3):
        raise ValueError(f"records {raw.shape} and output {out.shape} do not match (m, 13), "
                         "(m, 3)")
    first = np.empty(max(1, -(-len(raw) // FACE_BLOCK)), dtype=np.int64)
    with launch(len(raw)):
        _triangle_face_blocks(raw, int(n), bool(signed), out, FACE_BLOCK, first)
    bad = first[first >= 0]
    return int(bad[0]) if len(bad) else -1
