"""The pictures and the HTML page of a comparison (the paper's Figs. 2, 7, 8 and 9)."""

from __future__ import annotations

from pathlib import Path

from .compare import Comparison, best_weightings, improvement_score
from .protocol import shown_iterations, states_at

__all__ = ["default_up_axis", "figure_results", "figure_results_of", "figure_jobs", "error_maps", "write_figures",
           "write_comparison", "write_comparisons", "comparison_sections", "TABLE_COLUMNS"]

TABLE_COLUMNS = ["label", "tau", "E_v_0", "E_v_at_tau", "E_n_0", "E_n_at_tau", "E_v_at_5tau",
                 "E_n_at_5tau", "seconds_per_iteration"]


def default_up_axis(spec) -> str:
    """Up axis of the renders for a mesh given as ``spec``: ``z`` for the built-in models,
    ``y`` for files (the usual convention of scanned and modelled OBJ/PLY meshes)."""
    from ..models import is_model_name

    return "z" if is_model_name(spec) else "y"


def curve_scale(results, spread: float = 30.0) -> str:
    """``log`` when the curves of one metric span more than ``spread`` times their smallest
    value (a method that collapses the mesh would flatten the others), else ``linear``."""
    for metric in ("E_v", "E_n"):
        values = [v for r in results for v in getattr(r, metric) if v > 0]
        if values and max(values) > spread * min(values):
            return "log"
    return "linear"


def shown_results(comparison: Comparison) -> list:
    """The results shown in the render grids: every method, those run with several
    weightings only with their best one."""
    best = best_weightings(comparison.results)
    return [r for r in comparison.results if best.get(r.method, r) is r]


def figure_results(comparison: Comparison, executor=None) -> list[dict]:
    """Vertex positions at τ and 5τ of the shown methods: those the runs kept
    (:attr:`Comparison.states`), or rerun from the noisy mesh (on ``executor``, if given:
    see :func:`meshsmooth.study.jobs.run_jobs`)."""
    return figure_results_of([comparison], executor)[0]


def figure_results_of(comparisons, executor=None) -> list[list[dict]]:
    """:func:`figure_results` of several comparisons, their reruns run together."""
    from .jobs import run_jobs

    shown, reruns = [], []
    for c, comparison in enumerate(comparisons):
        kept = {id(r): s for r, s in zip(comparison.results, comparison.states)}
        rows = []
        for i, r in enumerate(shown_results(comparison)):
            # results are read where the curve has them: 5τ beyond the last iteration (a
            # run stopped by max_iterations) is clipped to it, as in CurveResult
            t1, t5 = shown_iterations(r)
            states = kept.get(id(r), {})
            if not {t1, t5} <= set(states):
                reruns.append(((c, i), states_at, (comparison.noisy, r.method, [t1, t5]),
                               {"weights": r.weights, "params": r.params}))
            rows.append((r, t1, t5, states))
        shown.append(rows)
    rerun = run_jobs(reruns, executor)
    out = []
    for c, (comparison, rows) in enumerate(zip(comparisons, shown)):
        out.append([])
        for i, (r, t1, t5, states) in enumerate(rows):
            states = rerun.get((c, i), states)
            # a curve that ended early shows its last mesh, and says so, in place of 5τ
            label = r.label + (f" ({r.ended} after t={r.ended_at})" if r.ended else "")
            out[-1].append({"result": r, "label": label, "t_tau": t1, "t_5tau": t5,
                            "V_tau": states[t1], "V_5tau": states[t5], "F": comparison.noisy.F})
    return out


def figure_jobs(comparison: Comparison, out_dir, states, *, up: str = "z",
                azimuth: float = -60.0) -> list[tuple]:
    """The figures of a comparison as independent jobs ``(name, fn, args, kwargs)`` (see
    :func:`meshsmooth.study.jobs.run_jobs`), each writing one PNG and returning its path:
    the curve plots, the render grid and the error maps. ``states`` is the output of
    :func:`figure_results`."""
    from ..viz import figures

    out = Path(out_dir)
    curves = [{"label": r.label, "method": r.method, "E_v": r.E_v, "E_n": r.E_n, "tau": r.tau,
               "auto": r.auto_iterations} for r in comparison.results]
    yscale = curve_scale(comparison.results)
    jobs = [("curves_t", figures.plot_error_curves, (curves, out / "curves.png"),
             {"x": "t", "yscale": yscale}),
            ("curves_tau", figures.plot_error_curves, (curves, out / "curves_tau.png"),
             {"x": "tau", "yscale": yscale})]
    ref, noisy = comparison.reference, comparison.noisy
    jobs.append(("renders", figures.render_comparison_grid, (
        (ref.V, ref.F), (noisy.V, noisy.F),
        [{"label": s["label"], "V_tau": s["V_tau"], "V_5tau": s["V_5tau"], "F": s["F"],
          "method": s["result"].method, "tau": s["result"].tau, "t_tau": s["t_tau"],
          "t_5tau": s["t_5tau"]} for s in states],
        out / "renders.png"), {"up": up, "azimuth": azimuth}))
    shown = [(f"{s['label']} at τ={s['t_tau']}", s["V_tau"]) for s in states]
    for field in ("E_v", "E_n"):
        # the fields are measured in the job, beside the other figures
        jobs.append((f"error_{field}", error_maps, (ref, noisy, shown, field,
                                                    out / f"error_{field}.png"),
                     {"up": up, "azimuth": azimuth}))
    # the longest first, so that the last job to start is a short one
    return sorted(jobs, key=lambda job: job[0] != "renders")


