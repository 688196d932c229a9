"""``meshsmooth reproduce``: rerun the paper's three experiments over seeds and noise levels,
and decide its findings.

The experiments (Sec. 4 of the paper):

``sphere``
    A polygonal sphere (the built-in ``small-sphere``), its upper half corrupted by noise
    (Fig. 3); Taubin with equal weights; MCF both as Desbrun et al.'s volume-preserving
    implicit fairing (the paper's [3], which decides claim 1) and as the plain flow.
``sharp``
    A model with sharp features (Fig. 5): the built-in ``cad-part``, or a given mesh such as
    fandisk.
``bunny``
    An irregularly meshed organic model (Fig. 6): the built-in ``irregular-bunny``, or a given mesh
    such as the Stanford bunny.

Every experiment runs over :data:`SEEDS` and three noise levels (both noise directions on
the irregular bunny, where tangential noise meets the edge weights), as one sweep through
:func:`meshsmooth.study.sweep.run_sweep` (so local processes or Dask run it, and a killed
run resumes from its store). :mod:`meshsmooth.study.claims` turns every run into a margin
per finding and the margins into verdicts. Nothing is tuned to make a finding hold: the
parameters are the methods' defaults (or those given with ``--param``), except MCF's time
step in claim 6, chosen per run by the documented rule of
:func:`~meshsmooth.study.claims.mcf_dt_rule`.

Registered methods beyond the paper's five run on the sharp and bunny experiments too, over
the seeds at the middle noise level with normal noise (the runs shown with figures), and
fill the "beyond the paper" section.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import atomic_write_text
from . import claims as C
from .protocol import CurveResult, variant_label

__all__ = ["EXPERIMENTS", "Experiment", "Variant", "SEEDS", "QUICK", "build_tasks",
           "collect_runs", "kept_meshes", "evaluate_claims", "beyond_the_paper",
           "write_reproduction", "InProcessExecutor"]

#: Seeds of the noise of every experiment and level.
SEEDS = (1, 2, 3, 4, 5)

#: ``--quick``: one seed, the middle noise level, normal noise only.
QUICK = {"seeds": (1,), "levels": "middle", "directions": ("normal",)}

#: MCF's time steps tried by claim 6's dt rule, as multiples of the base dt.
DT_FACTORS = (4, 16, 64)


@dataclass(frozen=True)
class Variant:
    """One method variant of an experiment, under the role the claims know it by."""

    role: str
    method: str
    weights: str | None
    params: tuple = ()
    min_iterations: int | None = None


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments: a model, its noise, and the variants to run."""

    name: str
    model: str
    title: str
    sigmas: tuple
    directions: tuple
    taubin_weights: tuple
    region: str | None = None
    max_iterations: int = 300
    extend_to: int | None = None
    roles: tuple = field(default=())  # extra roles beyond the paper's five


EXPERIMENTS = {
    "sphere": Experiment(
        "sphere", "small-sphere", "polygonal sphere, upper half corrupted by noise (Figs. 3, 4)",
        sigmas=(0.3, 0.5, 0.7), directions=("normal",), taubin_weights=("uniform",),
        region="upper-half", max_iterations=300, extend_to=600, roles=("mcf-vp",)),
    "sharp": Experiment(
        "sharp", "cad-part", "model with sharp features (Figs. 5, 7, 8)",
        sigmas=(0.2, 0.3, 0.5), directions=("normal",),
        taubin_weights=("uniform", "inverse-distance", "cotangent"), roles=("mcf-dt",)),
    "bunny": Experiment(
        "bunny", "irregular-bunny", "irregularly meshed organic model (Figs. 6, 9)",
        sigmas=(0.2, 0.3, 0.5), directions=("normal", "random"),
        taubin_weights=("uniform", "inverse-distance", "cotangent"), roles=("mcf-dt",)),
}


def _beyond_methods() -> list[str]:
    """Registered methods that are not among the paper's five (present at run time)."""
    from ..methods import registry

    return [m for m in registry.names() if m not in C.PAPER_METHODS]


