"""``meshsmooth reproduce``: rerun the paper's three experiments and check its findings.

The experiments (Sec. 4 of the paper):

``sphere``
    A polygonal sphere partially corrupted by noise (Fig. 3), Taubin with equal weights.
``sharp``
    A model with sharp features (Fig. 5): the built-in ``cad-part``, or a given mesh such as
    fandisk.
``bunny``
    An irregularly meshed organic model (Fig. 6): the built-in ``blob``, or a given mesh
    such as the Stanford bunny.

Each finding is checked with the measured numbers and reported as holding or not; nothing
is tuned to make a finding hold.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from .compare import Comparison, best_taubin, compare

__all__ = ["EXPERIMENTS", "Experiment", "run_experiments", "evaluate_claims",
           "steady_state_iterations", "write_reproduction", "STEADY_STATE_RTOL"]

#: A run is in a steady state once the mean vertex move of one iteration falls below this
#: fraction of the mean edge length.
STEADY_STATE_RTOL = 1e-4

#: The five methods as the paper plots them; Taubin appears with the weighting of each test.
PAPER_METHODS = ("laplacian", "mcf", "taubin", "bilaplacian", "normal-mean")


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments: a model, a noise, and the methods to run."""

    name: str
    model: str
    title: str
    noise: dict
    taubin_weights: tuple
    #: (method, weights, params) run besides the paper's five, as further evidence
    extra_variants: tuple = ()


def _upper_half(V):
    return V[:, 2] > 0.0


EXPERIMENTS = {
    "sphere": Experiment(
        "sphere", "sphere", "polygonal sphere, upper half corrupted by noise (Figs. 3, 4)",
        {"sigma": 0.5, "direction": "normal", "region": "upper-half", "seed": 1},
        ("uniform",),
        # Desbrun et al.'s implicit fairing rescales the mesh to its initial volume after
        # each step; without that, the flow shrinks the sphere (claim 1 reports both)
        (("mcf", "cotangent", {"preserve_volume": True}),)),
    "sharp": Experiment(
        "sharp", "cad-part", "model with sharp features (Figs. 5, 7, 8)",
        {"sigma": 0.3, "direction": "normal", "seed": 2},
        ("uniform", "inverse-distance", "cotangent")),
    "bunny": Experiment(
        "bunny", "blob", "irregularly meshed organic model (Figs. 6, 9)",
        {"sigma": 0.3, "direction": "normal", "seed": 3},
        ("uniform", "inverse-distance", "cotangent")),
}


def _variants(exp: Experiment):
    from ..methods import registry

    out = []
    for m in PAPER_METHODS:
        if m == "taubin":
            out.extend(("taubin", w) for w in exp.taubin_weights)
        else:
            out.append((m, registry.get(m).default_weights))
    return out + list(exp.extra_variants)


def _noisy(exp: Experiment, mesh):
    from ..noise import add_noise

    kw = {k: v for k, v in exp.noise.items() if k != "region"}
    if exp.noise.get("region") == "upper-half":
        kw["region"] = _upper_half(mesh.V)
    return add_noise(mesh, **kw)


def run_experiments(*, sharp=None, bunny=None, max_iterations: int = 300,
                    progress: bool = False) -> dict:
    """Run the three experiments.

    Parameters
    ----------
    sharp, bunny : str, optional
        Mesh paths replacing the built-in models of the ``sharp`` and ``bunny`` experiments.

    Returns
    -------
    dict
        ``{name: (Experiment, Comparison)}``.
    """
    from ..models import resolve

    given = {"sharp": sharp, "bunny": bunny}
    out = {}
    for name, exp in EXPERIMENTS.items():
        spec = given.get(name) or exp.model
        mesh = resolve(spec)
        noisy = _noisy(exp, mesh)
        desc = {"experiment": name, "reference": str(spec), "noisy": _noise_text(exp.noise),
                "noise": exp.noise}
        out[name] = (exp, compare(mesh, noisy, variants=_variants(exp),
                                  max_iterations=max_iterations, description=desc,
                                  progress=progress))
    return out


def _noise_text(noise: dict) -> str:
    where = " on the upper half" if noise.get("region") == "upper-half" else ""
    return (f"gaussian noise along the normals, sigma {noise['sigma']:g} mean edge lengths"
            f"{where}, seed {noise['seed']}")


