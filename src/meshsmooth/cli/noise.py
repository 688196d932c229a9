"""``meshsmooth noise IN OUT --sigma S --seed K``: write a seeded noisy copy of a mesh."""

from __future__ import annotations

from .common import (add_command, add_format_option, check_output_mesh, check_streams,
                     load_mesh, messages_stream, output_name, save_mesh)


def register(sub) -> None:
    p = add_command(
        sub, "noise", func=run, help="add seeded Gaussian or impulsive noise to a mesh",
        description="Write OUT (a mesh file, or '-' for standard output): IN (a mesh file, "
                    "a built-in model name, or '-' for standard input) with seeded noise.",
        example="meshsmooth noise cad-part - --format ply --sigma 0.3 --seed 1 > noisy.ply")
    p.add_argument("input", metavar="IN", help="mesh file, built-in model name, or '-'")
    p.add_argument("output", metavar="OUT", help="output mesh file (never the input), or '-'")
    add_format_option(p, "IN or OUT")
    p.add_argument("--sigma", type=float, required=True,
                   help="amplitude in units of the mean edge length")
    p.add_argument("--direction", choices=["normal", "random"], default="normal",
                   help="along vertex normals or in random directions")
    p.add_argument("--fraction", type=float, default=1.0,
                   help="share of the vertices to move")
    p.add_argument("--kind", choices=["gaussian", "impulsive"], default="gaussian",
                   help="Gaussian lengths, or a fixed length with a random sign")
    p.add_argument("--seed", type=int, required=True, help="random seed (required)")


def run(args) -> int:
    from ..noise import add_noise

    check_streams(args, inputs=[("IN", args.input)], outputs=[("OUT", args.output)])
    check_output_mesh(args.output, args.input, stream=True)
    mesh = load_mesh(args.input, args.format)
    noisy = add_noise(mesh, sigma=args.sigma, direction=args.direction,
                      fraction=args.fraction, kind=args.kind, seed=args.seed)
    save_mesh(noisy, args.output, args.format)
    moved = int((noisy.V != mesh.V).any(axis=1).sum())
    print(f"wrote {output_name(args.output)}: moved {moved} of {mesh.n_vertices} vertices "
          f"({args.kind}, sigma {args.sigma:g} x mean edge length {mesh.mean_edge_length:.6g})",
          file=messages_stream(args.output))
    return 0
