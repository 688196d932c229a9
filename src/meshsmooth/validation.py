"""Validation of vertex and face arrays: the checks every mesh passes, with errors naming the
offending element.

Kept apart from :mod:`meshsmooth.mesh` so that modules below the mesh (the operators) can
validate arrays without importing it.
"""

from __future__ import annotations

import numpy as np

from .errors import MeshValidationError

__all__ = ["validate_arrays", "first_non_finite", "first_invalid_face", "first_bad_index",
           "first_repeating_face"]


def validate_arrays(vertices, faces, *, face_checks=None,
                    copy: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Check and convert vertex and face arrays.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
        Vertex positions; converted to float64.
    faces : array_like, shape (m, 3)
        Vertex indices of each triangle; converted to int64.
    face_checks : callable, optional
        ``(F, n) -> (bad_index, repeating)`` as :func:`first_invalid_face` (its default)
        answers it: :class:`~meshsmooth.mesh.Mesh` passes one that runs a compiled pass on
        large meshes.
    copy : bool
        False: an input that already is a C-contiguous float64 (int64) array comes back as a
        read-only view of it instead of a copy (for a caller that only reads it while it
        runs and keeps nothing of it).

    Returns
    -------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
        New arrays (the inputs are never modified or aliased), or with ``copy=False``
        possibly read-only views.

    Raises
    ------
    MeshValidationError
        On a wrong shape, non-finite coordinates, an empty mesh, an index that is negative or
        out of range, or a face that repeats a vertex; the message names the first offending
        element.
    """
    try:
        V = np.array(vertices, dtype=np.float64, copy=True if copy else None, order="C")
    except (TypeError, ValueError) as exc:
        raise MeshValidationError(f"vertices are not numeric: {exc}") from None
    if V.ndim != 2 or V.shape[1] != 3:
        raise MeshValidationError(f"vertices must have shape (n, 3), got {V.shape}")
    if len(V) == 0:
        raise MeshValidationError("mesh has no vertices")
    i = first_non_finite(V)
    if i >= 0:
        raise MeshValidationError(f"vertex {i} has a non-finite coordinate {V[i].tolist()}")

    F_in = np.asarray(faces)
    if F_in.size == 0:
        raise MeshValidationError("mesh has no faces")
    if F_in.ndim != 2 or F_in.shape[1] != 3:
        raise MeshValidationError(f"faces must have shape (m, 3), got {F_in.shape}")
    if not np.issubdtype(F_in.dtype, np.integer):
        if np.issubdtype(F_in.dtype, np.floating) and np.all(np.mod(F_in, 1) == 0):
            F_in = F_in.astype(np.int64)
        else:
            raise MeshValidationError(f"faces must hold integer indices, got dtype {F_in.dtype}")
    F = np.array(F_in, dtype=np.int64, copy=True if copy else None, order="C")
    if not copy:  # views: the caller's own arrays keep their flags
        V, F = V.view(), F.view()
        V.flags.writeable = F.flags.writeable = False
    f, repeat = (face_checks or first_invalid_face)(F, len(V))
    if f >= 0:
        if (F[f] < 0).any():
            kind = "a negative index"
        else:
            kind = f"an index out of range (n_vertices={len(V)})"
        raise MeshValidationError(f"face {f} {F[f].tolist()} has {kind}")
    f = repeat
    if f >= 0:
        raise MeshValidationError(f"face {f} {F[f].tolist()} repeats a vertex")
    return V, F


def first_non_finite(V: np.ndarray) -> int:
    """Index of the first row of ``V`` (n, 3) with a non-finite coordinate, or -1.

    One reduction when all are finite: a sum is finite only if every term is (a non-finite
    sum may also be an overflow, so it is followed by the exact row check).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        total = V.sum()
    if np.isfinite(total):
        return -1
    finite = np.isfinite(V).all(axis=1)
    return -1 if finite.all() else int(np.flatnonzero(~finite)[0])


def first_invalid_face(F: np.ndarray, n: int) -> tuple[int, int]:
    """The first face of ``F`` (m, 3) int64 with an index outside ``[0, n)``, and, when
    every index is valid, the first that repeats a vertex; -1 for none (numpy passes:
    :func:`first_bad_index`, :func:`first_repeating_face`)."""
    bad = first_bad_index(F, n)
    return bad, first_repeating_face(F) if bad < 0 else -1


def first_bad_index(F: np.ndarray, n: int) -> int:
    """Index of the first face of ``F`` (m, 3) with a vertex index outside ``[0, n)``, or -1
    (two reductions when all are valid)."""
    if len(F) == 0 or (F.min() >= 0 and F.max() < n):
        return -1
    return int(np.flatnonzero(((F < 0) | (F >= n)).any(axis=1))[0])


def first_repeating_face(F: np.ndarray) -> int:
    """Index of the first face of ``F`` (m, 3) that uses a vertex twice, or -1."""
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    repeat = a == b
    repeat |= b == c
    repeat |= c == a
    hit = int(repeat.argmax())
    return hit if repeat[hit] else -1