def _variants(exp: Experiment, method_params: dict, *, beyond: bool = True) -> list[Variant]:
    from ..methods import registry

    def make(role, method, weights=None, extra=None, **kw):
        params = {**method_params.get(method, {}), **(extra or {})}
        w = weights or registry.get(method).default_weights
        return Variant(role, method, w, tuple(sorted(params.items())), **kw)

    out = [make("laplacian", "laplacian"), make("mcf", "mcf")]
    out += [make(f"taubin:{w}", "taubin", w) for w in exp.taubin_weights]
    # claim 5 reads normal-mean's steady state up to iteration 50, so its curve runs past it
    out += [make("bilaplacian", "bilaplacian"),
            make("normal-mean", "normal-mean", min_iterations=C.STEADY_STATE_LIMIT + 1)]
    if "mcf-vp" in exp.roles:
        out.append(make("mcf-vp", "mcf", extra={"preserve_volume": True}))
    if "mcf-dt" in exp.roles:
        from ..methods.registry import get

        base = method_params.get("mcf", {}).get(
            "dt", next(p.default for p in get("mcf").parameters if p.name == "dt"))
        out += [make(f"mcf:dt={k * base:g}", "mcf", extra={"dt": k * base}) for k in DT_FACTORS]
    if beyond and exp.name != "sphere":
        out += [make(f"beyond:{m}", m) for m in _beyond_methods()]
    return out


