"""Shared fixtures: the real meshes of ``$MESHSMOOTH_SHARED_MESHES`` and small generated ones.

Tests that need the shared meshes are skipped, with the reason, when the variable is not
set; when it is set, a missing file is an error (the test fails), not a skip.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

SHARED_ENV = "MESHSMOOTH_SHARED_MESHES"


def shared_dir() -> Path | None:
    value = os.environ.get(SHARED_ENV)
    return Path(value) if value else None


def pytest_collection_modifyitems(config, items):
    """Every test that uses the shared meshes carries the ``shared`` marker, so that
    ``-m "not shared"`` leaves out exactly those."""
    for item in items:
        if {"shared_meshes", "shared_mesh"} & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.shared)


@pytest.fixture(scope="session")
def shared_meshes() -> Path:
    """Folder of the shared test meshes; skips the test when the variable is unset."""
    d = shared_dir()
    if d is None:
        pytest.skip(f"{SHARED_ENV} is not set: the shared test meshes are not available")
    if not d.is_dir():
        pytest.fail(f"{SHARED_ENV}={d} is not a directory")
    return d


@pytest.fixture(scope="session")
def shared_mesh(shared_meshes):
    """Loader of one shared mesh by relative path, cached per session."""
    from meshsmooth import load

    cache = {}

    def get(relpath: str):
        if relpath not in cache:
            path = shared_meshes / relpath
            if not path.is_file():
                pytest.fail(f"shared mesh {path} is missing")
            cache[relpath] = load(path)
        return cache[relpath]

    return get


def grid_mesh(nx: int = 8, ny: int = 8, *, jitter: float = 0.0, seed: int = 0):
    """A planar triangulated grid in z = 0 over [0, 1]^2 with (nx+1)(ny+1) vertices."""
    from meshsmooth import Mesh

    x, y = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    if jitter:
        rng = np.random.default_rng(seed)
        interior = (V[:, 0] > 0) & (V[:, 0] < 1) & (V[:, 1] > 0) & (V[:, 1] < 1)
        V[interior, :2] += rng.uniform(-jitter, jitter, (interior.sum(), 2)) / max(nx, ny)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return Mesh(V, F)


@pytest.fixture
def grid():
    return grid_mesh()


@contextmanager
def _unprivileged():
    """Run a block as user ``nobody`` when the tests run as root, so permissions apply."""
    if os.geteuid() != 0:
        yield
        return
    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


@pytest.fixture
def unprivileged():
    """Context manager under which file permissions are enforced, even for root."""
    if not hasattr(os, "geteuid"):
        pytest.skip("needs POSIX user ids to test file permissions")
    return _unprivileged
