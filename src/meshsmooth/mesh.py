"""The :class:`Mesh` type: validated vertex and face arrays with cached topology."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from . import geometry
from .attributes import Attributes
from .errors import MeshValidationError
from .kernels import KERNELS_FROM
from .topology import Topology
from .validation import first_bad_index, first_non_finite, first_repeating_face, validate_arrays
from .validation import first_invalid_face as _numpy_face_checks

__all__ = ["Mesh", "as_mesh", "validate_arrays", "first_non_finite", "first_invalid_face",
           "first_bad_index", "first_repeating_face"]



def first_invalid_face(F: np.ndarray, n: int) -> tuple[int, int]:
    """The first face of ``F`` (m, 3) int64 with an index outside ``[0, n)``, and, when
    every index is valid, the first that repeats a vertex; -1 for none.

    The numpy passes of :func:`meshsmooth.validation.first_invalid_face` below
    :data:`meshsmooth.kernels.KERNELS_FROM` faces, one compiled pass
    (:mod:`meshsmooth.kernels.face_checks`, imported then) from there (the same answer).
    """
    if len(F) < KERNELS_FROM:
        return _numpy_face_checks(F, n)
    from .kernels.face_checks import first_invalid_face as one_pass

    bad, repeat = one_pass(F, n)
    return bad, repeat if bad < 0 else -1


class Mesh:
    """A triangle mesh: validated positions, faces, and topology computed once.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
    faces : array_like, shape (m, 3)
    attributes : Attributes, optional
        Colours, scalars, texture coordinates, materials (:mod:`meshsmooth.attributes`);
        checked against the vertex and face counts.

    Attributes
    ----------
    V : (n, 3) float64 array, read-only
        Read-only because the topology is cached and shared; :attr:`vertices` is a
        writable copy, and the ``to_*`` methods hand other libraries writable copies.
    F : (m, 3) int64 array, read-only
    topology : Topology
        Cached connectivity, shared by every mesh derived with :meth:`with_vertices`.
    attributes : Attributes
        Empty (false) for a plain mesh; handed on by :meth:`with_vertices`.

    Notes
    -----
    Boundaries, non-manifold edges, unreferenced vertices and zero-area faces are allowed;
    :meth:`summary` reports them.

    Examples
    --------
    >>> import numpy as np
    >>> m = Mesh(np.eye(3), [[0, 1, 2]])
    >>> m.n_vertices, m.n_faces, len(m.topology.boundary_edges)
    (3, 1, 3)
    """

    def __init__(
        self,
        vertices,
        faces,
        *,
        attributes: Attributes | None = None,
        _topology: Topology | None = None,
    ):
        if _topology is None:
            V, F = validate_arrays(vertices, faces, face_checks=first_invalid_face)
            _topology = Topology(F, len(V))
        else:
            V, F = np.array(vertices, dtype=np.float64), _topology.faces
            if V.shape != (_topology.n_vertices, 3):
                raise MeshValidationError(
                    f"vertices must have shape ({_topology.n_vertices}, 3), got {V.shape}"
                )
        V.setflags(write=False)
        F.setflags(write=False)
        self.V = V
        self.F = F
        self.topology = _topology
        if attributes is None:
            attributes = Attributes()
        elif attributes:
            attributes.check(len(V), len(F))
        self.attributes = attributes

    @classmethod
    def _reading(cls, vertices, faces) -> "Mesh":
        """A mesh validated as :class:`Mesh` validates, over read-only views of the arrays
        where they already are C-contiguous float64 and int64 (no copy): for a caller that
        keeps neither the mesh nor anything of it once it returns (``smooth(V, F)``, which
        returns new positions)."""
        V, F = validate_arrays(vertices, faces, face_checks=first_invalid_face, copy=False)
        return cls._from_checked(V, F)

    @classmethod
    def _from_checked(cls, V: np.ndarray, F: np.ndarray,
                      topology: Topology | None = None,
                      attributes: Attributes | None = None) -> "Mesh":
        """A mesh of arrays the caller has already validated and owns (no copy, no check):
        (n, 3) float64 and (m, 3) int64, as :func:`validate_arrays` would return them
        (``F`` is ``topology.faces`` when a topology is given), and attributes already
        checked against them."""
        mesh = cls.__new__(cls)
        V.setflags(write=False)
        F.setflags(write=False)
        mesh.V, mesh.F = V, F
        mesh.topology = Topology(F, len(V)) if topology is None else topology
        mesh.attributes = Attributes() if attributes is None else attributes
        return mesh

    def with_vertices(self, vertices) -> "Mesh":
        """A new mesh with the same faces, topology and attributes and new positions (n, 3)."""
        V = np.array(vertices, dtype=np.float64)
        if V.shape != self.V.shape:
            raise MeshValidationError(f"vertices must have shape {self.V.shape}, got {V.shape}")
        i = first_non_finite(V)
        if i >= 0:
            raise MeshValidationError(f"vertex {i} has a non-finite coordinate {V[i].tolist()}")
        return Mesh._from_checked(V, self.F, self.topology, self.attributes)

    @property
    def n_vertices(self) -> int:
        return len(self.V)

    @property
    def n_faces(self) -> int:
        return len(self.F)

    @cached_property
    def face_areas(self) -> np.ndarray:
        """Area of each face, shape (m,)."""
        return geometry.face_areas(self.V, self.F)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Unit normal of each face, shape (m, 3); zero for zero-area faces."""
        return geometry.face_normals(self.V, self.F)

    @cached_property
    def mean_edge_length(self) -> float:
        """Mean length of the unique edges (NaN without edges), in one compiled pass over the
        vertex rings (:func:`meshsmooth.kernels.discrepancy.mean_edge_length`, the scale of
        the automatic stop: no edge list built)."""
        from .kernels.discrepancy import mean_edge_length

        return mean_edge_length(self.topology.vertex_rings, self.V)

    @property
    def bbox_diagonal(self) -> float:
        return geometry.bbox_diagonal(self.V)

    def degenerate_faces(self, rtol: float = 1e-12) -> np.ndarray:
        """Indices of faces whose area is at most ``rtol`` times their longest edge squared."""
        e = self.V[self.F] - self.V[np.roll(self.F, -1, axis=1)]
        longest2 = (e**2).sum(axis=2).max(axis=1)
        return np.flatnonzero(self.face_areas <= rtol * longest2)

    def summary(self) -> dict:
        """Counts and sizes that describe the mesh, as printed by ``meshsmooth info``."""
        t = self.topology
        return {
            "vertices": self.n_vertices,
            "faces": self.n_faces,
            "boundary_edges": int(len(t.boundary_edges)),
            "non_manifold_edges": int(len(t.non_manifold_edges)),
            "degenerate_faces": int(len(self.degenerate_faces())),
            "unreferenced_vertices": int(np.count_nonzero(~t.referenced_vertices)),
            "components": t.n_components,
            "mean_edge_length": self.mean_edge_length,
            "bbox_diagonal": self.bbox_diagonal,
        }

    # -- other libraries (meshsmooth.peers) ------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """A new writable copy of :attr:`V`, shape (n, 3) float64."""
        return np.array(self.V)

    @property
    def faces(self) -> np.ndarray:
        """A new writable copy of :attr:`F`, shape (m, 3) int64."""
        return np.array(self.F)

    def to_trimesh(self):
        """A new ``trimesh.Trimesh`` (see :func:`meshsmooth.peers.to_trimesh`)."""
        from .peers import to_trimesh

        return to_trimesh(self)

    def to_open3d(self, *, tensor: bool = False):
        """A new Open3D ``TriangleMesh``, legacy or ``tensor=True`` (see
        :func:`meshsmooth.peers.to_open3d`)."""
        from .peers import to_open3d

        return to_open3d(self, tensor=tensor)

    def to_pyvista(self):
        """A new ``pyvista.PolyData`` (see :func:`meshsmooth.peers.to_pyvista`)."""
        from .peers import to_pyvista

        return to_pyvista(self)

    def to_meshio(self):
        """A new ``meshio.Mesh`` (see :func:`meshsmooth.peers.to_meshio`)."""
        from .peers import to_meshio

        return to_meshio(self)

    def __repr__(self) -> str:
        return f"Mesh(n_vertices={self.n_vertices}, n_faces={self.n_faces})"


