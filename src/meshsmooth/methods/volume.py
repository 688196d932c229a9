"""The enclosed volume of a mesh and the volume constraints of the explicit filters.

The volume is the signed volume of the cones from a reference point ``r`` over the faces,
``sum_f det(a - r, b - r, c - r) / 6``. For a closed, consistently oriented mesh it does not
depend on ``r`` and is the enclosed volume; for a surface with a boundary ``r`` matters, and
meshsmooth takes the mean of the input's referenced vertices, so that the constraint is
invariant under rigid motions (trimesh's divergence-theorem volume integrates ``x n_x``
only, which for such a surface changes when the mesh is rotated).

Two constraints use it (see docs/choices.md):

* :class:`VolumeConstraint`, ``laplacian(volume_constraint=True)`` as trimesh's
  ``filter_laplacian``: after each step the movable vertices are scaled by
  ``(V_0 / V)^(1/3)`` about the centre of mass of the input (the centroid of the cone
  solid; trimesh's ``center_mass``). Fixed vertices stay, so with a fixed boundary the
  volume is restored only approximately.
* :class:`NormalVolumeConstraint`, ``mutable-diffusion(volume_constraint=True)`` as
  trimesh's ``filter_mut_dif_laplacian``: after each step the movable vertices move along
  the vertex normals by ``slope * (V_0 - V)``, with the finite-difference slope
  ``eps / (V(x_1 + eps n) - V(x_1))`` taken at the first step from the input.

References
----------
M. Desbrun, M. Meyer, P. Schröder and A. H. Barr, "Implicit fairing of irregular meshes
using diffusion and curvature flow", SIGGRAPH 1999, Sec. 3.2 (rescaling to the initial
volume).
"""

from __future__ import annotations

import numpy as np

from ..kernels.peer_filters import add_along, scale_rows, volume_moments
from .base import Param, ParameterError, SmoothingError

__all__ = ["VOLUME_CONSTRAINT", "cone_volume", "reference_point", "check_encloses_volume",
           "VolumeConstraint", "NormalVolumeConstraint"]

VOLUME_CONSTRAINT = Param(
    "volume_constraint", False,
    "restore the input's enclosed volume after every step",
    kind="bool", peer="trimesh: volume_constraint",
)

#: A volume below this fraction of the cubed bounding-box diagonal counts as zero.
_VOLUME_FLOOR = 1e-12


def cone_volume(V: np.ndarray, F: np.ndarray, r) -> tuple[float, np.ndarray]:
    """Signed volume of the cones from ``r`` (3,) over the faces ``F`` (m, 3) at positions
    ``V`` (n, 3), and the centroid of that solid (``r`` when the volume is 0): the numpy
    reference of :func:`meshsmooth.kernels.peer_filters.volume_moments`."""
    r = np.asarray(r, dtype=np.float64)
    a, b, c = V[F[:, 0]] - r, V[F[:, 1]] - r, V[F[:, 2]] - r
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    total = det.sum()
    if total == 0:
        return 0.0, r.copy()
    return float(total / 6.0), r + (det[:, None] * (a + b + c)).sum(axis=0) / (4.0 * total)


def reference_point(mesh) -> np.ndarray:
    """(3,) mean of the referenced vertices of ``mesh``: the apex of the volume's cones."""
    used = mesh.topology.referenced_vertices
    return mesh.V[used].mean(axis=0) if used.any() else np.zeros(3)


def _input_volume(smoother) -> tuple[float, np.ndarray, np.ndarray]:
    """``(V_0, centre, r)`` of the smoother's (read-only) mesh, computed once per smoother:
    the check at set-up and the constraint built later share it."""
    known = smoother.__dict__.get("_input_volume")
    if known is not None:
        return known
    mesh = smoother.mesh
    r = reference_point(mesh)
    volume, centre = cone_volume(mesh.V, mesh.F, r)
    if not abs(volume) > _VOLUME_FLOOR * mesh.bbox_diagonal**3:
        raise ParameterError(
            f"{smoother.name}: volume_constraint needs a mesh that encloses a volume; this "
            f"one encloses {volume:.3g}"
        )
    smoother.__dict__["_input_volume"] = volume, centre, r
    return volume, centre, r


