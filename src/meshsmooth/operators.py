"""Discrete Laplace operators and mass matrices as scipy.sparse matrices.

Two families are provided:

* the *averaging* Laplacians used by the explicit filters (Laplacian flow, Taubin,
  bilaplacian): ``(L x)_i = sum_j w_ij x_j / sum_j w_ij - x_i`` with uniform (umbrella),
  inverse-distance (Fujiwara) or cotangent weights ``w_ij``;
* the symmetric cotangent *stiffness* matrix with a lumped mass matrix (Voronoi/mixed or
  barycentric), used by implicit mean curvature flow.

Every matrix is sized from the vertex count; unreferenced vertices (and vertices passed as
``fixed``) get zero rows in the averaging Laplacians, so that ``x + lam * L x`` leaves them
where they are.

Guards against degenerate triangles
-----------------------------------
* The cotangent of a corner is ``dot / |cross|`` where ``|cross|`` is floored at
  ``1e-8`` times the larger squared length of the two edges at the corner; a corner whose
  two edges both have zero length gets cotangent 0. Cotangents therefore stay below 1e8 in
  magnitude and never become inf or NaN.
* Inverse-distance weights use ``1 / max(|e|, 1e-8 * mean edge length)``.
* A row of an averaging Laplacian whose weight sum is not above ``1e-8`` times the sum of
  the absolute values of its per-corner contributions (possible with the signed cotangent
  weights of obtuse triangles) falls back to uniform weights for that row. The per-corner
  sum of vertex ``i`` is ``sum |cot| / 2`` over the corners of its incident faces that are
  not at ``i`` (each such corner is opposite an edge at ``i``); it bounds the sum of the
  absolute edge weights from above and can be computed vertex by vertex from the incident
  faces alone, as the kernels of :mod:`meshsmooth.kernels.averaging` do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:  # annotations only: the kernels import this module, and topology them;
    import scipy.sparse as sp  # scipy is imported where a matrix is built (~0.1 s of start-up)

    from .topology import Topology


__all__ = [
    "WEIGHTS",
    "corner_cotangents",
    "edge_weights",
    "averaging_laplacian",
    "cotangent_stiffness",
    "mass_matrix",
]

WEIGHTS = ("uniform", "inverse-distance", "cotangent")
Weights = Literal["uniform", "inverse-distance", "cotangent"]

_COT_FLOOR = 1e-8
_LENGTH_FLOOR = 1e-8
_ROW_SUM_FLOOR = 1e-8


def corner_cotangents(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Cotangent of the angle at each corner of each face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    (m, 3) float array
        ``cot[f, c]`` is the cotangent of the angle of face ``f`` at corner ``c``; finite for
        degenerate faces (see the module notes).
    """
    P = V[F]
    cot = np.empty((len(F), 3))
    for c in range(3):
        a = P[:, (c + 1) % 3] - P[:, c]
        b = P[:, (c + 2) % 3] - P[:, c]
        dot = np.einsum("ij,ij->i", a, b)
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        scale = np.maximum(np.einsum("ij,ij->i", a, a), np.einsum("ij,ij->i", b, b))
        denom = np.maximum(cross, _COT_FLOOR * scale)
        cot[:, c] = np.divide(dot, denom, out=np.zeros_like(dot), where=denom > 0)
    return cot


def edge_weights(V: np.ndarray, topology: Topology, weights: Weights = "uniform") -> np.ndarray:
    """Weight of each unique edge of ``topology.edges``.

    Parameters
    ----------
    V : (n, 3) float array
    topology : Topology
    weights : {"uniform", "inverse-distance", "cotangent"}
        ``uniform``: 1; ``inverse-distance``: 1 / |e| (Fujiwara, used by Taubin 1995);
        ``cotangent``: (cot alpha + cot beta) / 2 over the faces incident with the edge
        (Desbrun et al. 1999).

    Returns
    -------
    (k,) float array
    """
    E = topology.edges
    if weights == "uniform":
        return np.ones(len(E))
    if weights == "inverse-distance":
        length = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
        floor = _LENGTH_FLOOR * max(float(length.mean()), np.finfo(float).tiny)
        return 1.0 / np.maximum(length, floor)
    if weights == "cotangent":
        cot = corner_cotangents(V, topology.faces)
        # half-edge 3f + c goes from corner c to c+1; the opposite corner is c+2
        opposite = cot[:, [2, 0, 1]].ravel()
        return 0.5 * np.bincount(topology.halfedge_to_edge, weights=opposite, minlength=len(E))
    raise ValueError(f"unknown weights {weights!r}; valid: {', '.join(WEIGHTS)}")


