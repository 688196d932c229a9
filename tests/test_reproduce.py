"""The paper's findings: margins per run on constructed results whose answers are known, the
verdict rule, and ``reproduce`` end to end on a tiny configuration."""

import json

import numpy as np
import pytest

from meshsmooth.study import claims as C
from meshsmooth.study.protocol import CurveResult


def _result(method, weights, low_v, low_n, *, at=5, late_n=None, spi=0.01, params=None):
    """A result whose curves dip to ``low_v``/``low_n`` at t = ``at`` (so τ = at)."""
    t = np.arange(6 * at + 1, dtype=float)
    dip = np.exp(-((t - at) / at) ** 2)  # 1 at t = at

    def curve(low, rise):  # falls to ``low`` at t = at, then rises by ``rise`` by 5τ
        return np.where(t <= at, 1.0 + (low - 1.0) * dip, low + rise * (t - at) / (4 * at))

    E_v = curve(low_v, 4e-3)
    E_n = curve(low_n, late_n if late_n is not None else 1e-3)
    return CurveResult.from_curves(method, weights, params or {}, E_v, E_n, spi,
                                   cpu_seconds_per_iteration=spi)


def _run(values):
    """``values``: role -> (E_v min, E_n min, E_n rise to 5τ, CPU s/it, τ)."""
    out = {}
    for role, (v, n, late, spi, at) in values.items():
        method, _, rest = role.partition(":")
        weights = rest if method == "taubin" else None
        params = {"dt": float(rest[3:])} if rest.startswith("dt=") else {}
        out[role] = _result(method, weights, v, n, at=at, late_n=late, spi=spi, params=params)
    return out


PAPER_LIKE = {
    "laplacian": (0.5, 0.5, 0.3, 1e-4, 2), "mcf": (0.6, 0.6, 0.4, 1e-3, 2),
    "taubin:uniform": (0.45, 0.45, 0.2, 2e-4, 8), "taubin:inverse-distance": (0.3, 0.3, 0.1, 3e-4, 8),
    "taubin:cotangent": (0.4, 0.4, 0.1, 4e-4, 8), "bilaplacian": (0.35, 0.35, 0.15, 2e-4, 10),
    "normal-mean": (0.32, 0.2, 0.01, 1e-1, 20),
}


def test_the_margin_is_the_relative_gap_to_the_best_competitor():
    # claim 4 by hand: Taubin (inverse-distance, its best weights here) 0.3/0.3 against the
    # best others at τ, bilaplacian 0.35 by E_v and normal-mean 0.2 by E_n
    run = _run(PAPER_LIKE)
    margin, _ = C.taubin_best(run)
    assert C.best_taubin_role(run) == "taubin:inverse-distance"
    assert margin == pytest.approx(min((0.35 - 0.3) / 0.35, (0.2 - 0.3) / 0.2), abs=2e-3)
    # claim 3: normal-mean's E_n at 5τ against the lowest other (inverse-distance Taubin)
    margin, _ = C.oversmoothing(run)
    nm, tb = run["normal-mean"].E_n_at_5tau, run["taubin:inverse-distance"].E_n_at_5tau
    assert margin == pytest.approx((tb - nm) / tb)


def test_claim_1_sides_with_the_flow_that_reaches_the_lowest_minima():
    run = _run({**PAPER_LIKE, "mcf-vp": (0.1, 0.15, 0.1, 1e-3, 5)})
    vp, _ = C.sphere_minima(run, "mcf-vp")
    plain, _ = C.sphere_minima(run, "mcf")
    # E_v: 0.1 against 0.35 (bilaplacian), E_n: 0.15 against 0.2 (normal-mean)
    assert vp == pytest.approx(min(1 - 0.1 / 0.35, 1 - 0.15 / 0.2), abs=1e-9)
    assert plain == pytest.approx(min(1 - 0.6 / 0.35, 1 - 0.6 / 0.2), abs=1e-9) and plain < 0


