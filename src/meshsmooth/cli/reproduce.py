"""``meshsmooth reproduce``: rerun the paper's experiments over seeds and noise levels and
decide its findings."""

from __future__ import annotations


def register(sub) -> None:
    from .compare import add_param_option

    p = sub.add_parser("reproduce", help="rerun the paper's experiments and decide its findings")
    p.add_argument("--out", default="meshsmooth-reproduce", metavar="DIR", help="output folder")
    p.add_argument("--sharp", metavar="PATH", help="sharp-feature model (default: cad-part)")
    p.add_argument("--bunny", metavar="PATH",
                   help="irregular organic model (default: irregular-bunny)")
    p.add_argument("--quick", action="store_true",
                   help="one seed, the middle noise level, normal noise only")
    p.add_argument("--seeds", metavar="LIST", help="comma list of noise seeds (default 1-5)")
    p.add_argument("--max-iterations", type=int, default=None, metavar="N",
                   help="one cap for every curve (default: 300, the sphere's extended to 600 "
                        "while a minimum is not certain)")
    add_param_option(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this Dask scheduler (needs meshsmooth[dask])")
    where.add_argument("--workers", type=int, metavar="N",
                       help="start a local Dask cluster of N worker processes")
    where.add_argument("--processes", type=int, metavar="N",
                       help="local worker processes (default: one per core; 1: in this process)")
    p.add_argument("--restart", action="store_true",
                   help="rerun every curve instead of resuming from DIR/reproduce.sqlite")
    p.add_argument("--no-figures", action="store_true", help="claims and results only")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def _seeds(text):
    from ..errors import MeshsmoothError

    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise MeshsmoothError(f"--seeds expects a comma list of integers, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise MeshsmoothError(f"--seeds expects non-negative integers, got {text!r}")
    return seeds


def run(args) -> int:
    from ..errors import MeshsmoothError
    from ..methods.registry import parse_param_options
    from ..study.reproduce import write_reproduction
    from .common import check_iterations_option, check_output_folder

    if args.max_iterations is not None:
        check_iterations_option(args.max_iterations)
    for name in ("workers", "processes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise MeshsmoothError(f"--{name} must be at least 1, got {getattr(args, name)}")
    check_output_folder(args.out)
    method_params = parse_param_options(args.param)
    seeds = _seeds(args.seeds) if args.seeds else None
    result = write_reproduction(
        args.out, sharp=args.sharp, bunny=args.bunny, quick=args.quick, seeds=seeds,
        method_params=method_params, max_iterations=args.max_iterations,
        processes=args.processes, workers=args.workers, scheduler=args.scheduler,
        resume=not args.restart, progress=not args.quiet, figures=not args.no_figures)
    for c in result["claims"]:
        print(f"{c['id']}. [{c['verdict']}] {c['claim']} — {c['reading']}")
        print(f"   {c['evidence']}")
    s = result["summary"]
    print(f"claims: {result['paths']['claims']}  ({s['total']} curves, {s['skipped']} resumed, "
          f"{s['failed']} failed; {result['seconds']:.1f} s, curves {s['cpu_seconds']:.0f} s "
          "of CPU time)")
    return 1 if s["failed"] else 0
