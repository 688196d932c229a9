"""The benchmark meshes: the shared Stanford bunny subdivided, and the built-in models.

The bunny's unreferenced vertices are dropped first; each midpoint subdivision
(:func:`meshsmooth.models._midpoint_subdivide`) multiplies the faces by four: 139,122
vertices after one, 556,051 after two and 2,223,321 after three. The ``tiny`` size uses the
built-in ``blob`` instead, so that it runs without the shared meshes; ``small`` runs the
tasks on the bunny itself (34,834 vertices), for a quick check on a busy machine.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from meshsmooth import Mesh, load, models
from meshsmooth.models import _midpoint_subdivide

__all__ = ["SIZES", "base_mesh", "subdivided", "levels", "noisy"]

SIZES = ("tiny", "full", "small")

# subdivision levels of (the main benchmark, the 139k-vertex tasks, the memory test) and the
# ladder of the setup section; ``small`` is the bunny itself (35k) for quick runs
_LEVELS = {"full": {"main": 2, "medium": 1, "large": 3, "ladder": (0, 1, 2, 3)},
           "small": {"main": 0, "medium": 0, "large": 1, "ladder": (0, 1)},
           "tiny": {"main": 1, "medium": 0, "large": 1, "ladder": (0, 1)}}


def levels(size: str) -> dict:
    if size not in SIZES:
        raise ValueError(f"size must be one of {', '.join(SIZES)}, got {size!r}")
    return _LEVELS[size]


@lru_cache(maxsize=None)
def shared_bunny() -> Mesh:
    """The Stanford bunny of ``$MESHSMOOTH_SHARED_MESHES`` as stored (unreferenced vertices
    included)."""
    folder = os.environ.get("MESHSMOOTH_SHARED_MESHES")
    if not folder:
        raise SystemExit(
            "the full benchmark subdivides the shared Stanford bunny: set "
            "MESHSMOOTH_SHARED_MESHES to the folder of the shared meshes (or use --size tiny)"
        )
    return load(Path(folder) / "stanford-bunny.obj")


def base_mesh(size: str) -> tuple[str, Mesh]:
    """(name, mesh) of the mesh the benchmark subdivides."""
    levels(size)
    if size == "tiny":
        return "blob (built-in)", models.get("blob")
    mesh = shared_bunny()
    used = mesh.topology.referenced_vertices
    new_index = np.cumsum(used) - 1
    return "Stanford bunny", Mesh(mesh.V[used], new_index[mesh.F])


@lru_cache(maxsize=None)
def subdivided(size: str, level: int) -> Mesh:
    """The base mesh after ``level`` midpoint subdivisions."""
    if level == 0:
        return base_mesh(size)[1]
    prev = subdivided(size, level - 1)
    V, F = _midpoint_subdivide(np.asarray(prev.V), np.asarray(prev.F))
    return Mesh(V, F)


def noisy(mesh: Mesh, *, sigma: float = 0.3, seed: int = 0) -> np.ndarray:
    """Positions with Gaussian noise of ``sigma`` mean edge lengths along random directions."""
    rng = np.random.default_rng(seed)
    return mesh.V + sigma * mesh.mean_edge_length * rng.standard_normal(mesh.V.shape)
