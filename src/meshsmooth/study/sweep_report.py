"""``meshsmooth sweep-report``: aggregate a sweep's store over seeds.

Per model and noise level: each method's mean ± standard deviation of E_v(τ) and E_n(τ)
over the seeds, how often it wins (lowest value among the methods for one seed), and its
mean rank; a CSV export, rank plots and an HTML page in the style of ``meshsmooth compare``.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections import defaultdict
from pathlib import Path

from ..atomic import atomic_write_text
from .auto_stop_report import auto_stop_table, write_auto_stop_markdown

__all__ = ["aggregate", "auto_stop_table", "SUMMARY_COLUMNS", "write_sweep_report"]

SUMMARY_COLUMNS = [
    "mesh", "sigma", "label", "runs", "E_v_tau_mean", "E_v_tau_sd", "E_n_tau_mean",
    "E_n_tau_sd", "wins_E_v", "wins_E_n", "mean_rank_E_v", "mean_rank_E_n", "tau_mean",
]


def _sd(values):
    return statistics.stdev(values) if len(values) > 1 else 0.0


def _ranks(values: dict) -> dict:
    """Rank (1 = lowest) of each key's value; ties share the lower rank."""
    ordered = sorted(values.values())
    return {k: 1 + ordered.index(v) for k, v in values.items()}


def aggregate(rows) -> list[dict]:
    """Summary rows from the ``done`` rows of a store.

    A group is (mesh, sigma); a run is (group, seed). Wins and ranks compare the methods
    present in one run.

    Returns
    -------
    list of dict
        One per (mesh, sigma, method label), keys :data:`SUMMARY_COLUMNS`, sorted by mesh,
        sigma and mean E_n(τ).
    """
    runs = defaultdict(dict)  # (mesh, sigma, seed) -> label -> row
    for r in rows:
        runs[(r["mesh"], r["sigma"], r["seed"])][r["label"]] = r
    stats = defaultdict(lambda: defaultdict(list))
    for (mesh, sigma, _seed), by_label in runs.items():
        rank_v = _ranks({k: r["E_v_at_tau"] for k, r in by_label.items()})
        rank_n = _ranks({k: r["E_n_at_tau"] for k, r in by_label.items()})
        for label, r in by_label.items():
            s = stats[(mesh, sigma, label)]
            s["E_v"].append(r["E_v_at_tau"])
            s["E_n"].append(r["E_n_at_tau"])
            s["tau"].append(r["tau"])
            s["rank_v"].append(rank_v[label])
            s["rank_n"].append(rank_n[label])
            s["win_v"].append(rank_v[label] == 1)
            s["win_n"].append(rank_n[label] == 1)
    out = []
    for (mesh, sigma, label), s in stats.items():
        out.append({
            "mesh": mesh, "sigma": sigma, "label": label, "runs": len(s["E_v"]),
            "E_v_tau_mean": statistics.fmean(s["E_v"]), "E_v_tau_sd": _sd(s["E_v"]),
            "E_n_tau_mean": statistics.fmean(s["E_n"]), "E_n_tau_sd": _sd(s["E_n"]),
            "wins_E_v": sum(s["win_v"]), "wins_E_n": sum(s["win_n"]),
            "mean_rank_E_v": statistics.fmean(s["rank_v"]),
            "mean_rank_E_n": statistics.fmean(s["rank_n"]),
            "tau_mean": statistics.fmean(s["tau"]),
        })
    out.sort(key=lambda r: (r["mesh"], r["sigma"], r["E_n_tau_mean"]))
    return out


def write_summary_csv(summary, path) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(summary)
    atomic_write_text(path, buf.getvalue())
    return Path(path)


