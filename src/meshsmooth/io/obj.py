"""Wavefront OBJ: ``v x y z`` vertex lines and ``f`` face lines.

Reading keeps every ``v`` line as a vertex, in file order, referenced or not. Face corners may
be written ``v``, ``v/vt``, ``v/vt/vn`` or ``v//vn``; only the position index is used. Indices
count from 1; negative indices are relative to the vertices defined so far (``-1`` is the
last one), as the OBJ specification allows. Faces with more than three corners are split
into triangle fans (with a warning). Texture coordinates (``vt`` with ``f v/vt`` corners) are
kept as a table and per-corner indices, ``mtllib``, ``usemtl``, ``g``, ``o`` and ``s`` records
are kept verbatim with their place among the faces, and ``vn`` normals are noted and
recomputed from the positions on writing (:mod:`meshsmooth.attributes`). Vertex colours
written after the coordinates (``v x y z r g b``, MeshLab's convention, floats in [0, 1];
``r g b a`` too) become the vertex attributes ``red``, ``green``, ``blue`` (``alpha``) and are
written back the same way (PLY ``uchar`` colours divided by 255); when only some vertices
have them they are ignored with a note. Lines, points and free-form geometry are ignored.

A file whose lines are all simple (no line continuations, no leading white space before
``v``/``f``) and that holds no attributes but vertex colours (only ``v`` and ``f`` lines and
comments) is parsed
block-wise with numpy; any other file, and any file with an error, is
parsed line by line, which names the offending line.

The text is UTF-8; a leading byte-order mark is skipped, and comments (after ``#``) may hold
bytes of another encoding (Latin-1 comments are common), which are ignored like the rest of
the comment. Such bytes anywhere else are an error naming the line.
"""

from __future__ import annotations

import io

import numpy as np

from ..attributes import Attributes, vertex_normals
from ..errors import MeshFormatError
from ._common import KERNELS_FROM, RawMesh, decode_text, fan_triangulate, polygon_note, strip_bom
from ._text import COORD, Lines, float_tokens, write_rows

__all__ = ["read", "write"]

_SPACE, _TAB, _SLASH = 32, 9, 47
_CHUNK = 1 << 18  # bytes per numpy pass over face text (kept cache-sized)
_INDEX_LIMIT = 2**62
_STATEMENTS = ("mtllib", "usemtl", "g", "o", "s")
_RECORD_BYTES = np.frombuffer(b"gosum", dtype=np.uint8)  # first letters of _STATEMENTS
_COLOUR_NAMES = ("red", "green", "blue", "alpha")


def read(path, data: bytes) -> RawMesh:
    """Parse the bytes of an OBJ file (see the module notes)."""
    data = strip_bom(data)
    decode_text(path, data, comment=b"#")  # names the line of a byte that is not UTF-8
    raw = _read_blocks(data)
    return raw if raw is not None else _read_lines(path, data)


# -- fast path: whole blocks with numpy ----------------------------------------------------------
def _read_blocks(data: bytes) -> RawMesh | None:
    """Parse with numpy, or return ``None`` when the file needs the line-by-line parse."""
    if data.find(b"\\") >= 0 and (b"\\\n" in data or b"\\\r\n" in data):
        return None  # (one byte is found far faster than two)
    lines = Lines(data)
    first = lines.first_bytes()
    indented = np.flatnonzero((first == _SPACE) | (first == _TAB))
    if any(lines.text(i).lstrip()[:2].rstrip() in ("v", "f", "vt", "vn") for i in indented):
        return None
    d = np.frombuffer(data, dtype=np.uint8)
    second = np.full(len(lines), 10, dtype=np.uint8)
    long_enough = lines.starts + 1 < lines.ends
    second[long_enough] = d[lines.starts[long_enough] + 1]
    gap = (second == _SPACE) | (second == _TAB)
    keyword = (first == ord("v")) | (first == ord("f"))
    if (keyword & ((second == 10) | (second == 13) | (second == ord("#")))).any():
        return None  # a bare "v" or "f": let the careful parse report it
    textured = (first == ord("v")) & ((second == ord("t")) | (second == ord("n")))
    if textured.any() or np.isin(first, _RECORD_BYTES).any():
        return None  # attributes: the line-by-line parse keeps them
    is_v = (first == ord("v")) & gap
    is_f = (first == ord("f")) & gap
    if not is_v.any() or not is_f.any():
        return None
    blanked = bytearray(data)
    np.frombuffer(blanked, dtype=np.uint8)[lines.starts[is_v | is_f]] = _SPACE  # no keywords
    text = memoryview(blanked)  # joined without a copy of the whole
    v_lines, f_lines = np.flatnonzero(is_v), np.flatnonzero(is_f)

    V = _loadtxt(_join_lines(text, lines, is_v), np.float64)
    if V is None or len(V) != len(v_lines) or V.shape[1] < 3:
        return None
    colours = vertex_colours(V[:, 3:]) if V.shape[1] in (6, 7) else None
    face_text = _join_lines(text, lines, is_f)
    if b"/" in face_text:
        face_text = _drop_after_slash(face_text)
        if face_text is None:
            return None
    P = _integer_rows(face_text, len(f_lines))
    if P is None or len(P) != len(f_lines) or P.shape[1] < 3 or (P == 0).any():
        return None
    if (P < 0).any():
        defined = np.searchsorted(v_lines, f_lines)  # vertices defined before each face line
        P = np.where(P < 0, defined[:, None] + P, P - 1)
        if (P < 0).any():
            return None
    else:
        P = P - 1
    raw = RawMesh(
        np.ascontiguousarray(V[:, :3]),
        P,
        vertex_lines=v_lines + 1,
        face_lines=f_lines + 1,
        index_base=1,
    )
    if colours is not None:
        raw.attributes = Attributes(vertex=colours)
    if P.shape[1] > 3:
        raw.F, raw.tri_face = fan_triangulate(np.full(len(P), P.shape[1]), P.ravel())
        raw.notes.append(polygon_note(len(P), len(P), len(raw.F)))
    return raw