def error_maps(reference, noisy, shown, field: str, path, **options) -> Path:
    """:func:`meshsmooth.viz.figures.render_error_maps` of the shown meshes, each field
    measured here against ``reference``: the distance of every vertex to it (``"E_v"``)
    or every face's normal deviation (``"E_n"``).

    ``shown`` lists ``(label, V)`` pairs, meshes with the faces of ``noisy``."""
    from ..errors import MeshsmoothError
    from ..metrics import Reference
    from ..viz import figures

    if field not in ("E_v", "E_n"):
        raise MeshsmoothError(f"field must be 'E_v' or 'E_n', got {field!r}")
    ref = Reference(reference)
    measure = ref.vertex_distances if field == "E_v" else ref.face_normal_deviations
    maps = [{"label": label, "V": V, "F": noisy.F, "values": measure(noisy.with_vertices(V))}
            for label, V in shown]
    return figures.render_error_maps(maps, path, field=field, **options)


def write_figures(comparison: Comparison, out_dir, *, states=None, up: str = "z",
                  azimuth: float = -60.0, executor=None) -> dict:
    """Write the curve plots, the render grid and the error maps; return their paths.

    ``up`` names the model's up axis and ``azimuth`` the camera's turn about it; with an
    ``executor`` the figures (and the reruns of :func:`figure_results`) are drawn there,
    side by side.
    """
    from .jobs import run_jobs

    states = states if states is not None else figure_results(comparison, executor)
    return run_jobs(figure_jobs(comparison, out_dir, states, up=up, azimuth=azimuth), executor)


def comparison_sections(comparison: Comparison, paths: dict) -> list[dict]:
    """Sections of the HTML page: input, table, curves, renders and error maps."""
    d = comparison.description
    best = best_weightings(comparison.results)
    rows = []
    for r in comparison.results:
        row = {**r.to_dict(), "E_v_0": r.E_v[0], "E_n_0": r.E_n[0]}
        mark = " ★ best weights" if best.get(r.method) is r else ""
        rows.append([row[c] if c != "label" else r.label + mark for c in TABLE_COLUMNS])
    text = [f"Reference: {d.get('reference', '?')} ({comparison.reference.n_vertices} vertices, "
            f"{comparison.reference.n_faces} faces). Noisy: {d.get('noisy', '?')}."]
    unreached = [r.label for r in comparison.results if not r.minimum_reached]
    if unreached:
        text.append("Stopped before a minimum was certain: " + ", ".join(unreached) + ".")
    ended = [f"{r.label} ({r.ended} after t={r.ended_at}" + ("" if r.at_5tau_valid else
             "; its values at 5τ do not exist and are left empty") + ")"
             for r in comparison.results if r.ended]
    if ended:
        text.append("Curves ended early: " + ", ".join(ended) + ".")
    for method, r in best.items():
        text.append(f"Best {method} weighting by E_v(τ)/E_v(0) · E_n(τ)/E_n(0): {r.weights} "
                    f"(score {improvement_score(r):.3g}).")
    return [
        {"heading": "Input", "text": "\n\n".join(text)},
        {"heading": "Results (τ of eq. 6; values at τ and 5τ)",
         "table": {"columns": TABLE_COLUMNS, "rows": rows, "highlight": "min"}},
        {"heading": "Error curves (Fig. 7)",
         "images": [(paths["curves_t"], "E_v and E_n against the iteration t"),
                    (paths["curves_tau"], "E_v and E_n against t/τ")]},
        {"heading": "Results at τ and 5τ (Figs. 8 and 9)",
         "images": [(paths["renders"], "reference, noisy, each method at τ (top) and 5τ (bottom)")]},
        {"heading": "Error maps at τ (Fig. 2)",
         "images": [(paths["error_E_v"], "distance to the reference (E_v field)"),
                    (paths["error_E_n"], "normal deviation |n(T) - n(T')| (E_n field)")]},
    ]



def write_comparison(comparison: Comparison, out_dir, *, figures: bool = True,
                     up: str = "z", azimuth: float = -60.0, executor=None) -> dict:
    """Write a comparison's folder: figures, ``results.csv``, ``index.html``, ``results.json``.

    Every file is written atomically, and ``results.json`` last, so a folder whose
    ``results.json`` exists is complete. With an ``executor``, the figures are drawn there,
    side by side.

    Returns
    -------
    dict
        Paths of the written files by name.
    """
    return write_comparisons([(comparison, out_dir, up)], figures=figures, azimuth=azimuth,
                             executor=executor)[0]


def write_comparisons(items, *, figures: bool = True, azimuth: float = -60.0,
                      executor=None) -> list[dict]:
    """:func:`write_comparison` of several ``(comparison, out_dir, up)``, their figures
    drawn together (on ``executor``, if given); one dict of paths per item."""
    from ..viz.report import write_report
    from .jobs import run_jobs
    from .outputs import write_results_csv, write_results_json

    outs = [Path(out_dir) for _, out_dir, _ in items]
    for out in outs:
        out.mkdir(parents=True, exist_ok=True)
    paths = [{} for _ in items]
    if figures:
        states = figure_results_of([c for c, _, _ in items], executor)
        jobs = [((k, name), fn, args, kwargs)
                for k, ((c, _, up), out, s) in enumerate(zip(items, outs, states))
                for name, fn, args, kwargs in figure_jobs(c, out, s, up=up, azimuth=azimuth)]
        jobs.sort(key=lambda job: job[0][1] != "renders")  # the longest figures first
        for (k, name), path in run_jobs(jobs, executor).items():
            paths[k][name] = path
    for (comparison, _, _), out, p in zip(items, outs, paths):
        p["csv"] = write_results_csv(comparison, out / "results.csv")
        if figures:
            p["html"] = write_report(out / "index.html", title="meshsmooth comparison",
                                     sections=comparison_sections(comparison, p))
        p["json"] = write_results_json(comparison, out / "results.json")
    return paths
