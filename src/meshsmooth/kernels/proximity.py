"""Exact closest-point queries on a fixed triangle mesh, started from a guess and certified.

While a mesh is smoothed, its vertices and face centroids move little from one iteration to
the next, so the triangle of the reference M closest to a query point is, most of the time,
the one that was closest at the previous iteration or a neighbour of it. A query started from
such a guess T evaluates the point-triangle distance to every face of the ring N(T) (the
faces sharing a vertex with T, T included) and takes the smallest, d*. The answer is
*certified* exact with the *clearance* r(T) of T, a lower bound on the distance from T to
every face outside N(T), computed once per reference: for a point p at distance d_T from T
and any face S outside N(T),

    dist(p, S) >= dist(T, S) - d_T >= r(T) - d_T,

so d* is the distance from p to M whenever d* <= r(T) - d_T. When it is not, the query
walks to the closest face of the ring, if another one is closer, and tries again there. A
query that cannot be certified within a few steps is searched in a uniform grid of the
faces, in the same pass (:func:`warm_closest_points` with a grid; alone,
:func:`bounded_closest_points`): the distance to the face it ended at bounds the search,
which measures every face whose box and bound (below) come nearer; a point too far from M
for a small search is left to the caller's spatial tree.

Every search skips a face before its exact point-triangle distance when a lower bound is
no smaller than the best distance so far: ``h^2 + e^2``, ``h`` the distance from p to the
face's plane and ``e`` the largest distance of p's projection beyond the face's three edge
lines (zero inside), both from the face's packed row (:func:`pack_faces`). The bound is the
distance itself where the closest point lies inside the face or on an edge, so on a smooth
surface, where the faces of a ring are nearly coplanar and the plane alone rejects few, most
faces are skipped without the branches of the exact formula. Both terms are lowered by
:data:`ROUNDING` times the coordinates' size, more than the rounding of the distance it
stands for, so that it never skips a face the exact formula would have chosen: the answers
are those without it, also for points within rounding of an edge two faces share, where the
two are tied (tested bit for bit). The rings and the blocks also skip a face by its plane
alone, without that margin, as they did before the edge lines. A sliver, whose computed
normal is inexact (its corners off its own computed plane by more than
:data:`PLANE_TOLERANCE` of its longest edge), has neither plane nor lines in its packed row:
no bound skips it.

Clearances are exact triangle-triangle distances (the smallest of the vertex-triangle,
edge-edge and edge-crossing distances, zero for intersecting faces) to the faces found in
a uniform grid within a cap, the cap itself standing in beyond it; they are lowered by a
relative margin against rounding, which only makes certification more cautious.

The queries are tested against libigl's tree (the answer they must reproduce) and a
brute-force search; the clearances against :func:`clearances_numpy`, which checks every
pair of faces, and the triangle distances against dense sampling of both faces.

References
----------
C. Ericson, *Real-Time Collision Detection*, Morgan Kaufmann 2005, Sec. 5.1.5 (closest point
on a triangle) and 5.1.9 (closest points of two segments).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from .jit import kernel, launch, serial_kernel

__all__ = ["clearances", "pack_faces", "warm_closest_points", "FaceGrid",
           "face_grid", "bounded_closest_points", "clearances_numpy", "WALK_STEPS", "MARGIN",
           "GRID_SEARCH_CELLS", "ROUNDING", "PLANE_TOLERANCE"]

#: Ring centres a query tries before it is left to the grid search (or the tree).
WALK_STEPS = 4

#: Relative margin taken off every clearance (and a point's distances) against rounding.
MARGIN = 1e-9

#: A face whose corners lie farther from its computed plane than this many times its longest
#: edge gets no plane and no edge lines in :func:`pack_faces`: its normal, from the cross
#: product of two nearly parallel edges, is too inexact for the bounds (a sliver whose
#: height is 1e-11 of its length has a normal off by about 1e-5).
PLANE_TOLERANCE = 1e-12

#: The bound that skips a face (:func:`_face_bound2`) is lowered by this many times the
#: coordinates' size (``|p|_1 + |a|_1``, ``a`` the face's first corner): more than the
#: rounding of a computed distance, so that no face the exact distance would choose is
#: skipped.
ROUNDING = 1e-12


# -- point-triangle and segment-segment distances ------------------------------------------
@serial_kernel(inline="always")
def _closest(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):  # pragma: no cover - compiled
    """Closest point of triangle abc to p (Ericson, Sec. 5.1.5)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@serial_kernel(inline="always")
