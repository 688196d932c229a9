"""The quality harness (``benchmarks/quality.py``): its grids are valid settings of the
methods, its angular error is the angle between face normals, and its best iteration is the
minimum of the E_n curve."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import meshsmooth
from meshsmooth import Mesh
from meshsmooth.methods import registry

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import quality  # noqa: E402


@pytest.mark.parametrize("method", sorted(quality.GRIDS))
def test_every_grid_setting_is_valid_for_its_method(method):
    if method not in registry.names():
        pytest.skip(f"{method} is not registered")
    cls = registry.get(method)
    found = quality.settings(method)
    assert len({tuple(sorted(s.items())) for s in found}) == len(found)  # no repeats
    for setting in found:
        params = dict(setting)
        cls.check_weights(params.pop("weights", None))
        cls.resolve_params(params)


def test_settings_expand_each_sub_grid():
    assert len(quality.settings("bilateral-normal")) == 3 + 1 * 2
    assert quality.settings("laplacian") == [{}]  # no grid: the defaults


@pytest.mark.parametrize("degrees", [0.0, 30.0, 90.0])
def test_mean_angle_is_the_rotation_of_the_faces(degrees):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    a = np.radians(degrees)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    assert quality.mean_angle_degrees(V @ R.T, V, F) == pytest.approx(degrees, abs=1e-6)


def test_best_iteration_is_the_minimum_of_the_curve(monkeypatch):
    monkeypatch.setattr(quality, "MAX_ITERATIONS", 12)
    monkeypatch.setattr(quality, "PATIENCE", 100)
    original = meshsmooth.models.icosphere(3)
    noisy = meshsmooth.add_noise(original, sigma=0.4, seed=3)
    ref = meshsmooth.Reference(original)
    best = quality.evaluate(original, noisy, ref, "laplacian", {"weights": "uniform"})
    sm = meshsmooth.smoother(noisy, "laplacian")
    curve = [ref.metrics(Mesh(V, noisy.F))["E_n"] for V in sm.iterate(noisy.V, 12)]
    assert best["iteration"] == 1 + int(np.argmin(curve))
    assert best["E_n"] == pytest.approx(min(curve), rel=1e-12)
    assert best["E_n"] < best["start"]["E_n"] and best["seconds"] >= 0
