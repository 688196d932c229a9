"""STL (stereolithography), ASCII and binary.

STL stores a *triangle soup*: every facet lists its own three corner positions and nothing says
which corners are the same vertex. Loading therefore **merges corners whose coordinates are
exactly equal** (bit for bit, ``-0.0`` equal to ``0.0``) into one vertex, numbered in order of
first appearance, and says so with a :class:`~meshsmooth.errors.MeshFormatWarning`; no
tolerance is applied, so nearly equal corners stay apart. This is the one format whose vertex
list is not the file's: unreferenced vertices cannot be stored, and a mesh saved as STL and
loaded again has its vertices in order of first use by the faces.

Binary STL stores ``float32`` coordinates: saving float64 coordinates that are not exactly
representable in float32 rounds them, with a warning. ASCII STL is written with ``%.17g`` and
round-trips exactly. Facet normals are written (unit normals of the faces) and ignored on
reading. A binary file is recognised by its size (84 + 50 bytes per triangle) even when its
header starts with ``solid``; an ASCII file may start with a UTF-8 byte-order mark.
"""

from __future__ import annotations

import io

import numpy as np

from ..errors import MeshFormatError
from ..validation import first_non_finite
from ._common import (KERNELS_FROM, WRITE_BLOCK, RawMesh, decode_text, fan_triangulate,
                      polygon_note, record_blocks, strip_bom)
from ._text import COORD, Lines, float_tokens, write_rows

__all__ = ["read", "write", "merge_equal_points", "group_sorted", "binary_records"]

_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
_HEADER = b"binary STL written by meshsmooth".ljust(80, b" ")
_ASCII_COMMENTS = (b"endfacet", b"facet", b"outer", b"endsolid", b"solid")  # in this order


def read(path, data: bytes) -> RawMesh:
    """Parse an STL file and merge corners with equal coordinates (see the module notes)."""
    if _is_binary(data):
        corners, counts, corner_lines, facet_lines = _read_binary(path, data), None, None, None
    else:
        corners, counts, corner_lines, facet_lines = _read_ascii(path, strip_bom(data))
    c = first_non_finite(corners)
    if c >= 0:
        facet = (
            int(np.searchsorted(np.cumsum(counts), c, side="right"))
            if counts is not None
            else c // 3
        )
        line = None if corner_lines is None else int(corner_lines[c])
        raise MeshFormatError(
            path, f"facet {facet} has a non-finite coordinate {corners[c].tolist()}", line=line
        )
    V, corner_vertex, first = merge_equal_points(corners)
    raw = RawMesh(
        V,
        np.empty((0, 3), np.int64),
        face_name="facet",
        face_lines=facet_lines,
        vertex_lines=None if corner_lines is None else corner_lines[first],
    )
    if counts is None or (counts == 3).all():
        raw.F = corner_vertex.reshape(-1, 3)
    else:
        tri, raw.tri_face = fan_triangulate(counts, np.arange(len(corners)))
        raw.F = corner_vertex[tri]
        raw.notes.append(polygon_note(int(np.count_nonzero(counts > 3)), len(counts), len(tri)))
    if len(V) < len(corners):
        raw.notes.append(
            f"STL stores separate triangles: merged their {len(corners)} corners into "
            f"{len(V)} vertices with exactly equal coordinates"
        )
    return raw