def as_mesh(obj, what: str = "mesh") -> Mesh:
    """A :class:`Mesh` from a Mesh (returned as it is), a ``(V, F)`` pair or another
    library's mesh (trimesh, Open3D legacy and tensor, PyVista, meshio; read by
    :mod:`meshsmooth.peers` without importing them), validated and copied: the one coercion
    of the API.

    Parameters
    ----------
    obj : Mesh, (V, F) pair, trimesh.Trimesh, open3d TriangleMesh, pyvista.PolyData or \
meshio.Mesh
    what : str
        What the argument is, for the error message (``"reference mesh"``).

    Raises
    ------
    MeshValidationError
        ``"<what> must be a Mesh, a (V, F) pair, ..., got <type>"`` (also a ``TypeError``),
        or what is wrong with the arrays, prefixed by ``what``.

    Examples
    --------
    >>> as_mesh(([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])).n_faces
    1
    >>> as_mesh(3, "test mesh")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    meshsmooth.peers.NotAMeshError: test mesh must be a Mesh, a (V, F) pair, ... got int
    """
    if isinstance(obj, Mesh):
        return obj
    from .peers import mesh_arrays

    V, F = mesh_arrays(obj, what)
    try:
        return Mesh(V, F)
    except MeshValidationError as exc:
        raise MeshValidationError(f"{what}: {exc}") from None
