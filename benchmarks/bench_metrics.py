"""Speed of E_v + E_n against the bare libigl closest-point queries they are made of.

The reference mesh is the Stanford bunny of the shared test meshes subdivided twice
(1.1M faces), the test mesh the same mesh with Gaussian noise (556k vertices). The
:class:`meshsmooth.Reference` index is built once and reused; each timed run evaluates
``Reference.metrics`` (E_v and E_n). The baseline is the libigl ``AABB.squared_distance``
queries alone, for the same query points (the test vertices for E_v, the test face centroids
for E_n), with the points computed outside the timing. Runs alternate between the two, and
medians are taken over the runs after one warm-up.

Usage::

    MESHSMOOTH_SHARED_MESHES=path/to/meshes python benchmarks/bench_metrics.py [tiny|full]

``run(size)`` returns the result rows (dicts) for a benchmark runner.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import meshsmooth
from meshsmooth.models import _midpoint_subdivide

COLUMNS = ["benchmark", "size", "case", "n_vertices", "n_faces", "runs", "median_s", "min_s",
           "ratio_to_bare"]


def _meshes(size: str):
    if size == "full":
        folder = os.environ.get("MESHSMOOTH_SHARED_MESHES")
        if not folder:
            raise SystemExit("set MESHSMOOTH_SHARED_MESHES to the folder of the shared meshes")
        base = meshsmooth.load(Path(folder) / "stanford-bunny.obj")
        levels = 2
    elif size == "tiny":
        base = meshsmooth.models.get("blob")
        levels = 1
    else:
        raise ValueError(f"size must be 'full' or 'tiny', got {size!r}")
    V, F = base.V, base.F
    for _ in range(levels):
        V, F = _midpoint_subdivide(V, F)
    reference = meshsmooth.Mesh(V, F)
    test = meshsmooth.add_noise(reference, sigma=0.3, seed=0)
    return reference, test


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def run(size: str = "full", *, repeats: int = 5) -> list[dict]:
    """Time ``Reference.metrics`` against bare libigl AABB queries.

    Parameters
    ----------
    size : {"full", "tiny"}
        ``"full"``: the twice-subdivided bunny (needs ``MESHSMOOTH_SHARED_MESHES``);
        ``"tiny"``: the built-in blob subdivided once, for a quick check.
    repeats : int
        Timed runs per case (at least 5), after one warm-up run.

    Returns
    -------
    list of dict
        One row per case, keys :data:`COLUMNS`.
    """
    import igl

    repeats = max(5, int(repeats))
    reference, test = _meshes(size)
    build = _time(lambda: meshsmooth.Reference(reference))
    ref = meshsmooth.Reference(reference)

    tree = igl.AABB()
    tree.init(reference.V, reference.F)
    vertices = np.ascontiguousarray(test.V)
    centroids = np.ascontiguousarray(test.V[test.F].mean(axis=1))

    def bare():
        tree.squared_distance(reference.V, reference.F, vertices)
        tree.squared_distance(reference.V, reference.F, centroids)

    cases = {
        "libigl AABB.squared_distance, vertices + centroids (bare)": bare,
        "Reference.metrics(test): E_v + E_n": lambda: ref.metrics(test),
        "Reference.metrics(mesh.with_vertices(V))": lambda: ref.metrics(
            reference.with_vertices(test.V)),
    }
    times = {name: [] for name in cases}
    for fn in cases.values():  # warm-up
        fn()
    for _ in range(repeats):
        for name, fn in cases.items():
            times[name].append(_time(fn))

    common = {"benchmark": "metrics", "size": size, "n_vertices": test.n_vertices,
              "n_faces": reference.n_faces}
    bare_median = statistics.median(next(iter(times.values())))
    rows = [{**common, "case": "Reference(mesh): index build (once)", "runs": 1,
             "median_s": build, "min_s": build, "ratio_to_bare": build / bare_median}]
    for name, t in times.items():
        median = statistics.median(t)
        rows.append({**common, "case": name, "runs": len(t), "median_s": median,
                     "min_s": min(t), "ratio_to_bare": median / bare_median})
    return rows


def markdown_table(rows: list[dict]) -> str:
    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table(run(sys.argv[1] if len(sys.argv) > 1 else "full")))