def merge_equal_points(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge rows of ``P`` that are exactly equal, keeping the order of first appearance.

    One pass of a hash table over the bit patterns of the rows
    (:func:`meshsmooth.kernels.welding.weld_rows`); :func:`group_sorted` is the same grouping
    by a lexicographic sort, used below :data:`~meshsmooth.io._common.KERNELS_FROM` rows.

    Parameters
    ----------
    P : (k, 3) float32 or float64 array
        Finite points.

    Returns
    -------
    V : (n, 3) float64 array
        The distinct points, in order of first appearance.
    inverse : (k,) int64 array
        ``V[inverse] == P``.
    first : (n,) int64 array
        Row of ``P`` where each point of ``V`` first appears.

    Examples
    --------
    >>> import numpy as np
    >>> V, inv, first = merge_equal_points(np.array([[1., 0, 0], [0, 0, 0], [1, 0, 0]]))
    >>> V.tolist(), inv.tolist(), first.tolist()
    ([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [0, 1, 0], [0, 1])
    """
    from ..kernels.welding import weld_rows

    P = np.asarray(P)
    if P.dtype not in (np.float32, np.float64):
        P = P.astype(np.float64)
    P = np.ascontiguousarray(P) + P.dtype.type(0.0)  # -0.0 becomes 0.0
    if len(P) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)
    if len(P) < KERNELS_FROM:
        inverse, first = group_sorted(P)
    else:
        inverse, first = weld_rows(P.view(np.uint32))
    return P[first].astype(np.float64), inverse, first


def group_sorted(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``P`` (k, 3) by a lexicographic sort: the reference of
    :func:`merge_equal_points`.

    Returns
    -------
    inverse : (k,) int64 array
        Group of each row, groups numbered in order of first appearance.
    first : (n,) int64 array
        First row of each group, increasing.
    """
    P = np.asarray(P, dtype=np.float64) + 0.0
    order = np.lexsort(P.T[::-1])
    S = P[order]
    new = np.ones(len(P), dtype=bool)
    new[1:] = (S[1:] != S[:-1]).any(axis=1)
    group = np.cumsum(new) - 1
    inverse = np.empty(len(P), dtype=np.int64)
    inverse[order] = group
    first = np.minimum.reduceat(order, np.flatnonzero(new))
    rank = np.empty(len(first), dtype=np.int64)
    by_first = np.argsort(first, kind="stable")
    rank[by_first] = np.arange(len(first))
    return rank[inverse], first[by_first].astype(np.int64)


# -- binary --------------------------------------------------------------------------------------
def _is_binary(data: bytes) -> bool:
    if len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if 84 + 50 * n == len(data):
            return True
    data = strip_bom(data)
    if not data.lstrip().startswith(b"solid"):
        return True
    head = data[:1024]
    if b"\0" in head:
        return True
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        return exc.start < len(head) - 4  # not just a character cut at the end of the sample
    return False


def _read_binary(path, data: bytes) -> np.ndarray:
    if len(data) < 84:
        raise MeshFormatError(
            path,
            f"not an STL file: {len(data)} bytes is too short for a binary STL and it "
            "does not start with 'solid'",
        )
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    need = 84 + 50 * n
    if len(data) < need:
        raise MeshFormatError(
            path,
            f"binary STL header claims {n} triangles ({need} bytes), but the file has "
            f"{len(data)} bytes (truncated, or not an STL file)",
        )
    if n == 0:
        raise MeshFormatError(path, "binary STL with 0 triangles")
    rec = np.frombuffer(data, dtype=_RECORD, count=n, offset=84)
    return rec["corners"].reshape(-1, 3)  # float32, a strided view of the file


# -- ASCII ---------------------------------------------------------------------------------------
def _read_ascii(path, data: bytes):
    """Corners (k, 3), corners per facet (m,) or None, and the lines (None on the fast path)."""
    decode_text(path, data)
    corners = _ascii_blocks(data)
    if corners is not None:
        return corners, None, None, None
    return _ascii_lines(path, data)


def _ascii_blocks(data: bytes) -> np.ndarray | None:
    """The corners of a plain file, parsed with numpy, or ``None`` (use the line parse).

    ``vertex`` keywords become blanks and each ``endloop`` a marker row ``nan 0 0``, the other
    keywords start comments for :func:`numpy.loadtxt`;
    the result must then be exactly (three finite corners, one marker) per facet.
    """
    m = data.count(b"endfacet")
    if m == 0 or data.count(b"endloop") != m or data.count(b"vertex") != 3 * m:
        return None
    text = data.replace(b"vertex", b"      ").replace(b"endloop", b"nan 0 0")
    for word in _ASCII_COMMENTS:  # one comment string keeps numpy.loadtxt on its C path
        text = text.replace(word, b"#")
    try:
        P = np.loadtxt(io.BytesIO(text), comments="#", ndmin=2)
    except ValueError:
        return None
    if P.shape != (4 * m, 3):
        return None
    P = P.reshape(m, 4, 3)
    marker, c = P[:, 3], P[:, :3]
    if not (np.isnan(marker[:, 0]).all() and (marker[:, 1:] == 0).all() and np.isfinite(c).all()):
        return None
    same = [(c[:, a] == c[:, b]).all(axis=1) for a, b in ((0, 1), (1, 2), (2, 0))]
    if (same[0] | same[1] | same[2]).any():
        return None  # a facet with two equal corners: the line parse names its line
    return c.reshape(-1, 3)


_EXPECTED = {  # keywords allowed in each state of the ASCII parse
    "outside": ("solid",),
    "solid": ("facet", "endsolid"),
    "facet": ("outer", "endfacet"),
    "loop": ("vertex", "endloop"),
}


def _ascii_lines(path, data: bytes):
    lines = Lines(data)
    corners, corner_lines, counts, facet_lines = [], [], [], []
    state = "outside"  # outside -> solid -> facet -> loop -> facet -> solid -> outside
    for i in range(len(lines)):
        words = lines.tokens(i)
        if not words:
            continue
        line = lines.number(i)
        key = words[0]
        expected = _EXPECTED[state]
        if key not in expected:
            raise MeshFormatError(
                path,
                f"expected {' or '.join(repr(e) for e in expected)}, found {key[:40]!r}",
                line=line,
            )
        if key == "solid":
            state = "solid"
        elif key == "endsolid":
            state = "outside"
        elif key == "facet":
            state = "facet"
            facet_lines.append(line)
            counts.append(0)
        elif key == "outer":
            if counts[-1]:
                raise MeshFormatError(path, "a facet with two loops", line=line)
            state = "loop"
        elif key == "vertex":
            if len(words) != 4:
                raise MeshFormatError(
                    path, f"vertex needs 3 coordinates, found {len(words) - 1}", line=line
                )
            corners.append(float_tokens(path, words[1:], line))
            corner_lines.append(line)
            counts[-1] += 1
        elif key == "endloop":
            if counts[-1] < 3:
                raise MeshFormatError(
                    path,
                    f"facet {len(counts) - 1} has {counts[-1]} corners (at least 3 needed)",
                    line=line,
                )
            state = "facet"
        elif key == "endfacet":
            if counts[-1] == 0:
                raise MeshFormatError(path, f"facet {len(counts) - 1} has no loop", line=line)
            state = "solid"
    if state != "outside" and not (state == "solid" and counts):
        raise MeshFormatError(path, "the file ends inside a solid (truncated?)")
    if not counts:
        raise MeshFormatError(path, "no facets: an empty solid")
    return (
        np.array(corners, dtype=np.float64),
        np.array(counts, dtype=np.int64),
        np.array(corner_lines),
        np.array(facet_lines),
    )


# -- writing -------------------------------------------------------------------------------------
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def problems(V: np.ndarray, F: np.ndarray, *, binary: bool = True) -> str | None:
    """Why ``V`` cannot be written, or ``None``: binary STL cannot hold values beyond float32."""
    if binary and np.abs(V).max() > _FLOAT32_MAX:
        return "coordinates exceed the float32 range of binary STL (use binary=False)"
    return None


def _unit_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit face normals (m, 3) that stay finite for any finite coordinates (zero when
    degenerate), as a transposed view of a (3, m) array (not C-contiguous).

    Computed on the coordinates of all faces at a time, (3, m) arrays: numpy's reductions
    along rows of three and its fancy indexing of rows are several times slower than the
    arithmetic itself.
    """
    Vt = np.ascontiguousarray(V.T)
    p0, p1, p2 = (Vt.take(F[:, c], axis=1) for c in range(3))
    with np.errstate(over="ignore", invalid="ignore"):
        e1, e2 = p1 - p0, p2 - p0
        scale = np.maximum(np.abs(e1).max(axis=0), np.abs(e2).max(axis=0))
        scale[~(np.isfinite(scale) & (scale > 0))] = 1.0
        (u0, u1, u2), (v0, v1, v2) = e1 / scale, e2 / scale
        c = np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])  # np.cross's
        length = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        c /= np.where(length > 0, length, 1.0)
    c[:, ~np.isfinite(c).all(axis=0)] = 0.0
    return c.T


def binary_records(V: np.ndarray, V32: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The facet records of a binary STL built with numpy, their bytes written column by
    column (little-endian float32 normals and corners, a zero attribute; no unaligned
    structured fields): the reference of :func:`meshsmooth.kernels.records.stl_records`,
    and the writer of small files."""
    rec = np.zeros(len(F), dtype=_RECORD)
    raw = rec.view(np.uint8).reshape(len(F), _RECORD.itemsize)
    raw[:, :12] = np.ascontiguousarray(_unit_normals(V, F), dtype="<f4").view(np.uint8)
    corners = V32.astype("<f4", copy=False).take(F.ravel(), axis=0)
    raw[:, 12:48] = corners.reshape(len(F), 9).view(np.uint8)
    return rec


def write(fh, V: np.ndarray, F: np.ndarray, *, binary: bool = True,
          used: np.ndarray | None = None) -> list[str]:
    """Write the faces as a binary (float32) or ASCII (``%.17g``) STL; returns warnings.

    A binary file's records (:func:`meshsmooth.kernels.records.stl_records`, built and written
    in blocks of :data:`~meshsmooth.io._common.WRITE_BLOCK` facets): the unit face normals
    (:func:`meshsmooth.kernels.facets.unit_normal`) and the corners, rounded to float32, from
    one read of each face's vertices; the rounding is measured first over the vertices that
    faces use (:func:`meshsmooth.kernels.records.float32_rounding`); ``used``, the (n,) mask
    of those vertices where the caller knows it (a mesh's
    :attr:`~meshsmooth.topology.Topology.referenced_vertices`), spares finding them again.
    """
    notes = []
    large = len(F) >= KERNELS_FROM
    if large:
        from ..kernels.incidence import referenced_vertices
        from ..kernels.records import float32_rounding, stl_records

        used = referenced_vertices(F, len(V)) if used is None else used
    elif used is None:
        used = np.zeros(len(V), dtype=bool)
        used[F.ravel()] = True
    unused = len(V) - int(np.count_nonzero(used))
    if unused:
        notes.append(f"STL cannot store unreferenced vertices: {unused} not written")
    if binary:
        if large:
            moved = float32_rounding(V, used)
        else:
            V32 = V.astype(np.float32)
            moved = float(np.abs(V32[used] - V[used]).max(initial=0.0))
        if moved > 0:
            notes.append(
                f"binary STL stores float32: coordinates rounded by up to {moved:.3g} "
                "(use binary=False for an exact ASCII STL)"
            )
        fh.write(_HEADER + np.uint32(len(F)).astype("<u4").tobytes())
        if large:
            buffer = np.empty(50 * min(len(F), WRITE_BLOCK), dtype=np.uint8)
            for block in record_blocks(len(F)):
                fh.write(stl_records(V, F[block], out=buffer))
        else:
            fh.write(binary_records(V, V32, F))
        return notes
    fh.write(b"solid meshsmooth\n")
    if large:
        from ..kernels.facets import unit_face_normals

        normals = unit_face_normals(V, F)
    else:
        normals = _unit_normals(V, F)
    rows = np.concatenate([normals, V[F].reshape(len(F), 9)], axis=1)
    vertex = f"      vertex {COORD} {COORD} {COORD}\n"
    write_rows(
        fh,
        f"  facet normal %.9g %.9g %.9g\n    outer loop\n{vertex * 3}    endloop\n  endfacet\n",
        rows,
    )
    fh.write(b"endsolid meshsmooth\n")
    return notes
