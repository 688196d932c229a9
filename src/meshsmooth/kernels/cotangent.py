"""The averaging pass with cotangent weights recomputed from the current positions.

For every movable vertex ``i`` the pass walks the faces incident with ``i`` (in the order of
:attr:`~meshsmooth.kernels.connectivity.CompactTopology.vertex_faces`) and sums, per face
``(i, j, k)``, ``w_ij y_j + w_ik y_k`` with ``w_ij = cot(angle at k) / 2`` and
``w_ik = cot(angle at j) / 2``:

    out_i = base_i + lam * (sum w y / sum w - y_i)

with the guards of :mod:`meshsmooth.operators` (the floored corner cotangent, a uniform row
where the weight sum is not above ``1e-8`` times the sum of the absolute contributions).

How it is computed
------------------
Each face's three half cotangents are computed once per pass (:func:`face_half_cotangents`:
one cross product, one square root and one division for the three corners), not once for
each of its three vertices: a third of the square roots and divisions, and of the positions
gathered. They are computed from the edge vectors at the face's first corner (in the order
of the input faces), so every vertex of a face reads the same numbers: the weights are
symmetric bit for bit (``w_ij`` as seen from ``i`` equals ``w_ji`` as seen from ``j``).

Writing them to an array of all faces and reading them back through the faces of each
vertex would move that array through memory twice per pass, which costs what the
arithmetic saves. Instead the pass works on a *window*: the faces are taken in the order of
their smallest (internal) vertex, the *owner* (the order of
:attr:`~meshsmooth.kernels.connectivity.CompactTopology.faces` under a renumbering), and the
rows by increasing index; before a chunk of :data:`CHUNK_ROWS` rows is summed, the faces its
rows own are computed into a ring of the last :attr:`FaceWindow.width` faces, which holds
every face the chunk's rows need (the width is the largest distance, in faces, between a
chunk's last owned face and the earliest face one of its rows reads; a few thousand faces
under a breadth-first or RCM numbering, so the ring stays in the core's cache). Each thread
takes one run of consecutive chunks, starting with the faces its first rows need that
earlier rows own. Where the numbering is not local (the input numbering of a mesh whose
vertices were appended, e.g. by subdivision), the width would approach the number of faces;
the pass then computes all the faces first, into one array, and sums the rows after.

Within the ring, each face's values are stored four times in rotated rows (half cotangents
at corners ``1, 2, 0, 1`` and vertices ``1, 2, 0, 1``), so that a (vertex, face) pair with
the vertex at corner ``c`` reads its two neighbours and their weights at ``c * width + s``
and ``(c + 1) * width + s`` (``s`` the face's ring position): one index per pair, computed
once (:attr:`FaceWindow.slots`), and no arithmetic modulo 3 in the pass.

The faces are computed in chunks of :data:`CHUNK_FACES`: the edge vectors are gathered into
contiguous arrays, the half cotangents computed by a loop without indirection or branch,
which the compiler vectorizes (four faces per square root and division instruction), and
the degenerate faces, flagged there (``|cross|`` below ``1e-8`` times the largest squared
edge length, or zero), recomputed by the guarded scalar formula.

The results do not depend on the window, the chunking, the thread count or the numbering
(every face's values and every row's sum are computed by the same operations in the same
order); they equal the reference operator to round-off (``1e-12`` relative in the tests),
as the cotangents of each corner are computed from the edges at the face's first corner.

References
----------
M. Desbrun et al., "Implicit fairing of irregular meshes", SIGGRAPH 1999 (cotangent weights).
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from ..operators import _COT_FLOOR, _ROW_SUM_FLOOR
from .averaging import _finish_row, _neighbour_sum, edge_products
from .connectivity import faces_by_smallest_vertex
from .jit import BLOCK, kernel, serial_kernel

__all__ = ["cotangent_pass", "face_half_cotangents", "FaceWindow", "CHUNK_FACES",
           "CHUNK_ROWS", "WINDOW_SHARE"]

#: Faces per chunk of the staged face loops: the chunk's vectors and values stay in the
#: first-level cache.
CHUNK_FACES = 256

#: Rows per chunk of the windowed pass: their faces are computed, then the rows summed
#: (about 64 faces, still in the first-level cache when the rows read them: 8 % faster
#: than chunks of 128 rows at 556k vertices).
CHUNK_ROWS = 32

#: The pass is windowed where the window is at most this share of the faces (each thread
#: computes up to one window of faces that another thread computes too). Breadth-first and
#: RCM numberings give a few per cent; RCM with its irregular blocks sorted by degree about
#: two blocks of rows' faces (16.6k faces on the 69k-face Stanford bunny, 24 %: that mesh
#: computes all its faces first; a large scan stays windowed).
WINDOW_SHARE = 1 / 8

# rows of the chunk buffer
_UX, _UY, _UZ, _VX, _VY, _VZ, _H0, _H1, _H2, _BAD = range(10)


@serial_kernel(inline="always")
def face_half_cotangents(u0, u1, u2, v0, v1, v2):
    """Half the cotangents at corners ``0, 1, 2`` of the triangle with edge vectors
    ``u = p_1 - p_0``, ``v = p_2 - p_0``.

    The cotangent at a corner is ``dot / |u x v|``; where the triangle is degenerate
    (``|u x v|`` zero or below ``1e-8`` times its largest squared edge length) it is
    ``dot / max(|u x v|, 1e-8 * scale)``, ``scale`` the larger squared length of the
    corner's two edges, and 0 when that is 0: the guard of
    :func:`meshsmooth.operators.corner_cotangents` (one cross product serves the three
    corners).
    """
    uu, vv, ww, cross, dot_1, dot_2 = edge_products(u0, u1, u2, v0, v1, v2)
    dot_0 = u0 * v0 + u1 * v1 + u2 * v2
    if cross > 0 and cross >= _COT_FLOOR * max(uu, vv, ww):
        inv = 1.0 / cross
        return 0.5 * (dot_0 * inv), 0.5 * (dot_1 * inv), 0.5 * (dot_2 * inv)
    den_0 = max(cross, _COT_FLOOR * max(uu, vv))
    den_1 = max(cross, _COT_FLOOR * max(ww, uu))
    den_2 = max(cross, _COT_FLOOR * max(vv, ww))
    h0 = 0.5 * (dot_0 / den_0) if den_0 > 0 else 0.0
    h1 = 0.5 * (dot_1 / den_1) if den_1 > 0 else 0.0
    h2 = 0.5 * (dot_2 / den_2) if den_2 > 0 else 0.0
    return h0, h1, h2


# -- faces --------------------------------------------------------------------------------
@serial_kernel(inline="always")
def _face_chunk(p0, n, faces, P, buf, ring_w, ring_v, width):
    """Faces ``p0 : p0 + n`` (ring positions ``p0 % width`` on, without wrapping) into the
    ring: vertices and half cotangents in the rotated rows of the module notes."""
    s0 = p0 % width
    w2 = width + width
    w3 = w2 + width
    three = np.uint64(3)
    for q in range(n):  # gather the edge vectors at the first corner
        f = p0 + q
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ia = three * np.uint64(a)
        ib = three * np.uint64(b)
        ic = three * np.uint64(c)
        pa0 = P[ia]
        pa1 = P[ia + np.uint64(1)]
        pa2 = P[ia + np.uint64(2)]
        buf[_UX, q] = P[ib] - pa0
        buf[_UY, q] = P[ib + np.uint64(1)] - pa1
        buf[_UZ, q] = P[ib + np.uint64(2)] - pa2
        buf[_VX, q] = P[ic] - pa0
        buf[_VY, q] = P[ic + np.uint64(1)] - pa1
        buf[_VZ, q] = P[ic + np.uint64(2)] - pa2
        s = s0 + q
        ring_v[s] = b
        ring_v[width + s] = c
        ring_v[w2 + s] = a
        ring_v[w3 + s] = b
    n_bad = 0
    for q in range(n):  # vectorized: no indirection, no branch, an integer reduction
        u0 = buf[_UX, q]
        u1 = buf[_UY, q]
        u2 = buf[_UZ, q]
        v0 = buf[_VX, q]
        v1 = buf[_VY, q]
        v2 = buf[_VZ, q]
        uu, vv, ww, cross, dot_1, dot_2 = edge_products(u0, u1, u2, v0, v1, v2)
        dot_0 = u0 * v0 + u1 * v1 + u2 * v2
        inv = 1.0 / cross
        buf[_H0, q] = 0.5 * (dot_0 * inv)
        buf[_H1, q] = 0.5 * (dot_1 * inv)
        buf[_H2, q] = 0.5 * (dot_2 * inv)
        ok = (cross > 0) & (cross >= _COT_FLOOR * max(uu, vv, ww))
        buf[_BAD, q] = 0.0 if ok else 1.0
        n_bad += 0 if ok else 1
    if n_bad:
        for q in range(n):
            if buf[_BAD, q] != 0.0:
                h0, h1, h2 = face_half_cotangents(buf[_UX, q], buf[_UY, q], buf[_UZ, q],
                                                  buf[_VX, q], buf[_VY, q], buf[_VZ, q])
                buf[_H0, q] = h0
                buf[_H1, q] = h1
                buf[_H2, q] = h2
    for q in range(n):
        ring_w[s0 + q] = buf[_H1, q]
    for q in range(n):
        ring_w[width + s0 + q] = buf[_H2, q]
    for q in range(n):
        ring_w[w2 + s0 + q] = buf[_H0, q]
    for q in range(n):
        ring_w[w3 + s0 + q] = buf[_H1, q]


@serial_kernel(inline="always")
def _face_range(p0, p1, faces, P, buf, ring_w, ring_v, width):
    """Faces ``p0 : p1`` into the ring, by chunks that do not wrap around its end."""
    while p0 < p1:
        n = min(p1 - p0, np.uint64(CHUNK_FACES), width - p0 % width)
        _face_chunk(p0, n, faces, P, buf, ring_w, ring_v, width)
        p0 += n


# -- rows ---------------------------------------------------------------------------------
@serial_kernel(inline="always")
def _sum_rows(r0, r1, vf_indptr, slots, indptr, indices, movable, Y, Yf, lam, base,
              use_base, ring_w, ring_v, width, out):
    """Rows ``r0 : r1`` from the ring (all their faces in it)."""
    three = np.uint64(3)
    for r in range(r0, r1):
        s0 = s1 = s2 = ws = 0.0
        if movable[r]:
            was = 0.0
            for t in range(vf_indptr[r], vf_indptr[r + np.uint64(1)]):
                ik = np.uint64(slots[t])  # corner c + 1 of the face: vertex j, w_rk
                ij = ik + width  # corner c + 2: vertex k, w_rj
                j = three * np.uint64(ring_v[ik])
                k = three * np.uint64(ring_v[ij])
                wk = ring_w[ik]
                wj = ring_w[ij]
                s0 += wj * Yf[j] + wk * Yf[k]
                s1 += wj * Yf[j + np.uint64(1)] + wk * Yf[k + np.uint64(1)]
                s2 += wj * Yf[j + np.uint64(2)] + wk * Yf[k + np.uint64(2)]
                ws += wj + wk
                was += abs(wj) + abs(wk)
            if was > 0 and ws <= _ROW_SUM_FLOOR * was:
                # uniform fallback over the adjacency row
                s0, s1, s2 = _neighbour_sum(indices, indptr[r], indptr[r + np.uint64(1)], Y)
                ws = float(indptr[r + np.uint64(1)] - indptr[r])
        _finish_row(out, r, Y, base, use_base, lam, s0, s1, s2, ws)


@serial_kernel
def _window_rows(r0, r1, f0, owner_ptr, faces, P, vf_indptr, slots, indptr, indices,
                 movable, Y, Yf, lam, base, use_base, ring_w, ring_v, width, out):
    """Rows ``r0 : r1`` with a ring of ``width`` faces: first the faces ``f0 :
    owner_ptr[r0]`` (owned by earlier rows, read by these), then per chunk of rows the
    faces they own, then the rows."""
    r0 = np.uint64(r0)
    r1 = np.uint64(r1)
    width = np.uint64(width)
    buf = np.empty((10, CHUNK_FACES))
    _face_range(np.uint64(f0), np.uint64(owner_ptr[r0]), faces, P, buf, ring_w, ring_v, width)
    r = r0
    while r < r1:
        e = min(r1, r + np.uint64(CHUNK_ROWS))
        _face_range(np.uint64(owner_ptr[r]), np.uint64(owner_ptr[e]), faces, P, buf, ring_w,
                    ring_v, width)
        _sum_rows(r, e, vf_indptr, slots, indptr, indices, movable, Y, Yf, lam, base,
                  use_base, ring_w, ring_v, width, out)
        r = e


@kernel
def _windowed_pass(starts, first_faces, owner_ptr, faces, P, vf_indptr, slots, indptr,
                   indices, movable, Y, Yf, lam, base, use_base, rings_w, rings_v, width,
                   out):
    for s in prange(len(starts) - 1):
        _window_rows(starts[s], starts[s + 1], first_faces[s], owner_ptr, faces, P,
                     vf_indptr, slots, indptr, indices, movable, Y, Yf, lam, base, use_base,
                     rings_w[s], rings_v[s], width, out)


@serial_kernel
def _face_block(f0, f1, faces, P, ring_w, ring_v, width):
    buf = np.empty((10, CHUNK_FACES))
    _face_range(np.uint64(f0), np.uint64(f1), faces, P, buf, ring_w, ring_v, np.uint64(width))


@serial_kernel
def _row_block(r0, r1, vf_indptr, slots, indptr, indices, movable, Y, Yf, lam, base,
               use_base, ring_w, ring_v, width, out):
    _sum_rows(np.uint64(r0), np.uint64(r1), vf_indptr, slots, indptr, indices, movable, Y, Yf,
              lam, base, use_base, ring_w, ring_v, np.uint64(width), out)


@kernel
def _whole_pass(faces, P, vf_indptr, slots, indptr, indices, movable, Y, Yf, lam, base,
                use_base, ring_w, ring_v, out):
    """All the faces into one ring of ``len(faces)``, then all the rows."""
    m = len(faces)
    for b in prange((m + BLOCK - 1) // BLOCK):
        _face_block(b * BLOCK, min(m, (b + 1) * BLOCK), faces, P, ring_w, ring_v, m)
    n = len(vf_indptr) - 1
    for b in prange((n + BLOCK - 1) // BLOCK):
        _row_block(b * BLOCK, min(n, (b + 1) * BLOCK), vf_indptr, slots, indptr, indices,
                   movable, Y, Yf, lam, base, use_base, ring_w, ring_v, m, out)


# -- the window ---------------------------------------------------------------------------
@serial_kernel
def _owners(faces, n, owner_ptr):
    """``owner_ptr``: CSR pointers of the faces by owner (smallest vertex); returns whether
    ``faces`` are already in owner order."""
    owner_ptr[:] = 0
    ordered = True
    last = np.uint32(0)
    for f in range(len(faces)):
        o = min(faces[f, 0], faces[f, 1], faces[f, 2])
        owner_ptr[o + 1] += 1
        if o < last:
            ordered = False
        last = o
    for v in range(n):
        owner_ptr[v + 1] += owner_ptr[v]
    return ordered


@kernel
def _pair_slots(vf_indptr, vf, faces, position, width, slots, first):
    """Per (vertex, face) pair, ``c * width + position % width`` (``c`` the vertex's corner);
    per row, the smallest position of its faces (``len(position)`` where it has none)."""
    for r in prange(len(vf_indptr) - 1):
        lo = len(position)
        for t in range(vf_indptr[r], vf_indptr[r + 1]):
            f = vf[t]
            c = 0 if faces[f, 0] == r else (1 if faces[f, 1] == r else 2)
            p = position[f]
            slots[t] = c * width + p % width
            lo = min(lo, p)
        first[r] = lo


class FaceWindow:
    """What the cotangent pass reads besides positions: the faces in owner order, where each
    row's owned faces start, the ring width and the ring index of every (vertex, face) pair
    (module notes).

    Parameters
    ----------
    topo : CompactTopology
    windowed : bool, optional
        Whether the pass works on a window; by default where the window is at most
        :data:`WINDOW_SHARE` of the faces.

    Attributes
    ----------
    faces : (m, 3) uint32 array
        Internal faces in owner order (``topo.faces`` itself where it is in that order).
    owner_ptr : (n + 1,) int64 array
        Faces ``owner_ptr[r] : owner_ptr[r + 1]`` of :attr:`faces` have vertex ``r`` as their
        smallest.
    width : int
        Faces in a ring (all of them where the pass is not windowed).
    windowed : bool
    slots : (3m,) uint32 array (uint64 beyond ``2**32 / 4`` faces)
        ``c * width + position % width`` per entry of ``topo.vertex_faces``.
    chunk_first : (ceil(n / CHUNK_ROWS),) int64 array
        The smallest face position read by each chunk of rows.
    """

    def __init__(self, topo, *, windowed: bool | None = None):
        faces = topo.faces
        m = len(faces)
        n = topo.n_vertices
        owner_ptr = np.empty(n + 1, dtype=np.int64)
        if _owners(faces, n, owner_ptr):
            position = np.arange(m, dtype=np.int64)
        else:  # the input numbering's faces: sorted by owner (the tables' own sort)
            _, position, faces = faces_by_smallest_vertex(faces,
                                                          np.arange(n, dtype=np.int64))
        vf_indptr, vf = topo.vertex_faces
        first = np.empty(n, dtype=np.int64)
        slot_type = np.uint32 if 4 * max(m, 1) < 2**32 else np.uint64
        slots = np.empty(len(vf), dtype=slot_type)
        # the width is known once the first positions are: a first run with width m
        _pair_slots(vf_indptr, vf, topo.faces, position, max(m, 1), slots, first)
        n_chunks = max(1, -(-n // CHUNK_ROWS))
        padded = np.full(n_chunks * CHUNK_ROWS, m, dtype=np.int64)
        padded[:n] = first
        chunk_first = padded.reshape(n_chunks, CHUNK_ROWS).min(axis=1)
        ends = owner_ptr[np.minimum(np.arange(1, n_chunks + 1) * CHUNK_ROWS, n)]
        width = max(1, int((ends - np.minimum(chunk_first, ends)).max(initial=0)))
        if windowed is None:
            windowed = width <= WINDOW_SHARE * m
        if windowed:
            _pair_slots(vf_indptr, vf, topo.faces, position, width, slots, first)
        else:
            width = max(m, 1)
        self.faces, self.owner_ptr, self.slots = faces, owner_ptr, slots
        self.width, self.windowed, self.chunk_first = width, bool(windowed), chunk_first
        self._rings = {}

    def rings(self, count: int):
        """``count`` rings (weights (count, 4 width) float64, vertices (count, 4 width)
        uint32), kept for the next pass."""
        if count not in self._rings:
            self._rings = {count: (np.empty((count, 4 * self.width)),
                                   np.empty((count, 4 * self.width), dtype=np.uint32))}
        return self._rings[count]

    def segments(self, count: int):
        """Rows split into ``count`` runs of whole chunks: their starts (count + 1,) and the
        first face position each run computes (count,)."""
        n = len(self.owner_ptr) - 1
        n_chunks = len(self.chunk_first)
        count = max(1, min(int(count), n_chunks))
        bounds = (np.arange(count + 1) * n_chunks) // count
        starts = np.minimum(bounds * CHUNK_ROWS, n).astype(np.int64)
        first = np.minimum.reduceat(self.chunk_first, bounds[:-1])
        first = np.minimum(first, self.owner_ptr[starts[:-1]])
        return starts, first.astype(np.int64)


def cotangent_pass(Y, topo, P, lam: float, base, use_base: bool, out, *,
                   window: FaceWindow | None = None, segments: int | None = None) -> np.ndarray:
    """``base + lam * L(P) Y`` (``lam * L(P) Y`` without base) with cotangent weights at
    ``P``; internal numbering, called by :func:`~meshsmooth.kernels.averaging.laplacian_pass`
    inside a launch.

    Parameters
    ----------
    Y, P, base, out : (n, 3) float64 C-contiguous arrays
        ``out`` distinct from the others; ``base`` is read only where ``use_base``.
    topo : CompactTopology
    lam : float
    window : FaceWindow, optional
        Default ``topo.face_window``.
    segments : int, optional
        Runs of rows of a windowed pass (default: the launch's thread count); the result
        does not depend on it.

    Returns
    -------
    (n, 3) float64 array
        ``out``.
    """
    window = topo.face_window if window is None else window
    vf_indptr, _ = topo.vertex_faces
    Pf = P.reshape(-1)
    Yf = Y.reshape(-1)
    lam = float(lam)
    if window.windowed:
        starts, first = window.segments(numba.get_num_threads() if segments is None
                                        else segments)
        rings_w, rings_v = window.rings(len(starts) - 1)
        _windowed_pass(starts, first, window.owner_ptr, window.faces, Pf, vf_indptr,
                       window.slots, topo.indptr, topo.indices, topo.movable, Y, Yf, lam,
                       base, use_base, rings_w, rings_v, window.width, out)
    else:
        rings_w, rings_v = window.rings(1)
        _whole_pass(window.faces, Pf, vf_indptr, window.slots, topo.indptr, topo.indices,
                    topo.movable, Y, Yf, lam, base, use_base, rings_w[0], rings_v[0], out)
    return out
