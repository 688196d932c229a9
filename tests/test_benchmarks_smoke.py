"""The benchmark runner at its tiny size: it runs every section and writes the report with
the expected rows (no time is asserted)."""

from __future__ import annotations

import sys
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
    written = bench_run.run("tiny", path, repeats=5)
    assert written == path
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
                  "Implicit mean curvature flow", "Normal mean filter", "Memory",
                  "Cold start", "meshsmooth reproduce", "Targets"):
        assert f"## {title}" in report
    targets = [r[0] for r in table_rows(report)]
    for text in ("Taubin uniform: >= 10x faster than trimesh filter_taubin",
                 "Taubin uniform: within 2x of the memory-traffic floor",
                 "Laplacian uniform: >= 40x faster than PyMeshLab",
                 "Taubin cotangent: >= 5x faster than Open3D",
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
