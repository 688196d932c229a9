"""Moving the vertices to a field of target face normals: the shared Step 2 of the
two-stage denoisers.

Given unit target normals ``m_T`` (one per face), each iteration moves every free vertex by

    x_i <- x_i + 1/|F_i| sum_{T in F_i} m_T (m_T . (c_T - x_i)),

``F_i`` the faces around vertex ``i`` and ``c_T`` the centroid of ``T`` at the current
positions: each face pulls the vertex onto the plane through its centroid orthogonal to its
target normal, and the vertex moves by the mean of those pulls. It is a gradient-descent step
on ``sum_T sum_{i in T} (m_T . (x_i - c_T))^2`` (Taubin 2001; Sun et al. 2007, eq. (9)), the
"vertex update" of Sun et al.'s method and of the bilateral, guided and L0 normal filters
built on it.

A mesh whose face normals already equal the targets is a fixed point: every ``x_i - c_T`` lies
in the plane of ``T``, orthogonal to ``m_T``. Every move is a combination of the target
normals, so a planar mesh stays in its plane when the targets are its normal.

:meth:`VertexUpdate.step` and :meth:`VertexUpdate.run` run the kernel of
:mod:`meshsmooth.kernels.normal_fields`; :meth:`VertexUpdate.reference_step` is the numpy
(scipy.sparse) reference it is tested against.

References
----------
G. Taubin, "Linear anisotropic mesh filtering", IBM Research Report RC22213, 2001.
X. Sun, P. L. Rosin, R. R. Martin, F. C. Langbein, "Fast and effective feature-preserving
mesh denoising", IEEE TVCG 13(5), 2007, Sec. 3.2.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["vertex_update", "VertexUpdate"]


class VertexUpdate:
    """The vertex update precomputed for one connectivity.

    Parameters
    ----------
    F : (m, 3) int array
        Faces.
    n_vertices : int
    fixed : (n,) bool array, optional
        Vertices that never move (default none). Unreferenced vertices never move either.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.1]])
    >>> F = np.array([[0, 1, 2], [1, 3, 2]])
    >>> up = VertexUpdate(F, 4)
    >>> targets = np.tile([0., 0, 1], (2, 1))
    >>> W = up.run(V, targets, 200)
    >>> bool(np.ptp(W[:, 2]) < 1e-6)          # the two faces end up in one plane z = const
    True
    """

    def __init__(self, F: np.ndarray, n_vertices: int, fixed: np.ndarray | None = None):
        import scipy.sparse as sp

        from ..topology import Topology

        F = np.asarray(F, dtype=np.int64)
        m = len(F)
        rows = F.ravel()
        cols = np.repeat(np.arange(m), 3)
        #: (n, m) vertex-face incidence, as CSR
        self.incidence = sp.csr_matrix(
            (np.ones(3 * m), (rows, cols)), shape=(n_vertices, m)
        )
        counts = np.asarray(self.incidence.sum(axis=1)).ravel()
        self.F = F
        self.free = counts > 0
        if fixed is not None:
            self.free &= ~np.asarray(fixed, dtype=bool)
        self._inv_count = np.where(counts > 0, 1.0 / np.maximum(counts, 1), 0.0)
        self._vertex_faces = Topology(F, n_vertices).vertex_faces
        self._movable = self.free.astype(np.uint8)
        self._next_corners = None

    def step(self, V: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """One update of all free vertices (compiled kernel).

        Parameters
        ----------
        V : (n, 3) float array
            Current positions (not modified).
        targets : (m, 3) float array
            Unit target normal of each face (a zero row: the face does not pull).

        Returns
        -------
        (n, 3) float array
            New positions; fixed and unreferenced vertices unchanged.
        """
        from ..kernels.normal_fields import vertex_fit

        X = np.ascontiguousarray(V, dtype=np.float64)
        return vertex_fit(X, np.ascontiguousarray(targets, dtype=np.float64),
                          self._vertex_faces, self._corners, self._movable,
                          out=np.empty_like(X))

    @property
    def _corners(self) -> np.ndarray:
        """The two other corners of each face at each vertex (3m, 2), in the order of
        ``vertex_faces``: computed on the first step, the same for every step."""
        if self._next_corners is None:
            from ..kernels.connectivity import next_corners

            self._next_corners = next_corners(self._vertex_faces, self.F)
        return self._next_corners

    def reference_step(self, V: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """:meth:`step` with numpy and scipy.sparse (its reference): same arguments and
        result."""
        F = self.F
        c = V[F].mean(axis=1)                                   # (m, 3) centroids
        # sum over T of m_T (m_T . c_T) - m_T (m_T . x_i) for every corner (i, T)
        mc = np.einsum("ij,ij->i", targets, c)                  # (m,)
        pull_const = self.incidence @ (targets * mc[:, None])   # (n, 3)
        # sum_T m_T m_T^T x_i: the per-vertex sum of outer products applied to x_i
        outer = (targets[:, :, None] * targets[:, None, :]).reshape(len(F), 9)
        S = (self.incidence @ outer).reshape(-1, 3, 3)          # (n, 3, 3)
        pull = pull_const - np.einsum("ijk,ik->ij", S, V)
        out = V.copy()
        out[self.free] += self._inv_count[self.free, None] * pull[self.free]
        return out

    def run(self, V: np.ndarray, targets: np.ndarray, iterations: int, *,
            reference: bool = False) -> np.ndarray:
        """``iterations`` updates towards fixed ``targets``; returns new positions.

        Parameters
        ----------
        V : (n, 3) float array
        targets : (m, 3) float array
        iterations : int
        reference : bool
            Use :meth:`reference_step` (numpy) instead of the kernel.
        """
        step = self.reference_step if reference else self.step
        X = np.array(V, dtype=np.float64)
        targets = np.ascontiguousarray(targets, dtype=np.float64)
        for _ in range(int(iterations)):
            X = step(X, targets)
        return X


def vertex_update(V: np.ndarray, F: np.ndarray, targets: np.ndarray, iterations: int, *,
                  fixed: np.ndarray | None = None) -> np.ndarray:
    """Move the vertices towards target face normals (one-shot :class:`VertexUpdate`).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    targets : (m, 3) float array
        Unit target normals.
    iterations : int
        Number of updates.
    fixed : (n,) bool array, optional

    Returns
    -------
    (n, 3) float array
    """
    return VertexUpdate(F, len(V), fixed).run(V, targets, iterations)
