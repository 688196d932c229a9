"""Denoising quality of every method on the shared pairs: ``python -m benchmarks.quality``.

Each registered method runs on the noisy mesh of each pair of ``MESHSMOOTH_SHARED_MESHES``
(``pairs/Fandisk0.3`` and ``pairs/Block0.4``: ``noisy.obj`` against ``original.obj``, same
connectivity), once per parameter setting of its grid (:data:`GRIDS`; a method without an
entry runs with its defaults). A run iterates until :data:`MAX_ITERATIONS`, or until E_n has
not improved for :data:`PATIENCE` iterations and the method's default run
(``default_iterations``) has ended; its *best iteration* is the one of lowest E_n
(the quantity the study's goals are stated in), and the method's row is its setting with the
lowest best E_n. Reported at that iteration: E_v and E_n (meshsmooth's metrics, eqs. (4) and
(5) of the paper), the mean angular error of the face normals in degrees (face by face,
unweighted, as the denoising articles report it), the parameters, and the seconds of
smoothing up to it (metrics excluded). Writes ``QUALITY.md`` atomically.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["GRIDS", "PAIRS", "GOALS", "settings", "evaluate", "run", "main"]

PAIRS = ("Fandisk0.3", "Block0.4")
MAX_ITERATIONS = 80
PATIENCE = 10

#: method -> list of sub-grids (parameter -> values; ``weights`` is the edge weighting);
#: every combination of each sub-grid is one setting. Why each grid:
GRIDS: dict[str, list[dict[str, list]]] = {
    # the paper picks Taubin's weighting per model
    "taubin": [{"weights": ["uniform", "inverse-distance", "cotangent"]}],
    # the paper's CG fit, and the vertex update of the later denoisers as Step 2
    "normal-mean": [{"fit": ["cg"]}, {"fit": ["vertex-update"], "vertex_steps": [10, 20]}],
    # T across the article's range; the vertex steps per iteration
    "sun07": [{"threshold": [0.3, 0.5, 0.7], "vertex_steps": [10, 20]}],
    # the range width sigma_s around the article's 0.35; the global fidelity weight alpha
    # (the default 0.5 and 1.0; the global variant's sigma_s = 0.25 and alpha = 2.0, which
    # never gave a pair's best setting, were dropped: a global run, one sparse solve per
    # iteration, takes most of the benchmark's time)
    "bilateral-normal": [{"variant": ["local"], "sigma_s": [0.25, 0.35, 0.5]},
                         {"variant": ["global"], "sigma_s": [0.35], "alpha": [0.5, 1.0]}],
    # the spatial width (neighbourhood radius 2 sigma_c)
    "bilateral-vertex": [{"sigma_c": [0.5, 1.0, 1.5]}],
    # the spatial width around the article's default (in mean edge lengths) and the range
    # width around its 0.35
    "guided-normal": [{"sigma_s": [0.5774, 1.0, 1.25], "sigma_r": [0.25, 0.3, 0.35]}],
    # the sparsity weight lambda around the default 0.2 (in h^2 times the mean dihedral angle)
    "l0": [{"lam": [0.1, 0.2, 0.5]}],
}

#: (pair, method, largest best E_n) of the study's goals
GOALS = (("Fandisk0.3", "bilateral-normal", 0.090), ("Fandisk0.3", "guided-normal", 0.085),
         ("Block0.4", "guided-normal", 0.10), ("Fandisk0.3", "sun07", 0.13))


def settings(method: str) -> list[dict]:
    """The settings (``weights`` and parameters) the benchmark runs for ``method``."""
    out = []
    for grid in GRIDS.get(method, [{}]):
        names = list(grid)
        for values in itertools.product(*(grid[n] for n in names)):
            out.append(dict(zip(names, values)))
    return out


def mean_angle_degrees(V: np.ndarray, V_ref: np.ndarray, F: np.ndarray) -> float:
    """Mean angle in degrees between the normals of the same face in two positions."""
    from meshsmooth.geometry import face_normals

    cos = np.einsum("ij,ij->i", face_normals(V, F), face_normals(V_ref, F))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean())


def evaluate(original, noisy, reference, method: str, setting: dict) -> dict:
    """One method and setting on one pair: the curve until it stops, and its best point.

    Returns
    -------
    dict
        ``iteration`` (0 when no iteration lowers E_n), ``E_v``, ``E_n``, ``angle``,
        ``seconds``, ``iterations_run``.
    """
    import meshsmooth

    params = dict(setting)
    weights = params.pop("weights", None)
    sm = meshsmooth.smoother(noisy, method, weights=weights, **params)
    # a run reads at least the method's default run: l0's curve first rises, while its
    # regularizer fades, and falls only as its beta schedule proceeds
    min_run = min(MAX_ITERATIONS, type(sm).default_iterations or 0)
    start = reference.metrics(noisy)
    best = {"iteration": 0, **start, "angle": mean_angle_degrees(noisy.V, original.V, noisy.F),
            "seconds": 0.0}
    X = np.array(noisy.V)
    elapsed = 0.0
    t = 0
    for t in range(1, MAX_ITERATIONS + 1):
        t0 = time.perf_counter()
        X = sm.step(X)
        elapsed += time.perf_counter() - t0
        m = reference.metrics(noisy.with_vertices(X))
        if m["E_n"] < best["E_n"]:
            best = {"iteration": t, **m, "angle": mean_angle_degrees(X, original.V, noisy.F),
                    "seconds": elapsed}
        elif t - best["iteration"] >= PATIENCE and t >= min_run:
            break
    return {**best, "iterations_run": t, "start": start}


def run(folder: Path, output: Path, *, methods=None) -> dict:
    """Evaluate ``methods`` (default: all registered) on the pairs and write the report."""
    import meshsmooth
    from meshsmooth.atomic import atomic_write_text
    from meshsmooth.methods import registry

    from .timing import load_average

    methods = list(methods or registry.names())
    load_start = load_average()
    started = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    t_all = time.perf_counter()
    results = {}
    for pair in PAIRS:
        original = meshsmooth.load(folder / "pairs" / pair / "original.obj")
        noisy = meshsmooth.load(folder / "pairs" / pair / "noisy.obj")
        if not np.array_equal(original.F, noisy.F):
            raise SystemExit(f"pairs/{pair}: noisy.obj and original.obj differ in connectivity")
        reference = meshsmooth.Reference(original)
        for method in methods:
            rows = []
            for setting in settings(method):
                print(f"quality: {pair} {method} {setting} ...", file=sys.stderr, end="",
                      flush=True)
                rows.append((setting, evaluate(original, noisy, reference, method, setting)))
                r = rows[-1][1]
                print(f" E_n {r['E_n']:.4f} at {r['iteration']} ({r['seconds']:.3g} s)",
                      file=sys.stderr, flush=True)
            setting, best = min(rows, key=lambda r: r[1]["E_n"])
            results[pair, method] = {"setting": setting, **best, "settings_tried": len(rows)}
    text = render(results, methods, started=started, seconds=time.perf_counter() - t_all,
                  loads=(load_start, load_average()))
    atomic_write_text(output, text)
    return results


def _params_text(setting: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in setting.items()) or "defaults"


def render(results: dict, methods: list, *, started: str, seconds: float, loads) -> str:
    """The markdown of QUALITY.md."""
    lines = [
        "# Denoising quality on the shared pairs", "",
        f"Generated by `python -m benchmarks.quality` on {started} in {seconds:.0f} s "
        f"(load average at the start: {loads[0]}; at the end: {loads[1]}; seconds are wall "
        "time on a shared 2-core machine and vary with the load).", "",
        "Each method at its best iteration (lowest E_n, reading at most "
        f"{MAX_ITERATIONS} iterations, stopping {PATIENCE} iterations after the last "
        "improvement but not before the method's default run has ended) and with the best setting of its grid (`benchmarks/quality.py`, "
        "`GRIDS`; methods without a grid run their defaults). E_v and E_n are meshsmooth's "
        "metrics (eqs. 4 and 5 of the paper) against `original.obj`; the angle is the mean "
        "angle between the normals of the same face in the result and in the original; "
        "seconds are the smoothing time up to the best iteration, metrics excluded. "
        "'both lower' says whether E_v and E_n are both below those of the noisy mesh.", "",
    ]
    for pair in PAIRS:
        some = next((results[pair, m] for m in methods if (pair, m) in results), None)
        if some is None:
            continue
        s = some["start"]
        lines += [f"## {pair}", "",
                  f"Noisy mesh: E_v = {s['E_v']:.5f}, E_n = {s['E_n']:.4f}.", "",
                  "| method | parameters | iteration | E_v | E_n | mean angle (deg) | seconds "
                  "| both lower | settings tried |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for m in methods:
            r = results.get((pair, m))
            if r is None:
                continue
            lower = r["E_v"] < s["E_v"] and r["E_n"] < s["E_n"]
            lines.append(f"| {m} | {_params_text(r['setting'])} | {r['iteration']} | "
                         f"{r['E_v']:.5f} | {r['E_n']:.4f} | {r['angle']:.2f} | "
                         f"{r['seconds']:.3g} | {'yes' if lower else 'no'} | "
                         f"{r['settings_tried']} |")
        lines.append("")
    from meshsmooth.methods import registry

    lines += ["## Goals", "", "| goal | measured | met |", "|---|---|---|"]
    for pair, method, goal in GOALS:
        r = results.get((pair, method))
        why = "not run" if method in registry.names() else "method not registered"
        measured = f"n/a ({why})" if r is None else f"{r['E_n']:.4f}"
        met = "" if r is None else ("yes" if r["E_n"] <= goal else "no")
        lines.append(f"| {method} on {pair}: E_n <= {goal} | {measured} | {met} |")
    both = [results[k]["E_v"] < results[k]["start"]["E_v"]
            and results[k]["E_n"] < results[k]["start"]["E_n"] for k in results]
    lines.append(f"| every method lowers E_v and E_n on both pairs | {sum(both)} of "
                 f"{len(both)} runs | {'yes' if all(both) else 'no'} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.quality",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--output", default="QUALITY.md", metavar="PATH")
    parser.add_argument("--methods", nargs="+", metavar="NAME",
                        help="only these methods (default: every registered one)")
    args = parser.parse_args(argv)
    folder = os.environ.get("MESHSMOOTH_SHARED_MESHES")
    if not folder:
        print("python -m benchmarks.quality: set MESHSMOOTH_SHARED_MESHES to the folder of "
              "the shared meshes", file=sys.stderr)
        return 2
    from meshsmooth.methods import registry

    unknown = [m for m in args.methods or () if m not in registry.names()]
    if unknown:
        print(f"python -m benchmarks.quality: unknown method {unknown[0]!r}; valid: "
              f"{', '.join(registry.names())}", file=sys.stderr)
        return 2
    run(Path(folder), Path(args.output), methods=args.methods)
    print(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