def test_a_curve_cut_before_its_minimum_is_named_by_the_claim_resting_on_it():
    values = {**PAPER_LIKE, "mcf-vp": (0.1, 0.15, 0.1, 1e-3, 5)}
    run = _run(values)
    E = list(np.linspace(0.8, 0.4, 31))  # bilaplacian still falling at its limit of 30
    run["bilaplacian"] = CurveResult.from_curves("bilaplacian", "uniform", {}, E, E, 1e-4,
                                                 max_iterations=30)
    _, cut = C.sphere_minima(run, "mcf-vp")
    assert cut == ["bilaplacian (uniform)"]
    from meshsmooth.study.reproduce import _entry

    e = _entry(1, "volume-preserving MCF", True, [C.sphere_minima(run, "mcf-vp")] * 5)
    assert e["cut_before_minimum"] == {"labels": ["bilaplacian (uniform)"], "runs": 5}
    assert "cut before their minimum in 5 runs: bilaplacian (uniform)" in e["evidence"]


def test_claim_2_at_tau_and_over_the_graphs_can_disagree():
    # Laplacian is excellent at its own early τ but oversmooths right after: the three
    # best win over the graphs (E(kτ), k = 1..5) and lose at τ
    run = _run(PAPER_LIKE)
    run["laplacian"] = _result("laplacian", "uniform", 0.2, 0.15, at=2, late_n=5.0)
    run["laplacian"].E_v = [1.0, 0.6, 0.2] + [0.2 + 0.2 * k for k in range(1, 11)]
    at_tau, _ = C.three_best(run, "at τ")
    graphs, _ = C.three_best(run, "graphs")
    assert at_tau < 0 < graphs
    # the graph reading is the mean of the curve at τ, 2τ, ..., 5τ
    lap = run["laplacian"]
    assert C.graph_mean(lap, "E_v") == pytest.approx(np.mean([lap.E_v[t] for t in (2, 4, 6, 8, 10)]))


def test_claim_5_counts_iterations_to_the_steady_state_against_50():
    run = _run(PAPER_LIKE)
    run["normal-mean"].steady_state = 35
    assert C.steady_state(run)[0] == pytest.approx(0.3)
    run["normal-mean"].steady_state = None  # none within its 120 iterations: > 120
    assert run["normal-mean"].iterations == 120
    assert C.steady_state(run)[0] == pytest.approx((50 - 121) / 50)


def test_the_dt_rule_takes_the_largest_step_that_keeps_the_minima():
    values = {**PAPER_LIKE, "mcf:dt=0.5": (0.61, 0.62, 0.4, 1e-3, 1),
              "mcf:dt=2": (0.62, 0.6, 0.4, 1e-3, 1), "mcf:dt=8": (0.7, 0.6, 0.4, 1e-3, 1)}
    # dt = 8 loses 17 % of E_v's minimum; dt = 2 stays within 5 % of dt = 1/8 (role "mcf")
    assert C.mcf_dt_rule(_run(values)) == "mcf:dt=2"


def test_the_speed_claim_reads_iterations_or_cpu_time_to_tau():
    run = _run(PAPER_LIKE)
    margin, _ = C.speed_order(run, "iterations to τ", "taubin:inverse-distance")
    # fast pair at τ = 2, middle at 8 and 10, normal-mean at 20
    assert margin == pytest.approx(min(1 - 2 / 8, 1 - 10 / 20))
    cpu, _ = C.speed_order(run, "CPU time to τ", "taubin:inverse-distance")
    # MCF: 2 × 1e-3 against Taubin 8 × 3e-4 and bilaplacian 10 × 2e-4 = 2e-3: a tie
    assert cpu == pytest.approx(0.0)


@pytest.mark.parametrize("margins,verdict", [
    ([0.2, 0.1, 0.3, 0.15, 0.25], "holds"),
    ([-0.2, -0.1, -0.3], "does not hold"),
    ([0.2, 0.1, -0.01], "too close to call"),     # the range straddles zero
    ([0.04, 0.045, 0.03], "too close to call"),   # |median| < 5 %
    ([None, None], "too close to call"),
])
def test_verdict_rule(margins, verdict):
    v = C.verdict(margins)
    assert v["verdict"] == verdict and v["runs"] == len(margins)
    decided = [m for m in margins if m is not None]
    assert v["holds_in"] == sum(m > 0 for m in decided)
    if decided:
        assert v["margin"] == {"median": float(np.median(decided)), "min": min(decided),
                               "max": max(decided)}


