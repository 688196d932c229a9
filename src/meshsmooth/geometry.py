"""Geometric quantities of a triangle mesh: pure functions of the vertex positions.

All functions take vertex positions ``V`` of shape (n, 3) and faces ``F`` of shape (m, 3)
and return new arrays. Zero-area faces never produce NaN: their normal is the zero vector.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "face_cross_products",
    "face_areas",
    "face_normals",
    "unit_face_normals",
    "vertex_normals",
    "vertex_areas",
    "surface_area",
    "edge_lengths",
    "mean_edge_length",
    "bbox_diagonal",
    "face_centroids",
    "enclosed_volume",
]


def face_cross_products(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Cross products ``(p1 - p0) x (p2 - p0)`` of each face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    (m, 3) float array
        Twice the area times the unit normal of each face (counter-clockwise orientation).
    """
    p0 = V[F[:, 0]]
    return np.cross(V[F[:, 1]] - p0, V[F[:, 2]] - p0)


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area of each face, shape (m,)."""
    return 0.5 * np.linalg.norm(face_cross_products(V, F), axis=1)


def unit_face_normals(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas of the faces.

    Returns
    -------
    normals : (m, 3) float array
        Unit orientation normals; the zero vector for zero-area faces.
    areas : (m,) float array
    """
    c = face_cross_products(V, F)
    double_area = np.linalg.norm(c, axis=1)
    normals = np.zeros_like(c)
    nz = double_area > 0
    normals[nz] = c[nz] / double_area[nz, None]
    return normals, 0.5 * double_area


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit orientation normal of each face, shape (m, 3); zero for zero-area faces."""
    return unit_face_normals(V, F)[0]


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (n, 3).

    The normal of a vertex is the sum of ``A(T) n(T)`` over its incident faces T, normalized.
    Where that sum vanishes (unreferenced vertices, vertices of zero-area faces only, or
    exact cancellation) the normal is the zero vector, never NaN.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    """
    cross = face_cross_products(V, F)  # 2 A(T) n(T)
    idx = F.ravel()
    w = np.repeat(cross, 3, axis=0)
    s = np.stack([np.bincount(idx, weights=w[:, k], minlength=len(V)) for k in range(3)], axis=1)
    length = np.sqrt(s[:, 0] * s[:, 0] + s[:, 1] * s[:, 1] + s[:, 2] * s[:, 2])
    out = np.zeros_like(s)
    nz = length > 0.0
    out[nz] = s[nz] / length[nz, None]
    return out


def vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Sum of the areas of the faces incident with each vertex, shape (n,).

    This is A(P) of eq. (4) of the paper; unreferenced vertices get 0.
    """
    a = face_areas(V, F)
    return np.bincount(F.ravel(), weights=np.repeat(a, 3), minlength=len(V))


def surface_area(V: np.ndarray, F: np.ndarray) -> float:
    """Total area of the mesh."""
    return float(face_areas(V, F).sum())


def edge_lengths(V: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Length of each edge, shape (k,), for ``edges`` of shape (k, 2)."""
    return np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1)


def mean_edge_length(V: np.ndarray, F: np.ndarray) -> float:
    """Mean length of the unique edges of the mesh (as
    :attr:`meshsmooth.mesh.Mesh.mean_edge_length`)."""
    from .kernels.discrepancy import mean_edge_length as ring_mean
    from .topology import Topology

    return ring_mean(Topology(np.asarray(F), len(V)).vertex_rings, V)


def bbox_diagonal(V: np.ndarray) -> float:
    """Length of the diagonal of the axis-aligned bounding box of ``V``."""
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def face_centroids(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Centroid of each face, shape (m, 3)."""
    return V[F].mean(axis=1)


def enclosed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Signed volume enclosed by a closed, consistently oriented mesh (divergence theorem)."""
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6.0)
