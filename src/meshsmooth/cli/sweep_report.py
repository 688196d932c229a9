"""``meshsmooth sweep-report STORE``: mean ± sd over seeds, win counts, ranks, CSV, HTML."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("sweep-report", help="summarize a sweep's results store")
    p.add_argument("store", metavar="STORE", help="SQLite store written by 'meshsmooth sweep'")
    p.add_argument("--out", default="meshsmooth-sweep-report", help="output folder")
    p.add_argument("--auto-stop-md", metavar="FILE.md", default=None,
                   help="also write the automatic stop's goal tables here (e.g. AUTOSTOP.md)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import MeshsmoothError
    from ..study.sweep_report import write_sweep_report
    from ..paths import check_output_file
    from .common import check_output_folder, print_table

    if not Path(args.store).is_file():
        raise MeshsmoothError(f"{args.store}: no such results store")
    check_output_folder(args.out)
    if args.auto_stop_md is not None:
        check_output_file(args.auto_stop_md, label="--auto-stop-md", inputs=[args.store])
    command = "meshsmooth sweep-report " + " ".join(
        [Path(args.store).name, "--out", Path(args.out).name]
        + (["--auto-stop-md", Path(args.auto_stop_md).name] if args.auto_stop_md else []))
    result = write_sweep_report(args.store, args.out, auto_stop_md=args.auto_stop_md,
                                command=command)
    print_table(result["headline"], ["mesh", "sigma", "runs", "best_E_v", "E_v_tau",
                                     "best_E_n", "E_n_tau"])
    auto = result["paths"].get("auto_stop_md") or result["paths"].get("autostop")
    if auto is not None:
        print(f"automatic stop: {auto}")
    print(f"report: {result['paths']['html']}")
    return 0
