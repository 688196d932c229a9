"""The checks of a face array in one pass: indices in range and three distinct corners.

:func:`first_invalid_face` is what :func:`meshsmooth.validation.first_bad_index` and
:func:`meshsmooth.validation.first_repeating_face` find (their numpy passes are the
reference), fused into one loop that stops at the first offending face; the file readers use
it on large meshes.
"""

from __future__ import annotations

import numpy as np

from .jit import serial_kernel

__all__ = ["first_invalid_face"]


@serial_kernel
def _first_invalid(F, n):
    bad_index, repeat = -1, -1
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        if a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
            return f, repeat
        if repeat < 0 and (a == b or b == c or c == a):
            repeat = f
    return bad_index, repeat


def first_invalid_face(F: np.ndarray, n: int) -> tuple[int, int]:
    """The first face with an index outside ``[0, n)``, and the first face before it (or
    anywhere, when every index is valid) that uses a vertex twice; -1 for none.

    Parameters
    ----------
    F : (m, 3) int array
    n : int
        Number of vertices.

    Returns
    -------
    bad_index, repeating : int

    Examples
    --------
    >>> import numpy as np
    >>> first_invalid_face(np.array([[0, 1, 2], [1, 1, 2], [0, 1, 5]]), 3)
    (2, 1)
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {F.shape}")
    bad, repeat = _first_invalid(F, int(n))
    return int(bad), int(repeat)