def steady_state_iterations(mesh, *, method: str = "normal-mean", weights=None, params=None,
                            max_iterations: int = 200, rtol: float = STEADY_STATE_RTOL):
    """First iteration whose mean vertex move is below ``rtol`` mean edge lengths.

    Returns
    -------
    int or None
        None when no such iteration comes within ``max_iterations``.
    """
    from ..methods import smoother

    sm = smoother(mesh, method, weights=weights, **dict(params or {}))
    h = mesh.mean_edge_length
    prev = mesh.V
    for t, V in enumerate(sm.iterate(mesh.V, max_iterations), start=1):
        if np.linalg.norm(V - prev, axis=1).mean() < rtol * h:
            return t
        prev = V
    return None


def _paper_entries(comp: Comparison, taubin_weights=None) -> dict:
    """One result per paper method; Taubin with the given weights, or its best ones."""
    taubin = (comp.result("taubin", taubin_weights) if taubin_weights
              else best_taubin(comp.results))
    out = {}
    for m in PAPER_METHODS:
        out[m] = taubin if m == "taubin" else _plain(comp, m)
    return out


def _plain(comp: Comparison, method: str):
    """The result of ``method`` with its default parameters (not an extra variant)."""
    for r in comp.results:
        if r.method == method and not _volume_preserving(r):
            return r
    raise KeyError(f"no result for method {method!r} with its default parameters")


def _volume_preserving(r) -> bool:
    return bool((r.params or {}).get("preserve_volume", False))


def _mcf_lowest(entries: dict) -> bool:
    """Whether MCF has the lowest minimum of E_v and the lowest minimum of E_n."""
    return all(min(entries, key=lambda m, c=c: min(getattr(entries[m], c))) == "mcf"
               for c in ("E_v", "E_n"))


def _order(entries: dict, key: str) -> list[str]:
    return sorted(entries, key=lambda m: getattr(entries[m], key))


def _fmt(entries: dict, key: str) -> str:
    return ", ".join(f"{entries[m].label} {getattr(entries[m], key):.4g}"
                     for m in _order(entries, key))


def _min_fmt(entries: dict, curve: str) -> str:
    return ", ".join(f"{entries[m].label} {min(getattr(entries[m], curve)):.4g}"
                     for m in sorted(entries, key=lambda m: min(getattr(entries[m], curve))))