def _loadtxt(block: bytes, dtype):
    try:
        return np.loadtxt(io.BytesIO(block), dtype=dtype, comments="#", ndmin=2)
    except (ValueError, OverflowError):
        return None


def _integer_rows(block: bytes, rows: int):
    """The ``rows`` rows of integers of ``block`` (``np.loadtxt``'s values; a compiled pass
    for many rows), or ``None``."""
    if rows < KERNELS_FROM:
        return _loadtxt(block, np.int64)
    from ..kernels.decimal_rows import parse_rows

    return parse_rows(block, rows)


def _join_lines(text, lines: Lines, mask: np.ndarray) -> bytes:
    """The lines selected by ``mask``, joined run by run."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return b"\n".join(
        text[lines.starts[b] : lines.ends[e - 1]]
        for b, e in zip(edges[0::2], edges[1::2], strict=True)
    )


def _drop_after_slash(block: bytes) -> bytes | None:
    """Blank out ``/vt/vn`` after each corner index; ``None`` if a word starts with ``/``."""
    arr = np.frombuffer(bytearray(block), dtype=np.uint8)
    start = 0
    while start < len(arr):
        stop = block.find(b"\n", min(start + _CHUNK, len(arr)))
        stop = len(arr) if stop < 0 else stop + 1
        seg = arr[start:stop]
        word = seg > _SPACE
        tail = seg == _SLASH
        if tail[0] or (tail[1:] & ~word[:-1]).any():
            return None
        while True:  # grow each tail by one byte per pass, up to the end of its word
            grown = tail[:-1] & word[1:] & ~tail[1:]
            if not grown.any():
                break
            tail[1:] |= grown
        seg[tail] = _SPACE
        start = stop
    return arr.tobytes()


# -- careful path: line by line ----------------------------------------------------------------
def _read_lines(path, data: bytes) -> RawMesh:
    text = decode_text(path, data, comment=b"#")
    V, v_lines, VT, n_normals, colours = [], [], [], 0, []
    counts, flat, flat_vt, f_lines, statements, notes = [], [], [], [], [], []
    physical = text.split("\n")
    lineno = 0
    while lineno < len(physical):
        start = lineno + 1
        line = physical[lineno].rstrip("\r")
        lineno += 1
        while line.endswith("\\") and "#" not in line and lineno < len(physical):
            # a line continuation (a backslash that ends a comment is part of the comment)
            line = line[:-1] + " " + physical[lineno].rstrip("\r")
            lineno += 1
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        if parts[0] == "v":
            if len(parts) < 4:
                raise MeshFormatError(
                    path, f"vertex needs 3 coordinates, found {len(parts) - 1}", line=start
                )
            V.append(float_tokens(path, parts[1:4], start))
            v_lines.append(start)
            if len(parts) in (7, 8):  # x y z r g b [a]
                colours.append((len(V) - 1, float_tokens(path, parts[4:], start)))
        elif parts[0] == "vt":
            VT.append(float_tokens(path, parts[1:4], start))
        elif parts[0] == "vn":
            n_normals += 1
        elif parts[0] in _STATEMENTS:
            statements.append((len(counts), line.strip()))
        elif parts[0] == "f":
            corners = parts[1:]
            if len(corners) < 3:
                raise MeshFormatError(
                    path, f"face has {len(corners)} corners (at least 3 needed)", line=start
                )
            for c in corners:
                fields = c.split("/")
                flat.append(_corner_index(path, c, len(V), start))
                has_vt = len(fields) > 1 and fields[1] != ""
                flat_vt.append(
_texture_index(fields[1], len(VT)) if has_vt else -1
                )
            counts.append(len(corners))
            f_lines.append(start)
    raw = RawMesh(
        np.array(V, dtype=np.float64).reshape(-1, 3),
        np.empty((0, 3), dtype=np.int64),
        vertex_lines=np.array(v_lines),
        face_lines=np.array(f_lines),
        index_base=1,
    )
    beyond = np.flatnonzero(np.array(flat_vt, dtype=np.int64) >= len(VT))
    if len(beyond):
        face = int(np.searchsorted(np.cumsum(counts), beyond[0], side="right"))
        notes.append(
            f"line {f_lines[face]}: face {face + 1} has a texture coordinate index that names "
            f"none of the file's {len(VT)} 'vt' lines: texture coordinates ignored"
        )
        flat_vt = [-1] * len(flat_vt)
    if counts:
        counts_a = np.array(counts, dtype=np.int64)
        raw.F, tri_face = fan_triangulate(counts_a, np.array(flat, dtype=np.int64))
        n_poly = int(np.count_nonzero(counts_a > 3))
        if n_poly:
            raw.tri_face = tri_face
            raw.notes.append(polygon_note(n_poly, len(counts_a), len(raw.F)))
        raw.attributes = _attributes(counts_a, tri_face, flat_vt, VT, n_normals, statements,
                                     _line_colours(colours, len(V), notes))
    raw.notes.extend(notes)
    return raw


def _line_colours(colours: list, n: int, notes: list) -> dict:
    """The vertex colours of the line-by-line parse: kept when every vertex has the same
    number of them, else ignored with a note."""
    if not colours:
        return {}
    widths = {len(c) for _, c in colours}
    if len(colours) < n or len(widths) > 1:
        first_without = next((i for i, (j, _) in enumerate(colours) if i != j), len(colours))
        notes.append(
            f"only {len(colours)} of the {n} vertices have colours (vertex {first_without + 1} "
            "has none, or their counts differ): vertex colours ignored"
        )
        return {}
    return vertex_colours(np.array([c for _, c in colours], dtype=np.float64))


def vertex_colours(columns: np.ndarray) -> dict:
    """Vertex attributes of the colour columns after ``x y z`` (MeshLab's ``v x y z r g b``,
    floats in [0, 1], and ``r g b a``): ``red``, ``green``, ``blue`` [, ``alpha``]."""
    names = _COLOUR_NAMES[: columns.shape[1]]
    return {name: np.ascontiguousarray(columns[:, k]) for k, name in enumerate(names)}


def _attributes(counts, tri_face, flat_vt, VT, n_normals, statements, colours) -> Attributes:
    """Texture coordinates, records, normals and vertex colours of an OBJ, per triangle."""
    first_tri = np.concatenate([[0], np.cumsum(counts - 2)])  # triangle of each file face
    placed = tuple((int(first_tri[f]), text) for f, text in statements)
    corner, tables = {}, {}
    vt = np.array(flat_vt, dtype=np.int64)
    if (vt >= 0).any():
        width = max(len(row) for row in VT)
        table = np.zeros((len(VT), width))
        for i, row in enumerate(VT):
            table[i, : len(row)] = row
        corner["texcoord"], _ = fan_triangulate(counts, vt)
        tables["texcoord"] = table
    return Attributes(vertex=colours, corner=corner, tables=tables, statements=placed,
                      normals=n_normals > 0)


def _texture_index(word: str, n_defined: int) -> int:
    """0-based ``vt`` index of a corner's second field; ``len(VT)`` or more when it names no
    texture coordinate defined (then texture coordinates are ignored with a note)."""
    try:
        index = int(word)
    except ValueError:
        return _INDEX_LIMIT
    if index < 0:
        index += n_defined + 1
    return index - 1 if index > 0 else _INDEX_LIMIT


def _corner_index(path, corner: str, n_defined: int, line: int) -> int:
    """0-based vertex index of a face corner ``v``, ``v/vt``, ``v/vt/vn`` or ``v//vn``."""
    head = corner.split("/", 1)[0]
    try:
        index = int(head)
    except ValueError:
        raise MeshFormatError(path, f"cannot read face corner {corner!r}", line=line) from None
    if "_" in head or abs(index) >= _INDEX_LIMIT:
        raise MeshFormatError(
            path, f"face corner {corner[:40]!r} is not a valid vertex index", line=line
        )
    if index == 0:
        raise MeshFormatError(
            path, "vertex index 0 is invalid (OBJ counts vertices from 1)", line=line
        )
    if index > 0:
        return index - 1
    if n_defined + index < 0:
        raise MeshFormatError(
            path,
            f"relative vertex index {index} reaches before the first vertex "
            f"(only {n_defined} defined above this line)",
            line=line,
        )
    return n_defined + index


