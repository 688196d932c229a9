"""Helpers shared by the sub-commands: their parsers (help with defaults and an example),
meshes in and out (``-`` for standard input and output), output checks and tables."""

from __future__ import annotations

import argparse
import sys

#: The path that stands for standard input (an input) or standard output (an output).
STDIO = "-"

#: Formats a mesh read from standard input or written to standard output may have.
STREAM_FORMATS = ("obj", "ply", "stl", "off")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that shows each option's default (``(default: ...)``) unless its text already
    speaks of it, it has none (None, False, an empty list) or it is a flag; the description
    and the example below the options keep their lines."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False
                or default == [] or default is argparse.SUPPRESS or action.nargs == 0
                or not (action.option_strings or action.nargs in ("?", "*"))):
            return text
        return f"{text} (default: %(default)s)"


def add_command(sub, name: str, *, help: str, example: str, func, description: str | None = None):
    """Add the parser of one sub-command and return it.

    Parameters
    ----------
    sub : argparse subparsers action
    name : str
        The sub-command.
    help : str
        One line for ``meshsmooth --help``; also the description unless ``description``.
    example : str
        One command line, shown below the options (``example: meshsmooth ...``).
    func : callable
        ``func(args) -> int``, run by :func:`meshsmooth.cli.main`.
    """
    p = sub.add_parser(name, help=help, description=description or help,
                       epilog=f"example:\n  {example}", formatter_class=HelpFormatter)
    p.set_defaults(func=func)
    return p


def add_executor_options(p, *, processes: str) -> None:
    """``--scheduler``, ``--workers`` and ``--processes``: where the tasks of a sweep run
    (one of them at most); ``processes`` is the help of ``--processes``."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this Dask scheduler (needs meshsmooth[dask])")
    where.add_argument("--workers", type=int, metavar="N",
                       help="start a local Dask cluster of N worker processes")
    where.add_argument("--processes", type=int, metavar="N", help=processes)


def add_format_option(p, what: str) -> None:
    """``--format``: the format of ``-`` (standard input or output)."""
    p.add_argument("--format", choices=STREAM_FORMATS, type=str.lower,
                   help=f"format of {what} given as '-' (required with '-'; files take "
                        "theirs from the extension)")


def check_streams(args, *, inputs=(), outputs=()) -> None:
    """Check the use of ``-`` before any work: ``--format`` given with ``-`` and only then,
    one input at most from standard input, standard input not a terminal, and no binary
    mesh written to a terminal.

    Parameters
    ----------
    args : argparse.Namespace
        With ``format``.
    inputs, outputs : sequence of (label, value)
        The command's mesh arguments, e.g. ``[("IN", args.input)]``.

    Raises
    ------
    MeshsmoothError
    """
    from ..errors import MeshsmoothError
    from ..io import is_binary

    read = [label for label, value in inputs if value == STDIO]
    written = [label for label, value in outputs if value == STDIO]
    if (read or written) and args.format is None:
        raise MeshsmoothError(f"{(read + written)[0]} is '-': give --format "
                              f"({', '.join(STREAM_FORMATS)}), the format of the mesh "
                              f"{'read from standard input' if read else 'written to standard output'}")
    if args.format is not None and not (read or written):
        raise MeshsmoothError("--format is the format of '-' (standard input or output); "
                              "files take theirs from the extension")
    if len(read) > 1:
        raise MeshsmoothError(f"{' and '.join(read)} are both '-': only one mesh can come "
                              "from standard input")
    if read and sys.stdin is None:
        raise MeshsmoothError(f"{read[0]} is '-' but there is no standard input")
    if read and sys.stdin.isatty():
        raise MeshsmoothError(f"{read[0]} is '-' but standard input is a terminal: pipe a "
                              "mesh into it")
    if written and is_binary(args.format) and sys.stdout is not None and sys.stdout.isatty():
        raise MeshsmoothError(f"{written[0]} is '-': refusing to write binary {args.format} "
                              "to a terminal (redirect standard output)")


def add_mesh_argument(parser, name: str = "mesh", help: str = "mesh file or built-in model name"):
    parser.add_argument(name, metavar=name.upper(), help=help)


def load_mesh(spec: str, format: str | None = None):
    """Load a mesh file, build the built-in model of that name (see
    :func:`meshsmooth.models.resolve`), or read standard input in ``format`` when ``spec``
    is ``-``."""
    if spec == STDIO:
        from ..io import loads

        return loads(sys.stdin.buffer.read(), format=format, name="<stdin>")
    from ..models import resolve

    return resolve(spec)


def save_mesh(mesh, path: str, format: str | None = None) -> None:
    """Write ``mesh`` to ``path`` (atomically), or to standard output in ``format`` when
    ``path`` is ``-`` (built whole in memory first, so an error writes nothing)."""
    from ..io import dumps, save

    if path != STDIO:
        save(mesh, path)
        return
    data = dumps(mesh, format=format, name="<stdout>")
    sys.stdout.flush()
    sys.stdout.buffer.write(data)
    sys.stdout.buffer.flush()


def messages_stream(*outputs):
    """Where a command prints what it did: standard error when one of its outputs is
    standard output (which then holds the mesh), else standard output."""
    return sys.stderr if STDIO in outputs else sys.stdout


def output_name(path: str) -> str:
    """How messages call an output: its path, or ``standard output`` for ``-``."""
    return "standard output" if path == STDIO else path


def check_output_folder(path: str, label: str = "--out") -> None:
    """Fail early (before any work) if ``--out`` cannot be a folder to write to."""
    from ..paths import check_output_folder as check

    check(path, label=label)


def check_output_mesh(path: str, *inputs: str, label: str = "OUT", stream: bool = False) -> None:
    """Fail early (before any work) if the mesh file ``path`` cannot be written: unknown
    extension, missing or read-only folder, a folder, or one of ``inputs``. With ``stream``,
    ``-`` is standard output (checked by :func:`check_streams`)."""
    from ..io import FORMATS

    if stream and path == STDIO:
        return
    from ..paths import check_output_file

    check_output_file(path, label=label, suffixes=FORMATS, inputs=inputs)


def check_iterations_option(n: int) -> None:
    """``--max-iterations`` must be at least 1."""
    from ..errors import MeshsmoothError

    if n < 1:
        raise MeshsmoothError(f"--max-iterations must be at least 1, got {n}")


def print_table(rows: list[dict], columns: list[str], file=None) -> None:
    """Print dictionaries as an aligned plain-text table."""
    file = file or sys.stdout
    cells = [[_fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
              for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths)), file=file)
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)), file=file)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
