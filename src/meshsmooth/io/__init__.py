"""Reading and writing meshes, and taking meshes from other libraries' objects.

:func:`load` reads OBJ, PLY (ASCII, binary little and big endian), STL (ASCII and binary) and
OFF files, chosen by extension, and keeps the vertices exactly as the file lists them: same
order, same count, unreferenced ones included. Two things are not literal, and both raise a
:class:`~meshsmooth.errors.MeshFormatWarning`: faces with more than three corners are split
into triangle fans, and STL files, which store separate triangles, have the corners with
exactly equal coordinates merged into shared vertices. What the file holds besides geometry
(OBJ texture coordinates, materials and groups; PLY colours, quality and other vertex and face
properties) lands in ``mesh.attributes`` (:mod:`meshsmooth.attributes`), and :func:`save`
writes it back; normals are recomputed from the positions written.

:func:`load` also accepts a :class:`~meshsmooth.mesh.Mesh`, a ``(V, F)`` pair, a
``trimesh.Trimesh``, a ``pyvista.PolyData``, an Open3D ``TriangleMesh`` (legacy or tensor)
or a ``meshio.Mesh`` (:mod:`meshsmooth.peers`); none of those libraries is imported by
meshsmooth (objects are recognised by their type's module and their attributes).

:func:`save` writes by extension, atomically (a temporary file in the same folder, then
:func:`os.replace`); text formats print coordinates with ``%.17g``, so every format but
binary STL (float32) round-trips float64 coordinates exactly.

:func:`loads` and :func:`dumps` do the same with the bytes of a file held in memory (the
command line's ``-`` for standard input and output), the format given by name.

A file that cannot be read raises :class:`~meshsmooth.errors.MeshFormatError` with one line
naming the file, what is wrong and, for text formats, the line.

Examples
--------
>>> import numpy as np, os, tempfile
>>> from meshsmooth.io import load, save
>>> V = np.array([[0.1, 0, 0], [1, 0, 0], [0, 1, 0]]); F = [[0, 1, 2]]
>>> with tempfile.TemporaryDirectory() as folder:
...     save((V, F), os.path.join(folder, "tri.ply"))
...     m = load(os.path.join(folder, "tri.ply"))
>>> bool((m.V == V).all()), m.F.tolist()
(True, [[0, 1, 2]])
"""

from __future__ import annotations

import io as _io
import os
import warnings
from pathlib import Path

from ..errors import MeshFormatError, MeshFormatWarning
from ..mesh import Mesh, as_mesh
from . import obj, off, ply, ply_plain, stl
from ._common import atomic_write, open_file, read_all, to_mesh

__all__ = ["load", "save", "loads", "dumps", "from_object", "FORMATS", "is_binary"]

_MODULES = {"obj": obj, "ply": ply, "stl": stl, "off": off}
FORMATS = tuple(f".{name}" for name in _MODULES)
_BINARY_FORMATS = ("ply", "stl")
_ATTRIBUTE_FORMATS = ("obj", "ply")  # the writers that take attributes=


def is_binary(format: str, binary: bool | None = None) -> bool:
    """Whether :func:`save`/:func:`dumps` write ``format`` as binary data (PLY and STL
    unless ``binary=False``)."""
    fmt = str(format).lower().lstrip(".")
    return fmt in _BINARY_FORMATS and binary is not False


def load(source, *, format: str | None = None) -> Mesh:
    """Load a mesh from a file or take it from an in-memory object.

    Parameters
    ----------
    source : str, os.PathLike, Mesh, (V, F) pair, or another library's mesh
        A path to an ``.obj``, ``.ply``, ``.stl`` or ``.off`` file, or an object (see
        :func:`from_object`). A :class:`~meshsmooth.mesh.Mesh` is returned as it is.
    format : {"obj", "ply", "stl", "off"}, optional
        File format, when the extension does not tell it.

    Returns
    -------
    Mesh
        Vertices in file order and number (STL: merged corners, see :mod:`meshsmooth.io.stl`).

    Warns
    -----
    MeshFormatWarning
        When polygons were triangulated or STL corners merged.

    Raises
    ------
    MeshFormatError
        When the file is missing, a directory, unreadable, empty, of an unknown format, or
        malformed (one line: file, line number for text formats, what is wrong).
    MeshValidationError
        When arrays given in memory do not form a valid mesh.
    TypeError
        For an object that is none of the above.
    """
    if isinstance(source, Mesh):
        return source
    if isinstance(source, (str, os.PathLike)):
        mesh, notes = _load_file(source, format)
        for note in notes:
            warnings.warn(f"{os.fspath(source)}: {note}", MeshFormatWarning, stacklevel=2)
        return mesh
    if format is not None:
        raise TypeError("format= applies to files only")
    return from_object(source)


