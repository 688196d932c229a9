"""Stanford PLY: ASCII, binary little endian and binary big endian.

Reading keeps the ``vertex`` element as it is (order and count); ``x``, ``y``, ``z`` may be of
any numeric type. Faces come from the ``vertex_indices`` (or ``vertex_index``) list of the
``face`` element; faces with more than three corners are split into triangle fans (with a
warning). The other scalar properties of ``vertex`` (colours ``red``, ``green``, ``blue``,
``alpha``, ``quality``, any other) and of ``face`` are kept as attributes in their number type
(:mod:`meshsmooth.attributes`); ``nx``, ``ny``, ``nz`` are noted and written back recomputed
from the positions. Other elements and list properties are skipped, with a note.
Binary elements are read with :func:`numpy.frombuffer` and a structured dtype (a list
property whose length is the same in every record, such as the triangle lists of most files,
is read that way too); the sizes the header claims are compared with the size of the file
before anything is read. A large plain binary file of a bare triangle mesh is read straight
into its arrays by :mod:`meshsmooth.io.ply_plain` instead, which hands any other file, and
any file its checks refuse, to :func:`read`.

Writing stores ``double`` coordinates, so binary files round-trip bit for bit, and ASCII files
print ``%.17g``, which round-trips exactly; attributes are written after the coordinates with
the type they were read with (``%.9g`` for ``float`` in ASCII, which round-trips float32).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..attributes import Attributes, vertex_normals
from ..errors import MeshFormatError
from ._common import (KERNELS_FROM, RawMesh, decode_text, fan_triangulate, polygon_note,
                      record_blocks, strip_bom)
from ._text import (
    COORD,
    Lines,
    as_integers,
    float_tokens,
    polygons_from_rows,
    read_table,
    write_rows,
)

__all__ = ["read", "write"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_FACE_LISTS = ("vertex_indices", "vertex_index")
_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
          "u4": "uint", "f4": "float", "f8": "double"}  # fmt: skip
_NORMALS = ("nx", "ny", "nz")
_COLOURS = ("red", "green", "blue", "alpha")


@dataclass
class _Property:
    name: str
    type: str  # numpy type code of the value (of the items, for a list)
    count_type: str | None = None  # numpy type code of the list length; None for a scalar


@dataclass
class _Element:
    name: str
    count: int
    line: int
    props: list[_Property]

    def prop(self, name: str) -> _Property | None:
        return next((p for p in self.props if p.name == name), None)


def read(path, data: bytes) -> RawMesh:
    """Parse the bytes of a PLY file (see the module notes; a leading UTF-8 byte-order mark
    is skipped)."""
    data = strip_bom(data)
    byteorder, elements, body, n_header_lines = _parse_header(path, data)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    face = next((e for e in elements if e.name == "face"), None)
    if vertex is None:
        raise MeshFormatError(path, "the header declares no 'vertex' element")
    for axis in "xyz":
        p = vertex.prop(axis)
        if p is None or p.count_type is not None:
            raise MeshFormatError(
                path, f"element 'vertex' has no scalar property {axis!r}", line=vertex.line
            )
    if face is None:
        raise MeshFormatError(path, "the header declares no 'face' element (a point cloud?)")
    face_list = next((face.prop(n) for n in _FACE_LISTS if face.prop(n) is not None), None)
    if face_list is None or face_list.count_type is None:
        raise MeshFormatError(path, "element 'face' has no 'vertex_indices' list", line=face.line)
    if face_list.type[0] == "f" or face_list.count_type[0] == "f":
        raise MeshFormatError(path, "face vertex indices must be integers", line=face.line)
    wanted = {"vertex": vertex, "face": face}
    if byteorder is None:
        values, lines_of = _read_ascii(path, data[body:], n_header_lines + 1, elements, wanted)
    else:
        values, lines_of = _read_binary(path, data, body, byteorder, elements, wanted), {}
    V = _positions(values["vertex"], vertex.count)
    counts, flat = values["face"][face_list.name]
    raw = RawMesh(
        V,
        np.empty((0, 3), dtype=np.int64),
        vertex_lines=lines_of.get("vertex"),
        face_lines=lines_of.get("face"),
    )
    if len(counts) and (counts == 3).all():
        raw.F = flat.reshape(-1, 3)
        raw.attributes, notes = _attributes(elements, vertex, face, face_list, values, None)
        raw.notes += notes
        return raw
    short = np.flatnonzero(counts < 3)
    if len(short):
        j = int(short[0])
        raise MeshFormatError(
            path, f"face {j} has {counts[j]} corners (at least 3 needed)", line=raw.face_line(j)
        )
    raw.F, raw.tri_face = fan_triangulate(counts, flat)
    raw.attributes, notes = _attributes(elements, vertex, face, face_list, values, raw.tri_face)
    raw.notes += notes
    if len(counts):
        raw.notes.append(polygon_note(int(np.count_nonzero(counts > 3)), len(counts), len(raw.F)))
    return raw


def _positions(columns: dict, n: int) -> np.ndarray:
    """The (n, 3) float64 positions from the ``x``, ``y``, ``z`` columns: the records
    themselves when they are just three doubles (binary files written as meshsmooth writes
    them), else one copy per column."""
    base = columns["x"].base
    if (isinstance(base, np.ndarray) and base.shape == (n,) and base.dtype.names == tuple("xyz")
            and all(base.dtype[a] == np.float64 for a in "xyz")):
        return base.view(np.float64).reshape(n, 3)
    V = np.empty((n, 3))
    for k, axis in enumerate("xyz"):
        V[:, k] = columns[axis]
    return V


def _attributes(elements, vertex, face, face_list, values, tri_face):
    """The vertex and face properties besides positions and corners, and notes on what is
    skipped."""
    per_vertex, per_face, notes = {}, {}, []
    normals = all(vertex.prop(n) is not None for n in _NORMALS)
    for el, out, skip in ((vertex, per_vertex, ("x", "y", "z") + (_NORMALS if normals else ())),
                          (face, per_face, (face_list.name,))):
        for p in el.props:
            if p.name in skip:
                continue
            if p.count_type is not None:
                notes.append(f"the list property {p.name!r} of '{el.name}' is not kept")
                continue
            a = np.asarray(values[el.name][p.name]).astype(p.type)
            out[p.name] = a if el is vertex or tri_face is None else a[tri_face]
    others = [e.name for e in elements if e is not vertex and e is not face]
    if others:
        notes.append(f"element(s) {', '.join(map(repr, others))} not kept")
    attributes = Attributes(vertex=per_vertex, face=per_face, normals=normals)
    return attributes, notes


# -- header --------------------------------------------------------------------------------------
def _parse_header(path, data: bytes):
    """Returns (byte order or None for ASCII, elements, offset of the body, header lines)."""
    if not data.startswith(b"ply"):
        raise MeshFormatError(path, "not a PLY file (it does not start with 'ply')", line=1)
    end = data.find(b"end_header")
    if end < 0:
        raise MeshFormatError(path, "the header has no 'end_header' line (truncated?)")
    newline = data.find(b"\n", end)
    body = len(data) if newline < 0 else newline + 1
    try:
        header = data[:body].decode("ascii")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise MeshFormatError(path, "the header is not ASCII text", line=line) from None
    lines = [s.rstrip("\r") for s in header.split("\n")]
    if lines[0].strip() != "ply":
        raise MeshFormatError(path, "not a PLY file (first line is not 'ply')", line=1)
    byteorder = fmt_seen = None
    elements: list[_Element] = []
    for lineno, text in enumerate(lines[1:], 2):
        words = text.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        key = words[0]
        if key == "end_header":
            break
        if key == "format":
            if len(words) != 3 or words[1] not in _FORMATS:
                raise MeshFormatError(path, f"unknown format line {text.strip()!r}", line=lineno)
            if words[2] != "1.0":
                raise MeshFormatError(path, f"unsupported PLY version {words[2]!r}", line=lineno)
            byteorder, fmt_seen = _FORMATS[words[1]], True
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise MeshFormatError(path, f"malformed element line {text.strip()!r}", line=lineno)
            elements.append(_Element(words[1], int(words[2]), lineno, []))
        elif key == "property":
            if not elements:
                raise MeshFormatError(path, "property before any element", line=lineno)
            prop = _parse_property(path, words, lineno)
            if elements[-1].prop(prop.name) is not None:
                raise MeshFormatError(
                    path,
                    f"element {elements[-1].name!r} declares property {prop.name!r} twice",
                    line=lineno,
                )
            elements[-1].props.append(prop)
        else:
            raise MeshFormatError(path, f"unknown header keyword {key!r}", line=lineno)
    if not fmt_seen:
        raise MeshFormatError(path, "the header has no 'format' line")
    return byteorder, elements, body, len(lines) - (1 if newline >= 0 else 0)


def _parse_property(path, words: list[str], lineno: int) -> _Property:
    def code(t: str) -> str:
        if t not in _TYPES:
            raise MeshFormatError(path, f"unknown property type {t!r}", line=lineno)
        return _TYPES[t]

    if len(words) == 3 and words[1] != "list":
        return _Property(words[2], code(words[1]))
    if len(words) == 5 and words[1] == "list":
        count_type = code(words[2])
        if count_type[0] == "f":
            raise MeshFormatError(path, "a list length must have an integer type", line=lineno)
        return _Property(words[4], code(words[3]), count_type)
    raise MeshFormatError(path, f"malformed property line {' '.join(words)!r}", line=lineno)


# -- binary body ---------------------------------------------------------------------------------
def _read_binary(path, data: bytes, offset: int, bo: str, elements, wanted) -> dict:
    values = {}
    for el in elements:
        values[el.name], offset = _binary_element(path, data, offset, bo, el)
        if all(name in values for name in wanted):
            break
    return values


def _truncated(path, el: _Element, need: int, have: int) -> MeshFormatError:
    return MeshFormatError(
        path,
        f"the header claims {el.count} '{el.name}' elements needing at least {need} bytes, "
        f"but only {have} bytes are left in the file (truncated?)",
    )


def _negative_length(path, el: _Element, r: int, n: int) -> MeshFormatError:
    return MeshFormatError(path, f"{el.name} {r}: negative list length {n}")


def _binary_element(path, data: bytes, offset: int, bo: str, el: _Element):
    """Values of one binary element: scalar property -> array, list -> (counts, flat)."""
    have = len(data) - offset
    fixed = sum(np.dtype(p.count_type or p.type).itemsize for p in el.props)
    if el.count * fixed > have:  # also catches absurd counts before anything is allocated
        raise _truncated(path, el, el.count * fixed, have)
    lists = [p for p in el.props if p.count_type is not None]
    if el.count == 0:
        return {
            p.name: (np.zeros(0, np.int64), np.zeros(0, np.int64)) if p.count_type else np.zeros(0)
            for p in el.props
        }, offset
    lengths = _first_record_lengths(path, data, offset, bo, el) if lists else {}
    fields = []
    for p in el.props:
        if p.count_type is None:
            fields.append((p.name, bo + p.type))
        else:
            fields += [
                (f"{p.name}#n", bo + p.count_type),
                (p.name, bo + p.type, (lengths[p.name],)),
            ]
    dtype = np.dtype(fields)
    if el.count * dtype.itemsize <= have:
        rec = np.frombuffer(data, dtype=dtype, count=el.count, offset=offset)
        if not lists:  # one copy to aligned memory: numpy casts unaligned fields slowly
            return _aligned_columns(rec), offset + el.count * dtype.itemsize
        raw = np.frombuffer(data, dtype=np.uint8, count=el.count * dtype.itemsize,
                            offset=offset).reshape(el.count, dtype.itemsize)
        if all(_list_lengths(raw, dtype, p, bo) == lengths[p.name] for p in lists):
            out = {}
            for p in el.props:
                if p.count_type is None:
                    out[p.name] = rec[p.name]
                else:
                    # every record's length is the same: one value stands for them all
                    counts = np.broadcast_to(np.int64(lengths[p.name]), (el.count,))
                    out[p.name] = (counts, _list_items(raw, dtype, p, bo, rec).reshape(-1))
            return out, offset + el.count * dtype.itemsize
    if not lists:
        raise _truncated(path, el, el.count * dtype.itemsize, have)
    return _binary_records(path, data, offset, bo, el)


def _aligned_columns(rec: np.ndarray) -> dict:
    """The fields of the records ``rec`` as separate aligned arrays (one copy of the bytes
    to aligned memory, then one strided copy per field)."""
    aligned = np.empty(len(rec), dtype=rec.dtype)
    aligned.view(np.uint8)[:] = rec.view(np.uint8)
    return {name: aligned[name] for name in rec.dtype.names}


def _list_lengths(raw: np.ndarray, dtype: np.dtype, p: _Property, bo: str) -> int:
    """The length every record gives the list ``p``, or -1 when they differ."""
    offset = dtype.fields[f"{p.name}#n"][1]
    if p.count_type[1] == "1":  # uchar or char: the byte itself
        column = raw[:, offset].view(np.int8) if p.count_type[0] == "i" else raw[:, offset]
    else:
        column = _integer_field(raw, offset, 1, p.count_type, bo)[:, 0]
    n = int(column[0])
    return n if (column == n).all() else -1


def _list_items(raw: np.ndarray, dtype: np.dtype, p: _Property, bo: str, rec) -> np.ndarray:
    """The items of the fixed-length list ``p`` of every record, (m, length) int64."""
    width = dtype.fields[p.name][0].shape[0]
    if p.type[0] == "f" or width == 0:
        return rec[p.name].astype(np.int64)
    return _integer_field(raw, dtype.fields[p.name][1], width, p.type, bo)


def _integer_field(raw, offset: int, width: int, code: str, bo: str) -> np.ndarray:
    """``width`` integers of type ``code`` at ``offset`` of each record, int64, read by the
    byte-moving kernel (the unaligned structured fields numpy would cast one by one) for large
    elements, by numpy (the bytes copied out, then viewed) for small ones."""
    if len(raw) < KERNELS_FROM:
        size = int(code[1])
        block = np.ascontiguousarray(raw[:, offset : offset + width * size])
        return block.view(bo + code).astype(np.int64).reshape(len(raw), width)
    from ..kernels.records import integer_columns

    return integer_columns(raw, offset=offset, width=width, item=int(code[1]),
                           signed=code[0] == "i", big_endian=bo == ">")


def _first_record_lengths(path, data, offset, bo, el) -> dict[str, int]:
    lengths, pos = {}, offset
    for p in el.props:
        if p.count_type is None:
            pos += np.dtype(p.type).itemsize
            continue
        if pos + np.dtype(p.count_type).itemsize > len(data):
            raise _truncated(
                path, el, pos + np.dtype(p.count_type).itemsize - offset, len(data) - offset
            )
        (n,) = struct.unpack_from(bo + _struct_code(p.count_type), data, pos)
        if n < 0:
            raise _negative_length(path, el, 0, n)
        lengths[p.name] = int(n)
        pos += np.dtype(p.count_type).itemsize + int(n) * np.dtype(p.type).itemsize
        if pos > len(data):
            raise _truncated(path, el, pos - offset, len(data) - offset)
    return lengths


def _struct_code(code: str) -> str:
    return {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I",
            "f4": "f", "f8": "d"}[code]  # fmt: skip


def _binary_records(path, data: bytes, offset: int, bo: str, el: _Element):
    """Record-by-record reading, for lists whose length varies (mixed polygons)."""
    scalars = {p.name: [] for p in el.props if p.count_type is None}
    counts = {p.name: np.empty(el.count, dtype=np.int64) for p in el.props if p.count_type}
    items = {p.name: [] for p in el.props if p.count_type}
    pos, end = offset, len(data)
    for r in range(el.count):
        for p in el.props:
            size = np.dtype(p.count_type or p.type).itemsize
            if pos + size > end:
                raise _truncated(path, el, pos + size - offset, end - offset)
            value = struct.unpack_from(bo + _struct_code(p.count_type or p.type), data, pos)[0]
            pos += size
            if p.count_type is None:
                scalars[p.name].append(value)
                continue
            n, item = int(value), np.dtype(p.type).itemsize
            if n < 0:
                raise _negative_length(path, el, r, n)
            if pos + n * item > end:
                raise _truncated(path, el, pos + n * item - offset, end - offset)
            counts[p.name][r] = n
            items[p.name].append(struct.unpack_from(f"{bo}{n}{_struct_code(p.type)}", data, pos))
            pos += n * item
    out = {name: np.array(v) for name, v in scalars.items()}
    for name in counts:
        flat = [i for rec in items[name] for i in rec]
        out[name] = (counts[name], np.array(flat, dtype=np.int64))
    return out, pos


# -- ASCII body ----------------------------------------------------------------------------------
def _read_ascii(path, body: bytes, first_line: int, elements, wanted):
    decode_text(path, body, first_line=first_line)
    lines = Lines(body, first_line=first_line)
    rec = lines.content()
    values, lines_of, r = {}, {}, 0
    for el in elements:
        left = len(rec) - r
        if el.count > left:
            raise MeshFormatError(
                path,
                f"the header claims {el.count} '{el.name}' elements, but only {left} lines are "
                "left in the file (truncated?)",
            )
        block = rec[r : r + el.count]
        r += el.count
        if el.name in wanted:
            values[el.name] = _ascii_element(path, lines, block, el)
            lines_of[el.name] = lines.first_line + block
            if all(name in values for name in wanted):
                break
    return values, lines_of


def _ascii_element(path, lines: Lines, block: np.ndarray, el: _Element) -> dict:
    table = read_table(lines, block)
    scalar_only = all(p.count_type is None for p in el.props)
    if scalar_only and isinstance(table, np.ndarray) and table.shape[1:] == (len(el.props),):
        return {p.name: table[:, i] for i, p in enumerate(el.props)}
    if len(el.props) == 1 and el.props[0].count_type is not None:
        counts, flat = (
            polygons_from_rows(
                path, table, lines.first_line + block, trailing_ok=False, name=el.name
            )
            if el.count
            else (np.zeros(0, np.int64), np.zeros(0, np.int64))
        )
        return {el.props[0].name: (counts, flat)}
    return _ascii_records(path, lines, block, el)


def _ascii_records(path, lines: Lines, block: np.ndarray, el: _Element) -> dict:
    """Record-by-record reading, for elements that mix lists and scalars."""
    scalars = {p.name: [] for p in el.props if p.count_type is None}
    counts = {p.name: [] for p in el.props if p.count_type}
    items = {p.name: [] for p in el.props if p.count_type}
    for j, i in enumerate(block):
        line = lines.number(i)
        words = float_tokens(path, lines.tokens(i), line)
        pos = 0
        for p in el.props:
            if pos >= len(words):
                raise MeshFormatError(path, f"{el.name} {j}: too few values", line=line)
            if p.count_type is None:
                scalars[p.name].append(words[pos])
                pos += 1
                continue
            (n,) = as_integers(path, words[pos : pos + 1], line, f"{el.name} {j}", "list length")
            if n < 0:
                raise MeshFormatError(path, f"{el.name} {j}: negative list length {n}", line=line)
            if pos + 1 + n > len(words):
                raise MeshFormatError(path, f"{el.name} {j}: too few values", line=line)
            counts[p.name].append(n)
            items[p.name].extend(
                as_integers(path, words[pos + 1 : pos + 1 + n], line, f"{el.name} {j}")
            )
            pos += 1 + n
        if pos != len(words):
            raise MeshFormatError(path, f"{el.name} {j}: too many values", line=line)
    out = {name: np.array(v, dtype=np.float64) for name, v in scalars.items()}
    for name in counts:
        out[name] = (np.array(counts[name], dtype=np.int64), np.array(items[name], dtype=np.int64))
    return out


# -- writing -------------------------------------------------------------------------------------
def write(fh, V: np.ndarray, F: np.ndarray, *, binary: bool = True, attributes=None,
          vertex_properties: dict | None = None) -> list:
    """Write ``double`` vertices and ``list uchar int`` triangles, binary little endian or
    ASCII, with the vertex and face attributes in their types and recomputed ``float``
    normals when the input had normals. Returns notes on attributes PLY cannot hold.

    ``vertex_properties``: extra per-vertex scalars written after the attributes, name ->
    (n,) array of a PLY number type, e.g. MeshLab's ``quality`` and ``red green blue``.
    """
    a = attributes if attributes is not None else Attributes()
    index_type = "int" if len(V) < 2**31 else "uint"
    vcols = [("x", V[:, 0]), ("y", V[:, 1]), ("z", V[:, 2])]
    if a.normals:
        N = vertex_normals(V, F).astype(np.float32)
        vcols += [(name, N[:, k]) for k, name in enumerate(_NORMALS)]
    lost = [name for name in a.names() if name.startswith(("corner ", "OBJ "))]
    notes = [f"PLY cannot hold the {', '.join(lost)}; not written"] if lost else []
    for kind, attrs, cols in (("vertex", a.vertex, vcols), ("face", a.face, None)):
        for name, arr in attrs.items():
            if arr.ndim != 1 or arr.dtype.str[1:] not in _NAMES:
                notes.append(f"PLY cannot hold the {kind} {name} ({arr.dtype}, {arr.shape})")
            elif cols is not None:
                cols.append((name, _uchar_colour(name, arr)))
    vcols += [(name, np.asarray(arr)) for name, arr in (vertex_properties or {}).items()]
    fcols = [(n, c) for n, c in a.face.items() if c.ndim == 1 and c.dtype.str[1:] in _NAMES]
    header = [
        "ply",
        f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
        f"element vertex {len(V)}",
        *(f"property {_NAMES[np.asarray(c).dtype.str[1:]]} {n}" for n, c in vcols),
        f"element face {len(F)}",
        f"property list uchar {index_type} vertex_indices",
        *(f"property {_NAMES[c.dtype.str[1:]]} {n}" for n, c in fcols),
        "end_header",
    ]
    fh.write(("\n".join(header) + "\n").encode("ascii"))
    index_code = _TYPES[index_type]
    if binary:
        if len(vcols) == 3 and np.little_endian:  # positions only: the array is the records
            fh.write(np.ascontiguousarray(V, dtype="<f8"))
        else:
            fh.write(_records(vcols, len(V)))
        if not fcols and np.little_endian and len(F) >= KERNELS_FROM:
            from ..kernels.records import triangle_records

            for block in record_blocks(len(F)):
                fh.write(triangle_records(F[block]))
        else:
            fcols = [("#n", np.full(len(F), 3, np.uint8)),
                     ("#i", F.astype("<" + index_code))] + fcols
            fh.write(_records(fcols, len(F)))
    else:
        _write_ascii(fh, vcols, [], len(V))
        _write_ascii(fh, fcols, [F], len(F))
    return notes


def _uchar_colour(name: str, values: np.ndarray) -> np.ndarray:
    """Float vertex colours (OBJ's ``v x y z r g b``, in [0, 1]) as the ``uchar`` 0-255 that
    PLY readers such as MeshLab expect; any other column as it is."""
    if name not in _COLOURS or values.dtype.kind != "f":
        return values
    return np.rint(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)


def _records(cols, n: int) -> np.ndarray:
    """Little-endian structured records of the columns ``[(name, (n,) or (n, k) array)]``."""
    dtype = [(name, "<" + c.dtype.str[1:], c.shape[1:]) for name, c in cols]
    rec = np.empty(n, dtype=dtype)
    for name, c in cols:
        rec[name] = c
    return rec


def _write_ascii(fh, cols, lists, n: int) -> None:
    """Rows of ``3 i j k`` lists first (faces), then the scalar columns; a table of one
    type is formatted from a plain array, mixed types through Python objects."""
    fmts = ["3 %d %d %d"] * len(lists)
    fmts += [COORD if c.dtype == np.float64 else "%.9g" if c.dtype.kind == "f" else "%d"
             for _, c in cols]
    parts = list(lists) + [c[:, None] for _, c in cols]
    kinds = {p.dtype.kind for p in parts}
    if len(kinds) == 1:
        rows = np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]
    else:
        rows = np.concatenate([p.astype(object) for p in parts], axis=1)
    write_rows(fh, " ".join(fmts) + "\n", rows.reshape(n, -1))
