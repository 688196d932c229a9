"""The conjugate gradient fit of the normal filter's Step 2 as one compiled loop.

:func:`meshsmooth.numerics.cg.nonlinear_cg` with :func:`meshsmooth.numerics.line_search`
runs the fit in Python over the kernels of :mod:`.normals`: a CG step is a gradient, a line
search of about seven derivative evaluations, a move and a direction, some twenty launches
and numpy sums, whose Python overhead (5-10 µs each) is most of a step on meshes of a few
thousand faces (a normal-mean iteration of 50 CG steps on the 2,278-vertex irregular bunny:
16 ms). :func:`fit_to_normals` runs the same loop and the same line search, calling the same
kernels, in one compiled function. It adds in the same order as the Python loop (the blocks
in order; the per-face terms of the line search by :func:`pairwise_sum`, numpy's pairwise
summation) and rounds every product before a sum, so that its result is the Python loop's
bit for bit (tested), without its overhead. numpy sums a whole array pairwise from version
2.3 on; older versions sum arrays longer than their buffer (8,192 items) chunk by chunk, so
there the two agree bit for bit on meshes below 8,192 faces and to rounding above.

References
----------
J. Nocedal, S. J. Wright, *Numerical Optimization*, 2nd ed., Sec. 5.2 (PR+ and restarts).
"""

from __future__ import annotations

import math

import numpy as np

from ..numerics.line_search import line_search_next, line_search_start
from .jit import BLOCK, launch, serial_kernel
from .normals import (_direction, _face_residuals, _fit_gradient, _line_setup, _line_terms,
                      _move)

__all__ = ["fit_to_normals", "pairwise_sum"]

#: Below this many items numpy's pairwise summation adds in eight running sums.
_PAIRWISE_BLOCK = 128