def _closest_on_triangle(px, py, pz, V, a, b, c):  # pragma: no cover - compiled
    """Closest point of triangle (V[a], V[b], V[c]) to p."""
    return _closest(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1], V[b, 2],
                    V[c, 0], V[c, 1], V[c, 2])


@serial_kernel(inline="always")
def _closest_on_packed(px, py, pz, tri, S):  # pragma: no cover - compiled
    """Closest point of face S of ``tri`` (:func:`pack_faces`: corners a, b, c first) to p."""
    return _closest(px, py, pz, tri[S, 0], tri[S, 1], tri[S, 2], tri[S, 3], tri[S, 4],
                    tri[S, 5], tri[S, 6], tri[S, 7], tri[S, 8])


@serial_kernel(inline="always")
def _face_bound2(px, py, pz, pad, h, tri, S):  # pragma: no cover - compiled
    """A lower bound on the squared distance from p to face S of ``tri``, below it by more
    than the rounding of that distance: ``max(|h| - s, 0)^2 + max(e - s, 0)^2``, ``h`` the
    distance to the face's plane (computed by the caller), ``e`` the largest distance of
    p's projection beyond the face's three edge lines (columns 12-23 of
    :func:`pack_faces`, zero inside) and ``s`` :data:`ROUNDING` times the coordinates'
    size, ``pad`` p's share of it (:func:`_rounding_pad`)."""
    e0 = tri[S, 12] * px + tri[S, 13] * py + tri[S, 14] * pz - tri[S, 15]
    e1 = tri[S, 16] * px + tri[S, 17] * py + tri[S, 18] * pz - tri[S, 19]
    e2 = tri[S, 20] * px + tri[S, 21] * py + tri[S, 22] * pz - tri[S, 23]
    s = pad + ROUNDING * (abs(tri[S, 0]) + abs(tri[S, 1]) + abs(tri[S, 2]))
    e = max(max(e0, e1, e2) - s, 0.0)
    f = max(abs(h) - s, 0.0)
    return f * f + e * e


@serial_kernel(inline="always")
def _box_d2(px, py, pz, lo, hi, k):  # pragma: no cover - compiled
    """Squared distance from p to the box ``lo[k], hi[k]`` (0 inside)."""
    dx = max(lo[k, 0] - px, 0.0, px - hi[k, 0])
    dy = max(lo[k, 1] - py, 0.0, py - hi[k, 1])
    dz = max(lo[k, 2] - pz, 0.0, pz - hi[k, 2])
    return dx * dx + dy * dy + dz * dz


@serial_kernel(inline="always")
def _rounding_pad(px, py, pz):  # pragma: no cover - compiled
    """The query point's share of the margin of :func:`_face_bound2`."""
    return ROUNDING * (abs(px) + abs(py) + abs(pz))


@serial_kernel(inline="always")
def _plane_distance(px, py, pz, tri, S):  # pragma: no cover - compiled
    """Signed distance from p to the plane of face S of ``tri``."""
    return (tri[S, 9] * (px - tri[S, 0]) + tri[S, 10] * (py - tri[S, 1])
            + tri[S, 11] * (pz - tri[S, 2]))


@serial_kernel(inline="always")
def _point_triangle_d2(px, py, pz, V, a, b, c):  # pragma: no cover - compiled
    qx, qy, qz = _closest_on_triangle(px, py, pz, V, a, b, c)
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2


@serial_kernel(inline="always")
def _packed_d2(px, py, pz, tri, S):  # pragma: no cover - compiled
    qx, qy, qz = _closest_on_packed(px, py, pz, tri, S)
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2


