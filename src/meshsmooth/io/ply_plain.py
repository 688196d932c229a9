"""Binary PLY files of plain triangle meshes, read straight into their final arrays.

A plain file is what meshsmooth, trimesh, MeshLab and most tools write for a bare mesh: binary
little endian, a ``vertex`` element of ``x y z`` only (all ``double`` or all ``float``), then a
``face`` element of one ``list uchar int`` ``vertex_indices`` (``char`` counts and ``uint``
indices too) and nothing else.
Its vertices are one block of the file, read with one ``readinto`` into the (n, 3) array the
mesh keeps (``float`` ones into a float32 array, then converted once); its face records are
read with one more ``readinto`` (13 bytes a face) and decoded and checked in one parallel
pass (:func:`meshsmooth.kernels.records.triangle_faces`: counts of 3, indices in range,
distinct corners) into the (m, 3) int64 array the mesh keeps. With the finite coordinates
checked too, the mesh takes both arrays without another check or copy.

Anything else, and any problem a check finds (a polygon, an index out of range, a repeated
corner, a non-finite coordinate, a file shorter than its header says), hands the file to the
general reader :func:`meshsmooth.io.ply.read`, which reads it as before and names the problem:
both roads give the same mesh, and errors have one source.
"""

from __future__ import annotations

import numpy as np

from ._common import BOM, KERNELS_FROM, RawMesh

__all__ = ["read", "HEAD_BYTES"]

#: Bytes read first, in which the header must end for a file to be read here.
HEAD_BYTES = 1 << 16

_RECORD = 13  # uchar count, three 4-byte indices


class _Source:
    """The bytes of a file after its first read ``head``, handed out in order."""

    def __init__(self, fh, head: bytes, start: int):
        self.fh, self.head, self.pos = fh, memoryview(head), start

    def fill(self, out: memoryview) -> bool:
        """Fill ``out`` (bytes) with the next bytes; ``False`` if the file ends first."""
        take = min(len(out), len(self.head) - self.pos)
        if take > 0:
            out[:take] = self.head[self.pos : self.pos + take]
            self.pos += take
        while take < len(out):
            got = self.fh.readinto(out[take:])
            if not got:
                return False
            take += got
        return True


def _plain(elements, byteorder):
    """``(vertex type, signed indices)`` when the header is that of a plain file, else None."""
    from .ply import _FACE_LISTS

    if byteorder != "<" or [e.name for e in elements] != ["vertex", "face"]:
        return None
    vertex, face = elements
    if [p.name for p in vertex.props] != ["x", "y", "z"]:
        return None
    types = {(p.type, p.count_type) for p in vertex.props}
    if types not in ({("f8", None)}, {("f4", None)}):
        return None
    if len(face.props) != 1:
        return None
    (p,) = face.props
    if p.name not in _FACE_LISTS or p.count_type not in ("u1", "i1") or p.type not in ("i4", "u4"):
        return None
    return types.pop()[0], p.type == "i4"


def read(path, fh, size: int) -> RawMesh | None:
    """The checked arrays of a plain binary PLY (see the module notes), or ``None`` when the
    file is not plain, is small, or fails a check: the caller then reads it with
    :func:`meshsmooth.io.ply.read`.

    Parameters
    ----------
    path : str
        What error messages call the file.
    fh : binary file object
        Positioned at the start of the file; read with ``read`` and ``readinto``.
    size : int
        Bytes in the file.

    Returns
    -------
    RawMesh or None
        With ``checked=True``: ``V`` (n, 3) float64 and ``F`` (m, 3) int64, in file order.
    """
    from ..kernels.bounds import box
    from ..kernels.records import triangle_faces
    from .ply import _parse_header

    head = fh.read(min(size, HEAD_BYTES))
    end = head.find(b"end_header")
    newline = head.find(b"\n", end) if end >= 0 else -1
    if head.startswith(BOM) or newline < 0:
        return None
    body = newline + 1
    byteorder, elements, _, _ = _parse_header(path, head[:body])
    kind = _plain(elements, byteorder)
    if kind is None:
        return None
    code, signed = kind
    n, m = elements[0].count, elements[1].count
    itemsize = np.dtype(code).itemsize
    if m < KERNELS_FROM or n == 0 or body + 3 * itemsize * n + _RECORD * m > size:
        return None  # small files, empty or truncated ones: the general reader
    source = _Source(fh, head, body)
    V = np.empty((n, 3), dtype=code)
    if not source.fill(memoryview(V).cast("B")):
        return None
    if code != "f8":
        V = V.astype(np.float64)
    if not box(V).finite:  # one parallel pass
        return None
    records = np.empty((m, _RECORD), dtype=np.uint8)
    if not source.fill(memoryview(records).cast("B")):
        return None
    F = np.empty((m, 3), dtype=np.int64)
    if triangle_faces(records, n, F, signed=signed) >= 0:
        return None
    return RawMesh(V, F, checked=True)
