"""The comparison protocol's arithmetic: argmins, τ of eq. (6), values at τ and 5τ."""

import numpy as np
import pytest

from meshsmooth.study.protocol import (
    CurveResult,
    curve_argmin,
    iteration_at,
    optimal_iterations,
)


def test_argmin_is_first_index_of_the_minimum():
    assert curve_argmin([5, 4, 3, 3, 4]) == 2
    assert curve_argmin([1, 2, 3]) == 0


def test_argmin_ignores_round_off_improvements_on_a_plateau():
    plateau = [4.0, 2.0, 1.0, 1.0 - 1e-10, 1.0 - 2e-10]
    assert curve_argmin(plateau) == 2
    assert curve_argmin(plateau, rtol=0) == 4
    # a real improvement still moves the argmin
    assert curve_argmin([4.0, 2.0, 1.0, 0.99]) == 3


def test_tau_is_the_mean_of_the_two_argmins():
    E_v = [3, 2, 1, 2, 3, 4, 5]        # argmin 2
    E_n = [3, 2, 1.5, 1.2, 1.1, 1, 2]  # argmin 5
    assert optimal_iterations(E_v, E_n) == 3.5


@pytest.mark.parametrize("k,tau,t", [(1, 3.5, 4), (5, 3.5, 18), (1, 2.0, 2), (5, 0.5, 3), (1, 0, 0)])
def test_iteration_at_rounds_half_up(k, tau, t):
    assert iteration_at(k, tau) == t


def test_result_reads_values_at_tau_and_5tau():
    t = np.arange(40)
    E_v = list((t - 4.0) ** 2 + 1)      # argmin 4
    E_n = list((t - 6.0) ** 2 + 2)      # argmin 6
    r = CurveResult.from_curves("laplacian", "uniform", {}, E_v, E_n, 0.01)
    assert (r.argmin_E_v, r.argmin_E_n, r.tau) == (4, 6, 5.0)
    assert r.E_v_at_tau == E_v[5] and r.E_n_at_tau == E_n[5]
    assert r.E_v_at_5tau == E_v[25] and r.E_n_at_5tau == E_n[25]
    assert r.minimum_reached


def test_result_flags_a_minimum_not_reached_at_the_iteration_limit():
    E = list(np.linspace(2, 1, 11))  # still decreasing at t = 10
    r = CurveResult.from_curves("mcf", "cotangent", {}, E, E, 0.01, max_iterations=10)
    assert not r.minimum_reached
    assert r.E_v_at_5tau == E[-1]  # 5τ = 50 is clipped to the last iteration


# -- run_curve on scripted smoothers: collapse, divergence, extension ----------------------
class _Scripted:
    """A stand-in smoother whose positions after t steps are ``path(t)``."""

    name, weights, params = "laplacian", None, {}
    auto_stop_factor, auto_plateau, fixed, default_iterations = 1.0, 0.01, None, None
    auto_partial_step = False

    def __init__(self, path):
        self.path, self.t = path, 0

    def step(self, V):
        self.t += 1
        return self.path(self.t)


def _run(monkeypatch, path, **kw):
    import meshsmooth.methods as methods
    from meshsmooth import models
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve

    sphere = models.icosphere(1)
    monkeypatch.setattr(methods, "smoother", lambda mesh, method, **_: _Scripted(
        lambda t: path(t, sphere.V)))
    return run_curve(Reference(sphere), sphere.with_vertices(1.2 * sphere.V), "laplacian", **kw)


def test_a_collapse_ends_the_curves_and_leaves_no_values_at_5tau(monkeypatch):
    # the sphere shrinks from 1.2 to 1 by t = 3 (the minimum), then on towards a point,
    # which it reaches at t = 8: there E_v and E_n are undefined (zero area)
    def path(t, V):
        return V * (0.0 if t >= 8 else 1.2 - 0.2 * min(t, 3) / 3 - 0.12 * max(t - 3, 0))

    r = _run(monkeypatch, path, max_iterations=100)
    assert (r.ended, r.ended_at, r.iterations) == ("collapse", 7, 7)
    assert r.argmin_E_v == 3 and r.E_v[3] < 1e-12
    assert r.E_v_at_5tau is None and r.E_n_at_5tau is None and not r.at_5tau_valid
    assert r.E_v_at_tau == r.E_v[iteration_at(1, r.tau)]
    assert r.minimum_reached  # E_v's minimum lies behind the collapse


