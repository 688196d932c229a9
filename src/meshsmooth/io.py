"""Reading and writing meshes (OBJ for now), keeping vertex order and count as in the file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import MeshFormatError, MeshValidationError
from .mesh import Mesh

__all__ = ["load", "save"]


def load(source) -> Mesh:
    """Load a mesh from an OBJ file path."""
    if isinstance(source, Mesh):
        return source
    path = Path(source)
    V, F = [], []
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                V.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                F.append([int(p.split("/")[0]) - 1 for p in parts[1:4]])
    try:
        return Mesh(np.array(V), np.array(F))
    except MeshValidationError as exc:
        raise MeshFormatError(path, str(exc)) from None


def save(mesh, path) -> None:
    """Save a mesh (or a ``(V, F)`` pair) to an OBJ file, atomically."""
    V, F = (mesh.V, mesh.F) if isinstance(mesh, Mesh) else mesh
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, np.asarray(F) + 1, fmt="f %d %d %d")
    os.replace(tmp, path)