@serial_kernel(contract=False)
def _pairwise_leaf(a, first, n):  # pragma: no cover - compiled
    """numpy's sum of ``n <= 128`` items: in order below 8, else eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(first, first + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[first], a[first + 1], a[first + 2], a[first + 3]
    r4, r5, r6, r7 = a[first + 4], a[first + 5], a[first + 6], a[first + 7]
    i = 8
    while i < n - n % 8:
        j = first + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[first + i]
        i += 1
    return res


@serial_kernel(contract=False)
def _pairwise(a, first, n):  # pragma: no cover - compiled
    """numpy's pairwise sum of ``a[first:first + n]``: above 128 items, the sum of its two
    halves (the first a multiple of 8 long), each summed the same way. Written with an
    explicit stack (a recursive kernel does not reload from numba's cache)."""
    start = np.empty(64, dtype=np.int64)  # the pending ranges, deepest last
    size = np.empty(64, dtype=np.int64)
    left = np.empty(64)  # the first half's sum, once known
    stage = np.empty(64, dtype=np.int64)  # 0 new, 1 first half pending, 2 second half
    top = 0
    start[0], size[0], stage[0] = first, n, 0
    while True:
        k = size[top]
        if k > _PAIRWISE_BLOCK and stage[top] == 0:
            half = k // 2
            half -= half % 8
            stage[top] = 1
            top += 1
            start[top], size[top], stage[top] = start[top - 1], half, 0
            continue
        value = _pairwise_leaf(a, start[top], k)
        top -= 1
        while top >= 0 and stage[top] == 2:  # both halves known: combine, go up
            value = left[top] + value
            top -= 1
        if top < 0:
            return value
        # the first half of range ``top`` is known: its second half next
        half = size[top] // 2
        half -= half % 8
        left[top], stage[top] = value, 2
        top += 1
        start[top], size[top], stage[top] = start[top - 1] + half, size[top - 1] - half, 0


@serial_kernel(contract=False)
def pairwise_sum(a):  # pragma: no cover - compiled
    """``a.sum()`` of a 1-D contiguous float64 array as numpy adds it: its pairwise sum
    (up to 128 items in eight running sums, in order below 8; the two halves above)."""
    return _pairwise(a, 0, a.shape[0])


@serial_kernel(contract=False)
def _rows_sum(partial, column):  # pragma: no cover - compiled
    """The blocks' partial sums of one column, in block order
    (:func:`meshsmooth.numerics.sums.block_sums`)."""
    out = 0.0
    for b in range(partial.shape[0]):
        out += partial[b, column]
    return out


@serial_kernel(contract=False)
def _rows_max(partial, column):  # pragma: no cover - compiled
    out = partial[0, column]
    for b in range(1, partial.shape[0]):
        out = max(out, partial[b, column])
    return out


@serial_kernel(contract=False)
def _gradient(faces, vf_indptr, vf_faces, corners, movable, X, M, R, G, G_old,
              partial):  # pragma: no cover - compiled
    """``NormalFilterKernels.fit_gradient``: G, G.G, G.(G - G_old), max |G|^2."""
    _face_residuals(faces, X, M, R)
    _fit_gradient(vf_indptr, vf_faces, corners, movable, X, R, G, G_old, partial, BLOCK)
    return _rows_sum(partial, 0), _rows_sum(partial, 1), _rows_max(partial, 2)


@serial_kernel(contract=False)
def _derivatives(Q, t, tiny, a1, a2, slope, curvature):  # pragma: no cover - compiled
    """phi'(t) and phi''(t) along the line (``NormalFilterKernels.line_derivatives``)."""
    _line_terms(Q, t, tiny, slope, curvature)
    return (pairwise_sum(slope) - (a1 + 2.0 * a2 * t),
            pairwise_sum(curvature) - 2.0 * a2)


_line_search_start = serial_kernel(line_search_start, inline="always", contract=False)
_line_search_next = serial_kernel(line_search_next, inline="always", contract=False)


@serial_kernel(contract=False)
def _line_search(Q, tiny, a1, a2, slope, curvature, t_max):  # pragma: no cover - compiled
    """:func:`meshsmooth.numerics.line_search.line_search` on :func:`_derivatives`: its
    steps compiled (:func:`~meshsmooth.numerics.line_search.line_search_next`), driven
    here (a compiled function given another as an argument cannot be cached by numba)."""
    state = _line_search_start(t_max)
    t, done = 0.0, False
    while not done:
        g, h = _derivatives(Q, t, tiny, a1, a2, slope, curvature)
        t, done = _line_search_next(state, g, h)
    return t


@serial_kernel(contract=False)
def _fit(faces, vf_indptr, vf_faces, corners, movable, X, M, steps, max_move, gtol,
         tiny_floor):  # pragma: no cover - compiled; see the module notes
    n, m = X.shape[0], faces.shape[0]
    vertex_partial = np.empty((max(1, -(-n // BLOCK)), 3))
    face_partial = np.empty((max(1, -(-m // BLOCK)), 3))
    direction_partial = np.empty((vertex_partial.shape[0], 2))
    R = np.empty((m, 3))
    Q = np.empty((5, m))
    slope, curvature = np.empty(m), np.empty(m)
    G = np.empty_like(X)
    G_new = np.empty_like(X)
    gg, _, gmax = _gradient(faces, vf_indptr, vf_faces, corners, movable, X, M, R, G, G,
                            vertex_partial)
    D = -G
    dmax = gmax
    for _ in range(steps):
        if math.sqrt(gmax) <= gtol:
            break
        _line_setup(faces, X, D, M, Q, face_partial, BLOCK)
        a1 = _rows_sum(face_partial, 0)
        a2 = _rows_sum(face_partial, 1)
        scale = _rows_sum(face_partial, 2) / max(m, 1)
        tiny = 1e-14 * scale if scale > 0 else tiny_floor
        t = _line_search(Q, tiny, a1, a2, slope, curvature, max_move / math.sqrt(dmax))
        if t <= 0:
            break
        _move(X, t, D)
        nn, pr, gmax = _gradient(faces, vf_indptr, vf_faces, corners, movable, X, M, R,
                                 G_new, G, vertex_partial)
        _direction(D, G_new, max(0.0, pr / gg), direction_partial, BLOCK)
        dg, dmax = _rows_sum(direction_partial, 0), _rows_max(direction_partial, 1)
        if dg >= 0:  # not a descent direction: restart
            _direction(D, G_new, 0.0, direction_partial, BLOCK)
            dg, dmax = _rows_sum(direction_partial, 0), _rows_max(direction_partial, 1)
        G, G_new = G_new, G
        gg = nn
    return X


def fit_to_normals(kernels, X: np.ndarray, M: np.ndarray, *, steps: int, max_move: float,
                   gtol: float) -> np.ndarray:
    """Step 2 of the normal filter on internal positions, in one launch.

    Parameters
    ----------
    kernels : NormalFilterKernels
        The mesh's kernels (its compact topology gives the faces and the movable vertices).
    X : (n, 3) float64 array
        Start positions (not modified).
    M : (m, 3) float64 array
        Target unit normals of the internal faces.
    steps, max_move, gtol
        As :func:`meshsmooth.numerics.cg.nonlinear_cg`.

    Returns
    -------
    (n, 3) float64 array
        :meth:`NormalFilterKernels.fit_to_normals`'s positions, bit for bit.
    """
    topo = kernels.topo
    vf_indptr, vf_faces = topo.vertex_faces
    _, corners = topo.vertex_corners
    with launch(topo.n_faces):
        return _fit(topo.faces, vf_indptr, vf_faces, corners, topo.movable,
                    np.array(X, dtype=np.float64), np.ascontiguousarray(M, dtype=np.float64),
                    int(steps), float(max_move), float(gtol), float(np.finfo(float).tiny))
