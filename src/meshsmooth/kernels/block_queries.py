"""Exact closest points of M for blocks of nearby queries far from it: one pass over clusters
of M's faces per block, instead of one descent of a tree per query.

A mesh that shrinks or collapses while it is smoothed (mean curvature flow without volume
preservation, a large time step, a run that diverges) leaves its vertices far from the
reference M, where neither the rings of :mod:`meshsmooth.kernels.proximity` nor its grid can
certify an answer. A spatial tree answers such a point badly: when most of M is about as far
from the point as its closest face (a point near the centre of a sphere), every box comes
within the best distance found and the descent measures nearly every face. Points left over
by a moving mesh are, however, close to one another: the vertices of one small collapsed
blob. This module sorts them along a Morton curve, takes them in blocks of
:data:`QUERY_BLOCK`, and bounds each block at once:

* M's faces are sorted along a Morton curve of their centroids once per reference and cut into
  clusters of :data:`CLUSTER_SIZE`, each with its bounding box (:func:`face_clusters`);
* a block of queries within distance rho of its centre c, each with an upper bound u_i on
  its distance to M (the distance to a face near it, such as the one a local search ended
  at), can only have its closest faces in clusters whose box comes within
  max_i u_i + rho of c: one pass over the clusters per block lists them;
* each query then takes those clusters nearest the centre first, and measures the faces of
  those whose cluster box, plane, own box and plane with edge lines are all nearer than the
  best distance found so far (a face is no nearer than its plane, nor than its box, nor than
  the bound of :mod:`meshsmooth.kernels.proximity`'s notes); it stops at the first cluster
  farther from the centre than the query itself plus that distance.

Both bounds only discard faces that cannot be closer, so the answers are the tree's, to
rounding (ties between equally close faces may be resolved otherwise): the box and plane
tests compare with the best distance without a margin, as the ring search of
:mod:`meshsmooth.kernels.proximity` does, so a face closer by a rounding error of those
bounds may be passed over (the edge lines' bound keeps a margin: it adds no such case).

References
----------
C. Ericson, *Real-Time Collision Detection*, Morgan Kaufmann 2005, Sec. 5.1.5 (closest point
on a triangle) and 7.3.5 (Morton order).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from .jit import kernel, launch, serial_kernel
from .proximity import (MARGIN, _box_d2, _closest_on_packed, _face_bound2, _packed_d2,
                        _plane_distance, _rounding_pad)

__all__ = ["FaceClusters", "face_clusters", "block_closest_points", "morton_order",
           "CLUSTER_SIZE", "QUERY_BLOCK"]

#: Faces per cluster (consecutive along the Morton curve of their centroids).
CLUSTER_SIZE = 16

#: Queries per block (consecutive along the Morton curve of their positions).
QUERY_BLOCK = 32

#: Cells per axis of the Morton curve (10 bits each).
_MORTON_CELLS = 1024


@serial_kernel
def _morton_keys(P, lo, span):  # pragma: no cover - compiled
    """Morton key of each row of ``P`` (k, 3) in a grid of 1024^3 cells over the cube
    ``lo + [0, span]^3``; 30 bits, x in the lowest of each triple."""
    keys = np.empty(P.shape[0], dtype=np.int64)
    scale = (_MORTON_CELLS - 1e-3) / span
    for i in range(P.shape[0]):
        key = 0
        for axis in range(3):
            u = (P[i, axis] - lo[axis]) * scale
            # clamped as a float first: int() of an infinity or NaN is undefined
            c = int(min(max(u, 0.0), _MORTON_CELLS - 1.0)) if u == u else 0
            for bit in range(10):
                key |= ((c >> bit) & 1) << (3 * bit + axis)
        keys[i] = key
    return keys


def morton_order(P: np.ndarray) -> np.ndarray:
    """The rows of ``P`` (k, 3) in Morton order of a grid of 1024^3 cells over the cube of
    their finite coordinates: a stable argsort of their keys, shape (k,) int64 (a NaN
    coordinate counts as the cube's lowest cell on its axis, an infinite one as the lowest
    or the highest)."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    if not len(P):
        return np.zeros(0, dtype=np.int64)
    finite = P[np.isfinite(P).all(axis=1)]
    lo = finite.min(axis=0) if len(finite) else np.zeros(3)
    hi = finite.max(axis=0) if len(finite) else np.ones(3)
    span = float((hi - lo).max())
    span = span if np.isfinite(span) and span > 0.0 else 1.0
    return np.argsort(_morton_keys(P, lo, span), kind="stable")


