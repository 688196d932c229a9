"""Binary PLY files of plain triangle meshes, read straight into their final arrays.

A plain file is what meshsmooth, trimesh, MeshLab and most tools write for a bare mesh: binary
little endian, a ``vertex`` element of ``x y z`` only (all ``double`` or all ``float``), then a
``face`` element of one ``list uchar int`` ``vertex_indices`` (``char`` counts and ``uint``
indices too) and nothing else.
The file is mapped into memory, its pages populated by the one call that maps it
(``MAP_POPULATE``: no fault per page, no copy into a buffer of ours); its vertices are one
block of it, copied once into the (n, 3) float64 array the mesh keeps (``float`` ones
converted on the way); its face records (13 bytes a face) are decoded and checked where
they lie in one parallel pass (:func:`meshsmooth.kernels.records.triangle_faces`: counts of
3, indices in range, distinct corners) into the (m, 3) int64 array the mesh keeps. With the
finite coordinates checked too, the mesh takes both arrays without another check or copy.
At 556k vertices this took 6.2–10.8 ms against 8.8–15.3 ms reading both blocks with
``readinto`` into new arrays (in-process, 15 interleaved runs each). A file object without a
descriptor (or where mapping fails) is read with ``readinto`` instead. A mapped file that
another process truncates while it is read ends the process (``SIGBUS``), where a read would
come up short: the price of the mapping, as for every reader that maps files; meshsmooth's
own writers replace a file by renaming a new one over it, which leaves a mapped file whole.

Anything else, and any problem a check finds (a polygon, an index out of range, a repeated
corner, a non-finite coordinate, a file shorter than its header says), hands the file to the
general reader :func:`meshsmooth.io.ply.read`, which reads it as before and names the problem:
both roads give the same mesh, and errors have one source.
"""

from __future__ import annotations

import contextlib
import io
import mmap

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


@contextlib.contextmanager
def _mapped(fh):
    """The whole file as a read-only buffer, mapped with its pages populated; None where
    ``fh`` has no descriptor or the file cannot be mapped (the views taken from it must be
    dropped before the context ends)."""
    try:
        flags = mmap.MAP_SHARED | getattr(mmap, "MAP_POPULATE", 0)
        mapped = mmap.mmap(fh.fileno(), 0, flags=flags, prot=mmap.PROT_READ)
    except (OSError, ValueError, TypeError, AttributeError, io.UnsupportedOperation):
        yield None  # TypeError: a platform whose mmap takes no flags
        return
    try:
        yield mapped
    finally:
        try:
            mapped.close()
        except BufferError:  # a view kept alive by an exception's traceback: closed with it
            pass


def _blocks(mapped, fh, head: bytes, body: int, code: str, n: int, m: int):
    """``V`` (n, 3) as a new float64 array and the (m, 13) face records: views of
    ``mapped`` where the file is mapped, else read with ``readinto``; None where the file
    ends first."""
    if mapped is not None:
        try:
            V = np.frombuffer(mapped, dtype=code, count=3 * n, offset=body)
            records = np.frombuffer(mapped, dtype=np.uint8, count=_RECORD * m,
                                    offset=body + V.nbytes)
        except ValueError:  # shorter than it was at the size check
            return None
        return V.reshape(n, 3).astype(np.float64), records.reshape(m, _RECORD)
    source = _Source(fh, head, body)
    V = np.empty((n, 3), dtype=code)
    if not source.fill(memoryview(V).cast("B")):
        return None
    records = np.empty((m, _RECORD), dtype=np.uint8)
    if not source.fill(memoryview(records).cast("B")):
        return None
    records.flags.writeable = False  # as the mapping's: one compiled decoder for both
    return V.astype(np.float64, copy=False), records


def _checked(blocks, n: int, signed: bool):
    """``(V, F)`` from :func:`_blocks`, or None where a check fails."""
    from ..kernels.bounds import box
    from ..kernels.records import triangle_faces

    if blocks is None:
        return None
    V, records = blocks
    if not box(V).finite:  # one parallel pass
        return None
    F = np.empty((len(records), 3), dtype=np.int64)
    if triangle_faces(records, n, F, signed=signed) >= 0:
        return None
    return V, F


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
        Positioned at the start of the file; its header read with ``read``, the rest mapped
        through its descriptor (or, without one, read with ``readinto``).
    size : int
        Bytes in the file.

    Returns
    -------
    RawMesh or None
        With ``checked=True``: ``V`` (n, 3) float64 and ``F`` (m, 3) int64, in file order.
    """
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
    with _mapped(fh) as mapped:  # the views of the mapping die with the call
        arrays = _checked(_blocks(mapped, fh, head, body, code, n, m), n, signed)
    return None if arrays is None else RawMesh(*arrays, checked=True)
