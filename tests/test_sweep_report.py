"""The sweep report's aggregation, on a store of hand-made results whose summary is known."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from meshsmooth.study.store import ResultStore
from meshsmooth.study.sweep_report import aggregate, headline_table, write_sweep_report

# (mesh, sigma, seed, label) -> (E_v(τ), E_n(τ), τ); three methods, three seeds on "a" at
# sigma 0.3, and one seed at sigma 0.5 where "lap" and "tau" tie by E_v
VALUES = {
    ("a", 0.3, 0, "lap"): (0.10, 0.50, 3.0), ("a", 0.3, 0, "tau"): (0.08, 0.40, 10.0),
    ("a", 0.3, 0, "nm"): (0.09, 0.20, 5.0),
    ("a", 0.3, 1, "lap"): (0.12, 0.55, 4.0), ("a", 0.3, 1, "tau"): (0.07, 0.45, 11.0),
    ("a", 0.3, 1, "nm"): (0.11, 0.25, 5.5),
    ("a", 0.3, 2, "lap"): (0.05, 0.60, 3.5), ("a", 0.3, 2, "tau"): (0.09, 0.35, 9.0),
    ("a", 0.3, 2, "nm"): (0.10, 0.30, 6.0),
    ("a", 0.5, 0, "lap"): (0.20, 0.70, 2.0), ("a", 0.5, 0, "tau"): (0.20, 0.60, 8.0),
    ("a", 0.5, 0, "nm"): (0.30, 0.50, 4.0),
}


def _rows():
    return [{"task_key": f"k{i}", "status": "done", "mesh": m, "sigma": s, "seed": seed,
             "label": lbl, "E_v_at_tau": ev, "E_n_at_tau": en, "tau": tau}
            for i, ((m, s, seed, lbl), (ev, en, tau)) in enumerate(VALUES.items())]


def _summary_by(summary):
    return {(r["mesh"], r["sigma"], r["label"]): r for r in summary}


def test_means_sds_wins_and_ranks_over_seeds():
    got = _summary_by(aggregate(_rows()))
    for lbl in ("lap", "tau", "nm"):
        ev, en, tau = np.array([VALUES[("a", 0.3, seed, lbl)] for seed in range(3)]).T
        r = got[("a", 0.3, lbl)]
        assert r["runs"] == 3
        assert r["E_v_tau_mean"] == pytest.approx(ev.mean(), rel=1e-12)
        assert r["E_v_tau_sd"] == pytest.approx(ev.std(ddof=1), rel=1e-12)  # sample sd
        assert r["E_n_tau_mean"] == pytest.approx(en.mean(), rel=1e-12)
        assert r["E_n_tau_sd"] == pytest.approx(en.std(ddof=1), rel=1e-12)
        assert r["tau_mean"] == pytest.approx(tau.mean(), rel=1e-12)
    # by hand: E_v winners per seed tau, tau, lap; E_n winners nm, nm, nm
    assert [got[("a", 0.3, m)]["wins_E_v"] for m in ("lap", "tau", "nm")] == [1, 2, 0]
    assert [got[("a", 0.3, m)]["wins_E_n"] for m in ("lap", "tau", "nm")] == [0, 0, 3]
    # E_v ranks: seed 0 lap 3, tau 1, nm 2; seed 1 lap 3, tau 1, nm 2; seed 2 lap 1, tau 2, nm 3
    assert got[("a", 0.3, "lap")]["mean_rank_E_v"] == pytest.approx(7 / 3)
    assert got[("a", 0.3, "tau")]["mean_rank_E_v"] == pytest.approx(4 / 3)
    assert got[("a", 0.3, "nm")]["mean_rank_E_v"] == pytest.approx(7 / 3)
    # a tie shares the better rank, and both tied methods win
    assert got[("a", 0.5, "lap")]["mean_rank_E_v"] == got[("a", 0.5, "tau")]["mean_rank_E_v"] == 1
    assert got[("a", 0.5, "lap")]["wins_E_v"] == got[("a", 0.5, "tau")]["wins_E_v"] == 1
    assert got[("a", 0.5, "nm")]["mean_rank_E_v"] == 3


def test_groups_are_sorted_by_mean_normal_error_and_headlined():
    summary = aggregate(_rows())
    assert [(r["sigma"], r["label"]) for r in summary] == [
        (0.3, "nm"), (0.3, "tau"), (0.3, "lap"), (0.5, "nm"), (0.5, "tau"), (0.5, "lap")]
    head = {r["sigma"]: r for r in headline_table(summary)}
    assert head[0.3]["best_E_v"] == "tau" and head[0.3]["best_E_n"] == "nm"
    assert head[0.3]["E_v_tau"] == pytest.approx(0.08)  # mean of 0.08, 0.07, 0.09


def test_report_reads_only_finished_tasks_and_writes_the_summary(tmp_path):
    store_path = tmp_path / "s.sqlite"
    with ResultStore(store_path) as store:
        for row in _rows():
            store.put(row)
        store.put({"task_key": "bad", "status": "failed", "mesh": "a", "sigma": 0.3, "seed": 9,
                   "label": "lap", "error": "boom"})
    result = write_sweep_report(store_path, tmp_path / "report")
    with open(result["paths"]["csv"], newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 6
    row = next(r for r in table if r["sigma"] == "0.3" and r["label"] == "lap")
    assert int(row["runs"]) == 3  # the failed task is not a run
    assert float(row["E_v_tau_mean"]) == pytest.approx(np.mean([0.10, 0.12, 0.05]))
    html = result["paths"]["html"].read_text()
    assert "12 tasks done, 1 failed" in html


def _capped_rows(*capped):
    """The hand-made rows, with the runs ``(sigma, seed, label)`` stopped at the cap."""
    rows = _rows()
    for r in rows:
        r["minimum_reached"] = 0 if (r["sigma"], r["seed"], r["label"]) in capped else 1
    return rows


def test_a_run_stopped_at_the_cap_wins_no_seed_and_is_not_best():
    # tau's seed-1 run at sigma 0.3 (E_v 0.07, the lowest of that seed) stopped at the cap
    summary = aggregate(_capped_rows((0.3, 1, "tau")))
    got = _summary_by(summary)
    assert [got[("a", 0.3, m)]["runs_capped"] for m in ("lap", "tau", "nm")] == [0, 1, 0]
    # by hand: E_v winners per seed tau, (tau capped:) nm with 0.11 below lap's 0.12, lap
    assert [got[("a", 0.3, m)]["wins_E_v"] for m in ("lap", "tau", "nm")] == [1, 1, 1]
    assert [got[("a", 0.3, m)]["wins_E_n"] for m in ("lap", "tau", "nm")] == [0, 0, 3]
    # ranks still see the capped run at its recorded values (as without the cap)
    assert got[("a", 0.3, "tau")]["mean_rank_E_v"] == pytest.approx(4 / 3)
    head = {r["sigma"]: r for r in headline_table(summary)}
    # tau (mean E_v 0.08, the lowest) is left out: lap's mean 0.09 beats nm's 0.10
    assert head[0.3]["best_E_v"] == "lap" and head[0.3]["E_v_tau"] == pytest.approx(0.09)
    assert head[0.3]["best_E_n"] == "nm" and head[0.3]["left_out"] == 1
    assert head[0.5]["best_E_v"] in ("lap", "tau") and head[0.5]["left_out"] == 0


def test_a_group_whose_every_method_was_capped_has_no_best():
    rows = _capped_rows(*[(0.5, 0, m) for m in ("lap", "tau", "nm")])
    head = {r["sigma"]: r for r in headline_table(aggregate(rows))}
    assert head[0.5]["best_E_v"] is None and head[0.5]["best_E_n"] is None
    assert head[0.5]["left_out"] == 3
    assert all(r["wins_E_v"] == r["wins_E_n"] == 0 for r in aggregate(rows) if r["sigma"] == 0.5)


def test_the_report_lists_and_marks_the_capped_runs(tmp_path):
    store_path = tmp_path / "s.sqlite"
    with ResultStore(store_path) as store:
        for row in _capped_rows((0.3, 1, "tau")):
            store.put({**row, "iterations": 300, "max_iterations": 300})
    result = write_sweep_report(store_path, tmp_path / "report")
    html = result["paths"]["html"].read_text()
    assert "1 of 12 runs stopped at their iteration cap" in html
    section = html.split("Runs stopped at the iteration cap before their minimum</h2>")[1]
    section = section.split("</section>")[0]
    assert section.count("<tr>") == 2  # the header and the one capped run
    assert "<td>a</td><td class=\"num\">0.3</td><td class=\"num\">1</td><td>tau</td>" in section
    group = html.split("All methods on a, σ = 0.3 (mean and sd over seeds)</h2>")[1]
    group = group.split("</section>")[0]
    marked = re.findall(r'<tr class="marked"><td>([^<]+)</td>', group)
    assert marked == ["tau"]
    with open(result["paths"]["csv"], newline="") as fh:
        table = {(r["sigma"], r["label"]): r for r in csv.DictReader(fh)}
    assert table[("0.3", "tau")]["runs_capped"] == "1" and table[("0.3", "nm")]["runs_capped"] == "0"