def test_reproduction_end_to_end_on_a_tiny_run(tmp_path):
    from meshsmooth.study.reproduce import write_reproduction

    out = write_reproduction(tmp_path / "rep", quick=True, max_iterations=6, processes=1,
                             method_params={"taubin": {"mu": "-0.7"}}, figures=False)
    doc = json.loads((tmp_path / "rep" / "claims.json").read_text())
    assert doc["claims"] == out["claims"] and doc["method_params"] == {"taubin": {"mu": -0.7}}
    ids = [(c["id"], c["reading"]) for c in doc["claims"]]
    assert [i for i, _ in ids] == [1, 1, 2, 2, 3, 4, 5, 6, 6]
    for c in doc["claims"]:
        assert c["verdict"] in ("holds", "does not hold", "too close to call")
        assert {"reading", "runs", "holds_in", "margin", "verdict"} <= set(c)
    # claim 3's margin, recomputed from the sharp experiment's own results.json
    sharp = json.loads((tmp_path / "rep" / "sharp" / "results.json").read_text())
    by_label = {r["label"]: r["E_n_at_5tau"] for r in sharp["results"]}
    nm = by_label["normal-mean"]
    others = [by_label[k] for k in ("laplacian (uniform)", "mcf (cotangent)",
                                    "taubin (inverse-distance) [mu=-0.7]",
                                    "bilaplacian (uniform)")]
    (c3,) = [c for c in doc["claims"] if c["id"] == 3]
    assert c3["margin"]["median"] == pytest.approx((min(others) - nm) / min(others))
    # the given parameter reached every Taubin curve and is recorded in results.json
    assert sharp["input"]["method_params"] == {"taubin": {"mu": -0.7}}
    assert all(r["params"]["mu"] == -0.7 for r in sharp["results"] if r["method"] == "taubin")
    # a second run resumes every curve from the store
    again = write_reproduction(tmp_path / "rep", quick=True, max_iterations=6, processes=1,
                               method_params={"taubin": {"mu": "-0.7"}}, figures=False)
    assert again["summary"]["skipped"] == again["summary"]["total"]
    assert again["claims"] == out["claims"]


def test_beyond_the_paper_covers_registered_methods_outside_the_five():
    from meshsmooth.study.reproduce import beyond_the_paper

    run = _run(PAPER_LIKE)
    run["beyond:fancy"] = _result("fancy", None, 0.15, 0.1)
    runs = {"sharp": {(0.3, "normal", 1): run}}
    entries = beyond_the_paper(runs)
    assert [(e["method"], e["metric"]) for e in entries] == [("fancy", "E_v(τ)"),
                                                             ("fancy", "E_n(τ)")]
    # E_v: 0.15 against inverse-distance Taubin's 0.3 (at τ, within the dip's rounding)
    assert entries[0]["margin"]["median"] == pytest.approx(0.5, abs=5e-3)


def test_the_report_states_each_verdict_in_a_coloured_sentence():
    import re

    from meshsmooth.errors import MeshsmoothError
    from meshsmooth.study.reproduce import _claims_section, _entry
    from meshsmooth.viz.report import render_report

    entries = [_entry(4, "at τ", True, [(0.2, []), (0.3, [])]),
               _entry(5, "noisy", True, [(-0.2, []), (-0.1, [])]),
               _entry(6, "CPU", True, [(0.2, []), (-0.1, [])])]
    assert [e["verdict"] for e in entries] == ["holds", "does not hold", "too close to call"]
    assert entries[0]["evidence"] == ("Claim 4 (at τ) holds: it holds in 2 of 2 runs, margin "
                                      "median +25.0 % (min +20.0 %, max +30.0 %).")
    section = _claims_section(entries, {"total": 9, "skipped": 0}, [])
    page = render_report(title="t", sections=[section])
    found = re.findall(r'<p class="verdict (\w+)"><b>([^<]+)</b> Claim (\d)', page)
    assert found == [("holds", "holds", "4"), ("fails", "does not hold", "5"),
                     ("close", "too close to call", "6")]
    with pytest.raises(MeshsmoothError, match="verdict 0 must be a"):
        render_report(title="t", sections=[{"heading": "h", "verdicts": [("maybe", "x")]}])


