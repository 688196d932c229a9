"""The automatic choice of a denoiser's main parameter (meshsmooth.autoparam)."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth as ms
from meshsmooth.autoparam import AutoParameter, residual_correlation
from meshsmooth.autostop import _vertex_frame
from meshsmooth.methods import registry


def sphere_and_normals(level=3):
    mesh = ms.models.icosphere(level)
    return mesh, mesh.V / np.linalg.norm(mesh.V, axis=1, keepdims=True)


def test_a_constant_residual_is_fully_correlated_and_a_sign_flip_changes_nothing():
    mesh, n = sphere_and_normals()
    # every vertex moved inwards by the same height: r_i r_j = r^2 on every edge, rho = 1
    assert residual_correlation(mesh, 0.9 * mesh.V, normals=n) == pytest.approx(1.0, rel=1e-12)
    assert residual_correlation(mesh, 1.1 * mesh.V, normals=n) == pytest.approx(1.0, rel=1e-12)
    # no residual at all: nothing to correlate
    assert residual_correlation(mesh, mesh.V, normals=n) == 0.0


def test_independent_noise_is_uncorrelated_and_a_high_pass_remainder_is_anticorrelated():
    mesh, n = sphere_and_normals(4)
    rng = np.random.default_rng(3)
    edges = len(mesh.topology.edges)
    values = []
    for _ in range(20):
        e = rng.standard_normal(mesh.n_vertices)
        values.append(residual_correlation(mesh, mesh.V - 0.01 * e[:, None] * n, normals=n))
    # mean over 20 draws of a statistic with standard deviation ~ 1/sqrt(edges)
    assert abs(np.mean(values)) < 3 / np.sqrt(20 * edges)
    # the residual e - mean of the neighbours' e (what an umbrella step leaves of white
    # noise) has a negative neighbour correlation
    A = mesh.topology.vertex_adjacency
    e = rng.standard_normal(mesh.n_vertices)
    high = e - (A @ e) / np.diff(A.indptr)
    assert residual_correlation(mesh, mesh.V - 0.01 * high[:, None] * n, normals=n) < -0.1


def test_the_correlation_lies_in_its_bounds_and_ignores_fixed_vertices():
    mesh, n = sphere_and_normals()
    rng = np.random.default_rng(5)
    for _ in range(5):
        X = mesh.V + 0.05 * rng.standard_normal(mesh.V.shape)
        assert -1.0 <= residual_correlation(mesh, X, normals=n) <= 1.0
    # a residual only on fixed vertices does not count
    free = np.ones(mesh.n_vertices, bool)
    free[:10] = False
    X = mesh.V.copy()
    X[:10] += 3.0
    X[10:] = 0.95 * X[10:]
    assert residual_correlation(mesh, X, normals=n, free=free) == pytest.approx(1.0, rel=1e-12)
    # the default normals are the noisy mesh's area-weighted vertex normals
    assert residual_correlation(mesh, 0.9 * mesh.V) == pytest.approx(
        residual_correlation(mesh, 0.9 * mesh.V, normals=_vertex_frame(mesh.V, mesh.F)[0]))


def test_a_main_parameter_must_be_declared_with_valid_candidates():
    with pytest.raises(ValueError, match="2 to 6 distinct"):
        AutoParameter("x", (1.0, 1.0))

    with pytest.raises(TypeError, match="does not name one of its parameters"):
        class NoSuch(ms.Smoother):
            auto_parameter = AutoParameter("nope", (1.0, 2.0))

    with pytest.raises(TypeError, match="threshold"):
        class BadValue(registry.get("sun07")):
            auto_parameter = AutoParameter("threshold", (0.5, 2.0))   # T must be in [-1, 1)


def _noisy_part(sigma=0.3, direction="normal"):
    clean = ms.models.get("cad-part")
    return clean, ms.add_noise(clean, sigma=sigma, direction=direction, seed=1)


def test_a_parameter_given_explicitly_is_kept():
    _, noisy = _noisy_part()
    sm = ms.smoother(noisy, "sun07", threshold=0.7)
    out = sm.run(noisy.V, "auto")
    assert sm.auto_stop.parameters == {} and sm.auto_stop.selection is None
    assert sm.params["threshold"] == 0.7
    np.testing.assert_array_equal(out, ms.smoother(noisy, "sun07", threshold=0.7)
                                  .run(noisy.V, sm.auto_stop.iterations))
    out2, auto = ms.smooth(noisy, method="sun07", iterations="auto", threshold=0.7,
                           full_output=True)
    assert auto.parameters == {}
    np.testing.assert_array_equal(out2.V, out)


def test_the_reported_choice_is_what_was_run():
    _, noisy = _noisy_part()
    sm = ms.smoother(noisy, "sun07")
    out = sm.run(noisy.V, "auto")
    auto = sm.auto_stop
    spec = type(sm).auto_parameter
    assert auto.selection == "whiteness"
    assert [c["value"] for c in auto.candidates] == list(spec.grid)
    (name, value), = auto.parameters.items()
    assert name == "threshold" and value in spec.grid
    # the result is the chosen candidate's run with the count reported
    again = ms.smoother(noisy, "sun07", threshold=value)
    np.testing.assert_array_equal(out, again.run(noisy.V, auto.iterations))
    # the score is that result's residual correlation; the bound is two standard errors of
    # a white residual's, 2 / sqrt(edges between free vertices)
    assert auto.score == pytest.approx(residual_correlation(noisy, out, free=sm.free), rel=1e-9)
    E = noisy.topology.edges
    free_edges = int((sm.free[E[:, 0]] & sm.free[E[:, 1]]).sum())
    assert auto.bound == pytest.approx(2 / np.sqrt(free_edges), rel=1e-12)
    # the rule: the strongest smoothing (last in the grid) whose stop smooths and whose
    # residual is white; else the least correlated
    smooths = [c for c in auto.candidates if c["iterations"] > 0]
    white = [c for c in smooths if c["score"] <= auto.bound]
    expected = white[-1] if white else min(smooths, key=lambda c: c["score"])
    assert expected["value"] == value
    chosen = next(c for c in auto.candidates if c["value"] == value)
    assert (chosen["iterations"], chosen["score"]) == (auto.iterations, auto.score)
    # each candidate's count is that candidate's own automatic stop
    other = next(c for c in auto.candidates if c["value"] != value)
    probe = ms.smoother(noisy, "sun07", threshold=other["value"])
    probe.run(noisy.V, "auto")
    assert probe.auto_stop.iterations == other["iterations"]


def test_the_command_line_prints_the_chosen_parameter_and_its_score(tmp_path, capsys):
    from meshsmooth.cli import main

    _, noisy = _noisy_part()
    src, dst = tmp_path / "noisy.ply", tmp_path / "out.ply"
    ms.save(noisy, src)
    assert main(["smooth", str(src), str(dst), "--method", "sun07", "--iterations", "auto"]) == 0
    printed = capsys.readouterr()
    text = printed.out + printed.err
    _, auto = ms.smooth(ms.load(src), method="sun07", iterations="auto", full_output=True)
    value = auto.parameters["threshold"]
    assert f"threshold={value:g} chosen by whiteness" in text
    assert f"residual correlation {auto.score:+.3f}" in text
    assert f"{auto.iterations} iterations" in text
    # given on the command line, the threshold is kept and nothing is searched
    assert main(["smooth", str(src), str(dst), "--method", "sun07", "--iterations", "auto",
                 "--param", "threshold=0.7"]) == 0
    assert "chosen by" not in capsys.readouterr().out


def test_the_methods_listing_names_each_searched_parameter():
    entry = registry.describe("bilateral-normal")
    spec = registry.get("bilateral-normal").auto_parameter
    assert entry["auto_parameter"] == {"name": spec.name, "candidates": list(spec.grid)}
    assert registry.describe("laplacian")["auto_parameter"] is None


def test_the_chosen_range_width_is_near_the_oracles_best_and_better_than_the_worst():
    # bilateral normal filtering of the CAD part at sigma = 0.3: the candidates' E_n against
    # the clean mesh spread by almost 2x (too narrow a range width leaves noise, too wide
    # rounds the edges); the no-reference choice must be within 10 % of the best of them
    from meshsmooth.metrics import Reference

    clean, noisy = _noisy_part()
    reference = Reference(clean)
    out, auto = ms.smooth(noisy, method="bilateral-normal", iterations="auto",
                          full_output=True)
    spec = registry.get("bilateral-normal").auto_parameter
    oracle = {v: reference.E_n(noisy.with_vertices(
        ms.smoother(noisy, "bilateral-normal", sigma_s=v).run(noisy.V, "auto")))
        for v in spec.grid}
    chosen = reference.E_n(out)
    assert max(oracle.values()) > 1.5 * min(oracle.values())     # a clear ranking
    assert chosen == pytest.approx(oracle[auto.parameters["sigma_s"]], rel=1e-12)
    assert chosen <= 1.1 * min(oracle.values())
    assert chosen < max(oracle.values())
