"""The ``meshsmooth`` command line: thin wrappers that parse arguments and call the library.

Each sub-command lives in its own module with a ``register(subparsers)`` function that adds
its parser and sets ``func``; heavy imports happen inside ``func`` so that ``--help`` stays
fast. Expected errors print one line on stderr and exit with code 2: a
:class:`~meshsmooth.errors.MeshsmoothError` (bad input, an unknown name) or an ``OSError``
(a file that cannot be read or written). Every other exception is a bug and shows its
traceback. Warnings print one line each (``meshsmooth: warning: ...``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

# sub-command modules, in the order of ``meshsmooth --help``
COMMANDS = [
    "compare", "reproduce", "smooth", "methods", "noise", "metrics", "info", "models",
    "sweep", "sweep-report",
]


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line errors of the other expected errors (exit code 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Version(argparse.Action):
    """``--version``: the package metadata is read only when asked for (reading it costs
    more than the rest of ``--help``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"meshsmooth {__version__}")
        parser.exit(0)


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser of the command line, with the sub-commands ``commands`` (default: all of
    :data:`COMMANDS`, in that order)."""
    parser = _Parser(
        prog="meshsmooth",
        description="Smooth triangle meshes and compare smoothing methods quantitatively.",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="show the version of meshsmooth and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS if commands is None else commands:
        importlib.import_module(f"{__name__}.{name.replace('-', '_')}").register(sub)
    return parser


def _named_command(argv: list[str]) -> list[str] | None:
    """``[command]`` when the command line starts with the name of one, else None (all).

    Such a command line parses the same with the parser of that command alone, so the other
    commands' modules and parsers are not built (about half of the parser's start-up)."""
    return [argv[0]] if argv and argv[0] in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    from ..errors import MeshsmoothError

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_named_command(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except (MeshsmoothError, OSError) as exc:
        print(f"meshsmooth: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("meshsmooth: interrupted", file=sys.stderr)
        return 130


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"meshsmooth: warning: {message}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
