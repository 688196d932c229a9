"""``meshsmooth metrics REF TEST [--json]``: E_v and E_n of a test mesh against a reference."""

from __future__ import annotations

import json

from .common import add_mesh_argument, load_mesh


def register(sub) -> None:
    p = sub.add_parser(
        "metrics", help="error metrics E_v and E_n (eqs. 4, 5 of the paper) of TEST against REF"
    )
    add_mesh_argument(p, "ref", help="reference mesh file or built-in model name")
    add_mesh_argument(p, "test", help="test mesh file or built-in model name")
    p.add_argument("--json", action="store_true", help='print {"E_v": ..., "E_n": ...}')
    p.add_argument("--ties", choices=["best", "first"], default="best",
                   help="E_n: among reference faces equally close to a test face centroid, "
                        "take the best-matching normal (default) or the index's first pick")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..metrics import Reference

    values = Reference(load_mesh(args.ref), ties=args.ties).metrics(load_mesh(args.test))
    if args.json:
        print(json.dumps(values))
    else:
        for key, value in values.items():
            print(f"{key}  {value:.6g}")
    return 0
