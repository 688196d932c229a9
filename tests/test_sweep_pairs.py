"""Sweeps over given noisy/clean pairs and over both noise directions."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth as ms
from meshsmooth.metrics import Reference
from meshsmooth.study.sweep import execute_task
from meshsmooth.study.sweep_config import SweepConfigError, load_config


def _pair(folder, *, seed=4, faces=None):
    folder.mkdir()
    clean = ms.models.icosphere(2)
    noisy = ms.add_noise(clean, sigma=0.3, seed=seed)
    ms.save(clean, folder / "original.obj")
    ms.save(noisy if faces is None else ms.Mesh(noisy.V, faces), folder / "noisy.ply")
    return clean, noisy


def _config(tmp_path, body):
    path = tmp_path / "sweep.toml"
    path.write_text(body)
    return path


def test_both_directions_and_a_pair_expand_into_tasks(tmp_path, monkeypatch):
    _pair(tmp_path / "ball")
    monkeypatch.setenv("PAIRS_HOME", str(tmp_path))
    cfg = load_config(_config(tmp_path, """
meshes = ["sphere"]
pairs = ["${PAIRS_HOME}/ball"]
[noise]
sigma = [0.2, 0.3]
direction = ["normal", "random"]
seeds = [1, 2]
[[methods]]
name = "laplacian"
[[methods]]
name = "taubin"
"""))
    pair = [t for t in cfg.tasks if t.noisy is not None]
    noised = [t for t in cfg.tasks if t.noisy is None]
    assert len(pair) == 2                              # one task per variant: the noise is given
    assert len(noised) == 2 * 2 * 2 * 2
    assert {(t.sigma, t.direction, t.seed) for t in noised} == {
        (s, d, k) for s in (0.2, 0.3) for d in ("normal", "random") for k in (1, 2)}
    assert len({t.key for t in cfg.tasks}) == len(cfg.tasks)
    assert pair[0].description()["mesh"] == "ball/original.obj"
    assert pair[0].description()["noisy"] == "ball/noisy.ply"
    assert sorted(cfg.inputs[-2:]) == sorted(str(tmp_path / "ball" / f)
                                             for f in ("original.obj", "noisy.ply"))
    # seeds outermost: the first tasks cover every noise level once
    assert [(t.sigma, t.direction) for t in noised[:8:2]] == [
        (0.2, "normal"), (0.2, "random"), (0.3, "normal"), (0.3, "random")]


def test_a_pair_task_measures_the_given_noisy_mesh_against_its_reference(tmp_path):
    clean, noisy = _pair(tmp_path / "ball")
    cfg = load_config(_config(tmp_path, """
pairs = [{ reference = "ball/original.obj", noisy = "ball/noisy.ply" }]
max_iterations = 20
[[methods]]
name = "laplacian"
"""))
    (task,) = cfg.tasks
    row = execute_task(task)
    first = Reference(clean).metrics(noisy)
    assert row["E_v_0"] == pytest.approx(first["E_v"], rel=1e-6)
    assert row["E_n_0"] == pytest.approx(first["E_n"], rel=1e-6)
    V = ms.smoother(noisy, "laplacian").run(noisy.V, 3)
    assert row["curve_E_n"][3] == pytest.approx(Reference(clean).E_n(noisy.with_vertices(V)),
                                                 rel=1e-6)


def test_a_pair_of_different_connectivity_fails_its_tasks(tmp_path):
    clean = ms.models.icosphere(2)
    _pair(tmp_path / "ball", faces=clean.F[:, [0, 2, 1]])
    cfg = load_config(_config(tmp_path, 'pairs = ["ball"]\n[[methods]]\nname = "laplacian"\n'))
    with pytest.raises(ms.errors.MeshValidationError, match="not the same connectivity"):
        execute_task(cfg.tasks[0])


@pytest.mark.parametrize("body,match", [
    ('pairs = ["nowhere"]', r"pairs\[0\]: 'nowhere' is not a folder"),
    ('pairs = ["empty"]', "holds no original mesh"),
    ('pairs = [{ reference = "x.obj" }]', r"pairs\[0\] must be a folder or a table"),
    ('pairs = [{ reference = "x.obj", noisy = "y.obj" }]', r"pairs\[0\]\.reference: 'x.obj'"),
    ("meshes = ['sphere']\n[noise]\ndirection = ['normal', 'up']", "noise.direction must be"),
])
def test_bad_pairs_and_directions_name_the_entry(tmp_path, body, match):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SweepConfigError, match=match):
        load_config(_config(tmp_path, body))
