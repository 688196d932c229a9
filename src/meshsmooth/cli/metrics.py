"""``meshsmooth metrics REF TEST [--json] [--field-out err.ply]``: E_v and E_n of a test mesh
against a reference, and optionally TEST with its per-vertex distance field for MeshLab."""

from __future__ import annotations

import json

from .common import (add_command, add_format_option, add_mesh_argument, check_output_mesh,
                     check_streams, load_mesh)


def register(sub) -> None:
    p = add_command(
        sub, "metrics", func=run,
        help="error metrics E_v and E_n (eqs. 4, 5 of the paper) of TEST against REF",
        example="meshsmooth metrics fandisk.obj smoothed.obj --json")
    add_mesh_argument(p, "ref", help="reference mesh file, built-in model name, or '-'")
    add_mesh_argument(p, "test", help="test mesh file, built-in model name, or '-' "
                                      "(one of REF and TEST at most)")
    add_format_option(p, "REF or TEST")
    p.add_argument("--json", action="store_true", help='print {"E_v": ..., "E_n": ...}')
    p.add_argument("--ties", choices=["best", "first"], default="best",
                   help="E_n: among reference faces equally close to a test face centroid, "
                        "take the best-matching normal or the index's first pick")
    p.add_argument("--field-out", metavar="FILE.ply",
                   help="also write TEST with each vertex's distance to REF (E_v's field) as "
                        "PLY vertex quality and RGB colours (MeshLab: Color > Per Vertex)")
    p.add_argument("--colormap", default="viridis", metavar="NAME",
                   help="matplotlib colormap of --field-out, 0 to the largest distance "
                        "(default: viridis)")


def run(args) -> int:
    from ..metrics import Reference

    check_streams(args, inputs=[("REF", args.ref), ("TEST", args.test)])
    if args.field_out is not None:
        check_output_mesh(args.field_out, args.ref, args.test, label="--field-out")
        if not args.field_out.lower().endswith(".ply"):
            from ..errors import MeshsmoothError

            raise MeshsmoothError(f"--field-out {args.field_out}: must end in .ply (the "
                                  "format with per-vertex quality and colours)")
        _check_colormap(args.colormap)
    ref = Reference(load_mesh(args.ref, args.format), ties=args.ties)
    test = load_mesh(args.test, args.format)
    values = ref.metrics(test)
    if args.field_out is not None:
        from ..error_field import write_error_field

        write_error_field(args.field_out, test, ref.vertex_distances(test), cmap=args.colormap)
    if args.json:
        print(json.dumps(values))
    else:
        for key, value in values.items():
            print(f"{key}  {value:.6g}")
    if args.field_out is not None:
        import sys

        print(f"wrote {args.field_out}: per-vertex distance as quality, {args.colormap} "
              "colours", file=sys.stderr if args.json else sys.stdout)
    return 0


def _check_colormap(name: str) -> None:
    from matplotlib import colormaps

    from ..errors import UnknownNameError

    if name not in colormaps:
        raise UnknownNameError(f"--colormap: unknown matplotlib colormap {name!r} "
                               "(e.g. viridis, inferno, coolwarm)")
