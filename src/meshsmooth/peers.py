"""Meshes of other libraries in and out: trimesh, Open3D, PyVista and meshio.

:func:`as_mesh` is the one coercion of every public function that takes a mesh
(:func:`~meshsmooth.smooth`, :func:`~meshsmooth.smoother`, :class:`~meshsmooth.Reference`,
:func:`~meshsmooth.error_metrics`, :func:`~meshsmooth.add_noise`, :func:`~meshsmooth.save`,
:func:`~meshsmooth.load`). It accepts

* a :class:`~meshsmooth.mesh.Mesh` (returned as it is) or a ``(V, F)`` pair;
* ``trimesh.Trimesh``: ``vertices`` and ``faces`` as stored (build it with
  ``process=False`` to keep a file's vertices);
* Open3D ``open3d.geometry.TriangleMesh`` (``vertices``, ``triangles``) and
  ``open3d.t.geometry.TriangleMesh`` (``vertex.positions``, ``triangle.indices``);
* ``pyvista.PolyData`` of triangles (``points``, ``faces``); polygons are refused, since the
  result could not keep the input's faces (``poly.triangulate()`` first);
* ``meshio.Mesh``: its points and ``"triangle"`` cells; other cells are refused.

Objects are recognised by the module of their type, so none of those libraries is imported
unless the object comes from it.

:func:`like` turns a result back into the kind of object it came from, with that object's
other data copied (trimesh: ``visual`` and ``metadata``; Open3D: colours, UVs, normals
recomputed from the new positions; PyVista: point and cell data, ``Normals`` recomputed;
meshio: point, cell and field data); :func:`to_trimesh`, :func:`to_open3d`, :func:`to_pyvista` and
:func:`to_meshio` (also methods of :class:`~meshsmooth.mesh.Mesh`) make new objects.

Arrays
------
:attr:`Mesh.V <meshsmooth.mesh.Mesh.V>` and ``Mesh.F`` are read-only (a mesh's topology
is cached and shared, so its arrays must not change under it); some libraries refuse
read-only buffers (``open3d.utility.Vector3dVector(mesh.V)`` raises). The ``to_*`` functions
hand the libraries writable copies; :attr:`Mesh.vertices <meshsmooth.mesh.Mesh.vertices>`
and :attr:`Mesh.faces <meshsmooth.mesh.Mesh.faces>` are writable copies for any other use.

Examples
--------
>>> from meshsmooth import models
>>> m = models.icosphere(1)
>>> mesh_arrays((m.V, m.F))[1].shape
(80, 3)
>>> kind(m), kind((m.V, m.F))
('mesh', 'pair')
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import MeshValidationError

if TYPE_CHECKING:  # annotations only
    from .mesh import Mesh

__all__ = ["mesh_arrays", "kind", "like", "to_trimesh", "to_open3d", "to_pyvista", "to_meshio",
           "NotAMeshError"]

ACCEPTED = ("a Mesh, a (V, F) pair, a trimesh.Trimesh, an open3d TriangleMesh (legacy or "
             "tensor), a pyvista.PolyData of triangles or a meshio.Mesh")


class NotAMeshError(MeshValidationError, TypeError):
    """An object that is none of the kinds :func:`as_mesh` accepts."""


def kind(obj) -> str | None:
    """Which kind of mesh object ``obj`` is, without importing any library.

    Returns
    -------
    {"mesh", "pair", "trimesh", "open3d", "open3d.t", "pyvista", "meshio", "duck"} or None
        ``"duck"``: an object with ``vertices`` and ``triangles`` arrays; None: not a mesh.
    """
    if type(obj).__module__ == "meshsmooth.mesh" and type(obj).__name__ == "Mesh":
        return "mesh"
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return "pair"
    module = type(obj).__module__ or ""
    package = module.split(".")[0]
    if package == "trimesh" and hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return "trimesh"
    if package == "open3d":
        if ".t." in module + "." and hasattr(obj, "vertex") and hasattr(obj, "triangle"):
            return "open3d.t"
        if hasattr(obj, "vertices") and hasattr(obj, "triangles"):
            return "open3d"
    if package in ("pyvista", "vtkmodules") and hasattr(obj, "points") and hasattr(obj, "faces"):
        return "pyvista"
    if package == "meshio" and hasattr(obj, "points") and hasattr(obj, "cells"):
        return "meshio"
    if hasattr(obj, "vertices") and hasattr(obj, "triangles"):
        return "duck"
    return None


def mesh_arrays(obj, what: str = "mesh"):
    """Vertex and face arrays of any accepted object (as the library holds them), for
    :func:`~meshsmooth.mesh.as_mesh`.

    Raises
    ------
    NotAMeshError
        For an object of none of the accepted kinds.
    MeshValidationError
        For polygons or cells that are not triangles (``what`` leads the message).
    """
    k = kind(obj)
    if k is None or k == "mesh":
        if k == "mesh":
            return obj.V, obj.F
        raise NotAMeshError(f"{what} must be {ACCEPTED}, got {type(obj).__name__}")
    try:
        return _arrays(obj, k)
    except MeshValidationError as exc:
        raise MeshValidationError(f"{what}: {exc}") from None


def _arrays(obj, k: str):
    if k == "pair":
        return obj[0], obj[1]
    if k == "trimesh":
        return np.asarray(obj.vertices), np.asarray(obj.faces)
    if k in ("open3d", "duck"):
        # copies: Open3D's buffers belong to the C++ mesh, not to these arrays
        return np.array(obj.vertices), np.array(obj.triangles)
    if k == "open3d.t":
        return np.array(obj.vertex.positions.numpy()), np.array(obj.triangle.indices.numpy())
    if k == "pyvista":
        return np.asarray(obj.points), _triangles_of_cell_array(np.asarray(obj.faces))
    return np.asarray(obj.points), _meshio_triangles(obj)


def _triangles_of_cell_array(cells: np.ndarray) -> np.ndarray:
    """(m, 3) faces from a VTK cell array ``[3, i, j, k, 3, ...]``; polygons refused."""
    cells = np.asarray(cells, dtype=np.int64).ravel()
    if len(cells) % 4 == 0 and (cells[0::4] == 3).all():
        return cells.reshape(-1, 4)[:, 1:]
    pos, face = 0, 0
    while pos < len(cells) and cells[pos] == 3:
        pos, face = pos + 4, face + 1
    if pos < len(cells) and cells[pos] >= 3 and pos + cells[pos] < len(cells):
        raise MeshValidationError(
            f"pyvista PolyData face {face} has {cells[pos]} corners; only triangles are "
            "taken (call .triangulate() first)"
        )
    raise MeshValidationError("the faces cell array is not a list of polygons [k, i_1..i_k, ...]")


def _meshio_triangles(obj) -> np.ndarray:
    blocks = [(c.type, np.asarray(c.data)) for c in obj.cells]
    other = sorted({t for t, data in blocks if t != "triangle" and len(data)})
    if other:
        raise MeshValidationError(
            f"meshio Mesh has {', '.join(repr(t) for t in other)} cells; only 'triangle' "
            "cells are taken"
        )
    tri = [data for t, data in blocks if t == "triangle"]
    return np.concatenate(tri) if tri else np.zeros((0, 3), dtype=np.int64)


def like(template, mesh: Mesh, *, pair_as_mesh: bool = True):
    """``mesh`` as the kind of object ``template`` is (same faces), with its other data.

    Parameters
    ----------
    template : any object :func:`as_mesh` accepts
        The object ``mesh`` came from (same number of vertices and faces).
    mesh : Mesh
        New positions.
    pair_as_mesh : bool
        Return a Mesh for a ``(V, F)`` pair (else a new pair of writable arrays).

    Returns
    -------
    Mesh, (V, F) pair, trimesh.Trimesh, open3d TriangleMesh, pyvista.PolyData or meshio.Mesh
        A new object; ``template`` is not modified.
    """
    k = kind(template)
    if k in ("mesh", "duck", None) or (k == "pair" and pair_as_mesh):
        return mesh
    if k == "pair":
        return mesh.vertices, mesh.faces
    if k == "trimesh":
        out = template.copy()
        out.vertices = mesh.vertices
        return out
    if k == "open3d":
        import open3d as o3d

        out = o3d.geometry.TriangleMesh(template)
        out.vertices = o3d.utility.Vector3dVector(mesh.vertices)
        _refresh_open3d_normals(out, template.has_vertex_normals(),
                                template.has_triangle_normals())
        return out
    if k == "open3d.t":
        import open3d as o3d

        out = template.clone()
        dtype = template.vertex.positions.dtype
        out.vertex.positions = o3d.core.Tensor(mesh.vertices).to(dtype)
        if "normals" in out.vertex:
            out.compute_vertex_normals()
        if "normals" in out.triangle:
            out.compute_triangle_normals()
        return out
    if k == "pyvista":
        out = template.copy(deep=True)
        out.points = mesh.vertices.astype(np.asarray(template.points).dtype, copy=False)
        if "Normals" in out.point_data:  # recomputed, not left stale
            from .geometry import vertex_normals

            out.point_data["Normals"] = vertex_normals(mesh.V, mesh.F).astype(
                np.asarray(out.point_data["Normals"]).dtype)
        return out
    import meshio

    return meshio.Mesh(mesh.vertices, template.cells, point_data=dict(template.point_data),
                       cell_data=dict(template.cell_data), field_data=dict(template.field_data))


def _refresh_open3d_normals(out, vertex: bool, triangle: bool) -> None:
    if vertex:
        out.compute_vertex_normals()
    elif triangle:
        out.compute_triangle_normals()


def to_trimesh(mesh: Mesh):
    """A new ``trimesh.Trimesh`` (``process=False``: the vertices as they are)."""
    import trimesh

    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


def to_open3d(mesh: Mesh, *, tensor: bool = False):
    """A new Open3D triangle mesh: legacy ``open3d.geometry.TriangleMesh``, or with
    ``tensor=True`` an ``open3d.t.geometry.TriangleMesh`` (float64 positions, int64 indices)."""
    import open3d as o3d

    if tensor:
        out = o3d.t.geometry.TriangleMesh()
        out.vertex.positions = o3d.core.Tensor(mesh.vertices)
        out.triangle.indices = o3d.core.Tensor(mesh.faces)
        return out
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                     o3d.utility.Vector3iVector(mesh.faces.astype(np.int32)))


def to_pyvista(mesh: Mesh):
    """A new ``pyvista.PolyData`` of the triangles."""
    import pyvista

    cells = np.column_stack([np.full(mesh.n_faces, 3, dtype=np.int64), mesh.F]).ravel()
    return pyvista.PolyData(mesh.vertices, cells)


def to_meshio(mesh: Mesh):
    """A new ``meshio.Mesh`` with one ``"triangle"`` cell block."""
    import meshio

    return meshio.Mesh(mesh.vertices, [("triangle", mesh.faces)])
