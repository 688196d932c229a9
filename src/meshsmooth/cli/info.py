"""``meshsmooth info MESH [--json]``: counts, defects and sizes of a mesh."""

from __future__ import annotations

import json

from .common import add_command, add_format_option, check_streams, load_mesh


def register(sub) -> None:
    p = add_command(sub, "info", func=run,
                    help="describe a mesh: counts, boundaries, defects, sizes",
                    example="meshsmooth info fandisk.obj --json")
    p.add_argument("mesh", metavar="MESH", help="mesh file, built-in model name, or '-'")
    add_format_option(p, "MESH")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    import math
    import warnings

    import numpy as np

    check_streams(args, inputs=[("MESH", args.mesh)])
    mesh = load_mesh(args.mesh, args.format)
    with np.errstate(over="ignore", invalid="ignore"):
        summary = mesh.summary()
    if not all(math.isfinite(v) for v in summary.values() if isinstance(v, float)):
        warnings.warn(f"{args.mesh}: coordinates up to {np.abs(mesh.V).max():.3g} overflow "
                      "float64 in the edge lengths and sizes", stacklevel=1)
    if args.json:  # strict JSON: an overflowed size is null
        print(json.dumps({k: None if isinstance(v, float) and not math.isfinite(v) else v
                          for k, v in summary.items()}, allow_nan=False))
    else:
        width = max(map(len, summary))
        for key, value in summary.items():
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key.replace('_', ' '):<{width}}  {text}")
    return 0