# -- writing -------------------------------------------------------------------------------------
def write(fh, V: np.ndarray, F: np.ndarray, *, attributes: Attributes | None = None) -> list:
    """Write ``v`` lines with ``%.17g`` coordinates and 1-based ``f`` lines.

    With ``attributes``: the ``vt`` table (shortest round-trip text of each value) and the
    ``f v/vt`` corners, one recomputed ``vn`` per vertex when the input had normals, and the
    ``mtllib``/``usemtl``/``g``/``o``/``s`` records verbatim before the triangle they preceded.
    Returns notes on attributes OBJ cannot hold.
    """
    a = attributes if attributes is not None else Attributes()
    fh.write(f"# {len(V)} vertices, {len(F)} faces\n".encode("ascii"))
    head = [text for t, text in a.statements if t == 0 and text.split()[0] == "mtllib"]
    fh.write("".join(f"{text}\n" for text in head).encode("utf-8", "surrogateescape"))
    colours = _colours_to_write(a.vertex)
    if colours is None:
        write_rows(fh, f"v {COORD} {COORD} {COORD}\n", V)
    else:
        _write_coloured_vertices(fh, V, colours)
    vt = a.corner.get("texcoord")
    if vt is not None:
        table = a.tables["texcoord"]
        fh.write("".join(
            "vt " + " ".join(repr(float(x)) for x in row) + "\n" for row in table.tolist()
        ).encode("ascii"))
    if a.normals:
        write_rows(fh, f"vn {COORD} {COORD} {COORD}\n", vertex_normals(V, F))
    statements = [(t, text) for t, text in a.statements if (t, text) not in
                  [(0, h) for h in head]]
    cuts = [t for t, _ in statements] + [len(F)]
    start = 0
    for k, stop in enumerate(cuts):
        _write_faces(fh, F[start:stop] + 1, None if vt is None else vt[start:stop] + 1, a.normals)
        if k < len(statements):
            fh.write(f"{statements[k][1]}\n".encode("utf-8", "surrogateescape"))
        start = stop
    kept = {f"vertex {name}" for name in _COLOUR_NAMES} if colours is not None else set()
    lost = [name for name in a.names() if name.startswith(("vertex ", "face "))
            and name not in kept]
    return [f"OBJ cannot hold the {', '.join(lost)}; not written"] if lost else []