def _levels(exp: Experiment, levels) -> tuple:
    if levels == "middle":
        return (exp.sigmas[len(exp.sigmas) // 2],)
    return tuple(levels) if levels else exp.sigmas


def build_tasks(*, models: dict | None = None, seeds=SEEDS, levels=None, directions=None,
                method_params: dict | None = None, max_iterations: int | None = None):
    """The sweep tasks of the three experiments.

    Parameters
    ----------
    models : dict, optional
        ``{"sharp": spec, "bunny": spec}``: mesh files (or model names) replacing the
        built-in models of those experiments.
    seeds : sequence of int
    levels : "middle" or sequence of float, optional
        Noise levels (default: each experiment's three).
    directions : sequence of str, optional
        Noise directions (default: each experiment's).
    method_params : dict, optional
        ``{method: {name: value}}``, validated (see
        :func:`meshsmooth.methods.registry.check_method_params`).
    max_iterations : int, optional
        Replaces each experiment's cap (and its extension).

    Returns
    -------
    list of (Task, (experiment, sigma, direction, seed), role)
    """
    from ..methods.registry import check_method_params
    from ..models import resolve
    from .sweep_config import Task, mesh_hash

    method_params = check_method_params(method_params or {})
    out = []
    for name, exp in EXPERIMENTS.items():
        spec = str((models or {}).get(name) or exp.model)
        digest = mesh_hash(resolve(spec))
        cap = max_iterations or exp.max_iterations
        extend = None if max_iterations else exp.extend_to
        sigmas, dirs = _levels(exp, levels), tuple(directions or exp.directions)
        # the methods beyond the paper's five run on the run shown with figures, over the
        # seeds: the level nearest the middle one, the first direction
        middle = min(sigmas, key=lambda s: abs(s - exp.sigmas[len(exp.sigmas) // 2]))
        # the run shown with figures (_representative) keeps its meshes at τ and 5τ
        shown = (middle, "normal" if "normal" in dirs else dirs[0], min(seeds))
        for sigma in sigmas:
            for direction in dirs:
                variants = _variants(exp, method_params,
                                     beyond=(sigma, direction) == (middle, dirs[0]))
                for seed in seeds:
                    for v in variants:
                        task = Task(spec, digest, float(sigma), direction, 1.0, "gaussian",
                                    int(seed), v.method, v.weights, v.params, cap,
                                    region=exp.region, min_iterations=v.min_iterations,
                                    extend_to=extend,
                                    keep_shown=(sigma, direction, seed) == shown)
                        out.append((task, (name, float(sigma), direction, int(seed)), v.role))
    return out


def result_from_row(row: dict) -> CurveResult:
    """A :class:`CurveResult` from a done row of a sweep store."""
    params = dict(row["params"] or {})
    return CurveResult(
        method=row["method"], weights=row["weights"], params=params,
        E_v=list(row["curve_E_v"]), E_n=list(row["curve_E_n"]), tau=row["tau"],
        argmin_E_v=row["argmin_E_v"], argmin_E_n=row["argmin_E_n"],
        E_v_at_tau=row["E_v_at_tau"], E_n_at_tau=row["E_n_at_tau"],
        E_v_at_5tau=row["E_v_at_5tau"], E_n_at_5tau=row["E_n_at_5tau"],
        seconds_per_iteration=row["seconds_per_iteration"],
        minimum_reached=bool(row["minimum_reached"]),
        label=variant_label(row["method"], row["weights"], params),
        cpu_seconds_per_iteration=row.get("cpu_seconds_per_iteration") or 0.0,
        ended=row.get("ended"), ended_at=row.get("ended_at"),
        steady_state=row.get("steady_state"),
    )


def collect_runs(tasks, rows, of=result_from_row) -> dict:
    """Group the store's rows into runs: ``{experiment: {(sigma, direction, seed): {role:
    of(row)}}}`` (a :class:`CurveResult` by default); a task without a done row is missing
    from its run."""
    by_key = {r["task_key"]: r for r in rows}
    out: dict = {}
    for task, (name, sigma, direction, seed), role in tasks:
        row = by_key.get(task.key)
        if row is not None:
            out.setdefault(name, {}).setdefault((sigma, direction, seed), {})[role] = of(row)
    return out


def kept_meshes(tasks, rows) -> dict:
    """:func:`collect_runs` of the meshes the rows kept at the shown iterations (tasks with
    ``keep_shown``): ``{t: (n, 3) array}`` per role, empty where none were kept."""
    from .store import unpack_states

    return collect_runs(tasks, rows, of=lambda row: unpack_states(row.get("shown_states")))


class InProcessExecutor:
    """A ``concurrent.futures``-like executor that runs each task at once, in this process
    (a serial run, without worker start-up; for ``--processes 1``)."""

    def submit(self, fn, *args, **kwargs) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - handed to the caller like a pool would
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        pass


# -- claims ------------------------------------------------------------------------------
def _complete(runs: dict, needed) -> list[dict]:
    """The runs that have every role in ``needed``."""
    return [r for r in runs.values() if all(k in r for k in needed)]


def _entry(cid, reading, decided, outcomes, *, beside=False, note="") -> dict:
    """One claims.json entry from per-run ``(margin, cut labels)`` outcomes."""
    v = C.verdict([m for m, _ in outcomes])
    cut = sorted({lbl for _, labels in outcomes for lbl in labels})
    cut_runs = sum(bool(labels) for _, labels in outcomes)
    out = {"id": cid, "claim": C.CLAIMS[cid], "reading": reading, "decides": decided and not beside,
           **v, "holds": v["verdict"] == "holds"}
    if cut:
        out["cut_before_minimum"] = {"labels": cut, "runs": cut_runs}
    out["evidence"] = _sentence(out, note)
    return out


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def _sentence(e: dict, note: str = "") -> str:
    """The verdict of one entry in one sentence, with its margin."""
    head = f"Claim {e['id']} ({e['reading']}) {e['verdict']}"
    if e["margin"] is None:
        text = f"{head}: no run could decide it ({e['runs']} runs)."
    else:
        m = e["margin"]
        text = (f"{head}: it holds in {e['holds_in']} of {e['runs']} runs, margin median "
                f"{_pct(m['median'])} (min {_pct(m['min'])}, max {_pct(m['max'])}).")
    if e.get("cut_before_minimum"):
        c = e["cut_before_minimum"]
        text += (f" It rests on curves cut before their minimum in {c['runs']} runs: "
                 f"{', '.join(c['labels'])}.")
    return text + (f" {note}" if note else "")


def evaluate_claims(runs: dict) -> list[dict]:
    """Every finding, decided over the runs of :func:`collect_runs`.

    Returns
    -------
    list of dict
        One entry per (claim, reading) with keys ``id``, ``claim``, ``reading``,
        ``decides`` (False for a reading shown beside the deciding one), ``runs``,
        ``holds_in``, ``margin`` (``median``/``min``/``max`` relative gap, or None),
        ``verdict``, ``holds``, ``cut_before_minimum`` (when some curve in play was cut
        before its minimum) and ``evidence`` (one sentence).
    """
    out = []
    sphere = _complete(runs.get("sphere", {}), ("laplacian", "mcf", "mcf-vp", "taubin:uniform",
                                               "bilaplacian", "normal-mean"))
    out.append(_entry(1, "volume-preserving MCF (the paper's [3])", True,
                      [C.sphere_minima(r, "mcf-vp") for r in sphere]))
    out.append(_entry(1, "plain MCF (shown beside)", True,
                      [C.sphere_minima(r, "mcf") for r in sphere], beside=True,
                      note="The plain flow shrinks the sphere and may collapse it."))
    paper = ("laplacian", "mcf", "taubin:inverse-distance", "bilaplacian", "normal-mean")
    sharp = _complete(runs.get("sharp", {}), paper)
    out.append(_entry(2, "at τ", True, [C.three_best(r, "at τ") for r in sharp]))
    out.append(_entry(2, "according to the graphs: mean of E(kτ), k = 1..5", True,
                      [C.three_best(r, "graphs") for r in sharp]))
    out.append(_entry(3, "at 5τ", True, [C.oversmoothing(r) for r in sharp],
                      note="Values at 5τ of a mesh that collapsed before it are left out."))
    bunny = _complete(runs.get("bunny", {}), ("laplacian", "mcf", "bilaplacian", "normal-mean",
                                             "taubin:uniform"))
    out.append(_entry(4, "at τ, Taubin with its best weights per run", True,
                      [C.taubin_best(r) for r in bunny]))
    out.append(_entry(5, "on the noisy meshes of the sharp and bunny experiments", True,
                      [C.steady_state(r) for r in sharp + bunny]))
    both = [(r, "taubin:inverse-distance") for r in sharp] + [(r, None) for r in bunny]
    for reading in ("iterations to τ", "CPU time to τ"):
        out.append(_entry(6, reading, True, [C.speed_order(r, reading, t) for r, t in both],
                          note="MCF's dt: the largest whose minima stay within "
                               f"{100 * C.DT_RULE_RTOL:g} % of the smallest dt's."))
    return out


def beyond_the_paper(runs: dict) -> list[dict]:
    """Methods beyond the paper's five against its best, per experiment and metric at τ.

    Each entry: ``method``, ``experiment``, ``metric``, and the verdict (as
    :func:`~meshsmooth.study.claims.verdict`) of "lower than every paper method".
    """
    out = []
    for name in ("sharp", "bunny"):
        for method in sorted({k.split(":", 1)[1] for r in runs.get(name, {}).values()
                              for k in r if k.startswith("beyond:")}):
            for metric in ("E_v", "E_n"):
                margins = []
                for r in runs[name].values():
                    if f"beyond:{method}" not in r:
                        continue
                    paper = [v for k, v in r.items() if not k.startswith(("beyond:", "mcf:dt="))]
                    mine = getattr(r[f"beyond:{method}"], f"{metric}_at_tau")
                    margins.append(C.relative_gap(
                        mine, min(getattr(p, f"{metric}_at_tau") for p in paper)))
                out.append({"method": method, "experiment": name, "metric": f"{metric}(τ)",
                            **C.verdict(margins)})
    return out


# -- running and writing -----------------------------------------------------------------
def _executor_factory(processes, workers, scheduler):
    from .executors import dask_executor, local_executor

    if scheduler or workers:
        return lambda: dask_executor(scheduler, workers)
    if processes == 1:
        return InProcessExecutor
    return lambda: local_executor(processes)


def _representative(runs: dict, exp: Experiment) -> tuple:
    """The run shown with figures: seed 1 (or the first), the middle level, normal noise."""
    keys = sorted(runs, key=lambda k: (k[1] != "normal",
                                       abs(k[0] - exp.sigmas[len(exp.sigmas) // 2]), k[2]))
    return keys[0]


def _comparison(exp: Experiment, spec: str, key, run: dict, method_params: dict,
                kept: dict | None = None):
    """The comparison shown for one experiment's run; ``kept``, role -> the meshes its task
    kept (the run's entry of :func:`kept_meshes`), spares their figures a rerun."""
    from ..models import resolve
    from ..noise import add_noise
    from .compare import Comparison
    from .sweep_config import NOISE_REGIONS

    sigma, direction, seed = key
    mesh = resolve(spec)
    noisy = add_noise(mesh, sigma=sigma, direction=direction, seed=seed,
                      region=NOISE_REGIONS[exp.region] if exp.region else None)
    roles = [role for role in run if not role.startswith("mcf:dt=")]
    results = [run[role] for role in roles]
    noise = {"sigma": sigma, "direction": direction, "seed": seed, "region": exp.region}
    where = " on the upper half" if exp.region else ""
    desc = {"experiment": exp.name, "reference": spec, "noise": noise,
            "noisy": f"gaussian noise along {direction} directions, sigma {sigma:g} mean edge "
                     f"lengths{where}, seed {seed}", "method_params": method_params}
    return Comparison(mesh, noisy, results, desc,
                      states=[(kept or {}).get(role, {}) for role in roles])


def write_reproduction(out_dir, *, sharp=None, bunny=None, quick: bool = False, seeds=None,
                       method_params: dict | None = None, max_iterations: int | None = None,
                       processes: int | None = None, workers: int | None = None,
                       scheduler: str | None = None, resume: bool = True,
                       progress: bool = False, figures: bool = True) -> dict:
    """Run the experiments as one sweep and write ``claims.json``, one comparison folder per
    experiment (its representative run, with figures) and a report page.

    Parameters
    ----------
    out_dir : path
        Output folder; the sweep's store is ``reproduce.sqlite`` in it (a rerun resumes).
    sharp, bunny : str, optional
        Mesh files replacing the built-in models of those experiments.
    quick : bool
        :data:`QUICK`: one seed, one level, normal noise.
    seeds : sequence of int, optional
        Replace :data:`SEEDS`.
    method_params : dict, optional
        ``{method: {name: value}}`` for every variant of that method.
    max_iterations : int, optional
        One cap for every curve (default: each experiment's, with the sphere's extension).
    processes, workers, scheduler
        Where the tasks run, as for ``meshsmooth sweep``: local processes (default one
        per core; 1 runs them in this process), or a local Dask cluster of ``workers``, or
        the Dask ``scheduler`` at an address.
    resume : bool
        Keep the tasks already done in the store.

    Returns
    -------
    dict
        ``claims`` (list), ``beyond`` (list), ``paths``, ``seconds`` and ``summary`` (the
        sweep's counts).
    """
    from .executors import ReusablePool

    # the local workers of the sweep draw the figures after it (one pool, started once)
    pool = ReusablePool(processes) if processes != 1 else None
    try:
        return _write_reproduction(
            out_dir, sharp=sharp, bunny=bunny, quick=quick, seeds=seeds,
            method_params=method_params, max_iterations=max_iterations,
            make_executor=pool if pool is not None and not (workers or scheduler) else
            _executor_factory(processes, workers, scheduler),
            pool=pool, resume=resume, progress=progress, figures=figures)
    finally:
        if pool is not None:
            pool.close()


def _write_reproduction(out_dir, *, sharp, bunny, quick, seeds, method_params, max_iterations,
                        make_executor, pool, resume, progress, figures) -> dict:
    from ..methods.registry import check_method_params
    from ..viz.report import write_report
    from .report import comparison_sections, default_up_axis, write_comparisons
    from .store import ResultStore
    from .sweep import run_sweep

    start = time.perf_counter()
    method_params = check_method_params(method_params or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = dict(QUICK) if quick else {"seeds": SEEDS, "levels": None, "directions": None}
    if seeds:
        plan["seeds"] = tuple(seeds)
    tasks = build_tasks(models={"sharp": sharp, "bunny": bunny}, method_params=method_params,
                        max_iterations=max_iterations, **plan)
    with ResultStore(out / "reproduce.sqlite") as store:
        summary = run_sweep([t for t, _, _ in tasks], store, make_executor, resume=resume,
                            progress=progress)
        rows = store.rows()
        failed = store.rows("failed")
    keys = {t.key for t, _, _ in tasks}
    summary["cpu_seconds"] = sum(r.get("cpu_seconds") or 0.0 for r in rows if r["task_key"] in keys)
    runs = collect_runs(tasks, rows)
    kept = kept_meshes(tasks, rows)
    claims = evaluate_claims(runs)
    beyond = beyond_the_paper(runs)
    paths = {}
    sections = [_claims_section(claims, summary, failed), _beyond_section(beyond)]
    specs = {name: str({"sharp": sharp, "bunny": bunny}.get(name) or exp.model)
             for name, exp in EXPERIMENTS.items()}
    shown = []
    for name, exp in EXPERIMENTS.items():
        if runs.get(name):
            key = _representative(runs[name], exp)
            shown.append((name, _comparison(exp, specs[name], key, runs[name][key],
                                            method_params, kept[name][key])))
    written = write_comparisons([(comp, out / name, default_up_axis(specs[name]))
                                 for name, comp in shown], figures=figures,
                                executor=pool() if figures and pool is not None else None)
    for (name, comp), sub in zip(shown, written):
        paths[name] = sub
        if figures:
            for s in comparison_sections(comp, sub):
                sections.append({**s, "heading": f"{EXPERIMENTS[name].title}: {s['heading']}"})
    atomic_write_text(out / "claims.json", json.dumps(
        {"claims": claims, "beyond_the_paper": beyond, "method_params": method_params,
         "seeds": list(plan["seeds"]), "failed_tasks": len(failed)},
        indent=1, allow_nan=False))
    paths["claims"] = out / "claims.json"
    if figures:
        paths["html"] = write_report(out / "index.html", title="meshsmooth: reproducing "
                                     "'A Comparison of Mesh Smoothing Methods'", sections=sections)
    return {"claims": claims, "beyond": beyond, "paths": paths, "summary": summary,
            "seconds": time.perf_counter() - start}


def _claims_section(claims, summary, failed) -> dict:
    deciding = [c for c in claims if c["decides"]]
    text = [f"{summary['total']} curves ({summary['skipped']} from an earlier run of this "
            f"folder), {summary.get('cpu_seconds', 0.0):.0f} s of CPU time in all. A margin is the relative gap between the value a finding needs to win "
            "and its best competitor; a verdict is 'too close to call' when the margins of "
            f"the runs straddle zero or their median is within {100 * C.TOO_CLOSE:g} %."]
    if failed:
        text.append(f"{len(failed)} tasks failed and are left out: "
                    + "; ".join(f"{r['label']}: {r['error']}" for r in failed[:3]))
    rows = [[c["id"], c["reading"], c["verdict"], c["holds_in"], c["runs"]]
            + ([c["margin"][k] for k in ("median", "min", "max")] if c["margin"]
               else [None] * 3) for c in claims]
    return {"heading": "Findings of the paper, decided over seeds and noise levels",
            "text": text, "verdicts": [(c["verdict"], c["evidence"]) for c in claims],
            "table": {"columns": ["id", "reading", "verdict", "holds in", "runs",
                                  "median margin", "min", "max"], "rows": rows,
                      "caption": f"{len(deciding)} deciding readings, "
                                 f"{len(claims) - len(deciding)} shown beside"}}


def _beyond_section(beyond) -> dict:
    heading = "Beyond the paper: methods not among its five"
    if not beyond:
        return {"heading": heading, "text": "No method beyond the paper's five is registered."}
    return {"heading": heading,
            "text": "Each registered method beyond the paper's five against the best of the "
                    "paper's methods in the same run (margin > 0: lower than all of them), "
                    "over the seeds at the middle noise level with normal noise.",
            "verdicts": [(b["verdict"], f"{b['method']} on the {b['experiment']} experiment, "
                          f"{b['metric']}: lowest in {b['holds_in']} of {b['runs']} runs"
                          + (f", margin median {_pct(b['margin']['median'])}" if b["margin"]
                             else "") + ".") for b in beyond]}
