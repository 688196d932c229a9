"""Benchmark section of the feature-preserving denoisers: one iteration on the 139k-vertex
mesh, and a whole default run on the bunny.

A *default run* is the method's ``default_iterations`` iterations with its default
parameters (the article's settings, see each method's module); one iteration is one normal
filtering pass and its vertex update (``bilateral-vertex``: one pass over the vertices;
``l0``: one beta step of the alternating minimisation, one sparse solve, the default run the
article's schedule).
"""

from __future__ import annotations

from .meshes import base_mesh, levels, noisy, subdivided
from .smoothing import methods_available
from .timing import time_cases

__all__ = ["CASES", "RUN_GOALS", "denoisers"]

#: (label, method, parameters) of the timed cases
CASES = (
    ("sun07", "sun07", {}),
    ("bilateral-normal (local)", "bilateral-normal", {}),
    ("bilateral-normal (global)", "bilateral-normal", {"variant": "global"}),
    ("bilateral-vertex", "bilateral-vertex", {}),
    ("normal-mean, fit=vertex-update", "normal-mean", {"fit": "vertex-update"}),
    ("guided-normal", "guided-normal", {}),
    ("l0", "l0", {}),
)

#: (label, seconds) goals of the issue for a default run on the bunny
RUN_GOALS = (("bilateral-normal (local)", 5.0), ("guided-normal", 5.0), ("l0", 60.0))


def _row(task, label, mesh, timing, iterations):
    return {"task": task, "implementation": label, "n_vertices": mesh.n_vertices,
            "n_faces": mesh.n_faces, "iterations": iterations, **timing}


def denoisers(size: str, repeats: int = 5) -> dict:
    """Seconds per iteration at 139k vertices and per default run (set-up included) on the
    bunny."""
    title = "Feature-preserving denoisers"
    if not methods_available():
        return {"title": title, "rows": [], "targets": [], "notes": []}
    import meshsmooth

    rows, targets = [], []
    medium = subdivided(size, levels(size)["medium"])
    V = noisy(medium)
    cases = {}
    for label, method, params in CASES:
        sm = meshsmooth.smoother(medium, method, **params)
        cases[label] = ((lambda sm=sm: sm.step(V)), 1)
    for label, t in time_cases(cases, repeats=repeats).items():
        rows.append(_row("one iteration", label, medium, t, 1))
    name, bunny = base_mesh(size)
    start = bunny.with_vertices(noisy(bunny))
    cases, counts = {}, {}
    for label, method, params in CASES:
        cls = meshsmooth.methods.registry.get(method)
        n = getattr(cls, "default_iterations", None)
        if n is None:  # no article default (normal-mean's alternative Step 2)
            continue
        counts[label] = n
        cases[label] = ((lambda method=method, n=n, params=params:
                         meshsmooth.smooth(start, method=method, iterations=n, **params)), 1)
    timings = time_cases(cases, repeats=repeats)
    for label, t in timings.items():
        rows.append(_row(f"default run on the {name}", label, bunny, t, counts[label]))
    for label, goal in RUN_GOALS:
        measured = timings[label]["median_s"]
        targets.append({"target": f"{label}: default run on the {name} in under {goal:g} s",
                        "measured": f"{measured:.3g} s", "met": bool(measured < goal)})
    return {"title": title, "rows": rows, "targets": targets, "notes": [
        "Positions with Gaussian noise of 0.3 mean edge lengths; each method with its "
        "default parameters; `iterations` is the default run's count (the classes' "
        "`default_iterations`); a default run is one whole `meshsmooth.smooth` call (building "
        "the smoother included: guided-normal's neighbourhoods, l0's operators). One l0 "
        "iteration is the first step of a run: one sparse Cholesky factorization (CHOLMOD "
        "through cholespy); within a run the factor of an earlier step preconditions "
        "conjugate gradients on the next steps' systems and is refactored when they slow "
        "down (`meshsmooth.numerics.pcg`)."]}
