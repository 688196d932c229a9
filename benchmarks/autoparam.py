"""The automatic choice of the denoisers' main parameter against the oracle:
``python -m benchmarks.autoparam``.

Every method that declares :attr:`~meshsmooth.methods.base.Smoother.auto_parameter` runs,
once per candidate of its grid (given explicitly, so that only the count is chosen), with
the automatic stop on each noisy mesh: the shared pairs ``Fandisk0.3`` and ``Block0.4`` of
``MESHSMOOTH_SHARED_MESHES`` (when set) and the built-in ``cad-part`` noised with
:func:`meshsmooth.add_noise` at σ ∈ {0.1, 0.2, 0.3, 0.5} mean edge lengths along the normals
and in random directions (seed 1). Per candidate it records the oracle (E_n of the result
against the clean mesh) and the no-reference scores a selection rule may use:

* ``rho``: the neighbour correlation of the normal residual
  (:func:`meshsmooth.autoparam.residual_correlation`; 0 for white noise), and ``bound``
  (:func:`meshsmooth.autoparam.white_bound`);
* ``value``: D / target at the stop, and the stop's criterion (discrepancy or plateau);
* ``sure`` and ``gcv``: Stein's unbiased risk estimate of the normal residual and
  generalized cross-validation, with the divergence of the run estimated by one Monte Carlo
  probe (the run repeated, with the same count, from the noisy mesh moved by ``eps b`` along
  its normals, ``b`` a standard normal vector; Ramani, Blu and Unser 2008).

Then each rule picks one candidate per (mesh, method) and is scored by
E_n(picked) / E_n(oracle's best candidate). Writes the records as JSON (``--json``) and the
summary as markdown (``--output``), with the load average.

References
----------
S. Ramani, T. Blu, M. Unser, "Monte-Carlo SURE: a black-box optimization of regularization
parameters for general denoising algorithms", IEEE TIP 17(9), 2008. G. H. Golub, M. Heath,
G. Wahba, "Generalized cross-validation as a method for choosing a good ridge parameter",
Technometrics 21(2), 1979.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

__all__ = ["CASES", "RULES", "cases", "measure", "summarize", "main"]

#: (sigma, direction) of the noised cad-part cases
CASES = tuple((s, d) for s in (0.1, 0.2, 0.3, 0.5) for d in ("normal", "random"))
#: cap of every automatic run (that of the goal sweep's curves)
MAX_ITERATIONS = 150
#: the Monte Carlo probe's step, in units of the estimated noise
PROBE = 0.05


def cases(folder: str | None):
    """(name, clean mesh, noisy mesh) of every case."""
    import meshsmooth as ms

    out = []
    if folder:
        for pair in ("Fandisk0.3", "Block0.4"):
            base = Path(folder) / "pairs" / pair
            out.append((pair, ms.load(base / "original.obj"), ms.load(base / "noisy.obj")))
    clean = ms.models.get("cad-part")
    for sigma, direction in CASES:
        out.append((f"cad-part σ={sigma:g} {direction}", clean,
                    ms.add_noise(clean, sigma=sigma, direction=direction, seed=1)))
    return out


def measure(clean, noisy, method: str) -> list[dict]:
    """One record per candidate of ``method``'s grid on one noisy mesh."""
    import meshsmooth as ms
    from meshsmooth.autoparam import residual_correlation, white_bound
    from meshsmooth.autostop import _vertex_frame
    from meshsmooth.metrics import Reference

    reference = Reference(clean)
    cls = ms.methods.registry.get(method)
    spec = cls.auto_parameter
    normals = _vertex_frame(noisy.V, noisy.F)[0]
    h = noisy.mean_edge_length
    b = np.random.default_rng(7).standard_normal(noisy.n_vertices)
    out = []
    for value in spec.grid:
        sm = ms.smoother(noisy, method, **{spec.name: value})
        t0 = time.process_time()
        X = sm.run(noisy.V, "auto")
        seconds = time.process_time() - t0
        auto = sm.auto_stop
        free = sm.free
        r = np.einsum("ij,ij->i", noisy.V - X, normals)[free]
        sigma = auto.noise * h
        eps = PROBE * sigma
        Y = sm.run(noisy.V + eps * b[:, None] * normals, auto.iterations)
        div = float(b[free] @ np.einsum("ij,ij->i", Y - X, normals)[free]) / eps
        N = int(free.sum())
        rss = float(r @ r)
        out.append({
            "method": method, "parameter": spec.name, "value": value,
            "default": value == cls.resolve_params({})[spec.name],
            "iterations": auto.iterations, "criterion": auto.criterion,
            "ratio_D": auto.value, "E_n": reference.E_n(noisy.with_vertices(X)),
            "E_n_0": reference.E_n(noisy),
            "rho": residual_correlation(noisy, X, normals=normals, free=free),
            "bound": white_bound(noisy, free),
            "sure": (rss - N * sigma**2 + 2 * sigma**2 * div) / (N * h * h),
            "gcv": (rss / N) / max(1.0 - div / N, 1e-9) ** 2 / (h * h),
            "cpu_seconds": seconds,
        })
    return out