class FaceClusters(NamedTuple):
    """M's faces in Morton order, cut into clusters with bounding boxes.

    Attributes
    ----------
    order : (m,) int64 array
        ``order[j]`` is the face (row of the packed faces) at sorted position j.
    position : (m,) int64 array
        The inverse: the sorted position of each face.
    packed : (m, 24) float64 array
        The packed faces (:func:`meshsmooth.kernels.proximity.pack_faces`) in that order.
    lo, hi : (c, 3) float64 arrays
        Bounding box of cluster k: the faces at sorted positions ``k * size`` to
        ``(k + 1) * size - 1``.
    size : int
        Faces per cluster (the last one may have fewer).
    """

    order: np.ndarray
    position: np.ndarray
    packed: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    size: int


def face_clusters(packed: np.ndarray, size: int = CLUSTER_SIZE) -> FaceClusters:
    """Sort the packed faces of M along a Morton curve of their centroids and cut them into
    clusters of ``size``.

    Parameters
    ----------
    packed : (m, 24) float64 array
        From :func:`meshsmooth.kernels.proximity.pack_faces`.
    size : int
        Faces per cluster (the last cluster may have fewer).

    Returns
    -------
    FaceClusters
    """
    corners = packed[:, :9].reshape(-1, 3, 3)
    order = morton_order(corners.mean(axis=1))
    sorted_packed = np.ascontiguousarray(packed[order])
    box = sorted_packed[:, :9].reshape(-1, 3, 3)
    firsts = np.arange(0, len(order), size)  # each cluster's first face
    lo = np.ascontiguousarray(np.minimum.reduceat(box.min(axis=1), firsts, axis=0))
    hi = np.ascontiguousarray(np.maximum.reduceat(box.max(axis=1), firsts, axis=0))
    order = order.astype(np.int64)
    position = np.empty_like(order)
    position[order] = np.arange(len(order))
    return FaceClusters(order, position, sorted_packed, lo, hi, int(size))


@serial_kernel(inline="always")
def _corner_box_d2(px, py, pz, tri, S):  # pragma: no cover - compiled
    """Squared distance from p to the bounding box of face S of ``tri`` (packed)."""
    out = 0.0
    for axis in range(3):
        a, b, c = tri[S, axis], tri[S, 3 + axis], tri[S, 6 + axis]
        p = px if axis == 0 else (py if axis == 1 else pz)
        d = max(min(a, b, c) - p, 0.0, p - max(a, b, c))
        out += d * d
    return out


