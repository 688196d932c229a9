"""The automatic stop against τ over a sweep: the goal table of AUTOSTOP.md.

For every ``done`` task of a store the ratio E_n(auto) / E_n(τ) is read on the task's E_n
curve, at the iteration the automatic stop (:mod:`meshsmooth.autostop`) chooses. When the
store holds the task's discrepancy curve D(t) and noise estimate (``curve_D``,
``auto_noise``: stores written since they were added), the stop is decided again on that
curve by :func:`meshsmooth.autostop.decide` with the method's current constants: exactly
the iteration :meth:`~meshsmooth.methods.base.Smoother.run_auto` stops at (D depends only
on the iterates, which do not depend on the criterion), so that a change of the criterion
is measured without running the curves again. Otherwise the recorded ``auto_iterations``
is used.

The goal: median E_n(auto) / E_n(τ) ≤ :data:`GOAL_MEDIAN`, 90th percentile ≤
:data:`GOAL_P90`, and no task whose E_n(auto) exceeds the noisy input's E_n(0).
"""

from __future__ import annotations

import datetime as _dt
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text

__all__ = ["GOAL_MEDIAN", "GOAL_P90", "auto_stop_ratios", "auto_stop_table",
           "auto_stop_markdown"]

#: The goal's bound on the median of E_n(auto) / E_n(τ).
GOAL_MEDIAN = 1.10
#: The goal's bound on the 90th percentile of E_n(auto) / E_n(τ).
GOAL_P90 = 1.30


def _method(name: str):
    from ..methods import registry

    try:
        return registry.get(name)
    except Exception:  # noqa: BLE001 - a method no longer installed: its recorded stop
        return None


def _stop(row: dict) -> tuple[int | None, str | None]:
    """The automatic stop of one stored task: (iteration, criterion), None beyond its curve."""
    from ..autostop import decide

    cls = _method(row["method"])
    D, noise = row.get("curve_D"), row.get("auto_noise")
    if cls is None or not D or noise is None:
        return row.get("auto_iterations"), row.get("auto_criterion")
    if cls.auto_stop_factor is None:
        n = cls.default_iterations or 0
        return (n, "schedule") if n < len(D) else (None, None)
    found = decide(D, cls.auto_stop_factor * noise, plateau=cls.auto_plateau,
                   partial=getattr(cls, "auto_partial_step", False))
    return found if found is not None else (None, None)


def auto_stop_ratios(rows) -> list[dict]:
    """One record per task: ``label``, ``method``, ``family``, ``case`` (the pair's name, or
    ``σ=S direction``), ``auto`` (iteration), ``criterion``, ``ratio`` = E_n(auto) / E_n(τ)
    and ``worse`` (E_n(auto) > E_n(0)); ``ratio`` and ``worse`` are None when the stop lies
    beyond the stored curve (or is a ``"partial"`` first step the task's run did not
    record)."""
    out = []
    for r in rows:
        cls = _method(r["method"])
        t, criterion = _stop(r)
        E_n = r.get("curve_E_n") or []
        if criterion == "partial":  # not on the curve: recorded by a run with this rule
            value = r.get("E_n_at_auto") if r.get("auto_criterion") == "partial" else None
        elif t is not None and t < len(E_n):
            value = E_n[t]
        elif t is not None and t == r.get("auto_iterations"):
            value = r.get("E_n_at_auto")
        else:
            value = None
        ok = value is not None and r.get("E_n_at_tau")
        case = (r["mesh"].split("/")[0] if r.get("direction") == "given"
                else f"{r['mesh']} σ={r['sigma']:g} {r['direction']}")
        out.append({
            "label": r["label"], "method": r["method"],
            "family": cls.family if cls is not None else "other", "case": case,
            "auto": t, "criterion": criterion or "beyond the curve",
            "ratio": value / r["E_n_at_tau"] if ok else None,
            "worse": bool(value > r["E_n_0"]) if value is not None else None,
        })
    return out