def check_encloses_volume(smoother) -> None:
    """Refuse, with a :class:`~meshsmooth.methods.base.ParameterError`, a smoother whose mesh
    encloses no volume to keep (as building its constraint would, later)."""
    _input_volume(smoother)


class VolumeConstraint:
    """Rescaling of the movable vertices to the input's volume, about its centre of mass.

    Parameters
    ----------
    smoother : Smoother
        Its mesh gives the target volume ``V_0``, the centre and the reference point; its
        ``_topo`` (a CompactTopology) the faces (in their input order) and the movable rows.
    """

    def __init__(self, smoother):
        self.name = smoother.name
        self.volume, self.centre, self.r = _input_volume(smoother)
        self._smoother = smoother  # its kernels' connectivity may be built later (_plan)

    @property
    def _topo(self):
        return self._smoother._topo

    def _factor(self, volume: float) -> float:
        ratio = self.volume / volume if volume != 0 else -1.0
        if not ratio > 0:
            raise SmoothingError(
                f"{self.name}: the enclosed volume vanished or changed sign ({volume:.3g}); "
                "volume_constraint cannot restore it (try a smaller step size)"
            )
        return ratio ** (1.0 / 3.0)

    def apply(self, X: np.ndarray) -> np.ndarray:
        """Rescale internal positions ``X`` (n, 3) in place; returns ``X``."""
        volume, _ = volume_moments(X, self._topo.input_faces, self.r)
        return scale_rows(X, self._topo.movable, self.centre, self._factor(volume))

    def reference(self, V: np.ndarray, F: np.ndarray, free: np.ndarray) -> np.ndarray:
        """The same on positions ``V`` (n, 3) in the input numbering (numpy); a new array."""
        volume, _ = cone_volume(V, F, self.r)
        out = V.copy()
        out[free] = self.centre + self._factor(volume) * (V[free] - self.centre)
        return out


class NormalVolumeConstraint:
    """Displacement of the movable vertices along fixed vertex normals towards the input's
    volume: ``x <- x + n * slope * (V_0 - V(x))``.

    Parameters
    ----------
    smoother : Smoother
        As for :class:`VolumeConstraint`.
    normals : (n, 3) array
        Vertex normals, internal numbering.
    first_step : (n, 3) array
        Internal positions after the first step from the input (without the constraint),
        where the slope is taken.
    eps : float
        Finite-difference displacement of the slope.
    """

    def __init__(self, smoother, normals, first_step, eps: float):
        self.name = smoother.name
        self.volume, _, self.r = _input_volume(smoother)
        self._topo = smoother._topo
        self.normals = normals
        v1, _ = volume_moments(first_step, self._topo.input_faces, self.r)
        moved = add_along(first_step.copy(), np.ones(len(first_step), np.uint8), normals, eps)
        v2, _ = volume_moments(moved, self._topo.input_faces, self.r)
        change = v2 - v1
        self.slope = eps / change if change != 0 else 0.0

    def apply(self, X: np.ndarray) -> np.ndarray:
        """Correct internal positions ``X`` (n, 3) in place; returns ``X``."""
        volume, _ = volume_moments(X, self._topo.input_faces, self.r)
        return add_along(X, self._topo.movable, self.normals, self.slope * (self.volume - volume))

    def reference(self, V: np.ndarray, F: np.ndarray, free: np.ndarray,
                  normals: np.ndarray) -> np.ndarray:
        """The same on positions ``V`` (n, 3) in the input numbering, with ``normals`` in that
        numbering (numpy); a new array."""
        volume, _ = cone_volume(V, F, self.r)
        out = V.copy()
        out[free] += normals[free] * (self.slope * (self.volume - volume))
        return out