def test_the_full_plan_runs_each_curve_once_and_the_beyond_methods_on_the_figure_runs():
    from meshsmooth.study.reproduce import EXPERIMENTS, SEEDS, build_tasks

    tasks = build_tasks()
    keys = [t.key for t, _, _ in tasks]
    assert len(keys) == len(set(keys))  # no curve is run twice for two claims
    for name, exp in EXPERIMENTS.items():
        mine = [(run, role) for _, run, role in tasks if run[0] == name]
        runs = {run for run, _ in mine}
        assert len(runs) == len(SEEDS) * len(exp.sigmas) * len(exp.directions)
        paper = {role for run, role in mine if not role.startswith("beyond:")}
        for run in runs:  # every paper role in every run
            assert {role for r, role in mine if r == run and not role.startswith("beyond:")} \
                == paper
        middle = exp.sigmas[len(exp.sigmas) // 2]
        beyond = {run for run, role in mine if role.startswith("beyond:")}
        if name == "sphere":
            assert not beyond
        else:
            assert beyond == {(name, middle, exp.directions[0], s) for s in SEEDS}


def test_the_run_shown_with_figures_keeps_its_meshes_and_the_others_do_not():
    from meshsmooth.study.reproduce import EXPERIMENTS, _representative, build_tasks

    tasks = build_tasks()
    for name, exp in EXPERIMENTS.items():
        mine = [(task, run) for task, run, _ in tasks if run[0] == name]
        shown = _representative({run[1:]: None for _, run in mine}, exp)
        assert {run[1:] for task, run in mine if task.keep_shown} == {shown}
    # keeping them does not change a task's key (a store written before still resumes)
    from dataclasses import replace

    task = tasks[0][0]
    assert replace(task, keep_shown=not task.keep_shown).key == task.key


def test_a_task_keeping_its_shown_meshes_stores_those_a_rerun_gives(tmp_path):
    from dataclasses import replace

    from meshsmooth.study.protocol import shown_iterations, states_at
    from meshsmooth.study.reproduce import (InProcessExecutor, build_tasks, kept_meshes,
                                            result_from_row)
    from meshsmooth.study.store import ResultStore
    from meshsmooth.study.sweep import _noisy, execute_task, run_sweep

    tasks = [(replace(t, max_iterations=8, extend_to=None), run, role)
             for t, run, role in build_tasks(seeds=(1,), levels="middle",
                                             directions=("normal",))
             if run[0] == "sphere" and role.split(":")[0] in ("laplacian", "taubin")]
    assert len(tasks) == 2 and all(t.keep_shown for t, _, _ in tasks)
    with ResultStore(tmp_path / "s.sqlite") as store:
        run_sweep([t for t, _, _ in tasks], store, InProcessExecutor)
        rows = {r["task_key"]: r for r in store.rows()}
    kept = kept_meshes(tasks, list(rows.values()))
    for task, run, role in tasks:
        r = result_from_row(rows[task.key])
        noisy = _noisy(task.mesh, task.sigma, task.direction, task.fraction, task.kind,
                       task.seed, task.region)
        rerun = states_at(noisy, r.method, list(shown_iterations(r)), weights=r.weights,
                          params=r.params)
        got = kept[run[0]][run[1:]][role]
        assert got and sorted(got) == sorted(rerun)
        for t in got:
            assert np.array_equal(got[t], rerun[t])  # bit for bit
    # a task without the flag keeps nothing
    assert execute_task(replace(tasks[0][0], keep_shown=False))["shown_states"] is None