def _stats(records) -> dict:
    ratios = np.array([x["ratio"] for x in records if x["ratio"] is not None], dtype=float)
    worse = sum(1 for x in records if x["worse"])
    missing = sum(1 for x in records if x["ratio"] is None)
    if len(ratios) == 0:
        return {"tasks": len(records), "missing": missing, "median": None, "p90": None,
                "max": None, "worse_than_noisy": worse, "goal_met": False}
    median, p90 = float(np.median(ratios)), float(np.percentile(ratios, 90))
    return {"tasks": len(records), "missing": missing, "median": median, "p90": p90,
            "max": float(ratios.max()), "worse_than_noisy": worse,
            "goal_met": bool(median <= GOAL_MEDIAN and p90 <= GOAL_P90 and worse == 0
                             and missing == 0)}


def auto_stop_table(rows, *, by: str = "label") -> list[dict]:
    """The distribution of E_n(auto) / E_n(τ) per group and over all tasks.

    Parameters
    ----------
    rows : list of dict
        ``done`` rows of a results store.
    by : {"label", "family", "case", "criterion"}
        The grouping (method variant, method family, noisy mesh, or the criterion that
        stopped the run).

    Returns
    -------
    list of dict
        One per group, then ``"all"``: ``tasks``, ``missing`` (the stop beyond the stored
        curve), ``median``, ``p90``, ``max``, ``worse_than_noisy`` and ``goal_met``.
    """
    records = auto_stop_ratios(rows)
    groups = defaultdict(list)
    for x in records:
        groups[str(x[by])].append(x)
    out = [{by: key, **_stats(groups[key])} for key in sorted(groups)]
    if out:
        out.append({by: "all", **_stats(records)})
    return out


def _cell(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def _markdown_table(rows) -> list[str]:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(r[c]) for c in cols) + " |" for r in rows]
    return lines


def auto_stop_markdown(rows, *, store_name: str, command: str = "") -> str:
    """AUTOSTOP.md's goal tables (overall, per family, per method, per noisy mesh and per
    criterion) for the ``done`` rows of a store."""
    overall = auto_stop_table(rows, by="family")
    total = overall[-1] if overall else _stats([])
    lines = [
        "# The automatic stop against τ", "",
        f"Generated by `meshsmooth sweep-report` from the store {store_name} on "
        f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC; the store is written by "
        "`meshsmooth sweep CONFIG.toml --store STORE` (the goal's configuration: "
        "`examples/sweep-autostop.toml`)"
        + (f", the tables by\n\n```bash\n{command}\n```\n" if command else "."),
        "",
        "`--iterations auto` chooses the iteration count from the noisy mesh alone "
        "(docs/choices.md, \"Stopping without the clean mesh\"); τ (eq. 6 of the paper) needs "
        "the clean mesh. Each task is one method's E_n curve on one noisy mesh; the ratio is "
        "E_n at the automatic stop over E_n at τ, both read on that curve (a partial first "
        "step lies between two iterations: its E_n is the one the task's run recorded); the "
        "stop is decided "
        "on the task's stored D(t) with the current constants (`meshsmooth.autostop.decide`, "
        "the rule `run_auto` applies). "
        "`worse_than_noisy` counts tasks with E_n(auto) > E_n(0); `missing`, tasks whose "
        "stop lies beyond the stored curve.", "",
        f"Goal: median ≤ {GOAL_MEDIAN:.2f}, 90th percentile ≤ {GOAL_P90:.2f}, never worse "
        f"than the noisy input. Over all {total['tasks']} tasks: median {_cell(total['median'])}, "
        f"p90 {_cell(total['p90'])}, {total['worse_than_noisy']} worse than the noisy input: "
        f"goal {'met' if total['goal_met'] else 'not met'}.", "",
    ]
    if not rows:
        return "\n".join(lines)
    for heading, by in (("Per method family", "family"), ("Per method", "label"),
                        ("Per noisy mesh", "case"), ("Per stopping criterion", "criterion")):
        lines += [f"## {heading}", "", *_markdown_table(auto_stop_table(rows, by=by)), ""]
    return "\n".join(lines)


def write_auto_stop_markdown(rows, path, *, store_name: str, command: str = "") -> Path:
    atomic_write_text(path, auto_stop_markdown(rows, store_name=store_name, command=command))
    return Path(path)