def _colours_to_write(vertex: dict) -> np.ndarray | None:
    """The (n, 3) or (n, 4) colour columns of ``v x y z r g b [a]``, or ``None``: floats as
    they are, integer colours (PLY ``uchar``) divided by the largest value of their type."""
    names = [name for name in _COLOUR_NAMES if name in vertex]
    if names not in (list(_COLOUR_NAMES[:3]), list(_COLOUR_NAMES)):
        return None
    columns = []
    for name in names:
        c = vertex[name]
        if c.ndim != 1 or c.dtype.kind not in "fiu":
            return None
        columns.append(c / np.iinfo(c.dtype).max if c.dtype.kind in "iu" else c)
    return np.stack(columns, axis=1).astype(np.float64)


def _write_coloured_vertices(fh, V: np.ndarray, colours: np.ndarray, chunk: int = 65536):
    """``v x y z r g b [a]`` lines: ``%.17g`` positions, and each colour as the shortest text
    that reads back the same double (as ``vt`` values are written)."""
    width = colours.shape[1]
    for s in range(0, len(V), chunk):
        pos = V[s : s + chunk].tolist()
        col = colours[s : s + chunk].tolist()
        fh.write("".join(
            f"v {p[0]:.17g} {p[1]:.17g} {p[2]:.17g} " + " ".join(map(repr, c[:width])) + "\n"
            for p, c in zip(pos, col, strict=True)
        ).encode("ascii"))


def _write_faces(fh, F1: np.ndarray, T1: np.ndarray | None, normals: bool) -> None:
    """Face lines for 1-based positions ``F1`` (and texture indices ``T1``, 0 where none)."""
    if T1 is None or not len(F1):
        write_rows(fh, "f %d//%d %d//%d %d//%d\n" if normals else "f %d %d %d\n",
                   np.repeat(F1, 2, axis=1) if normals else F1)
        return
    tail = "/%d" if normals else ""
    if (T1 > 0).all():
        rows = np.stack([F1, T1] + ([F1] if normals else []), axis=2).reshape(len(F1), -1)
        write_rows(fh, "f" + f" %d/%d{tail}" * 3 + "\n", rows)
        return
    for f, t in zip(F1.tolist(), T1.tolist(), strict=True):
        corners = [f"{v}/{u if u > 0 else ''}" + (f"/{v}" if normals else "")
                   if u > 0 or normals else str(v) for v, u in zip(f, t, strict=True)]
        fh.write(("f " + " ".join(corners) + "\n").encode("ascii"))
