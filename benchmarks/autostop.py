"""Benchmark section of the automatic stop: what the criterion costs against the smoothing it
steers.

Per iteration: one iteration of the method (``Smoother.run(V, k)`` over ``k`` iterations)
against one update of the discrepancy monitor (:meth:`meshsmooth.autostop.DiscrepancyMonitor.update`:
one pass over the vertices). In total: ``Smoother.run(V, "auto")`` (noise estimate, monitor
set-up, every update, the copies near the target) against ``Smoother.run(V, n)`` with the
count ``n`` it chose. The cases of a method run interleaved in one process.
"""

from __future__ import annotations

import time

from .meshes import base_mesh, levels, noisy, subdivided
from .sampled_stop import EVERY_VERTEX, sampling
from .smoothing import methods_available
from .timing import time_cases

__all__ = ["CASES", "autostop"]

#: (label, method, weights, on a new Mesh) of the timed cases: the cheapest filters (where
#: the criterion weighs most) and the two-stage denoisers; the last field: also timed as
#: one-shot calls on a new Mesh each (the cheap filters, whose calls the topology's set-up
#: weighs on; the denoisers' calls take seconds to minutes)
CASES = (
    ("laplacian", "laplacian", None, True),
    ("taubin", "taubin", None, True),
    ("bilaplacian", "bilaplacian", None, True),
    ("simple", "simple", None, True),
    ("windowed-sinc", "windowed-sinc", None, True),
    ("normal-mean", "normal-mean", None, False),
    ("bilateral-normal", "bilateral-normal", None, False),
)

#: iterations of a timed per-iteration run
ITERATIONS = 5

#: Timed runs of each cheap whole-run and one-shot case (a call under ``CHEAP_S``): the
#: cheap filters' automatic runs take a few milliseconds, and the ratio of two medians of
#: 15 such runs moved by a third between two runs of the section on a shared machine
WHOLE_RUN_REPEATS = 61