def _load_file(source, format: str | None) -> tuple[Mesh, list[str]]:
    path = os.fspath(source)
    with open_file(path) as (fh, size):
        name = (format or Path(path).suffix.lstrip(".")).lower()
        if name not in _MODULES:
            raise MeshFormatError(
                path, f"unknown mesh format {name!r} (supported: {', '.join(FORMATS)})"
            )
        raw = _read(path, fh, size, name)
    return to_mesh(path, raw), raw.notes


def _read(where, fh, size: int, name: str):
    """What the reader of format ``name`` finds in the ``size`` bytes of ``fh``: a plain
    binary PLY straight into its arrays (:mod:`meshsmooth.io.ply_plain`), anything else
    through the bytes of the whole file."""
    if name == "ply":
        raw = ply_plain.read(where, fh, size)
        if raw is not None:
            return raw
        fh.seek(0)
    return _MODULES[name].read(where, read_all(fh, size))


def from_object(obj) -> Mesh:
    """A :class:`~meshsmooth.mesh.Mesh` from another library's mesh object or a pair.

    The coercion :func:`meshsmooth.peers.as_mesh` (trimesh, Open3D legacy and tensor,
    PyVista, meshio), under the name :mod:`meshsmooth.io` has always given it.

    Raises
    ------
    MeshValidationError
        When the arrays are not a valid mesh.
    TypeError
        For an object of none of these kinds.
    """
    return as_mesh(obj)


def save(mesh, path, *, binary: bool | None = None) -> None:
    """Write a mesh to a file whose extension picks the format, atomically.

    Parameters
    ----------
    mesh : Mesh, (V, F) pair or any object :func:`from_object` accepts
    path : str or os.PathLike
        Ending in ``.obj``, ``.ply``, ``.stl`` or ``.off``.
    binary : bool, optional
        For ``.ply`` and ``.stl`` only; default ``True`` (binary little endian PLY with
        ``double`` coordinates; binary STL, float32). Text formats print ``%.17g``.

    Warns
    -----
    MeshFormatWarning
        When binary STL rounds coordinates to float32, STL drops unreferenced vertices, or
        the format cannot hold an attribute the mesh has (one warning per attribute, naming
        it: STL and OFF hold none, OBJ no per-vertex or per-face values, PLY no per-corner
        texture coordinates).

    Raises
    ------
    MeshFormatError
        For an unknown extension, ``binary=True`` with a text-only format, coordinates beyond
        float32 for a binary STL, a path that is a
        directory, a folder that does not exist, or a folder that cannot be written to. No
        partial file is left behind.
    """
    if isinstance(mesh, (str, os.PathLike)):
        raise TypeError("save() takes a mesh (or a (V, F) pair) first, then the path")
    name = Path(path).suffix.lstrip(".").lower()
    if name not in _MODULES:
        raise MeshFormatError(
            path,
            f"cannot write: unknown extension {Path(path).suffix!r} (use {', '.join(FORMATS)})",
        )
    write, notes = _writer(mesh, name, path, binary)
    atomic_write(path, write)
    for note in notes:
        warnings.warn(f"{os.fspath(path)}: {note}", MeshFormatWarning, stacklevel=2)