def plot_ranks(summary, path) -> Path:
    """Mean rank of each method by E_v(τ) and E_n(τ), one line per (mesh, sigma) group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_path

    labels = sorted({r["label"] for r in summary})
    groups = sorted({(r["mesh"], r["sigma"]) for r in summary})
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.45 * len(labels) + 2.5), sharey=True)
    for ax, key, name in ((axes[0], "mean_rank_E_v", "E_v(τ)"), (axes[1], "mean_rank_E_n", "E_n(τ)")):
        markers = "osD^vP*X"
        for gi, g in enumerate(groups):
            ranks = {r["label"]: r[key] for r in summary if (r["mesh"], r["sigma"]) == g}
            xs = [ranks.get(lbl, float("nan")) for lbl in labels]
            ys = [y + 0.25 * (gi - (len(groups) - 1) / 2) / max(len(groups), 1)
                  for y in range(len(labels))]
            ax.plot(xs, ys, markers[gi % len(markers)], ms=7, alpha=0.8,
                    label=f"{g[0]}, σ={g[1]:g}")
        ax.set_yticks(range(len(labels)), labels)
        ax.set_xlabel(f"mean rank by {name} (1 = best)")
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def headline_table(summary) -> list[dict]:
    """The best method of each (mesh, sigma) group by mean E_v(τ) and by mean E_n(τ)."""
    out = []
    for g in sorted({(r["mesh"], r["sigma"]) for r in summary}):
        rows = [r for r in summary if (r["mesh"], r["sigma"]) == g]
        bv = min(rows, key=lambda r: r["E_v_tau_mean"])
        bn = min(rows, key=lambda r: r["E_n_tau_mean"])
        out.append({"mesh": g[0], "sigma": g[1], "runs": bn["runs"],
                    "best_E_v": bv["label"], "E_v_tau": bv["E_v_tau_mean"],
                    "best_E_n": bn["label"], "E_n_tau": bn["E_n_tau_mean"]})
    return out


def write_sweep_report(store_path, out_dir, *, auto_stop_md=None, command: str = "") -> dict:
    """Write ``summary.csv``, ``ranks.png``, ``autostop.md`` and ``index.html`` for a store.

    ``autostop.md`` (and ``auto_stop_md``, a further path, e.g. AUTOSTOP.md) holds the goal
    tables of the automatic stop (:mod:`~meshsmooth.study.auto_stop_report`); ``command``
    is the command line named in it.

    Returns
    -------
    dict
        ``summary`` rows, ``headline`` rows and the written ``paths``.
    """
    from ..viz.report import write_report
    from .store import ResultStore

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with ResultStore(store_path) as store:
        rows = store.rows("done")
        counts = store.counts()
    summary = aggregate(rows)
    headline = headline_table(summary)
    paths = {"csv": write_summary_csv(summary, out / "summary.csv")}
    if summary:
        paths["ranks"] = plot_ranks(summary, out / "ranks.png")
    cols = SUMMARY_COLUMNS
    sections = [
        {"heading": "Sweep", "text": f"Store {Path(store_path).name}: "
            f"{counts.get('done', 0)} tasks done, {counts.get('failed', 0)} failed."},
        {"heading": "Best method per model and noise level",
         "table": {"columns": list(headline[0]) if headline else [],
                   "rows": [list(r.values()) for r in headline]}},
        {"heading": "All methods (mean ± sd over seeds)",
         "table": {"columns": cols, "rows": [[r[c] for c in cols] for r in summary]}},
    ]
    if rows:
        name = Path(store_path).name
        paths["autostop"] = write_auto_stop_markdown(rows, out / "autostop.md",
                                                     store_name=name, command=command)
        if auto_stop_md is not None:
            paths["auto_stop_md"] = write_auto_stop_markdown(rows, auto_stop_md,
                                                             store_name=name, command=command)
    for by, what in (("family", "per method family"), ("label", "per method")):
        auto = auto_stop_table(rows, by=by)
        if auto:
            sections.append({
                "heading": f"Automatic stop against τ, {what} (E_n(auto) / E_n(τ))",
                "text": "The automatic stop chooses the iteration count from the noisy mesh "
                        "alone (discrepancy principle, docs/choices.md); τ needs the clean "
                        "mesh. worse_than_noisy counts tasks where E_n(auto) > E_n(0).",
                "table": {"columns": list(auto[0]), "rows": [list(r.values()) for r in auto]}})
    if "ranks" in paths:
        sections.append({"heading": "Ranks", "images": [(paths["ranks"], "mean rank per method")]})
    paths["html"] = write_report(out / "index.html", title="meshsmooth sweep report",
                                 sections=sections)
    return {"summary": summary, "headline": headline, "paths": paths}
