"""``meshsmooth smooth IN OUT --method NAME --iterations N [...]``: smooth a mesh file."""

from __future__ import annotations

from .common import (add_command, add_format_option, check_output_mesh, check_streams,
                     load_mesh, messages_stream, output_name, save_mesh)


def register(sub) -> None:
    p = add_command(
        sub, "smooth", func=run,
        help="smooth a mesh with one of the methods (see 'meshsmooth methods')",
        description="Smooth IN (a mesh file, a built-in model name, or '-' for standard "
                    "input) and write OUT (a mesh file, or '-' for standard output).",
        example="meshsmooth smooth noisy.obj smoothed.obj --method taubin --weights "
                "cotangent --iterations 20",
    )
    p.add_argument("input", metavar="IN", help="mesh file, built-in model name, or '-'")
    p.add_argument("output", metavar="OUT", help="output mesh file (never the input), or '-'")
    add_format_option(p, "IN or OUT")
    p.add_argument("--method", required=True, help="smoothing method")
    p.add_argument("--weights", help="edge weights: uniform, inverse-distance or cotangent")
    p.add_argument("--iterations", type=_iterations, required=True, metavar="N|auto",
                   help="number of iterations, or 'auto' to choose it from the noisy mesh "
                        "alone (discrepancy principle, see docs/choices.md)")
    p.add_argument("--lambda", dest="lam", type=float, metavar="X", help="step size lambda")
    p.add_argument("--mu", type=float, metavar="X", help="Taubin's mu (negative)")
    p.add_argument("--dt", type=float, metavar="X",
                   help="mcf time step, in squared mean edge lengths")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="any other method parameter (repeatable)")
    p.add_argument("--fixed", metavar="FILE|IDS",
                   help="vertices to keep in place: a file of vertex indices (whitespace "
                        "separated) or a comma list such as 0,5,7")
    p.add_argument("--only", metavar="FILE|IDS",
                   help="smooth only these vertices (file or comma list); the rest stay fixed")
    p.add_argument("--feature-angle", type=float, metavar="DEG",
                   help="explicit filters: keep the vertices on edges whose face normals "
                        "differ by more than DEG degrees fixed")
    p.add_argument("--allow-unstable", action="store_true",
                   help="accept step sizes outside the method's stable range (a run that "
                        "diverges still stops with an error)")


def _iterations(text: str):
    """``--iterations``: a non-negative integer or ``auto``."""
    import argparse

    if text.strip().lower() == "auto":
        return "auto"
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer or 'auto', got {text!r}")
    return n


def vertex_ids(text: str, option: str) -> list[int]:
    """Vertex indices from ``--fixed``/``--only``: a file of whitespace-separated indices,
    or a comma list of them."""
    import os

    from ..errors import MeshsmoothError

    if os.path.isfile(text):
        try:
            with open(text, encoding="utf-8") as fh:
                lines = fh.read().splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise MeshsmoothError(f"{option} {text}: cannot read: {exc}") from None
        tokens = [(f"{text}:{n}", t) for n, line in enumerate(lines, 1) for t in line.split()]
    else:
        tokens = [(option, t.strip()) for t in text.split(",")]
    ids = []
    for where, token in tokens:
        try:
            ids.append(int(token))
        except ValueError:
            raise MeshsmoothError(
                f"{where}: expected a vertex index (or a file of them), got {token!r}"
            ) from None
    return ids


def selections(args) -> dict:
    """``fixed``/``only``/``feature_angle`` keywords from the command line."""
    out = {}
    if args.fixed is not None:
        out["fixed"] = vertex_ids(args.fixed, "--fixed")
    if args.only is not None:
        out["only"] = vertex_ids(args.only, "--only")
    if args.feature_angle is not None:
        out["feature_angle"] = args.feature_angle
    return out


def parse_params(args) -> dict:
    """Method parameters from ``--lambda/--mu/--dt`` and ``--param key=value``."""
    from ..methods.base import ParameterError

    params = {}
    for item in args.param:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--param expects KEY=VALUE, got {item!r}")
        params[key.strip()] = value.strip()
    for key in ("lam", "mu", "dt"):
        value = getattr(args, key)
        if value is not None:
            params[key] = value
    return params


def run(args) -> int:
    from ..methods import registry, smooth

    params = parse_params(args)
    # reject an unknown method, weighting or parameter, or an invalid value, before any work
    # (unstable values too), and an output that cannot be written
    registry.check_params(args.method, params, weights=args.weights,
                          allow_unstable=args.allow_unstable)
    check_streams(args, inputs=[("IN", args.input)], outputs=[("OUT", args.output)])
    check_output_mesh(args.output, args.input, stream=True)
    chosen = selections(args)
    mesh = load_mesh(args.input, args.format)
    out = smooth(mesh, method=args.method, iterations=args.iterations, weights=args.weights,
                 full_output=True, allow_unstable=args.allow_unstable, **chosen, **params)
    out, auto = out
    save_mesh(out, args.output, args.format)
    count = args.iterations if auto is None else (
        auto.iterations if auto.fraction == 1.0 else f"{auto.fraction:.3g} of {auto.iterations}")
    report = messages_stream(args.output)
    print(f"wrote {output_name(args.output)}: {args.method} x {count} "
          f"({out.n_vertices} vertices, {out.n_faces} faces)", file=report)
    if auto is not None:
        print(f"automatic stop: {auto}", file=report)
    return 0
