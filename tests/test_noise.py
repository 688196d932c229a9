"""Seeded noise models: amplitudes, directions, partial corruption, reproducibility, CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from meshsmooth import Mesh, MeshsmoothError, add_noise, load, models
from meshsmooth.noise import vertex_normals

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.fixture(scope="module")
def sphere10k():
    return models.icosphere(5)  # 10242 vertices


def area_weighted_normals(mesh):
    """Independent loop version: sum over incident faces of the face cross product."""
    n = np.zeros_like(mesh.V)
    for f in mesh.F:
        a, b, c = mesh.V[f]
        n[f] += np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def mean_edge_length(mesh):
    e = {tuple(sorted((int(f[i]), int(f[(i + 1) % 3])))) for f in mesh.F for i in range(3)}
    e = np.array(sorted(e))
    return np.linalg.norm(mesh.V[e[:, 0]] - mesh.V[e[:, 1]], axis=1).mean()


def moved_mask(a, b):
    return (a.V != b.V).any(axis=1)


def test_gaussian_normal_noise_has_the_requested_rms(sphere10k):
    noisy = add_noise(sphere10k, sigma=0.3, seed=0)
    d = noisy.V - sphere10k.V
    rms = np.sqrt((d**2).sum(axis=1).mean())
    assert rms / mean_edge_length(sphere10k) == pytest.approx(0.3, rel=0.05)
    # every displacement is along the area-weighted vertex normal
    n = area_weighted_normals(models.icosphere(3))
    small = models.icosphere(3)
    d_small = add_noise(small, sigma=0.5, seed=3).V - small.V
    np.testing.assert_allclose(np.cross(d_small, n), 0.0, atol=1e-12)
    signs = np.sign(np.einsum("ij,ij->i", d_small, n))
    assert 0.4 < (signs > 0).mean() < 0.6  # zero-mean: both directions


def test_random_direction_noise(sphere10k):
    noisy = add_noise(sphere10k, sigma=0.3, direction="random", seed=1)
    d = noisy.V - sphere10k.V
    rms = np.sqrt((d**2).sum(axis=1).mean())
    assert rms / mean_edge_length(sphere10k) == pytest.approx(0.3, rel=0.05)
    # directions uniform on the sphere: |cos| to the normal is uniform on [0, 1], mean 1/2
    cos = np.abs(np.einsum("ij,ij->i", d, sphere10k.V)) / np.linalg.norm(d, axis=1)
    assert cos.mean() == pytest.approx(0.5, abs=0.02)


def test_same_seed_same_mesh_bit_for_bit(sphere10k):
    for kwargs in ({}, {"direction": "random"}, {"kind": "impulsive", "fraction": 0.1}):
        a = add_noise(sphere10k, sigma=0.3, seed=42, **kwargs)
        b = add_noise(sphere10k, sigma=0.3, seed=42, **kwargs)
        assert a.V.tobytes() == b.V.tobytes()
        c = add_noise(sphere10k, sigma=0.3, seed=43, **kwargs)
        assert not np.array_equal(a.V, c.V)


def test_input_is_not_modified():
    m = models.icosphere(2)
    V, F = np.array(m.V), np.array(m.F)
    noisy = add_noise((V, F), sigma=0.3, seed=0)
    assert np.array_equal(V, m.V) and np.array_equal(F, m.F)
    assert np.array_equal(noisy.F, F)


def test_fraction_moves_exactly_that_share(sphere10k):
    noisy = add_noise(sphere10k, sigma=0.3, fraction=0.5, seed=5)
    moved = moved_mask(noisy, sphere10k)
    assert moved.sum() == round(0.5 * sphere10k.n_vertices)
    assert noisy.V[~moved].tobytes() == sphere10k.V[~moved].tobytes()
    assert not moved_mask(add_noise(sphere10k, sigma=0.3, fraction=0.0, seed=5), sphere10k).any()


def test_region_mask_and_callable_give_the_partially_corrupted_sphere():
    sphere = models.get("sphere")
    upper = sphere.V[:, 2] > 0.2
    by_mask = add_noise(sphere, sigma=0.4, region=upper, seed=9)
    by_callable = add_noise(sphere, sigma=0.4, region=lambda V: V[:, 2] > 0.2, seed=9)
    assert by_mask.V.tobytes() == by_callable.V.tobytes()
    assert np.array_equal(moved_mask(by_mask, sphere), upper)
    # region and fraction together: half of the region
    half = add_noise(sphere, sigma=0.4, region=upper, fraction=0.5, seed=9)
    moved = moved_mask(half, sphere)
    assert moved.sum() == round(0.5 * upper.sum()) and not moved[~upper].any()


def test_impulsive_noise_moves_the_expected_count_by_sigma(sphere10k):
    ell = mean_edge_length(sphere10k)
    for direction in ("normal", "random"):
        noisy = add_noise(sphere10k, sigma=1.5, kind="impulsive", fraction=0.1,
                          direction=direction, seed=11)
        moved = moved_mask(noisy, sphere10k)
        assert moved.sum() == round(0.1 * sphere10k.n_vertices)
        length = np.linalg.norm(noisy.V - sphere10k.V, axis=1)[moved]
        np.testing.assert_allclose(length, 1.5 * ell, rtol=1e-9)
    d = noisy.V[moved] - sphere10k.V[moved]
    assert 0.4 < (np.einsum("ij,ij->i", d, sphere10k.V[moved]) > 0).mean() < 0.6


def test_unreferenced_vertices_are_never_moved():
    m = models.icosphere(2)
    V = np.vstack([m.V, [[5.0, 5.0, 5.0], [-3.0, 0.0, 1.0]]])
    mesh = Mesh(V, m.F)
    for direction in ("normal", "random"):
        noisy = add_noise(mesh, sigma=0.5, direction=direction, seed=2)
        assert noisy.V[-2:].tobytes() == V[-2:].tobytes()
        assert moved_mask(noisy, mesh)[: m.n_vertices].all()


def test_vertices_without_normal_stay_put_without_nan():
    # a double-sided triangle: the normals of its two faces cancel at every vertex
    base = models.icosphere(1)
    k = base.n_vertices
    V = np.vstack([base.V, [[3, 0, 0], [4, 0, 0], [3, 1, 0.0]]])
    F = np.vstack([base.F, [[k, k + 1, k + 2], [k, k + 2, k + 1]]])
    mesh = Mesh(V, F)
    assert not vertex_normals(mesh.V, mesh.F)[k:].any()
    noisy = add_noise(mesh, sigma=0.5, seed=0)
    assert np.isfinite(noisy.V).all()
    assert noisy.V[k:].tobytes() == V[k:].tobytes()
    assert moved_mask(noisy, mesh)[:k].all()


def test_vertex_normals_match_an_independent_loop():
    m = models.get("blob")
    np.testing.assert_allclose(vertex_normals(m.V, m.F), area_weighted_normals(m), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sigma": -0.1, "seed": 0}, r"sigma must be a finite number >= 0, got -0.1"),
        ({"sigma": float("nan"), "seed": 0}, r"sigma must be a finite number"),
        ({"sigma": 0.1, "fraction": 1.5, "seed": 0}, r"fraction must be in \[0, 1\], got 1.5"),
        ({"sigma": 0.1, "direction": "up", "seed": 0}, r"unknown direction 'up'"),
        ({"sigma": 0.1, "kind": "salt", "seed": 0}, r"unknown kind 'salt'"),
        ({"sigma": 0.1, "seed": None}, r"seed must be a non-negative integer, got None"),
        ({"sigma": 0.1, "seed": -3}, r"seed must be a non-negative integer, got -3"),
        ({"sigma": 0.1, "seed": 0, "region": np.ones(5, bool)}, r"region must be a boolean mask"),
        ({"sigma": 0.1, "seed": 0, "region": lambda V: V[:, 0]}, r"dtype float64"),
        ({"sigma": "big", "seed": 0}, r"sigma and fraction must be numbers"),
    ],
)
def test_bad_options_are_rejected(kwargs, match):
    with pytest.raises(MeshsmoothError, match=match):
        add_noise(models.icosphere(1), **kwargs)


def test_seed_is_required():
    with pytest.raises(TypeError, match="seed"):
        add_noise(models.icosphere(1), sigma=0.1)


# -- command line --------------------------------------------------------------------------
def _cli(*args):
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "meshsmooth", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=120)


def test_cli_noise_is_reproducible_and_matches_the_api(tmp_path):
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    for out in (a, b):
        proc = _cli("noise", "sphere", out, "--sigma", "0.3", "--fraction", "0.5", "--seed", "7")
        assert proc.returncode == 0, proc.stderr
    assert a.read_bytes() == b.read_bytes()
    api = add_noise(models.get("sphere"), sigma=0.3, fraction=0.5, seed=7)
    assert load(a).V.tobytes() == api.V.tobytes()
    assert "moved 1281 of 2562 vertices" in proc.stdout


def test_cli_noise_refuses_to_overwrite_its_input(tmp_path):
    src = tmp_path / "in.obj"
    proc = _cli("noise", "sphere", src, "--sigma", "0.1", "--seed", "1")
    assert proc.returncode == 0, proc.stderr
    before = src.read_bytes()
    alias = tmp_path / "sub" / ".." / "in.obj"
    (tmp_path / "sub").mkdir()
    for out in (src, alias):
        proc = _cli("noise", src, out, "--sigma", "0.1", "--seed", "1")
        assert proc.returncode == 2
        assert proc.stderr.strip().startswith("meshsmooth: error: refusing to overwrite")
        assert proc.stderr.count("\n") == 1
    assert src.read_bytes() == before


def test_cli_noise_bad_option_is_one_line(tmp_path):
    proc = _cli("noise", "sphere", tmp_path / "o.obj", "--sigma", "-1", "--seed", "1")
    assert proc.returncode == 2 and "sigma must be" in proc.stderr
    assert not (tmp_path / "o.obj").exists()


@pytest.mark.shared
def test_noise_reproduces_the_statistics_of_an_independently_made_pair(shared_mesh):
    """Fandisk0.3 was made elsewhere with sigma = 0.3 mean edge lengths along the normals."""
    from meshsmooth import Reference

    original = shared_mesh("pairs/Fandisk0.3/original.obj")
    ref = Reference(original)
    pair = ref.metrics(shared_mesh("pairs/Fandisk0.3/noisy.obj"))
    ours = ref.metrics(add_noise(original, sigma=0.3, seed=2024))
    assert ours["E_v"] == pytest.approx(pair["E_v"], rel=0.05)
    assert ours["E_n"] == pytest.approx(pair["E_n"], rel=0.05)