def evaluate_claims(runs: dict, steady_state: int | None) -> list[dict]:
    """Check the paper's six findings against the measured results.

    Parameters
    ----------
    runs : dict
        As returned by :func:`run_experiments`.
    steady_state : int or None
        :func:`steady_state_iterations` of normal mean filtering on the sharp model.

    Returns
    -------
    list of dict
        Keys ``id`` (1-6), ``claim``, ``holds`` (bool), ``evidence`` (text with the numbers).
    """
    claims = []

    def add(cid, text, holds, evidence):
        claims.append({"id": cid, "claim": text, "holds": bool(holds), "evidence": evidence})

    sphere = _paper_entries(runs["sphere"][1], "uniform")
    evidence = f"min E_v: {_min_fmt(sphere, 'E_v')}; min E_n: {_min_fmt(sphere, 'E_n')}"
    kept = [r for r in runs["sphere"][1].results if r.method == "mcf" and _volume_preserving(r)]
    if kept:  # the same check with the volume-preserving flow in place of the plain one
        holds = _mcf_lowest({**sphere, "mcf": kept[0]})
        evidence += (f". With volume preservation ({kept[0].label}: min E_v "
                     f"{min(kept[0].E_v):.4g}, min E_n {min(kept[0].E_n):.4g}) the finding "
                     f"{'holds' if holds else 'does not hold either'}")
    add(1, "sphere: mean curvature flow reaches the lowest minimum of E_v and of E_n",
        _mcf_lowest(sphere), evidence)

    sharp = _paper_entries(runs["sharp"][1], "inverse-distance")
    top_v, top_n = _order(sharp, "E_v_at_tau")[:3], _order(sharp, "E_n_at_tau")[:3]
    expected = {"bilaplacian", "taubin", "normal-mean"}
    add(2, "sharp model: bilaplacian, Taubin (inverse-distance) and normal mean filtering are "
           "the three best by E_v and E_n at τ, and normal mean filtering is best by E_n",
        set(top_v) == expected and set(top_n) == expected and top_n[0] == "normal-mean",
        f"E_v(τ): {_fmt(sharp, 'E_v_at_tau')}; E_n(τ): {_fmt(sharp, 'E_n_at_tau')}")

    add(3, "sharp model at 5τ: normal mean filtering resists oversmoothing best (lowest E_n "
           "at 5τ)", _order(sharp, "E_n_at_5tau")[0] == "normal-mean",
        f"E_n(5τ): {_fmt(sharp, 'E_n_at_5tau')}")

    bunny = _paper_entries(runs["bunny"][1])
    add(4, "bunny: Taubin is best (lowest E_v and E_n at τ; Taubin with its best weights)",
        _order(bunny, "E_v_at_tau")[0] == "taubin" and _order(bunny, "E_n_at_tau")[0] == "taubin",
        f"E_v(τ): {_fmt(bunny, 'E_v_at_tau')}; E_n(τ): {_fmt(bunny, 'E_n_at_tau')}")

    add(5, "normal mean filtering reaches a steady state in 30-50 iterations",
        steady_state is not None and steady_state <= 50,
        f"sharp model: mean vertex move per iteration below {STEADY_STATE_RTOL:g} mean edge "
        f"lengths after {steady_state if steady_state is not None else 'more than 200'} "
        "iterations")

    speed_holds, evidence = True, []
    for name in ("sharp", "bunny"):
        entries = _paper_entries(runs[name][1])
        wall = {m: max(r.tau, 1.0) * r.seconds_per_iteration for m, r in entries.items()}
        order = sorted(wall, key=wall.get)
        fast = max(wall["laplacian"], wall["mcf"])
        rest = [wall[m] for m in wall if m not in ("laplacian", "mcf", "normal-mean")]
        # strict: a tie (all times equal, say) is no evidence of an ordering
        speed_holds &= all(fast < t < wall["normal-mean"] for t in rest)
        evidence.append(f"{name}: wall time to τ " + ", ".join(
            f"{entries[m].label} {wall[m] * 1e3:.3g} ms" for m in order))
    add(6, "speed: Laplacian flow and implicit MCF reach their τ in the least wall time, "
           "normal mean filtering in the most", speed_holds, "; ".join(evidence))
    return claims


def write_reproduction(out_dir, *, sharp=None, bunny=None, max_iterations: int = 300,
                       progress: bool = False, figures: bool = True) -> dict:
    """Run everything and write ``claims.json``, one comparison folder per experiment and a
    report page with the claims table.

    Returns
    -------
    dict
        ``claims`` (list), ``paths`` and ``seconds``.
    """
    from ..viz.report import write_report
    from .report import comparison_sections, default_up_axis, write_comparison

    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = run_experiments(sharp=sharp, bunny=bunny, max_iterations=max_iterations,
                           progress=progress)
    steady = steady_state_iterations(runs["sharp"][1].reference)
    claims = evaluate_claims(runs, steady)
    sections = [{
        "heading": "Findings of the paper, checked",
        "table": {"columns": ["id", "claim", "holds", "evidence"],
                  "rows": [[c["id"], c["claim"], "holds" if c["holds"] else "does not hold",
                            c["evidence"]] for c in claims]},
    }]
    paths = {}
    for name, (exp, comp) in runs.items():
        sub = write_comparison(comp, out / name, figures=figures,
                               up=default_up_axis(comp.description["reference"]))
        paths[name] = sub
        if figures:
            for s in comparison_sections(comp, sub):
                sections.append({**s, "heading": f"{exp.title}: {s['heading']}"})
    atomic_write_text(out / "claims.json", json.dumps(claims, indent=1))
    paths["claims"] = out / "claims.json"
    if figures:
        paths["html"] = write_report(out / "index.html", title="meshsmooth: reproducing "
                                     "'A Comparison of Mesh Smoothing Methods'", sections=sections)
    return {"claims": claims, "paths": paths, "seconds": time.perf_counter() - start}
