"""The benchmark runner at its tiny size: it runs every section and writes the report with
the expected rows (no time is asserted).

The runner is started as ``python -m benchmarks.run``, as a user starts it, in a process of
its own: the peers it times (Open3D, PyMeshLab, VTK, trimesh) then load their native
libraries and run their file readers and filters in a heap that no other test shares.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

pytest.importorskip("numba")
from benchmarks import run as bench_run  # noqa: E402


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "BENCHMARKS.md"
    path_dirs = [str(ROOT), str(ROOT / "src"), os.environ.get("PYTHONPATH")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(d for d in path_dirs if d))
    run = subprocess.run([sys.executable, "-m", "benchmarks.run", "--size", "tiny",
                          "--repeats", "5", "--output", str(path)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, run.stderr[-2000:]
    return path.read_text(encoding="utf-8")


def table_rows(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip().strip("|").split(" | ")]
            for line in text.splitlines() if line.startswith("| ")]


def test_report_has_machine_and_bandwidth(report):
    assert "## Machine" in report
    assert "Copy bandwidth" in report
    header = next(r for r in table_rows(report) if r[0] == "cores")
    assert {"numpy", "numba", "blas"} <= set(header)


def test_report_has_every_section_and_target(report):
    for title in ("Explicit iterations, uniform weights",
                  "Explicit iterations, weights recomputed each step",
                  "Implicit mean curvature flow", "Normal mean filter",
                  "Filters of the peer libraries", "Feature-preserving denoisers", "Memory",
                  "Cold start", "meshsmooth reproduce", "Setup", "One-shot calls",
                  "Loading and saving", "Command line end to end", "Busy machine",
                  "Automatic stop: the criterion against the smoothing", "Targets"):
        assert f"## {title}" in report
    targets = [r[0] for r in table_rows(report)]
    for text in ("Taubin uniform: >= 10x faster than trimesh filter_taubin",
                 "Taubin uniform: within 2x of the memory-traffic floor",
                 "Laplacian uniform: >= 40x faster than PyMeshLab",
                 "Taubin cotangent: >= 5x faster than Open3D",
                 "hc-laplacian: >= 10x faster than trimesh filter_humphrey",
                 "hc-laplacian: >= 40x faster than PyMeshLab",
                 "mutable-diffusion: >= 10x faster than trimesh",
                 "laplacian: >= 10x faster than trimesh filter_laplacian(volume_constraint",
                 "simple: >= 40x faster than Open3D filter_smooth_simple",
                 "laplacian-scale-dependent: >= 40x faster than PyMeshLab",
                 "meshsmooth --help answers in under 1 s"):
        assert any(t.startswith(text) for t in targets), text


def test_each_peer_has_a_row_timed_or_reported_missing(report):
    rows = table_rows(report)
    taubin = [r for r in rows if r[0].startswith("Taubin λ\\|μ iteration, uniform")]
    labels = {r[1]: r for r in taubin}
    for peer in ("trimesh filter_taubin", "PyMeshLab apply_coord_taubin_smoothing",
                 "Open3D filter_smooth_taubin (inverse-distance)", "plain scipy CSR mat-vec",
                 "memory-traffic floor"):
        assert peer in labels, peer
        row = labels[peer]
        assert row[-1].startswith("missing:") or row[4].endswith("ms") or row[4].endswith(" s")
    assert any(label.startswith("meshsmooth") for label in labels)


def test_unknown_size_and_section_raise(tmp_path):
    with pytest.raises(ValueError, match="size must be one of tiny, full"):
        bench_run.run("huge", tmp_path / "x.md")
    with pytest.raises(ValueError, match="unknown section 'gpu'"):
        bench_run.run("tiny", tmp_path / "x.md", sections=("gpu",))
    assert not (tmp_path / "x.md").exists()


def _seconds(text: str) -> float:
    value, unit = text.split()
    return float(value) * {"ms": 1e-3, "s": 1.0}[unit]


@pytest.mark.parametrize(("task", "short"), [("Taubin λ\\|μ iteration, uniform", "Taubin"),
                                            ("Laplacian iteration, uniform", "Laplacian")])
def test_speed_verdicts_follow_from_the_timing_rows(report, task, short):
    # every ratio and verdict of the Targets table is recomputed here from the timed rows
    rows = table_rows(report)
    timed = {r[1]: r for r in rows if r[0] == task}
    verdicts = {r[0]: r for r in rows if len(r) == 3 and r[0].startswith(f"{short} uniform:")}
    ours = _seconds(timed["meshsmooth Smoother.run"][4])
    for peer, goal in ((next(p for p in timed if p.startswith("trimesh")), 10),
                       (next(p for p in timed if p.startswith("PyMeshLab")), 40)):
        if timed[peer][-1].startswith("missing:"):
            continue
        ratio = _seconds(timed[peer][4]) / ours
        (measured, met) = verdicts[f"{short} uniform: >= {goal}x faster than {peer}"][1:]
        # the report rounds the times to 3 digits: allow for it
        assert float(measured.rstrip("x")) == pytest.approx(ratio, rel=0.01)
        if float(measured.rstrip("x")) != goal:  # rounded onto the goal: either verdict
            assert met == ("yes" if float(measured.rstrip("x")) >= goal else "**no**")
    floor = _seconds(timed["memory-traffic floor"][4])
    measured, met = verdicts[f"{short} uniform: within 2x of the memory-traffic floor"][1:]
    assert float(measured.split("x")[0]) == pytest.approx(ours / floor, rel=0.01)
    if float(measured.split("x")[0]) != 2:
        assert met == ("yes" if float(measured.split("x")[0]) <= 2 else "**no**")


def test_the_peers_of_the_test_extra_are_timed(report):
    # trimesh and PyMeshLab are in the test extra: where they import, they must be timed
    rows = table_rows(report)
    for module, label in (("trimesh", "trimesh filter_taubin"),
                          ("pymeshlab", "PyMeshLab apply_coord_taubin_smoothing")):
        try:
            __import__(module)
        except Exception:  # noqa: BLE001 - any import failure: the row says missing
            continue
        (row,) = [r for r in rows if r[0].startswith("Taubin λ\\|μ iteration, uniform")
                  and r[1] == label]
        assert not row[-1].startswith("missing:") and _seconds(row[4]) > 0


def test_denoisers_have_an_iteration_row_a_default_run_row_and_a_target(report):
    assert "## Feature-preserving denoisers" in report
    rows = table_rows(report)
    for method, n, goal in (("guided-normal", "20", "5"), ("l0", "40", "60")):
        mine = [r for r in rows if len(r) > 1 and r[1] == method]
        tasks = {r[0]: r for r in mine}
        assert "one iteration" in tasks
        run = next(r for t, r in tasks.items() if t.startswith("default run on the"))
        assert n in run  # the default run's iteration count is in its row
        assert any(r[0] == f"{method}: default run on the blob (built-in) in under {goal} s"
                   for r in rows)


def test_cheap_cases_run_more_often_interleaved_with_each_other(monkeypatch):
    """Cases whose first timed run is shorter than CHEAP_S run CHEAP_REPEATS times, the others
    ``repeats`` times; each round runs every case still due, alternating the order."""
    from benchmarks import timing

    monkeypatch.setattr(timing, "CHEAP_S", 0.005)
    order = []

    def case(label, seconds):
        def run():
            order.append(label)
            time.sleep(seconds)
        return run

    cases = {"slow": (case("slow", 0.01), 1), "a": (case("a", 0), 1), "b": (case("b", 0), 2)}
    t = timing.time_cases(cases, repeats=5)
    assert {k: v["runs"] for k, v in t.items()} == {"slow": 5, "a": timing.CHEAP_REPEATS,
                                                     "b": timing.CHEAP_REPEATS}
    timed = order[3:]  # after the warm-ups
    assert timed[:6] == ["slow", "a", "b", "b", "a", "slow"]
    assert timed[15:19] == ["b", "a", "a", "b"] and "slow" not in timed[15:]  # then cheap only
    assert t["slow"]["min_s"] >= 0.01 and t["b"]["median_s"] < t["slow"]["median_s"] / 2


def test_a_diverging_case_is_reported_not_timed():
    """A case whose warm-up run stops with an expected error leaves the timing (it runs no
    more) and gets a row with the error's first clause; the peers' ratios are left blank
    when it was meshsmooth's own case; other errors still end the benchmark."""
    from benchmarks.smoothing import _rows
    from benchmarks.timing import CHEAP_REPEATS, time_cases
    from meshsmooth.methods.base import SmoothingError

    calls = {"ours": 0, "peer": 0}

    def diverging():
        calls["ours"] += 1
        raise SmoothingError("taubin (cotangent): diverged at iteration 43: box grew; stable "
                             "range: f(2) >= -1")

    def peer():
        calls["peer"] += 1

    cases = {"ours": (diverging, 1), "peer": (peer, 1)}
    diverged = {}
    t = time_cases(cases, repeats=5, failed=diverged, expected=(SmoothingError,))
    assert list(t) == ["peer"] and t["peer"]["runs"] == CHEAP_REPEATS  # a cheap case
    assert calls == {"ours": 1, "peer": 1 + CHEAP_REPEATS}  # one warm-up each, no trial run
    with pytest.raises(SmoothingError):
        time_cases(cases, repeats=5)

    class Mesh:
        n_vertices, n_faces = 3, 1

    rows = _rows("one-shot", Mesh, t, {"gone": "no peer"}, "ours", diverged=diverged)
    notes = {r["implementation"]: r["note"] for r in rows}
    assert notes == {"peer": "", "gone": "missing: no peer",
                     "ours": "taubin (cotangent): diverged at iteration 43: box grew"}
    assert all(r["ratio"] is None for r in rows)