def averaging_laplacian(
    V: np.ndarray,
    topology: Topology,
    weights: Weights = "uniform",
    *,
    fixed: np.ndarray | None = None,
) -> sp.csr_matrix:
    """Normalized averaging Laplacian ``L = D^-1 W - I`` of a mesh with a given topology.

    Parameters
    ----------
    V : (n, 3) float array
    topology : Topology
    weights : {"uniform", "inverse-distance", "cotangent"}
    fixed : (n,) bool array, optional
        Vertices whose rows are set to zero (they do not move under ``x + lam * L x``).

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
        Rows of ``L + I`` sum to one (zero rows for fixed and unreferenced vertices).
    """
    import scipy.sparse as sp

    A = topology.vertex_adjacency
    n = topology.n_vertices
    rows = topology.adjacency_rows
    w = edge_weights(V, topology, weights)[topology.adjacency_edge_index]
    row_sum = np.bincount(rows, weights=w, minlength=n)
    if weights == "cotangent":
        abs_sum = _corner_abs_sums(V, topology.faces, n)
        bad = (row_sum <= _ROW_SUM_FLOOR * abs_sum) & (abs_sum > 0)
        if bad.any():
            w = np.where(bad[rows], 1.0, w)
            row_sum = np.bincount(rows, weights=w, minlength=n)
    keep = row_sum > 0
    if fixed is not None:
        keep &= ~np.asarray(fixed, dtype=bool)
    inv = np.zeros(n)
    inv[keep] = 1.0 / row_sum[keep]
    W = sp.csr_matrix((w * inv[rows], A.indices, A.indptr), shape=(n, n))
    return (W - sp.diags(keep.astype(float))).tocsr()


def _corner_abs_sums(V: np.ndarray, F: np.ndarray, n: int) -> np.ndarray:
    """Per vertex, ``sum |cot| / 2`` over the corners of its faces opposite an edge at it."""
    half = 0.5 * np.abs(corner_cotangents(V, F)).ravel()
    # corner c of face f is opposite the edge joining corners c + 1 and c + 2
    return (np.bincount(F[:, [1, 2, 0]].ravel(), weights=half, minlength=n)
            + np.bincount(F[:, [2, 0, 1]].ravel(), weights=half, minlength=n))


def cotangent_stiffness(V: np.ndarray, F: np.ndarray, n_vertices: int | None = None) -> sp.csr_matrix:
    """Symmetric cotangent stiffness matrix, with libigl's sign convention.

    ``K_ij = (cot alpha_ij + cot beta_ij) / 2`` for an edge (i, j) and
    ``K_ii = -sum_j K_ij``: symmetric, negative semi-definite, zero row sums; equal to
    ``igl.cotmatrix(V, F)``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    n_vertices : int, optional
        Size of the matrix (default ``len(V)``).

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
    """
    import scipy.sparse as sp

    n = len(V) if n_vertices is None else n_vertices
    cot = 0.5 * corner_cotangents(V, F)
    # the edge opposite corner c joins corners c+1 and c+2
    i = F[:, [1, 2, 0]].ravel()
    j = F[:, [2, 0, 1]].ravel()
    w = cot.ravel()
    rows = np.concatenate([i, j, i, j])
    cols = np.concatenate([j, i, i, j])
    data = np.concatenate([w, w, -w, -w])
    return sp.csr_matrix((data, (rows, cols)), shape=(n, n))


def mass_matrix(
    V: np.ndarray,
    F: np.ndarray,
    kind: Literal["voronoi", "barycentric"] = "voronoi",
    n_vertices: int | None = None,
) -> sp.dia_matrix:
    """Lumped (diagonal) mass matrix.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    kind : {"voronoi", "barycentric"}
        ``voronoi``: the mixed Voronoi area of Meyer et al. 2003 (Voronoi regions for
        non-obtuse triangles; half the area to the obtuse corner and a quarter to the others
        otherwise), as ``igl.massmatrix(..., MASSMATRIX_TYPE_VORONOI)``;
        ``barycentric``: one third of the area of each incident face.
    n_vertices : int, optional

    Returns
    -------
    (n, n) scipy.sparse.dia_matrix
        Its diagonal sums to the surface area.
    """
    import scipy.sparse as sp

    n = len(V) if n_vertices is None else n_vertices
    P = V[F]
    d = np.stack([P[:, (c + 1) % 3] - P[:, (c + 2) % 3] for c in range(3)], axis=1)
    sq = (d**2).sum(axis=2)  # squared length of the edge opposite each corner
    area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    if kind == "barycentric":
        corner = np.repeat(area[:, None] / 3.0, 3, axis=1)
    elif kind == "voronoi":
        cot = corner_cotangents(V, F)
        # Voronoi part of corner c: (|e_{c,c+1}|^2 cot_{c+2} + |e_{c,c+2}|^2 cot_{c+1}) / 8
        corner = np.empty_like(sq)
        for c in range(3):
            c1, c2 = (c + 1) % 3, (c + 2) % 3
            corner[:, c] = (sq[:, c2] * cot[:, c2] + sq[:, c1] * cot[:, c1]) / 8.0
        # obtuse test by the law of cosines: angle at c is obtuse iff opposite^2 > sum of others
        obtuse = np.stack([sq[:, c] > sq[:, (c + 1) % 3] + sq[:, (c + 2) % 3] for c in range(3)], 1)
        any_obtuse = obtuse.any(axis=1)
        corner[any_obtuse] = np.where(obtuse[any_obtuse], 0.5, 0.25) * area[any_obtuse, None]
    else:
        raise ValueError(f"unknown mass matrix kind {kind!r}; valid: voronoi, barycentric")
    diag = np.bincount(F.ravel(), weights=corner.ravel(), minlength=n)
    return sp.diags(diag)