@kernel
def _block_query(points, order, start, face_order, tri, lo, hi, size, block, d2_out,
                 face_out, closest_out):  # pragma: no cover - compiled; see the module notes
    """Blocks of ``block`` queries in ``order``; ``start`` and ``tri`` in sorted positions,
    ``face_order`` maps them back to the packed faces' rows."""
    k, m, n_clusters = order.shape[0], tri.shape[0], lo.shape[0]
    for b in prange(-(-k // block)):
        first, last = b * block, min(k, (b + 1) * block)
        # the block's centre, radius and largest upper bound
        cx = cy = cz = 0.0
        for i in range(first, last):
            q = order[i]
            cx += points[q, 0]
            cy += points[q, 1]
            cz += points[q, 2]
        n = last - first
        cx, cy, cz = cx / n, cy / n, cz / n
        rho, reach = 0.0, 0.0
        upper = np.empty(n)
        for i in range(first, last):
            q = order[i]
            px, py, pz = points[q, 0], points[q, 1], points[q, 2]
            rho = max(rho, np.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2))
            upper[i - first] = _packed_d2(px, py, pz, tri, start[q])
            reach = max(reach, np.sqrt(upper[i - first]))
        reach = (reach + rho) * (1.0 + MARGIN)
        # the clusters that may hold a closest face of some query of the block
        near = np.empty(n_clusters, dtype=np.int64)
        gap = np.empty(n_clusters)
        n_near = 0
        for c in range(n_clusters):
            g = _box_d2(cx, cy, cz, lo, hi, c)
            if g <= reach * reach:
                near[n_near], gap[n_near] = c, g
                n_near += 1
        # nearest first, so that the best distance falls fast and the loop below ends early
        by_gap = np.argsort(gap[:n_near])
        for i in range(first, last):
            q = order[i]
            px, py, pz = points[q, 0], points[q, 1], points[q, 2]
            off = np.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
            pad = _rounding_pad(px, py, pz)
            best, best_at = upper[i - first], start[q]
            for a in by_gap:
                # every later cluster is at least sqrt(gap) - |p - c| from the query
                beyond = np.sqrt(gap[a]) - off
                if beyond > 0.0 and beyond * beyond > best * (1.0 + MARGIN):
                    break
                c = near[a]
                if _box_d2(px, py, pz, lo, hi, c) >= best:
                    continue
                for S in range(c * size, min(m, (c + 1) * size)):
                    # the plane of S is no farther than S itself, nor are its corners'
                    # box and the plane with the edge lines
                    h = _plane_distance(px, py, pz, tri, S)
                    if (h * h >= best or _corner_box_d2(px, py, pz, tri, S) >= best
                            or _face_bound2(px, py, pz, pad, h, tri, S) >= best):
                        continue
                    d = _packed_d2(px, py, pz, tri, S)
                    if d < best:
                        best, best_at = d, S
            d2_out[q] = best
            face_out[q] = face_order[best_at]
            closest_out[q, 0], closest_out[q, 1], closest_out[q, 2] = _closest_on_packed(
                px, py, pz, tri, best_at)


def block_closest_points(points, start, clusters: FaceClusters, *, block: int = QUERY_BLOCK):
    """Closest points of M to ``points``, each query bounded by the distance to its start
    face, in blocks of nearby queries (see the module notes).

    Parameters
    ----------
    points : (k, 3) float64 array
        Finite coordinates.
    start : (k,) int64 array
        A face of M (a row of the packed faces) for each point, e.g. the face a local
        search ended at: its distance bounds the search. Every entry in ``[0, m)``.
    clusters : FaceClusters
        From :func:`face_clusters` on M's packed faces.
    block : int
        Queries per block.

    Returns
    -------
    d2 : (k,) float64 array
        Squared distance to M.
    face : (k,) int64 array
        A closest face (a row of the packed faces).
    closest : (k, 3) float64 array
        The closest point of M.
    """
    points = np.require(points, dtype=np.float64, requirements=["C", "W"])
    start = np.asarray(start, dtype=np.int64)
    k = len(points)
    if k and not (start.min() >= 0 and start.max() < len(clusters.order)):
        raise ValueError(f"start faces must lie in [0, {len(clusters.order)}): "
                         f"got {start.min()} to {start.max()}")
    start = np.ascontiguousarray(clusters.position[start])
    d2, face, closest = np.empty(k), np.empty(k, dtype=np.int64), np.empty((k, 3))
    if k:
        order = morton_order(points)
        # the pass over the clusters, once per block, sizes the work
        with launch(-(-k // block) * len(clusters.lo)):
            _block_query(points, order, start, clusters.order, clusters.packed, clusters.lo,
                         clusters.hi, clusters.size, int(block), d2, face, closest)
    return d2, face, closest