def autostop(size: str, repeats: int = 5) -> dict:
    """Seconds per iteration of each method and of the criterion, and of a whole automatic
    run against a run of the same length."""
    title = "Automatic stop: the criterion against the smoothing"
    if not methods_available():
        return {"title": title, "rows": [], "targets": [], "notes": []}
    import meshsmooth
    from meshsmooth import autostop
    from meshsmooth.autostop import DiscrepancyMonitor

    mesh = subdivided(size, levels(size)["medium"])
    V = noisy(mesh)
    start = mesh.with_vertices(V)
    rows, targets = [], []
    worst_step, worst_total, worst_call = 0.0, 0.0, 0.0
    for label, method, weights, on_a_new_mesh in CASES:
        # the main parameter given (its default): the stop's own cost, not the parameter
        # search's (one automatic run per candidate, docs/choices.md)
        cls = meshsmooth.methods.registry.get(method)
        spec = cls.auto_parameter
        given = {} if spec is None else {spec.name: cls.resolve_params({})[spec.name]}
        sm = meshsmooth.smoother(start, method, weights=weights, **given)
        monitor = DiscrepancyMonitor(start, sm.auto_stop_factor or 1.0, fixed=sm.fixed)
        X = sm.run(V, 1)

        def updates(monitor=monitor, X=X):
            for _ in range(ITERATIONS):
                monitor.update(X)

        t = time_cases({"iteration": (lambda sm=sm: sm.run(V, ITERATIONS), ITERATIONS),
                        "criterion": (updates, ITERATIONS)}, repeats=repeats)
        sm.run(V, "auto")
        n = sm.auto_stop.iterations

        def call(iterations, method=method, weights=weights, given=given, fresh=False):
            mesh_in = meshsmooth.Mesh(V, mesh.F) if fresh else start
            return meshsmooth.smooth(mesh_in, method=method, weights=weights,
                                     iterations=iterations, **given)

        def every_vertex(sm=sm):  # the stop measured at every vertex, as below the threshold
            with sampling(EVERY_VERTEX):
                return sm.run(V, "auto")

        # CPU time: the extra work itself, whatever else runs on the machine
        cases = {"auto": (lambda sm=sm: sm.run(V, "auto"), 1),
                 "auto, every vertex": (every_vertex, 1),
                 "fixed": (lambda sm=sm, n=n: sm.run(V, n), 1),
                 "call auto": (lambda: call("auto"), 1),
                 "call fixed": (lambda n=n: call(n), 1)}
        if on_a_new_mesh:
            cases.update({"new mesh auto": (lambda: call("auto", fresh=True), 1),
                          "new mesh fixed": (lambda n=n: call(n, fresh=True), 1)})
        total = time_cases(cases, repeats=repeats, clock=time.process_time,
                           cheap_repeats=WHOLE_RUN_REPEATS)
        step = t["criterion"]["median_s"] / t["iteration"]["median_s"]
        whole = total["auto"]["median_s"] / total["fixed"]["median_s"] - 1.0
        one_shot = total["call auto"]["median_s"] / total["call fixed"]["median_s"] - 1.0
        worst_step, worst_total = max(worst_step, step), max(worst_total, whole)
        worst_call = max(worst_call, one_shot)
        rows.append({"task": "per iteration", "implementation": label,
                     "n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces,
                     "iteration_s": t["iteration"]["median_s"],
                     "criterion_s": t["criterion"]["median_s"], "criterion / iteration": step,
                     "runs": t["iteration"]["runs"]})

        def against(task, auto, fixed):
            """A row of the case ``auto``'s extra time over the case ``fixed``."""
            a, f = total[auto]["median_s"], total[fixed]["median_s"]
            return {"task": task, "implementation": label, "n_vertices": mesh.n_vertices,
                    "n_faces": mesh.n_faces, "iteration_s": f, "criterion_s": a - f,
                    "criterion / iteration": a / f - 1.0, "runs": total[auto]["runs"]}

        rows += [against(f"whole run ({n} iterations, {sm.auto_stop.criterion})",
                         "auto", "fixed"),
                 against(f"whole run, every vertex measured ({n} iterations)",
                         "auto, every vertex", "fixed"),
                 against(f"one-shot smooth() ({n} iterations)", "call auto", "call fixed")]
        if on_a_new_mesh:
            rows.append(against(f"one-shot smooth() on a new Mesh ({n} iterations)",
                                "new mesh auto", "new mesh fixed"))
    targets.append({"target": "the criterion costs less than the iteration it follows "
                              "(every method timed)",
                    "measured": f"at most {worst_step:.2f} of an iteration",
                    "met": bool(worst_step < 1.0)})
    targets.append({"target": "a whole automatic run costs less than twice the run of the "
                              "same length (the criterion less than the smoothing)",
                    "measured": f"extra CPU time at most {worst_total:.3g} × the fixed run's",
                    "met": bool(worst_total < 1.0)})
    targets.append({"target": "a one-shot smooth(iterations=\"auto\") costs less than twice "
                              "smooth() with the count it chose (set-up included)",
                    "measured": f"extra CPU time at most {worst_call:.3g} × the fixed call's",
                    "met": bool(worst_call < 1.0)})
    name = base_mesh(size)[0]
    measured = (f"D(t) at the {autostop.SAMPLE_SIZE} sampled vertices: more than "
                f"{autostop.SAMPLED_ABOVE} move" if mesh.n_vertices > autostop.SAMPLED_ABOVE
                else "D(t) at every vertex: the mesh is below the sampling threshold, and "
                "the `every vertex measured` rows repeat the automatic run")
    return {"title": title, "rows": rows, "targets": targets, "notes": [
        f"On the {name} at {mesh.n_vertices} vertices with Gaussian noise of 0.3 mean edge "
        "lengths. Per iteration: `iteration_s` is one iteration of `Smoother.run(V, "
        f"{ITERATIONS})`, `criterion_s` one `DiscrepancyMonitor.update` ({measured}). "
        "Whole run: `iteration_s` is `Smoother.run(V, n)` with "
        "the count n that `Smoother.run(V, \"auto\")` chose, `criterion_s` the extra time of "
        "the automatic run (noise estimate, monitor set-up, updates, copies) and the ratio "
        "that extra over the fixed run, both on a smoother already built and planned (its "
        "mesh's topology holding, after the first run, the sample and its faces); "
        "`every vertex measured` is the same automatic run with the noise and D measured at "
        "every vertex, as on a mesh below the threshold (the count it chose may differ by "
        "one; the ratio is over the same fixed run). One-shot: "
        "`smooth(mesh, method=M, iterations=\"auto\")` against `smooth(..., iterations=n)`, "
        "each building its smoother on the same Mesh (an automatic run starts in the input "
        "vertex numbering, as a fixed run of a few iterations does, and renumbers once it "
        "has gone on as long as renumbering pays; the mesh's topology keeps its vertex "
        "rings, and for a sampled stop the sample and the faces at each sampled vertex, "
        "`autostop.stop_sample` kept by `Topology.keep`, from "
        "the first call). `on a new Mesh` (the cheap filters): the same calls on a "
        "`Mesh(V, F)` made in the call, which validates it and builds its topology (for "
        "the automatic run, the sample and its faces too), as a first call on a mesh does. "
        "Whole runs and one-shot calls are CPU time "
        "(`time.process_time`, every thread of the process), interleaved, medians "
        f"({WHOLE_RUN_REPEATS} runs of a call under 0.25 s)."]}
