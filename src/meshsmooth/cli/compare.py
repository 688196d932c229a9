"""``meshsmooth compare``: every method's E_v and E_n curves on one noisy mesh, τ, results at
τ and 5τ, figures and an HTML report (the protocol of Sec. 4 of the paper)."""

from __future__ import annotations

import sys
import warnings

from .common import add_command

DEFAULT_REFERENCE = "cad-part"


def register(sub) -> None:
    p = add_command(sub, "compare", func=run,
                    help="compare the smoothing methods on one noisy mesh",
                    example="meshsmooth compare fandisk.obj --sigma 0.2 --methods "
                            "laplacian,taubin:cotangent --out fandisk-report")
    p.add_argument("reference", nargs="?", default=DEFAULT_REFERENCE, metavar="REF",
                   help=f"reference (noise-free) mesh or built-in model (default {DEFAULT_REFERENCE})")
    p.add_argument("--noisy", metavar="NOISY",
                   help="noisy mesh, normally the reference with noise (same vertices and "
                        "faces); default: add noise")
    add_noise_options(p)
    p.add_argument("--methods", default="all",
                   help="'all', or a comma list of METHOD or METHOD:WEIGHTS (default all)")
    p.add_argument("--max-iterations", type=int, default=None, metavar="N",
                   help="stop every curve here (default 300)")
    add_param_option(p)
    p.add_argument("--out", default="meshsmooth-report", metavar="DIR", help="output folder")
    p.add_argument("--no-figures", action="store_true", help="write results.json/csv only")
    p.add_argument("--up", choices=["x", "y", "z"], default=None,
                   help="up axis of the renders (default: z for built-in models, y for files)")
    p.add_argument("--processes", type=int, default=None, metavar="N",
                   help="curves and figures run at a time, on N-1 worker processes and this "
                        "one (default: one per core; 1: all in this process, in turn)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def add_noise_options(p) -> None:
    p.add_argument("--sigma", type=float, default=0.3,
                   help="noise in mean edge lengths (default 0.3)")
    p.add_argument("--direction", choices=["normal", "random"], default="normal",
                   help="noise along the vertex normals or in random directions")
    p.add_argument("--fraction", type=float, default=1.0, help="fraction of vertices corrupted")
    p.add_argument("--kind", choices=["gaussian", "impulsive"], default="gaussian",
                   help="Gaussian lengths, or a fixed length with a random sign")
    p.add_argument("--seed", type=int, default=0, help="noise seed")


def add_param_option(p) -> None:
    p.add_argument("--param", action="append", default=[], metavar="METHOD.NAME=VALUE",
                   help="a method parameter, e.g. taubin.lam=0.5 (repeatable)")


def with_params(variants, method_params: dict) -> list:
    """``(method, weights)`` variants as ``(method, weights, params)``, each method with
    its parameters from ``method_params``; a method given parameters must be among them."""
    from ..errors import MeshsmoothError

    missing = sorted(set(method_params) - {v[0] for v in variants})
    if missing:
        raise MeshsmoothError(f"--param {missing[0]}.*: {missing[0]} is not among the "
                              "compared methods")
    return [(m, w, dict(method_params.get(m, {}))) for m, w in variants]


def parse_variants(text: str):
    """``'all'`` or ``'laplacian,taubin:cotangent'`` -> list of (method, weights)."""
    from ..errors import MeshsmoothError
    from ..methods import registry

    if text.strip() == "all":
        return registry.default_variants()
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, weights = item.partition(":")
        out.append(registry.check_variant(name, weights or None))
    if not out:
        raise MeshsmoothError("--methods names no method")
    return out


def run(args) -> int:
    from ..methods import registry
    from ..study.compare import DEFAULT_MAX_ITERATIONS
    from .common import check_iterations_option, check_output_folder, load_mesh, print_table

    from ..errors import MeshsmoothError
    from ..study.jobs import pool_for

    max_it = DEFAULT_MAX_ITERATIONS if args.max_iterations is None else args.max_iterations
    check_iterations_option(max_it)
    if args.processes is not None and args.processes < 1:
        raise MeshsmoothError(f"--processes must be at least 1, got {args.processes}")
    check_output_folder(args.out)
    method_params = registry.parse_param_options(args.param)
    variants = with_params(parse_variants(args.methods), method_params)
    reference = load_mesh(args.reference)
    noisy = load_mesh(args.noisy) if args.noisy else None
    # the workers start while the noise is added
    pool = pool_for(args.processes, len(variants), start=True)
    try:
        comparison, paths = _compare(args, variants, method_params, max_it, pool, reference,
                                     noisy)
    except BaseException:
        if pool is not None:  # an error or Ctrl-C: leave the running curves behind
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    if pool is not None:
        pool.shutdown()
    rows = [{"method": r.label, "tau": r.tau, "E_v(0)": r.E_v[0], "E_v(tau)": r.E_v_at_tau,
             "E_n(0)": r.E_n[0], "E_n(tau)": r.E_n_at_tau, "E_n(5tau)": r.E_n_at_5tau if r.at_5tau_valid else f"({r.ended} at t={r.ended_at})",
             "s/it": r.seconds_per_iteration} for r in comparison.results]
    print_table(rows, list(rows[0]))
    print(f"results: {paths['json']}" + (f"\nreport:  {paths['html']}" if "html" in paths else ""))
    return 0


def _compare(args, variants, method_params, max_it, pool, reference, noisy):
    """The comparison of ``run`` and the paths of what it wrote, on ``pool`` (or here);
    ``noisy`` None: the reference with the noise of the options."""
    from ..noise import add_noise
    from ..study.compare import compare
    from ..study.report import default_up_axis, write_comparison

    description = {"reference": args.reference, "method_params": method_params}
    if noisy is not None:
        description["noisy"] = args.noisy
        if (noisy.n_vertices, noisy.n_faces) != (reference.n_vertices, reference.n_faces):
            warnings.warn(
                f"{args.noisy} has {noisy.n_vertices} vertices and {noisy.n_faces} faces, the "
                f"reference {reference.n_vertices} and {reference.n_faces}: not a noisy copy "
                "of it (the metrics still compare the surfaces)", stacklevel=1)
    else:
        noisy = add_noise(reference, sigma=args.sigma, direction=args.direction,
                          fraction=args.fraction, kind=args.kind, seed=args.seed)
        description["noisy"] = (f"{args.kind} noise, sigma {args.sigma:g} mean edge lengths, "
                                f"direction {args.direction}, fraction {args.fraction:g}, "
                                f"seed {args.seed}")
        description["noise"] = {"sigma": args.sigma, "direction": args.direction,
                                "fraction": args.fraction, "kind": args.kind, "seed": args.seed}
    comparison = compare(reference, noisy, variants=variants, max_iterations=max_it,
                         description=description, progress=not args.quiet, executor=pool)
    if not args.quiet:
        print("writing figures and report ...", file=sys.stderr)
    paths = write_comparison(comparison, args.out, figures=not args.no_figures,
                             up=args.up or default_up_axis(args.reference), executor=pool)
    return comparison, paths
