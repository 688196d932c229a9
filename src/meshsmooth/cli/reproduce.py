"""``meshsmooth reproduce``: rerun the paper's experiments and check its findings."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's experiments and check its findings")
    p.add_argument("--out", default="meshsmooth-reproduce", metavar="DIR", help="output folder")
    p.add_argument("--sharp", metavar="PATH", help="sharp-feature model (default: cad-part)")
    p.add_argument("--bunny", metavar="PATH", help="irregular organic model (default: blob)")
    p.add_argument("--max-iterations", type=int, default=300, metavar="N")
    p.add_argument("--no-figures", action="store_true", help="claims and results only")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..study.reproduce import write_reproduction
    from .common import check_iterations_option, check_output_folder

    check_iterations_option(args.max_iterations)
    check_output_folder(args.out)
    result = write_reproduction(args.out, sharp=args.sharp, bunny=args.bunny,
                                max_iterations=args.max_iterations, progress=not args.quiet,
                                figures=not args.no_figures)
    for c in result["claims"]:
        print(f"{c['id']}. [{'holds' if c['holds'] else 'does not hold'}] {c['claim']}")
        print(f"   {c['evidence']}")
    print(f"claims: {result['paths']['claims']}  ({result['seconds']:.1f} s)")
    return 0
