"""The unit face normals STL facets carry, in one pass over the faces.

Each normal is the cross product of two edges of the face, each edge first divided by the
largest absolute coordinate of the two (so that no finite input overflows), normalised; zero
for a degenerate face. Compiled without fused multiply-adds (``contract=False``): with them
the cross product of two equal edges leaves a rounding residue, which would be normalised to
a spurious unit normal. The reference is ``meshsmooth.io.stl._unit_normals`` (numpy, the
same operations in the same order).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import kernel, launch, serial_kernel
from .normals import _cross3, _edges

__all__ = ["unit_face_normals", "unit_normal"]


@serial_kernel(inline="always", contract=False)
def unit_normal(V, a, b, c):
    """The unit normal of the face ``(a, b, c)`` of ``V`` as three scalars (module notes)."""
    e0, e1, e2, g0, g1, g2 = _edges(V, a, b, c)
    scale = max(abs(e0), abs(e1), abs(e2), abs(g0), abs(g1), abs(g2))
    if not (math.isfinite(scale) and scale > 0):
        scale = 1.0
    e0, e1, e2 = e0 / scale, e1 / scale, e2 / scale
    g0, g1, g2 = g0 / scale, g1 / scale, g2 / scale
    x, y, z = _cross3(e0, e1, e2, g0, g1, g2)
    length = math.sqrt(x * x + y * y + z * z)
    if length > 0:
        x, y, z = x / length, y / length, z / length
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        x, y, z = 0.0, 0.0, 0.0
    return x, y, z


@kernel(contract=False)
def _unit_normals(V, F, out):
    for f in prange(F.shape[0]):
        out[f, 0], out[f, 1], out[f, 2] = unit_normal(V, F[f, 0], F[f, 1], F[f, 2])


def unit_face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit normals of the faces, finite for every finite input.

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (m, 3) int array

    Returns
    -------
    (m, 3) float64 array
        Zero rows for degenerate faces.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    out = np.empty((len(F), 3))
    with launch(len(F)):
        _unit_normals(V, F, out)
    return out
