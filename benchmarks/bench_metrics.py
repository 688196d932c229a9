"""Speed of E_v + E_n against the bare libigl closest-point queries they are made of.

The reference mesh is the Stanford bunny of the shared test meshes subdivided twice
(1.1M faces), the test mesh the same mesh with Gaussian noise (556k vertices). The
:class:`meshsmooth.Reference` index is built once and reused; each timed run evaluates
``Reference.metrics`` (E_v and E_n). The baseline is the libigl ``AABB.squared_distance``
queries alone, for the same query points (the test vertices for E_v, the test face centroids
for E_n), with the points computed outside the timing. Runs alternate between the two, and
medians are taken over the runs after one warm-up.

A second part times one point of a smoothing curve (the errors after one Taubin iteration,
measured with a :class:`meshsmooth.metrics.Tracker` that answered the previous iteration)
against the bare libigl queries of the same points, on the bunny (35k vertices) and the bunny
subdivided once (139k): :func:`run_curve_point`.

Usage::

    MESHSMOOTH_SHARED_MESHES=path/to/meshes python -m benchmarks.bench_metrics [tiny|full]

``run(size)`` returns the result rows (dicts) for a benchmark runner.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import meshsmooth
from meshsmooth.models import _midpoint_subdivide

from .meshes import shared_bunny

COLUMNS = ["benchmark", "size", "case", "n_vertices", "n_faces", "runs", "median_s", "min_s",
           "ratio_to_bare"]


def _meshes(size: str):
    if size == "full":
        base = shared_bunny()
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


def _bare_queries(reference, test):
    """libigl's tree over ``reference`` and a function querying the vertices and the face
    centroids of ``test`` (the points computed here, outside any timing)."""
    import igl

    tree = igl.AABB()
    tree.init(reference.V, reference.F)
    vertices = np.ascontiguousarray(test.V)
    centroids = np.ascontiguousarray(test.V[test.F].mean(axis=1))

    def bare():
        tree.squared_distance(reference.V, reference.F, vertices)
        tree.squared_distance(reference.V, reference.F, centroids)

    return bare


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

    repeats = max(5, int(repeats))
    reference, test = _meshes(size)
    build = _time(lambda: meshsmooth.Reference(reference))
    ref = meshsmooth.Reference(reference)

    cases = {
        "libigl AABB.squared_distance, vertices + centroids (bare)": _bare_queries(reference,
                                                                                   test),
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


def _curve_meshes(size: str):
    """(name, reference) pairs of :func:`run_curve_point`."""
    if size == "full":
        bunny = shared_bunny()
        return [("bunny", bunny), ("bunny, subdivided once",
                                   meshsmooth.Mesh(*_midpoint_subdivide(bunny.V, bunny.F)))]
    if size == "tiny":
        return [("blob", meshsmooth.models.get("blob"))]
    raise ValueError(f"size must be 'full' or 'tiny', got {size!r}")


def run_curve_point(size: str = "full", *, repeats: int = 5) -> tuple[list[dict], list[dict]]:
    """One curve point, warm-started (:class:`meshsmooth.metrics.Tracker`) against bare libigl.

    The reference is the mesh, the run Taubin smoothing of it with Gaussian noise of 0.3
    mean edge lengths; the point measured is E_v and E_n after iteration 2, with the tracker
    holding the answers of iteration 1 (restored before every timed run). The bare case is
    libigl's ``AABB.squared_distance`` of the same vertices and face centroids, computed
    outside the timing. Runs alternate between the two; medians after one warm-up.

    Returns
    -------
    rows : list of dict
        Keys :data:`COLUMNS`.
    targets : list of dict
        "one curve point >= 3x faster than the bare libigl query", per mesh.
    """
    repeats = max(5, int(repeats))
    rows, targets = [], []
    for name, reference in _curve_meshes(size):
        noisy = meshsmooth.add_noise(reference, sigma=0.3, seed=0)
        sm = meshsmooth.smoother(noisy, "taubin")
        V1 = sm.step(noisy.V)
        before, test = noisy.with_vertices(V1), noisy.with_vertices(sm.step(V1))
        ref = meshsmooth.Reference(reference)
        track = ref.tracker()
        build = _time(lambda: (ref._local_index(), ref._face_grid()))
        track.metrics(before)
        after_first = dict(track._guesses)

        bare = _bare_queries(reference, test)

        def warm():
            track._guesses = dict(after_first)
            track.metrics(test)

        cases = {"libigl AABB.squared_distance, vertices + centroids (bare)": bare,
                 "one curve point: Tracker.metrics, warm-started (E_v + E_n)": warm,
                 "one curve point: Reference.metrics, tree only (E_v + E_n)":
                     lambda: ref.metrics(test)}
        times = {k: [] for k in cases}
        for fn in cases.values():
            fn()
        for _ in range(repeats):
            for k, fn in cases.items():
                times[k].append(_time(fn))
        common = {"benchmark": f"curve point, {name}", "size": size,
                  "n_vertices": test.n_vertices, "n_faces": reference.n_faces}
        bare_median = statistics.median(times[next(iter(cases))])
        rows.append({**common, "case": "local search: rings and clearances (once)", "runs": 1,
                     "median_s": build, "min_s": build, "ratio_to_bare": build / bare_median})
        for k, t in times.items():
            median = statistics.median(t)
            rows.append({**common, "case": k, "runs": len(t), "median_s": median,
                         "min_s": min(t), "ratio_to_bare": median / bare_median})
        speedup = bare_median / statistics.median(times[list(cases)[1]])
        targets.append({"target": f"one curve point on the {name} ({test.n_vertices:,} "
                                  "vertices): >= 3x faster than the bare libigl query",
                        "measured": f"{speedup:.3g}x", "met": bool(speedup >= 3.0)})
    return rows, targets


def markdown_table(rows: list[dict]) -> str:
    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


if __name__ == "__main__":
    size = sys.argv[1] if len(sys.argv) > 1 else "full"
    curve_rows, curve_targets = run_curve_point(size)
    print(markdown_table(run(size) + curve_rows))
    for t in curve_targets:
        print(f"- {t['target']}: {t['measured']} ({'met' if t['met'] else 'not met'})")