def _pick_white(c):
    """meshsmooth's rule (:func:`meshsmooth.autoparam.choose`)."""
    from meshsmooth.autoparam import choose

    return c[choose([{"iterations": x["iterations"], "score": x["rho"]} for x in c],
                    c[0]["bound"])]


def _pick_abs_rho(c):
    return min(c, key=lambda x: abs(x["rho"]))


def _pick_sure(c):
    return min(c, key=lambda x: x["sure"])


def _pick_gcv(c):
    return min(c, key=lambda x: x["gcv"])


def _pick_discrepancy(c):
    """The candidate whose stop comes closest to the discrepancy target."""
    return min(c, key=lambda x: abs(x["ratio_D"] - 1.0))


def _pick_default(c):
    return next(x for x in c if x["default"])


#: name -> rule picking one candidate record from the list of a (mesh, method), in grid
#: order (the most feature-preserving first)
RULES = {"default (no search)": _pick_default,
         "strongest white residual (meshsmooth)": _pick_white,
         "whitest residual: min abs(rho)": _pick_abs_rho,
         "D closest to the target": _pick_discrepancy,
         "SURE (Monte Carlo)": _pick_sure, "GCV (Monte Carlo)": _pick_gcv}


def summarize(records: list[dict]) -> list[dict]:
    """Per rule and per method: median and max of E_n(picked) / E_n(best candidate),
    how often the pick is the best, and how often it beats the default."""
    groups = {}
    for x in records:
        groups.setdefault((x["case"], x["method"]), []).append(x)
    rows = []
    methods = sorted({m for _, m in groups})
    for rule, pick in RULES.items():
        for method in [*methods, "all"]:
            ratios, best, beats, worst = [], 0, 0, 0
            for (case, m), c in groups.items():
                if method != "all" and m != method:
                    continue
                chosen = pick(c)
                oracle = min(x["E_n"] for x in c)
                ratios.append(chosen["E_n"] / oracle)
                best += chosen["E_n"] == oracle
                beats += chosen["E_n"] < _pick_default(c)["E_n"]
                worst += chosen["E_n"] == max(x["E_n"] for x in c)
            if ratios:
                rows.append({"rule": rule, "method": method, "cases": len(ratios),
                             "median": float(np.median(ratios)),
                             "p90": float(np.percentile(ratios, 90)),
                             "max": float(np.max(ratios)), "best": best,
                             "beats_default": beats, "worst": worst})
    return rows


def _markdown(rows: list[dict], records: list[dict], load: str) -> str:
    lines = [f"Load average at the end: {load}.", "",
             "| rule | method | cases | median | p90 | max | best | beats default | worst |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['rule']} | {r['method']} | {r['cases']} | {r['median']:.3f} | "
                     f"{r['p90']:.3f} | {r['max']:.3f} | {r['best']} | {r['beats_default']} "
                     f"| {r['worst']} |")
    cost = {}
    for x in records:
        cost.setdefault(x["method"], []).append(x)
    lines += ["", "| method | candidates | CPU s of the search / of the default run |",
              "|---|---|---|"]
    for m, c in sorted(cost.items()):
        per_case = {}
        for x in c:
            per_case.setdefault(x["case"], []).append(x)
        ratios = [sum(x["cpu_seconds"] for x in v) / next(x for x in v if x["default"])
                  ["cpu_seconds"] for v in per_case.values()]
        lines.append(f"| {m} | {len(next(iter(per_case.values())))} | "
                     f"{np.median(ratios):.2f} (median over {len(ratios)} meshes) |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.autoparam",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--json", default="autoparam.json", metavar="PATH")
    parser.add_argument("--output", default="autoparam.md", metavar="PATH")
    parser.add_argument("--methods", nargs="+", metavar="NAME")
    parser.add_argument("--summary-only", action="store_true",
                        help="summarize the records of --json again without running")
    args = parser.parse_args(argv)
    from meshsmooth.atomic import atomic_write_text
    from meshsmooth.methods import registry

    if args.summary_only:
        records = json.loads(Path(args.json).read_text())
    else:
        names = args.methods or [n for n in registry.names()
                                 if registry.get(n).auto_parameter is not None]
        records = []
        for name, clean, noisy in cases(os.environ.get("MESHSMOOTH_SHARED_MESHES")):
            for method in names:
                for x in measure(clean, noisy, method):
                    records.append({"case": name, **x})
                print(f"{name}: {method} done", flush=True)
                atomic_write_text(args.json, json.dumps(records, indent=1))
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    atomic_write_text(args.output, _markdown(summarize(records), records, load))
    print(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
