"""The goal table of the automatic stop, on hand-made rows whose ratios are known."""

from __future__ import annotations

import pytest

from meshsmooth.study.auto_stop_report import (auto_stop_markdown, auto_stop_ratios,
                                               auto_stop_table)


def _row(method, label, E_n, tau_value, *, D=None, noise=None, auto=None, case="a"):
    return {"method": method, "label": label, "mesh": case, "sigma": 0.3,
            "direction": "normal", "curve_E_n": E_n, "E_n_0": E_n[0],
            "E_n_at_tau": tau_value, "curve_D": D, "auto_noise": noise,
            "auto_iterations": auto, "auto_criterion": "discrepancy" if auto else None,
            "E_n_at_auto": E_n[auto] if auto is not None else None}


def test_the_stop_is_decided_on_the_stored_discrepancy_curve():
    # laplacian: c = 1; D crosses 0.3 between t = 2 (0.25) and t = 3 (0.32): t = 3 is closer
    r = _row("laplacian", "laplacian (uniform)", [1.0, 0.8, 0.6, 0.5, 0.55], 0.5,
             D=[0.0, 0.1, 0.25, 0.32, 0.4], noise=0.3, auto=1)
    (x,) = auto_stop_ratios([r])
    assert (x["auto"], x["criterion"], x["ratio"], x["worse"]) == (3, "discrepancy", 1.0, False)
    assert x["family"] == "vertex filters"
    # without a stored curve, the recorded stop
    r = _row("laplacian", "laplacian (uniform)", [1.0, 0.8, 0.6, 0.5], 0.5, auto=1)
    assert auto_stop_ratios([r])[0]["ratio"] == pytest.approx(1.6)
    # l0 stops at its schedule (40 iterations): beyond a shorter curve it is missing
    r = _row("l0", "l0", [1.0, 0.5], 0.5, D=[0.0, 0.1], noise=0.3)
    assert auto_stop_ratios([r])[0]["ratio"] is None


def test_medians_percentiles_worse_counts_and_the_goal_per_family():
    rows = [_row("laplacian", "lap", [1.0, 0.9, 0.5], 0.5, auto=2),        # 1.0
            _row("laplacian", "lap", [1.0, 0.6, 0.5], 0.5, auto=1),        # 1.2
            _row("taubin", "tau", [1.0, 1.1, 0.5], 0.5, auto=1),           # 2.2, worse
            _row("sun07", "sun", [1.0, 0.5, 0.52], 0.5, auto=2)]           # 1.04
    by_family = {r["family"]: r for r in auto_stop_table(rows, by="family")}
    assert by_family["normal filters"]["median"] == pytest.approx(1.04)
    assert by_family["normal filters"]["goal_met"] is True
    f = by_family["vertex filters"]
    assert f["tasks"] == 3 and f["worse_than_noisy"] == 1 and f["goal_met"] is False
    assert f["median"] == pytest.approx(1.2) and f["max"] == pytest.approx(2.2)
    assert f["p90"] == pytest.approx(1.2 + 0.8 * (2.2 - 1.2))      # linear interpolation
    overall = by_family["all"]
    assert overall["tasks"] == 4 and overall["median"] == pytest.approx((1.04 + 1.2) / 2)
    text = auto_stop_markdown(rows, store_name="s.sqlite")
    assert "Over all 4 tasks" in text and "goal not met" in text
    assert "| normal filters | 1 | 0 | 1.040 |" in text
