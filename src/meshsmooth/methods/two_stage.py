"""The frame of the two-stage denoisers: filter the face normals, then move the vertices.

One *iteration* of a two-stage method (``sun07``, ``bilateral-normal``) is

1. one filtering pass over the unit face normals of the current mesh, giving target normals
   ``m_T`` (the method's own filter, :meth:`TwoStageSmoother.filter_normals`);
2. ``vertex_steps`` steps of the shared vertex update towards ``m_T``
   (:class:`~meshsmooth.methods.vertex_update.VertexUpdate`).

The articles describe a run as ``n1`` normal passes on a fixed mesh followed by ``n2``
vertex steps; here the normals of each pass are those of the mesh the previous iteration
left, so that the study's error curves (one point per iteration) follow the process. The
articles' per-run iteration counts are the classes' ``default_iterations``.

:meth:`TwoStageSmoother.reference_step` runs the same iteration with the numpy filter and the
numpy vertex update, the reference of the kernel path.
"""

from __future__ import annotations

import numpy as np

from ..geometry import face_centroids, unit_face_normals
from .base import Param, Smoother, positive
from .vertex_update import VertexUpdate

__all__ = ["TwoStageSmoother", "VERTEX_STEPS", "weighted_ring_mean", "ring_pairs",
           "unit_rows"]


def VERTEX_STEPS(default: int) -> Param:
    """The ``vertex_steps`` parameter (vertex-update steps per iteration) with a default."""
    return Param("vertex_steps", default, "vertex-update steps towards the filtered normals "
                 "per iteration", kind="int", check=positive, requirement=">= 1")


def ring_pairs(face_rings) -> tuple[np.ndarray, np.ndarray]:
    """Row (face ``T``) and column (face ``S`` of ``N(T)``) of every entry of a ring CSR."""
    indptr, indices = face_rings
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    return rows, np.asarray(indices, dtype=np.int64)


def weighted_ring_mean(normals: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                       w: np.ndarray) -> np.ndarray:
    """``normalize(sum_{S in N(T)} w_TS n_S)`` for every face ``T``, in numpy.

    Parameters
    ----------
    normals : (m, 3) float array
    rows, cols : (k,) int arrays
        :func:`ring_pairs`.
    w : (k,) float array
        Weight of each pair.

    Returns
    -------
    (m, 3) float array
        Unit vectors; a face whose weighted sum vanishes keeps its own normal.
    """
    m = len(normals)
    s = np.stack([np.bincount(rows, weights=w * normals[cols, c], minlength=m)
                  for c in range(3)], axis=1)
    return unit_rows(s, normals)


def unit_rows(s: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Rows of ``s`` (k, 3) normalized; a zero row takes the row of ``fallback`` instead."""
    norm = np.sqrt(np.einsum("ij,ij->i", s, s))
    out = np.array(fallback, dtype=np.float64)
    ok = norm > 0
    out[ok] = s[ok] / norm[ok, None]
    return out


class TwoStageSmoother(Smoother):
    """A normal filter (Step 1) followed by the shared vertex update (Step 2).

    Subclasses implement :meth:`filter_normals` (kernel path) and
    :meth:`reference_filter_normals` (numpy) and declare a ``vertex_steps`` parameter.
    """

    family = "normal filters"
    auto_plateau = 0.005  # their D levels off while E_n still falls (AUTOSTOP.md)
    auto_partial_step = False  # a fraction of a fit to filtered normals is no filter

    #: iterations of a default run, from the article (``None``: the article gives none)

    def _setup(self) -> None:
        mesh = self.mesh
        self.vertex_update = VertexUpdate(mesh.F, mesh.n_vertices, self.fixed)
        self._setup_filter()

    def _setup_filter(self) -> None:
        """Precompute what the filter needs (called once)."""

    def face_data(self, V: np.ndarray, *, reference: bool = False):
        """Unit normals (m, 3), areas (m,) and centroids (m, 3) of the faces at ``V`` (by the
        kernel, or by :mod:`meshsmooth.geometry` with ``reference``)."""
        F = self.mesh.F
        if not reference:
            from ..kernels.normal_fields import face_geometry

            return face_geometry(V, F)
        normals, areas = unit_face_normals(V, F)
        return normals, areas, face_centroids(V, F)

    def filter_normals(self, V: np.ndarray) -> np.ndarray:
        """Step 1 on the kernels: target unit normals (m, 3) for positions ``V``."""
        raise NotImplementedError

    def reference_filter_normals(self, V: np.ndarray) -> np.ndarray:
        """Step 1 in numpy, the reference of :meth:`filter_normals`."""
        raise NotImplementedError

    def _step(self, V: np.ndarray) -> np.ndarray:
        targets = self.filter_normals(V)
        return self.vertex_update.run(V, targets, self.params["vertex_steps"])

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration with the numpy filter and vertex update (fixed vertices not yet put
        back)."""
        targets = self.reference_filter_normals(V)
        return self.vertex_update.run(V, targets, self.params["vertex_steps"], reference=True)
