"""``meshsmooth sweep-report STORE``: mean ± sd over seeds, win counts, ranks, CSV, HTML."""

from __future__ import annotations

from pathlib import Path

from .common import add_command


def register(sub) -> None:
    p = add_command(sub, "sweep-report", func=run, help="summarize a sweep's results store",
                    example="meshsmooth sweep-report small.sqlite --out small-report")
    p.add_argument("store", metavar="STORE", help="SQLite store written by 'meshsmooth sweep'")
    p.add_argument("--out", default="meshsmooth-sweep-report", metavar="DIR",
                   help="output folder")


def run(args) -> int:
    from ..errors import MeshsmoothError
    from ..study.sweep_report import write_sweep_report
    from .common import check_output_folder, print_table

    if not Path(args.store).is_file():
        raise MeshsmoothError(f"{args.store}: no such results store")
    check_output_folder(args.out)
    result = write_sweep_report(args.store, args.out)
    print_table(result["headline"], ["mesh", "sigma", "runs", "best_E_v", "E_v_tau",
                                     "best_E_n", "E_n_tau", "left_out"])
    capped = sum(r["runs_capped"] for r in result["summary"])
    if capped:
        print(f"{capped} runs stopped at their iteration cap before their minimum: they win "
              "no seed, and their methods are left out of the best (left_out)")
    print(f"report: {result['paths']['html']}")
    return 0
