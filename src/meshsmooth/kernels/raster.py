"""Filling triangles into an image, in the painter's order: the rasterizer of the renders.

Each triangle, given in pixel coordinates (x to the right, y down, pixel ``(i, j)`` covering
``[j, j + 1) x [i, i + 1)``), sets every pixel whose centre lies inside it, or within
``grow`` pixels outside one of its edges, to its colour; later triangles overwrite earlier
ones, so triangles sorted back to front give the picture of the painter's algorithm. With
``grow`` half of a thin outline's width this is what matplotlib's Agg canvas draws for a
``PolyCollection`` without antialiasing whose edges take the faces' colour (the pixels
whose centre the filled or outlined polygon covers), without drawing one path per face.

:func:`fill_triangles_numpy` is the plain numpy version the kernel is tested against.
"""

from __future__ import annotations

import numpy as np

from .jit import serial_kernel

__all__ = ["fill_triangles", "fill_triangles_numpy"]


def _check(P, colors, image):
    P = np.ascontiguousarray(P, dtype=np.float64)
    colors = np.ascontiguousarray(colors, dtype=np.uint8)
    if P.ndim != 3 or P.shape[1:] != (3, 2):
        raise ValueError(f"triangles must have shape (k, 3, 2), got {P.shape}")
    if image.ndim != 3 or image.dtype != np.uint8 or not image.flags.c_contiguous:
        raise ValueError("image must be a C-contiguous (h, w, c) uint8 array")
    if colors.shape != (len(P), image.shape[2]):
        raise ValueError(f"colors must have shape ({len(P)}, {image.shape[2]}), got "
                         f"{colors.shape}")
    if not np.isfinite(P).all():
        raise ValueError("triangle coordinates must be finite")
    return P, colors


def _edge_tests(x0, y0, x1, y1, x2, y2, grow):
    """Signed edge functions of a triangle, scaled so that ``e_k(p) >= -grow`` means "within
    ``grow`` of the inner side of edge k": (a, b, c) per edge with e(p) = a x + b y + c."""
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    s = 1.0 if area > 0.0 else -1.0
    out = []
    for ax, ay, bx, by in ((x0, y0, x1, y1), (x1, y1, x2, y2), (x2, y2, x0, y0)):
        length = np.hypot(bx - ax, by - ay)
        a, b = -s * (by - ay), s * (bx - ax)
        out.append((a / length, b / length, -(a * ax + b * ay) / length))
    return out


def fill_triangles_numpy(P, colors, image, *, grow: float = 0.0) -> np.ndarray:
    """Reference of :func:`fill_triangles`: one triangle at a time, its bounding box's
    pixel centres tested at once."""
    P, colors = _check(P, colors, image)
    h, w = image.shape[:2]
    for f in range(len(P)):
        (x0, y0), (x1, y1), (x2, y2) = P[f]
        if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) == 0.0:
            continue
        lo_x = max(0, int(np.floor(min(x0, x1, x2) - grow - 0.5)))
        hi_x = min(w - 1, int(np.ceil(max(x0, x1, x2) + grow - 0.5)))
        lo_y = max(0, int(np.floor(min(y0, y1, y2) - grow - 0.5)))
        hi_y = min(h - 1, int(np.ceil(max(y0, y1, y2) + grow - 0.5)))
        if lo_x > hi_x or lo_y > hi_y:
            continue
        py, px = np.mgrid[lo_y:hi_y + 1, lo_x:hi_x + 1] + 0.5
        inside = np.ones(px.shape, dtype=bool)
        for a, b, c in _edge_tests(x0, y0, x1, y1, x2, y2, grow):
            inside &= a * px + b * py + c >= -grow
        image[lo_y:hi_y + 1, lo_x:hi_x + 1][inside] = colors[f]
    return image


@serial_kernel(contract=False)
def _fill(P, colors, image, grow):  # pragma: no cover - compiled; see fill_triangles_numpy
    h, w, nc = image.shape
    for f in range(P.shape[0]):
        x0, y0 = P[f, 0, 0], P[f, 0, 1]
        x1, y1 = P[f, 1, 0], P[f, 1, 1]
        x2, y2 = P[f, 2, 0], P[f, 2, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0.0:
            continue
        s = 1.0 if area > 0.0 else -1.0
        # the three edges (0 -> 1, 1 -> 2, 2 -> 0) as normalized a x + b y + c
        l0 = np.hypot(x1 - x0, y1 - y0)
        a0, b0 = -s * (y1 - y0) / l0, s * (x1 - x0) / l0
        c0 = -(-s * (y1 - y0) * x0 + s * (x1 - x0) * y0) / l0
        l1 = np.hypot(x2 - x1, y2 - y1)
        a1, b1 = -s * (y2 - y1) / l1, s * (x2 - x1) / l1
        c1 = -(-s * (y2 - y1) * x1 + s * (x2 - x1) * y1) / l1
        l2 = np.hypot(x0 - x2, y0 - y2)
        a2, b2 = -s * (y0 - y2) / l2, s * (x0 - x2) / l2
        c2 = -(-s * (y0 - y2) * x2 + s * (x0 - x2) * y2) / l2
        lo_x = max(0, int(np.floor(min(x0, x1, x2) - grow - 0.5)))
        hi_x = min(w - 1, int(np.ceil(max(x0, x1, x2) + grow - 0.5)))
        lo_y = max(0, int(np.floor(min(y0, y1, y2) - grow - 0.5)))
        hi_y = min(h - 1, int(np.ceil(max(y0, y1, y2) + grow - 0.5)))
        for i in range(lo_y, hi_y + 1):
            py = i + 0.5
            for j in range(lo_x, hi_x + 1):
                px = j + 0.5
                if (a0 * px + b0 * py + c0 >= -grow and a1 * px + b1 * py + c1 >= -grow
                        and a2 * px + b2 * py + c2 >= -grow):
                    for k in range(nc):
                        image[i, j, k] = colors[f, k]


def fill_triangles(P, colors, image, *, grow: float = 0.0) -> np.ndarray:
    """Fill triangles into ``image`` in the given order (later ones on top).

    Parameters
    ----------
    P : (k, 3, 2) float array
        Corners in pixel coordinates: x = column, y = row, both growing from the image's
        top-left corner; pixel (i, j) is the square [j, j + 1) x [i, i + 1).
    colors : (k, c) uint8 array
        One colour per triangle (c channels, as many as ``image`` has).
    image : (h, w, c) uint8 array, C-contiguous
        Drawn into, in place.
    grow : float
        Pixels whose centre lies within this distance (in pixels) outside an edge count as
        covered too, as under an outline of width ``2 * grow`` (half a pixel of outline:
        0.25). Zero-area triangles are skipped.

    Returns
    -------
    (h, w, c) uint8 array
        ``image``.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((4, 4, 1), np.uint8)
    >>> tri = np.array([[[0.0, 0.0], [4.2, 0.0], [0.0, 4.2]]])
    >>> fill_triangles(tri, np.array([[9]], np.uint8), img)[..., 0]
    array([[9, 9, 9, 9],
           [9, 9, 9, 0],
           [9, 9, 0, 0],
           [9, 0, 0, 0]], dtype=uint8)
    """
    P, colors = _check(P, colors, image)
    _fill(P, colors, image, float(grow))
    return image