def loads(data: bytes, *, format: str, name: str = "<bytes>") -> Mesh:
    """Read a mesh from the bytes of a file (e.g. standard input).

    Parameters
    ----------
    data : bytes
        The whole content of an OBJ, PLY (ASCII or binary), STL or OFF file.
    format : {"obj", "ply", "stl", "off"}
        The format of ``data`` (a leading dot is accepted).
    name : str
        What the error messages and warnings call the data (``"<stdin>"``).

    Returns
    -------
    Mesh
        As :func:`load` returns for a file with these bytes.

    Raises
    ------
    MeshFormatError
        For an unknown format, no bytes, or malformed data (naming ``name`` and, for text
        formats, the line).

    Examples
    --------
    >>> m = loads(b"v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nf 1 2 3\\n", format="obj")
    >>> m.n_vertices, m.F.tolist()
    (3, [[0, 1, 2]])
    """
    fmt = _format_name(format, name)
    if not data:
        raise MeshFormatError(name, "no data (0 bytes)")
    raw = ply_plain.read(name, _io.BytesIO(data), len(data)) if fmt == "ply" else None
    if raw is None:  # the bytes themselves, not a copy
        raw = _MODULES[fmt].read(name, bytes(data))
    mesh = to_mesh(name, raw)
    for note in raw.notes:
        warnings.warn(f"{name}: {note}", MeshFormatWarning, stacklevel=2)
    return mesh


def dumps(mesh, *, format: str, binary: bool | None = None, name: str = "<bytes>") -> bytes:
    """The bytes :func:`save` would write for ``mesh`` in ``format`` (e.g. for standard
    output).

    Parameters
    ----------
    mesh : Mesh, (V, F) pair or any object :func:`from_object` accepts
    format : {"obj", "ply", "stl", "off"}
        A leading dot is accepted.
    binary : bool, optional
        As for :func:`save`: PLY and STL are binary by default.
    name : str
        What the warnings call the output (``"<stdout>"``).

    Returns
    -------
    bytes
        The whole file, built in memory (nothing is written when it cannot be made).

    Raises
    ------
    MeshFormatError
        For an unknown format and the other cases of :func:`save`.

    Examples
    --------
    >>> import numpy as np
    >>> text = dumps((np.eye(3), [[0, 1, 2]]), format="off").decode()
    >>> text.splitlines()[:2]
    ['OFF', '3 1 0']
    """
    fmt = _format_name(format, name)
    write, notes = _writer(mesh, fmt, name, binary)
    buf = _io.BytesIO()
    write(buf)
    for note in notes:
        warnings.warn(f"{name}: {note}", MeshFormatWarning, stacklevel=2)
    return buf.getvalue()


def _format_name(format, where) -> str:
    """``format`` as a key of the format modules, or a one-line error."""
    fmt = str(format).lower().lstrip(".")
    if fmt not in _MODULES:
        raise MeshFormatError(
            where, f"unknown mesh format {format!r} (supported: {', '.join(_MODULES)})")
    return fmt


def _writer(mesh, name: str, where, binary):
    """``(write(fh), notes)``: the writer of ``mesh`` in format ``name``, checked before a
    byte is written, and the warnings it adds to (``where`` names the output in errors)."""
    if not isinstance(mesh, Mesh):
        mesh = from_object(mesh)
    options = {}
    if name in _BINARY_FORMATS:
        options["binary"] = True if binary is None else bool(binary)
    elif binary:
        raise MeshFormatError(
            where, f"cannot write: .{name} is a text format (binary=True is for .ply and .stl)"
        )
    check = getattr(_MODULES[name], "problems", None)
    problem = check(mesh.V, mesh.F, **options) if check else None
    if problem:
        raise MeshFormatError(where, f"cannot write: {problem}")
    notes: list[str] = []
    if name == "stl":  # it skips unused vertices: the mesh's topology may know them already
        options["used"] = mesh.topology.referenced_vertices

    if not mesh.attributes:
        pass  # a plain mesh is written as it always was
    elif name in _ATTRIBUTE_FORMATS:
        options["attributes"] = mesh.attributes
    else:
        notes.append(f".{name} cannot hold the {', '.join(mesh.attributes.names())}; "
                     "not written")

    def write(fh):
        notes.extend(_MODULES[name].write(fh, mesh.V, mesh.F, **options) or [])

    return write, notes
