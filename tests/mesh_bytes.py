"""Builders of small mesh files as bytes, written here with numpy and struct (not with
meshsmooth's writers), so that readers are tested against an independent encoding."""

from __future__ import annotations

import struct

import numpy as np

PLY_TYPES = {"float": "f4", "double": "f8", "int": "i4", "uint": "u4", "uchar": "u1",
             "short": "i2", "char": "i1", "ushort": "u2"}  # fmt: skip


def ply_binary(
    V,
    faces,
    *,
    endian: str = "<",
    vtype: str = "float",
    count_type: str = "uchar",
    index_type: str = "int",
    n_vertices=None,
    n_faces=None,
    extra: bytes = b"",
) -> bytes:
    """A binary PLY; ``faces`` is a list of index lists (any lengths); counts can be faked."""
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    V = np.asarray(V, dtype=float)
    header = (
        f"ply\nformat {fmt} 1.0\ncomment test file\n"
        f"element vertex {len(V) if n_vertices is None else n_vertices}\n"
        f"property {vtype} x\nproperty {vtype} y\nproperty {vtype} z\n"
        f"element face {len(faces) if n_faces is None else n_faces}\n"
        f"property list {count_type} {index_type} vertex_indices\nend_header\n"
    ).encode()
    body = V.astype(endian + PLY_TYPES[vtype]).tobytes()
    for f in faces:
        body += np.array([len(f)], endian + PLY_TYPES[count_type]).tobytes()
        body += np.array(f, endian + PLY_TYPES[index_type]).tobytes()
    return header + body + extra


def ply_ascii(V, faces, *, n_vertices=None, n_faces=None, vtype: str = "float") -> bytes:
    lines = [
        "ply", "format ascii 1.0",
        f"element vertex {len(V) if n_vertices is None else n_vertices}",
        f"property {vtype} x", f"property {vtype} y", f"property {vtype} z",
        f"element face {len(faces) if n_faces is None else n_faces}",
        "property list uchar int vertex_indices", "end_header",
    ]  # fmt: skip
    lines += [" ".join(repr(float(x)) for x in v) for v in V]
    lines += [" ".join(map(str, [len(f), *f])) for f in faces]
    return ("\n".join(lines) + "\n").encode()


def stl_binary(triangles, *, header: bytes = b"test", n_claimed=None) -> bytes:
    """A binary STL of ``triangles`` (t, 3, 3); the triangle count can be faked."""
    T = np.asarray(triangles, dtype="<f4").reshape(-1, 3, 3)
    out = header.ljust(80, b" ")[:80] + struct.pack(
        "<I", len(T) if n_claimed is None else n_claimed
    )
    for tri in T:
        out += struct.pack("<3f", 0, 0, 0) + tri.tobytes() + struct.pack("<H", 0)
    return out


def stl_ascii(triangles) -> bytes:
    out = ["solid test"]
    for tri in np.asarray(triangles, dtype=float).reshape(-1, 3, 3):
        out += ["facet normal 0 0 0", " outer loop"]
        out += [f"  vertex {p[0]!r} {p[1]!r} {p[2]!r}" for p in tri.tolist()]
        out += [" endloop", "endfacet"]
    out.append("endsolid test")
    return ("\n".join(out) + "\n").encode()


def obj_text(V, faces) -> bytes:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=float).tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    return ("\n".join(lines) + "\n").encode()


def off_text(V, faces) -> bytes:
    lines = ["OFF", f"{len(V)} {len(faces)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=float).tolist()]
    lines += [" ".join(map(str, [len(f), *f])) for f in faces]
    return ("\n".join(lines) + "\n").encode()