def test_a_divergence_ends_the_curves_at_the_last_finite_step(monkeypatch):
    from meshsmooth.methods.base import SmoothingError

    def path(t, V):
        if t == 5:
            raise SmoothingError("vertex 0 became non-finite")
        return V * (1.2 - 0.04 * t)  # still falling when the step fails

    r = _run(monkeypatch, path, max_iterations=100)
    assert (r.ended, r.ended_at, len(r.E_v)) == ("divergence", 4, 5)
    assert not r.minimum_reached  # cut while falling: its minimum may lie further


def test_tail_estimate_of_a_geometric_approach_is_its_remaining_fall():
    from meshsmooth.study.protocol import tail_estimate

    E = [0.3 + 0.5 * 0.95 ** t for t in range(80)]
    assert tail_estimate(E) == pytest.approx(E[-1] - 0.3, rel=1e-9)  # the rest of the fall
    assert tail_estimate(E[:10]) == float("inf")  # shorter than the fitted window
    assert tail_estimate(list(np.linspace(2, 1, 40))) == float("inf")  # no slowing down


def test_a_curve_still_falling_at_the_limit_is_extended_until_its_minimum_is_certain(monkeypatch):
    from meshsmooth.study.protocol import PLATEAU_RTOL, tail_estimate

    # a radial offset of 1 % that fades away geometrically: E_v falls towards 0.01
    def path(t, V):
        return V * (1.01 + 0.19 * 0.9 ** t)

    cut = _run(monkeypatch, path, max_iterations=20)
    assert cut.iterations == 20 and not cut.minimum_reached
    r = _run(monkeypatch, path, max_iterations=20, extend_to=400)
    assert 20 < r.iterations < 400 and r.minimum_reached
    assert tail_estimate(r.E_v) <= PLATEAU_RTOL * r.E_v[-1] < tail_estimate(r.E_v[:-1])


def test_steady_state_is_the_first_step_that_moves_less_than_the_threshold(monkeypatch):
    from meshsmooth.study.protocol import STEADY_STATE_RTOL

    def path(t, V):
        return V * (1.0 + 0.2 * 0.5 ** t)

    r = _run(monkeypatch, path, max_iterations=40, min_iterations=40)
    # the mean move of step t is 0.2 * 0.5**t (1 - ... ) times |V| = 1, in mean edge lengths h
    from meshsmooth import models

    noisy = models.icosphere(1).with_vertices(1.2 * models.icosphere(1).V)
    h = noisy.mean_edge_length
    moves = [0.2 * (0.5 ** (t - 1) - 0.5 ** t) for t in range(1, 41)]
    assert r.steady_state == 1 + next(i for i, m in enumerate(moves) if m < STEADY_STATE_RTOL * h)


def test_a_curve_covers_the_default_run_of_a_method_that_has_one():
    """l0's article prescribes 40 beta steps: its curve runs at least that far even where its
    early minimum (the first step's regularizer) would stop the 5 tau rule at 10; the
    paper's methods have no default run and stop at max(5 tau, 10)."""
    import meshsmooth
    from meshsmooth.metrics import Reference
    from meshsmooth.study.protocol import run_curve

    clean = meshsmooth.models.icosphere(2)
    noisy = meshsmooth.add_noise(clean, sigma=0.3, seed=2)
    ref = Reference(clean)
    l0 = run_curve(ref, noisy, "l0")
    assert len(l0.E_v) - 1 >= 40
    lap = run_curve(ref, noisy, "laplacian")
    assert len(lap.E_v) - 1 == max(10, int(np.ceil(5 * lap.tau)))


def test_run_curve_keeps_the_meshes_shown_at_tau_and_5tau():
    from meshsmooth import Reference, add_noise, models
    from meshsmooth.study.protocol import run_curve, shown_iterations, states_at

    mesh = models.icosphere(3)
    noisy = add_noise(mesh, sigma=0.3, seed=2)
    kept: dict = {}
    r = run_curve(Reference(mesh), noisy, "taubin", max_iterations=60, states=kept)
    shown = shown_iterations(r)
    assert set(kept) == set(shown)
    rerun = states_at(noisy, "taubin", shown)
    for t in shown:  # the same positions, bit for bit, as a second run from the noisy mesh
        assert np.array_equal(kept[t], rerun[t])
