"""Pieces shared by the format modules.

* :func:`open_file` and :func:`read_file`: a file opened, or its bytes, with one-line errors
  for a missing, unreadable or empty file, a directory or a special file (FIFO, device,
  socket), checked before reading;
* :func:`strip_bom` and :func:`decode_text`: text with a leading UTF-8 byte-order mark, and
  comments in another encoding;
* :class:`RawMesh` and :func:`to_mesh`: what a reader found, checked against the file so that
  an error names the element and, for text formats, the line;
* :func:`fan_triangulate`: polygons with more than three sides split into triangle fans;
* :func:`atomic_write`: a file written to a temporary name in the same folder and moved into
  place with :func:`os.replace`, so that a reader never sees half a file.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..atomic import atomic_path
from ..attributes import Attributes
from ..errors import MeshFormatError, MeshValidationError
from ..kernels import KERNELS_FROM  # the readers' and writers' threshold, re-exported
from ..mesh import Mesh, first_invalid_face, first_non_finite

#: Faces per block of records the binary writers build and write at a time: a block's buffer
#: stays in the caches and its memory is reused by the next one, where one buffer the size of
#: the file would be written once and touched for the first time (fresh pages) on every save.
WRITE_BLOCK = 1 << 15


def record_blocks(n: int):
    """``slice`` objects covering ``range(n)`` in blocks of :data:`WRITE_BLOCK` items."""
    return (slice(start, min(n, start + WRITE_BLOCK)) for start in range(0, n, WRITE_BLOCK))

__all__ = ["open_file", "read_file", "read_all", "strip_bom", "decode_text", "RawMesh", "to_mesh", "fan_triangulate", "atomic_write",
           "KERNELS_FROM", "WRITE_BLOCK", "record_blocks"]


BOM = b"\xef\xbb\xbf"  # UTF-8 byte-order mark


def read_file(path) -> bytes:
    """All bytes of ``path``, after checking that it is a regular file (:func:`open_file`).

    Raises
    ------
    MeshFormatError
        As :func:`open_file`.
    """
    with open_file(path) as (fh, size):
        return read_all(fh, size)


def read_all(fh, size: int) -> bytes:
    """The next ``size`` bytes of ``fh`` (fewer if it ends first)."""
    chunks = []
    while size > 0:
        chunk = fh.read(size)
        if not chunk:
            break
        chunks.append(chunk)
        size -= len(chunk)
    return b"".join(chunks)


@contextlib.contextmanager
def open_file(path):
    """Open ``path`` for reading, after checking that it is a regular file that is not empty;
    yields ``(file, size)``.

    The file is opened without blocking and its type and size are taken from the open
    descriptor, so a FIFO (which would wait for a writer), a device such as ``/dev/zero``
    (endless) or a socket is refused before a byte is read; a reader reads up to the size
    the file had when it was opened. An :class:`OSError` while reading becomes the
    one-line error below.

    Raises
    ------
    MeshFormatError
        If the file does not exist, is a directory or a special file, cannot be read
        (permissions are tested by opening the file, so this also holds for a privileged
        user), or is empty.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise MeshFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise MeshFormatError(path, "is a directory, not a mesh file") from None
    except PermissionError:
        raise MeshFormatError(path, "permission denied: the file cannot be read") from None
    except OSError as exc:
        raise MeshFormatError(path, f"cannot be read: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        kind = _special_kind(info.st_mode)
        if kind == "a directory":
            raise MeshFormatError(path, "is a directory, not a mesh file")
        if kind:
            raise MeshFormatError(path, f"is {kind}, not a regular mesh file")
        if info.st_size == 0:
            raise MeshFormatError(path, "empty file (0 bytes)")
        with os.fdopen(fd, "rb", buffering=0, closefd=False) as fh:
            yield fh, info.st_size
    except OSError as exc:
        raise MeshFormatError(path, f"cannot be read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def _special_kind(mode: int) -> str | None:
    """What a file of ``mode`` is when it is not a regular file, else ``None``."""
    for test, kind in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return None if stat.S_ISREG(mode) else "not a regular file"


def strip_bom(data: bytes) -> bytes:
    """``data`` without a leading UTF-8 byte-order mark.

    The mark is not part of the text (RFC 3629, Sec. 6); text editors on Windows write it.
    It holds no line break, so line numbers are those of the file.
    """
    return data[len(BOM) :] if data.startswith(BOM) else data


def decode_text(path, data: bytes, *, first_line: int = 1, comment: bytes | None = None) -> str:
    """``data`` decoded as UTF-8 (a leading byte-order mark dropped).

    Parameters
    ----------
    comment : bytes, optional
        The format's comment marker. Bytes that are not UTF-8 are then accepted after the
        marker on their line (comments written in Latin-1 or another legacy encoding; they
        decode to lone surrogates, ``errors="surrogateescape"``), never before it, where
        they would be data.

    Raises
    ------
    MeshFormatError
        Naming the line of the first byte that is not valid UTF-8 (outside a comment);
        ``first_line`` is the number of the line ``data`` starts on.
    """
    data = strip_bom(data)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        start = exc.start
    pos = 0
    while True:
        bad = pos + start
        line_start = data.rfind(b"\n", 0, bad) + 1
        if comment is None or data.find(comment, line_start, bad) < 0:
            line = first_line + data.count(b"\n", 0, bad)
            raise MeshFormatError(
                path, f"not a text mesh file: byte 0x{data[bad]:02x} is not valid UTF-8",
                line=line,
            )
        newline = data.find(b"\n", bad)
        if newline < 0:
            break
        pos = newline + 1
        try:
            data[pos:].decode("utf-8")
            break
        except UnicodeDecodeError as exc:
            start = exc.start
    return data.decode("utf-8", errors="surrogateescape")


@dataclass
class RawMesh:
    """Arrays as a reader found them, before they are checked.

    Attributes
    ----------
    V : (n, 3) float64 array
    F : (t, 3) int64 array
        0-based vertex indices of the triangles, not yet range-checked.
    vertex_lines : (n,) int array, optional
        Line of the file each vertex was read from (text formats).
    face_lines : (m,) int array, optional
        Line of each face of the file (text formats).
    tri_face : (t,) int array, optional
        Face of the file each triangle comes from; ``None`` when triangles are the faces.
    index_base : int
        How the file numbers vertices and faces (1 for OBJ, else 0); used in messages.
    face_name : str
        What the format calls a face ("face", "facet").
    notes : list of str
        Things the reader did that the caller should hear of as warnings.
    attributes : Attributes, optional
        Colours, texture coordinates, materials the file holds (per triangle where per face).
    checked : bool
        Whether the reader has already made every check of :func:`to_mesh` (finite
        coordinates, indices in range, three distinct corners) on ``V`` and ``F``, which are
        then its own (n, 3) float64 and (t, 3) int64 arrays, taken without a copy.
    """

    V: np.ndarray
    F: np.ndarray
    vertex_lines: np.ndarray | None = None
    face_lines: np.ndarray | None = None
    tri_face: np.ndarray | None = None
    index_base: int = 0
    face_name: str = "face"
    notes: list[str] = field(default_factory=list)
    attributes: Attributes | None = None
    checked: bool = False

    def vertex_line(self, i: int) -> int | None:
        return None if self.vertex_lines is None else int(self.vertex_lines[i])

    def source_face(self, t: int) -> int:
        return t if self.tri_face is None else int(self.tri_face[t])

    def face_line(self, t: int) -> int | None:
        return None if self.face_lines is None else int(self.face_lines[self.source_face(t)])


def to_mesh(path, raw: RawMesh) -> Mesh:
    """Check what a reader found and build the :class:`~meshsmooth.mesh.Mesh`.

    Raises
    ------
    MeshFormatError
        For no vertices, no faces, a non-finite coordinate, a vertex index that is negative
        or beyond the vertex count, or a face that uses a vertex twice; the message names the
        vertex or face (numbered as the file numbers them) and its line for text formats.
    """
    V, F, base = raw.V, raw.F, raw.index_base
    if len(V) == 0:
        raise MeshFormatError(path, "no vertices: not a mesh file")
    if len(F) == 0:
        raise MeshFormatError(path, f"{len(V)} vertices but no faces (a point cloud?)")
    if raw.checked:  # the reader's one pass did every check below
        return Mesh._from_checked(V, F, attributes=raw.attributes)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise MeshFormatError(path, f"vertices {V.shape} and faces {F.shape} are not (n, 3)")
    i = first_non_finite(V)
    if i >= 0:
        coords = " ".join(repr(float(x)) for x in V[i])
        raise MeshFormatError(
            path,
            f"vertex {i + base} has a non-finite coordinate ({coords})",
            line=raw.vertex_line(i),
        )
    n = len(V)
    t, repeat = first_invalid_face(F, n)
    if t >= 0:
        bad = (F[t] < 0) | (F[t] >= n)
        index = int(F[t][bad][0])
        face = f"{raw.face_name} {raw.source_face(t) + base}"
        if index < 0:
            what = f"{face} has a negative vertex index {index + base}"
        else:
            what = f"{face} refers to vertex {index + base}, but the file has {n} vertices"
        raise MeshFormatError(path, what, line=raw.face_line(t))
    t = repeat
    if t >= 0:
        corners = " ".join(str(int(v) + base) for v in F[t])
        raise MeshFormatError(
            path,
            f"{raw.face_name} {raw.source_face(t) + base} uses a vertex twice ({corners})",
            line=raw.face_line(t),
        )
    if raw.attributes:
        try:
            raw.attributes.check(len(V), len(F))
        except MeshValidationError as exc:  # pragma: no cover - readers build them to fit
            raise MeshFormatError(path, str(exc)) from None
    # validated once, here: the arrays are the reader's own, so the mesh takes them uncopied
    return Mesh._from_checked(V, F, attributes=raw.attributes)


def fan_triangulate(counts: np.ndarray, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split polygons into triangle fans around their first corner.

    Parameters
    ----------
    counts : (m,) int array
        Number of corners of each polygon, at least 3.
    flat : (sum(counts),) int array
        The corners of all polygons, one after the other.

    Returns
    -------
    triangles : (t, 3) int64 array
        ``t = sum(counts - 2)``; polygon ``(a, b, c, d)`` gives ``(a, b, c), (a, c, d)``.
    tri_face : (t,) int64 array
        Polygon of each triangle.

    Examples
    --------
    >>> import numpy as np
    >>> tri, src = fan_triangulate(np.array([3, 4]), np.array([0, 1, 2, 3, 4, 5, 6]))
    >>> tri.tolist(), src.tolist()
    ([[0, 1, 2], [3, 4, 5], [3, 5, 6]], [0, 1, 1])
    """
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat, dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = counts - 2
    tri_face = np.repeat(np.arange(len(counts), dtype=np.int64), n_tri)
    tri_start = np.concatenate([[0], np.cumsum(n_tri)[:-1]])
    k = np.arange(len(tri_face), dtype=np.int64) - tri_start[tri_face] + 1
    base = first[tri_face]
    tri = np.stack([flat[base], flat[base + k], flat[base + k + 1]], axis=1)
    return tri, tri_face


def polygon_note(n_polygons: int, n_faces: int, n_triangles: int) -> str:
    """The warning text for fan-triangulated polygons."""
    return (
        f"triangulated {n_polygons} faces with more than 3 sides (fan from the first corner): "
        f"{n_faces} faces became {n_triangles} triangles"
    )


def atomic_write(path, write: Callable[[BinaryIO], None]) -> None:
    """Write a file atomically: ``write(fh)`` fills a temporary file beside ``path``, which
    then replaces ``path`` in one step (:func:`meshsmooth.atomic.atomic_path`).

    Raises
    ------
    MeshFormatError
        When ``path`` is a directory, its folder does not exist or is not a folder, or the
        folder cannot be written to. No partial file is left behind on any error; those of
        killed writes are removed (:func:`meshsmooth.atomic.remove_stale_temporaries`).
    """
    path = Path(path)
    folder = path.parent
    if os.path.isdir(path):
        raise MeshFormatError(path, "cannot write: is a directory")
    try:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            write(fh)
    except FileNotFoundError as exc:
        if os.path.isdir(folder):
            raise MeshFormatError(path, f"cannot write: {exc.strerror or exc}") from None
        raise MeshFormatError(
            path, f"cannot write: folder {str(folder)!r} does not exist"
        ) from None
    except NotADirectoryError:
        raise MeshFormatError(path, f"cannot write: {str(folder)!r} is not a folder") from None
    except PermissionError:
        raise MeshFormatError(path, "cannot write: permission denied") from None
    except OSError as exc:
        raise MeshFormatError(path, f"cannot write: {exc.strerror or exc}") from None
