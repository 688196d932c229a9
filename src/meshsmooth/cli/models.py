"""``meshsmooth models [NAME OUT]``: list the built-in models, or write one to a file."""

from __future__ import annotations

from .common import add_command, check_output_mesh


def register(sub) -> None:
    p = add_command(sub, "models", func=run,
                    help="list the built-in models, or write one to a file",
                    example="meshsmooth models cad-part part.obj")
    p.add_argument("name", nargs="?", help="model to write")
    p.add_argument("out", nargs="?", help="output file (.obj, .ply, .stl, .off)")


def run(args) -> int:
    from .. import models

    if args.name is None:
        for name, desc in models.describe().items():
            m = models.get(name)
            print(f"{name:<10} {m.n_vertices:>6} vertices {m.n_faces:>6} faces  {desc}")
        return 0
    if args.out is None:
        from ..errors import MeshsmoothError

        raise MeshsmoothError(f"give an output file to write model {args.name!r} to")
    check_output_mesh(args.out)
    mesh = models.get(args.name)
    from ..io import save

    save(mesh, args.out)
    print(f"wrote {args.name} ({mesh.n_vertices} vertices, {mesh.n_faces} faces) to {args.out}")
    return 0