@serial_kernel
def _segment_segment_d2(V, p, q, r, s):  # pragma: no cover - compiled
    """Squared distance of segments V[p]V[q] and V[r]V[s] (Ericson, Sec. 5.1.9)."""
    d1x, d1y, d1z = V[q, 0] - V[p, 0], V[q, 1] - V[p, 1], V[q, 2] - V[p, 2]
    d2x, d2y, d2z = V[s, 0] - V[r, 0], V[s, 1] - V[r, 1], V[s, 2] - V[r, 2]
    rx, ry, rz = V[p, 0] - V[r, 0], V[p, 1] - V[r, 1], V[p, 2] - V[r, 2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    if a <= 0.0 and e <= 0.0:
        sc, tc = 0.0, 0.0
    elif a <= 0.0:
        sc, tc = 0.0, min(max(f / e, 0.0), 1.0)
    elif e <= 0.0:
        sc, tc = min(max(-c / a, 0.0), 1.0), 0.0
    else:
        denom = a * e - b * b
        sc = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
        tc = (b * sc + f) / e
        if tc < 0.0:
            tc, sc = 0.0, min(max(-c / a, 0.0), 1.0)
        elif tc > 1.0:
            tc, sc = 1.0, min(max((b - c) / a, 0.0), 1.0)
    x = rx + sc * d1x - tc * d2x
    y = ry + sc * d1y - tc * d2y
    z = rz + sc * d1z - tc * d2z
    return x * x + y * y + z * z


@serial_kernel
def _edge_crossing_d2(V, p, q, a, b, c):  # pragma: no cover - compiled
    """Squared distance from triangle abc to the point where segment pq meets its plane
    (inf when pq does not meet it): zero when pq crosses the triangle."""
    ux, uy, uz = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
    wx, wy, wz = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
    nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    s0 = nx * (V[p, 0] - V[a, 0]) + ny * (V[p, 1] - V[a, 1]) + nz * (V[p, 2] - V[a, 2])
    s1 = nx * (V[q, 0] - V[a, 0]) + ny * (V[q, 1] - V[a, 1]) + nz * (V[q, 2] - V[a, 2])
    if s0 * s1 > 0.0 or s0 == s1:
        return np.inf
    t = s0 / (s0 - s1)
    x = V[p, 0] + t * (V[q, 0] - V[p, 0])
    y = V[p, 1] + t * (V[q, 1] - V[p, 1])
    z = V[p, 2] + t * (V[q, 2] - V[p, 2])
    return _point_triangle_d2(x, y, z, V, a, b, c)


@serial_kernel
def _triangle_triangle_d2(V, F, f, g):  # pragma: no cover - compiled
    """Squared distance between faces f and g: the smallest vertex-triangle, edge-edge and
    edge-crossing distance (every one a distance between points of the two faces)."""
    best = np.inf
    for k in range(3):
        for side in range(2):
            s, o = (f, g) if side == 0 else (g, f)
            i = F[s, k]
            d = _point_triangle_d2(V[i, 0], V[i, 1], V[i, 2], V, F[o, 0], F[o, 1], F[o, 2])
            best = min(best, d)
            d = _edge_crossing_d2(V, F[s, k], F[s, (k + 1) % 3], F[o, 0], F[o, 1], F[o, 2])
            best = min(best, d)
        for j in range(3):
            d = _segment_segment_d2(V, F[f, k], F[f, (k + 1) % 3], F[g, j], F[g, (j + 1) % 3])
            best = min(best, d)
    return best


# -- a uniform grid of the faces -----------------------------------------------------------
@serial_kernel(inline="always")
def _cell_span(x_lo, x_hi, origin, cell, n):  # pragma: no cover - compiled
    """First and last cell along one axis met by [x_lo, x_hi], clamped to the grid in
    floating point first (a far point must not overflow the integer conversion)."""
    a = min(max((x_lo - origin) / cell, 0.0), n - 1.0)
    b = min(max((x_hi - origin) / cell, 0.0), n - 1.0)
    return int(a), int(b)


@serial_kernel
def _grid(lo, cell, dims, boxes_lo, boxes_hi):  # pragma: no cover - compiled
    """The faces overlapping each cell of a uniform grid, as a CSR pair."""
    m = boxes_lo.shape[0]
    ny, nz = dims[1], dims[2]
    counts = np.zeros(dims[0] * ny * nz + 1, dtype=np.int64)
    indptr = counts
    faces = np.empty(0, dtype=np.int64)
    for phase in range(2):  # count, then fill
        if phase == 1:
            indptr = np.cumsum(counts)
            fill = indptr[:-1].copy()
            faces = np.empty(indptr[-1], dtype=np.int64)
        for f in range(m):
            i0, i1 = _cell_span(boxes_lo[f, 0], boxes_hi[f, 0], lo[0], cell, dims[0])
            j0, j1 = _cell_span(boxes_lo[f, 1], boxes_hi[f, 1], lo[1], cell, ny)
            k0, k1 = _cell_span(boxes_lo[f, 2], boxes_hi[f, 2], lo[2], cell, nz)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    for k in range(k0, k1 + 1):
                        c = (i * ny + j) * nz + k
                        if phase == 0:
                            counts[c + 1] += 1
                        else:
                            faces[fill[c]] = f
                            fill[c] += 1
    return indptr, faces


class FaceGrid(NamedTuple):
    """The faces of M binned in a uniform grid of cubes, for :func:`bounded_closest_points`.

    Attributes
    ----------
    lo : (3,) float64 array
        The grid's corner (the smallest coordinates of M's faces).
    cell : float
        Side of a cell.
    dims : (3,) int64 array
        Cells along each axis.
    cell_ptr, cell_faces : int64 arrays
        CSR pair: the faces whose bounding box meets each cell, cells numbered
        ``(i * dims[1] + j) * dims[2] + k``.
    boxes_lo, boxes_hi : (m, 3) float64 arrays
        Each face's bounding box: its smallest and largest coordinates.
    """

    lo: np.ndarray
    cell: float
    dims: np.ndarray
    cell_ptr: np.ndarray
    cell_faces: np.ndarray
    boxes_lo: np.ndarray
    boxes_hi: np.ndarray


def face_grid(V: np.ndarray, F: np.ndarray, cell: float) -> FaceGrid:
    """Bin the faces of M in cubes of side ``cell`` (> 0), coarsened so that there are at
    most about four cells per face.

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
    cell : float
        Wanted side of a cell, e.g. the mean edge length of M.

    Returns
    -------
    FaceGrid
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    tri = V[np.ascontiguousarray(F, dtype=np.int64)]
    boxes_lo, boxes_hi = tri.min(axis=1), tri.max(axis=1)
    # the faces' extent: a vertex no face uses (far away, say) must not stretch the cells
    lo, hi = boxes_lo.min(axis=0), boxes_hi.max(axis=0)
    cell = float(cell)
    while np.prod(np.floor((hi - lo) / cell) + 1) > 4 * len(F) + 64:
        cell *= 1.5
    dims = (np.floor((hi - lo) / cell) + 1).astype(np.int64)
    cell_ptr, cell_faces = _grid(lo, cell, dims, boxes_lo, boxes_hi)
    return FaceGrid(lo, cell, dims, cell_ptr, cell_faces, boxes_lo, boxes_hi)


#: Grid cells a bounded search may visit; a query whose box covers more (a point far from
#: M, or a poor start) is left to the caller's spatial tree.
GRID_SEARCH_CELLS = 64

#: The grid arguments of a query without a grid (typed as a grid's, so that both compile
#: to one specialization; never read: its one cell's pointers are not a valid CSR).
_NO_GRID = FaceGrid(np.zeros(3), 1.0, np.ones(3, dtype=np.int64), np.zeros(1, dtype=np.int64),
                    np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)))


# -- clearances ----------------------------------------------------------------------------
@kernel
def _clearances(V, F, ring_ptr, ring, boxes_lo, boxes_hi, lo, cell, dims, cell_ptr,
                cell_faces, cap):  # pragma: no cover - compiled; see clearances_numpy
    m = F.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    out = np.empty(m)
    for f in prange(m):
        best2 = cap * cap
        i0, i1 = _cell_span(boxes_lo[f, 0] - cap, boxes_hi[f, 0] + cap, lo[0], cell, nx)
        j0, j1 = _cell_span(boxes_lo[f, 1] - cap, boxes_hi[f, 1] + cap, lo[1], cell, ny)
        k0, k1 = _cell_span(boxes_lo[f, 2] - cap, boxes_hi[f, 2] + cap, lo[2], cell, nz)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    c = (i * ny + j) * nz + k
                    for e in range(cell_ptr[c], cell_ptr[c + 1]):
                        g = cell_faces[e]
                        # the gap between the boxes bounds the distance from below
                        gap2 = 0.0
                        for x in range(3):
                            gx = max(boxes_lo[g, x] - boxes_hi[f, x],
                                     boxes_lo[f, x] - boxes_hi[g, x], 0.0)
                            gap2 += gx * gx
                        if gap2 >= best2:
                            continue
                        inside = False
                        for r in range(ring_ptr[f], ring_ptr[f + 1]):
                            if ring[r] == g:
                                inside = True
                                break
                        if inside:
                            continue
                        best2 = min(best2, _triangle_triangle_d2(V, F, np.int64(f), g))
        out[f] = np.sqrt(best2)
    return out


def clearances(V: np.ndarray, F: np.ndarray, rings: tuple[np.ndarray, np.ndarray], *,
               cap: float, grid: FaceGrid | None = None) -> np.ndarray:
    """A lower bound on the distance from each face to every face outside its ring.

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
        Faces of positive area.
    rings : (indptr (m + 1,), faces) int64 arrays
        The ring N(T) of every face (faces sharing a vertex with it, itself included), as
        :attr:`meshsmooth.topology.Topology.face_rings`.
    cap : float
        Largest clearance reported (> 0): faces farther than ``cap`` are not looked for.
    grid : FaceGrid, optional
        The faces binned by :func:`face_grid` (any cell size; default: cells of ``cap``),
        e.g. the grid a caller keeps for :func:`bounded_closest_points`.

    Returns
    -------
    (m,) float64 array
        ``min(cap, min_{S not in N(T)} dist(T, S)) * (1 - MARGIN)``, zero for a face that
        meets a face outside its ring.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    g = grid if grid is not None else face_grid(V, F, cap)
    with launch(len(F)):
        out = _clearances(V, F, rings[0], rings[1], g.boxes_lo, g.boxes_hi, g.lo, g.cell,
                          g.dims, g.cell_ptr, g.cell_faces, float(cap))
    return out * (1.0 - MARGIN)


# -- queries -------------------------------------------------------------------------------
@serial_kernel
def _by_guess(guess, m):  # pragma: no cover - compiled; a counting sort
    """The queries in the order of their guessed faces (stable; no guess first): guesses
    must lie in ``[-1, m)`` (unchecked: the counters are indexed by them)."""
    count = np.zeros(m + 2, dtype=np.int64)
    for q in range(len(guess)):
        count[guess[q] + 2] += 1
    for f in range(1, m + 2):
        count[f] += count[f - 1]
    order = np.empty(len(guess), dtype=np.int64)
    for q in range(len(guess)):
        g = guess[q] + 1
        order[count[g]] = q
        count[g] += 1
    return order


@serial_kernel
def _grid_search(px, py, pz, S0, tri, boxes_lo, boxes_hi, lo, cell, dims, cell_ptr,
                 cell_faces, max_cells):  # pragma: no cover - compiled
    """The search of :func:`bounded_closest_points` from face ``S0``: ``(found, d2, face,
    qx, qy, qz)``, the last three the closest point.

    Not inlined by numba: both kernels that search the grid call this one compiled
    function, the closest point included (inlined, each caller's code may fuse other
    products and sums into multiply-adds: ``kernels.jit``); their answers agree to rounding
    (``test_proximity.py``; bit for bit here, not in every compile)."""
    if not np.isfinite(px + py + pz):
        return False, 0.0, S0, 0.0, 0.0, 0.0
    ny, nz = dims[1], dims[2]
    # the start face is a face of M: no closer face lies outside its distance
    pad = _rounding_pad(px, py, pz)
    best = _packed_d2(px, py, pz, tri, S0)
    best_face = S0
    u = np.sqrt(best) * (1.0 + MARGIN)
    i0, i1 = _cell_span(px - u, px + u, lo[0], cell, dims[0])
    j0, j1 = _cell_span(py - u, py + u, lo[1], cell, ny)
    k0, k1 = _cell_span(pz - u, pz + u, lo[2], cell, nz)
    if (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1) > max_cells:
        return False, 0.0, S0, 0.0, 0.0, 0.0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            for kk in range(k0, k1 + 1):
                c = (i * ny + j) * nz + kk
                for e in range(cell_ptr[c], cell_ptr[c + 1]):
                    g = cell_faces[e]
                    # the gap between p and the face's box bounds its distance below
                    if _box_d2(px, py, pz, boxes_lo, boxes_hi, g) >= best:
                        continue
                    # the plane and the edge lines, less a margin against rounding
                    h = _plane_distance(px, py, pz, tri, g)
                    if _face_bound2(px, py, pz, pad, h, tri, g) >= best:
                        continue
                    d = _packed_d2(px, py, pz, tri, g)
                    if d < best:
                        best, best_face = d, g
    qx, qy, qz = _closest_on_packed(px, py, pz, tri, best_face)
    return True, best, best_face, qx, qy, qz


@serial_kernel(inline="always")
def _store_answer(q, d2, face, qx, qy, qz, d2_out, face_out,
                  closest_out):  # pragma: no cover - compiled
    d2_out[q] = d2
    face_out[q] = face
    closest_out[q, 0], closest_out[q, 1], closest_out[q, 2] = qx, qy, qz


@kernel
def _warm_query(points, guess, order, tri, ring_ptr, ring, clearance, search_grid, boxes_lo,
                boxes_hi, lo, cell, dims, cell_ptr, cell_faces, max_cells, d2_out, face_out,
                closest_out, certified):  # pragma: no cover - compiled; see the module notes
    for i in prange(points.shape[0]):
        q = order[i]
        certified[q] = False
        T = guess[q]
        face_out[q] = T
        if T < 0:
            continue
        px, py, pz = points[q, 0], points[q, 1], points[q, 2]
        pad = _rounding_pad(px, py, pz)
        for _ in range(WALK_STEPS):
            # T first: its distance makes the bounds below reject most of the ring
            dT = _packed_d2(px, py, pz, tri, T)
            best, best_face = dT, T
            for r in range(ring_ptr[T], ring_ptr[T + 1]):
                S = ring[r]
                if S == T:
                    continue
                # the plane of S is no farther than S itself, nor are the plane and the
                # edge lines together
                h = _plane_distance(px, py, pz, tri, S)
                if h * h >= best or _face_bound2(px, py, pz, pad, h, tri, S) >= best:
                    continue
                d = _packed_d2(px, py, pz, tri, S)
                if d < best:
                    best, best_face = d, S
            bound = clearance[T] - np.sqrt(dT) * (1.0 + MARGIN)
            if bound > 0.0 and best * (1.0 + MARGIN) <= bound * bound:
                qx, qy, qz = _closest_on_packed(px, py, pz, tri, best_face)
                _store_answer(q, best, best_face, qx, qy, qz, d2_out, face_out, closest_out)
                certified[q] = True
                break
            if best_face == T:
                break
            T = best_face
        if certified[q]:
            continue
        face_out[q] = T  # the last ring centre: the start of a wider search
        if search_grid:
            ok, best, face, qx, qy, qz = _grid_search(px, py, pz, T, tri, boxes_lo, boxes_hi,
                                                      lo, cell, dims, cell_ptr, cell_faces,
                                                      max_cells)
            if ok:
                _store_answer(q, best, face, qx, qy, qz, d2_out, face_out, closest_out)
                certified[q] = True


def pack_faces(V: np.ndarray, F: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Corners, unit normal and edge lines of every face in one row: the layout the queries
    read (one face, one stretch of memory).

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
        Faces of positive area.
    normals : (m, 3) float64 array
        Their unit normals, ``(b - a) x (c - a)`` normalized.

    Returns
    -------
    (m, 24) float64 array
        Columns 0-8 the corners a, b, c; 9-11 the normal n; 12-23, for each edge (a, b),
        (b, c), (c, a) in turn, its unit normal within the face's plane pointing away from
        the face (``(b - a) x n`` normalized, turned round where ``normals`` has the other
        orientation) and that normal's product with the edge's first corner: a point of
        the face lies on the inner side of every line. Columns 9-23 are zero for a face
        whose own corners lie off its computed plane by more than :data:`PLANE_TOLERANCE`
        times its longest edge (a sliver, whose normal is known to a few digits only): no
        bound then skips it, and its distance is always computed.
    """
    corners = V[F]
    normals = np.array(normals, dtype=np.float64)
    off_plane = np.maximum(
        np.abs(np.einsum("ij,ij->i", normals, corners[:, 1] - corners[:, 0])),
        np.abs(np.einsum("ij,ij->i", normals, corners[:, 2] - corners[:, 0])))
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    sliver = ~(off_plane <= PLANE_TOLERANCE * longest)
    lines = np.empty((len(F), 3, 4))
    for i in range(3):
        a = corners[:, i]
        out = np.cross(corners[:, (i + 1) % 3] - a, normals)
        length = np.linalg.norm(out, axis=1, keepdims=True)
        out = np.divide(out, length, out=np.zeros_like(out), where=length > 0)
        inward = np.einsum("ij,ij->i", out, corners[:, (i + 2) % 3] - a) > 0
        out[inward] *= -1.0
        lines[:, i, :3] = out
        lines[:, i, 3] = np.einsum("ij,ij->i", out, a)
    normals[sliver] = 0.0
    lines[sliver] = 0.0
    return np.ascontiguousarray(np.concatenate(
        [corners.reshape(len(F), 9), normals, lines.reshape(len(F), 12)], axis=1))


def warm_closest_points(points, guess, packed, rings, clearance, *,
                        grid: FaceGrid | None = None, max_cells: int | None = None):
    """Closest points of M to ``points``, started from guessed faces, where certified.

    Parameters
    ----------
    points : (k, 3) float64 array
    guess : (k,) int64 array
        A face of M near each point (e.g. the closest one at the previous iteration); -1
        for none.
    packed : (m, 24) float64 array
        The faces of the reference M (of positive area), from :func:`pack_faces`.
    rings : (indptr, faces) int64 arrays
        The ring N(T) of every face.
    clearance : (m,) float64 array
        From :func:`clearances`.
    grid : FaceGrid, optional
        The faces binned by :func:`face_grid`: a query the rings cannot certify is then
        searched in it in the same pass, as :func:`bounded_closest_points` would from the
        face the local search ended at (the same answers to rounding, without a second
        pass).
    max_cells : int, optional
        The grid search's limit (default :data:`GRID_SEARCH_CELLS`); unused without a grid.

    Returns
    -------
    d2 : (k,) float64 array
        Squared distance to M (where certified).
    face : (k,) int64 array
        A closest face where certified; elsewhere the face the ring search ended at (where
        a wider search starts: :func:`bounded_closest_points`, the tree), or -1 for no
        guess.
    closest : (k, 3) float64 array
        The closest point of M (where certified).
    certified : (k,) bool array
        Where the answer is exact (by the rings or the grid); the other entries are
        undefined.
    """
    # writable arrays (copies only where needed): a read-only input (Mesh.V) would compile a
    # second specialization
    points = np.require(points, dtype=np.float64, requirements=["C", "W"])
    guess = np.require(guess, dtype=np.int64, requirements=["C", "W"])
    k = len(points)
    d2, face = np.empty(k), np.empty(k, dtype=np.int64)
    closest, certified = np.empty((k, 3)), np.empty(k, dtype=np.bool_)
    # queried in the order of their guesses, so that neighbouring queries read neighbouring
    # faces (the vertices of a test mesh guess faces all over M; its face centroids guess
    # them in order already): the answers do not depend on the order. A few queries are not
    # worth a pass over the faces' counters.
    order = (_by_guess(guess, len(packed)) if 8 * k >= len(packed)
             else np.arange(k, dtype=np.int64))
    g = _NO_GRID if grid is None else grid
    cells = GRID_SEARCH_CELLS if max_cells is None else int(max_cells)
    with launch(k):
        _warm_query(points, guess, order, packed, rings[0], rings[1], clearance,
                    grid is not None, g.boxes_lo, g.boxes_hi, g.lo, float(g.cell), g.dims,
                    g.cell_ptr, g.cell_faces, cells, d2, face, closest, certified)
    return d2, face, closest, certified


# -- the search a local one could not certify ----------------------------------------------
@kernel
def _bounded_query(points, start, tri, boxes_lo, boxes_hi, lo, cell, dims, cell_ptr,
                   cell_faces, max_cells, d2_out, face_out, closest_out,
                   found):  # pragma: no cover - compiled; see bounded_closest_points
    for q in prange(points.shape[0]):
        found[q] = False
        S0 = start[q]
        face_out[q] = S0  # where not found: the start, as warm_closest_points leaves it
        if S0 < 0:
            continue
        px, py, pz = points[q, 0], points[q, 1], points[q, 2]
        ok, best, face, qx, qy, qz = _grid_search(px, py, pz, S0, tri, boxes_lo, boxes_hi, lo,
                                                  cell, dims, cell_ptr, cell_faces, max_cells)
        if ok:
            _store_answer(q, best, face, qx, qy, qz, d2_out, face_out, closest_out)
            found[q] = True


def bounded_closest_points(points, start, packed, grid: FaceGrid, *,
                           max_cells: int = GRID_SEARCH_CELLS):
    """Closest points of M to ``points``, searched in a grid within the distance of a start
    face: exact wherever the search box is small enough.

    The distance from a point p to its start face S, a face of M, bounds its distance to M
    from above, so that the closest face lies among the faces whose bounding boxes come
    within that distance of p: those binned in the grid cells the cube of that half side
    about p meets. Every such face whose box and bound (the module notes) are nearer than
    the best distance found so far is measured. A point whose cube meets more than
    ``max_cells`` cells (far from M, or far from its start) is not searched.

    Parameters
    ----------
    points : (k, 3) float64 array
    start : (k,) int64 array
        A face of M near each point (the face a local search ended at); -1: not searched
        (nor is a point with a non-finite coordinate).
    packed : (m, 24) float64 array
        From :func:`pack_faces`.
    grid : FaceGrid
        From :func:`face_grid` on the same faces.
    max_cells : int

    Returns
    -------
    d2, face, closest, found
        As :func:`warm_closest_points`; ``found`` marks the exact answers, ``face`` is the
        start face where there is none.
    """
    points = np.require(points, dtype=np.float64, requirements=["C", "W"])
    start = np.require(start, dtype=np.int64, requirements=["C", "W"])
    k = len(points)
    d2, face = np.empty(k), np.empty(k, dtype=np.int64)
    closest, found = np.empty((k, 3)), np.empty(k, dtype=np.bool_)
    with launch(k):
        _bounded_query(points, start, packed, grid.boxes_lo, grid.boxes_hi, grid.lo, grid.cell,
                       grid.dims, grid.cell_ptr, grid.cell_faces, int(max_cells), d2, face,
                       closest, found)
    return d2, face, closest, found


# -- brute-force reference -----------------------------------------------------------------
def clearances_numpy(V: np.ndarray, F: np.ndarray, rings, *, cap: float) -> np.ndarray:
    """:func:`clearances` by checking every pair of faces (O(m^2) pair tests, no grid)."""
    out = np.empty(len(F))
    indptr, ring = rings
    for f in range(len(F)):
        inside = set(ring[indptr[f]:indptr[f + 1]].tolist())
        best = cap
        for g in range(len(F)):
            if g not in inside:
                best = min(best, float(np.sqrt(_triangle_triangle_d2(V, F, f, g))))
        out[f] = best
    return out * (1.0 - MARGIN)
