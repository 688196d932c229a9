"""``meshsmooth --help``: the defaults and one example per command; ``--version`` from the
package metadata."""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from meshsmooth.cli import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]


def subparsers() -> dict:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_shows_one_example_that_parses(name):
    p = subparsers()[name]
    text = p.format_help()
    tail = text.split("\nexample:\n", 1)
    assert len(tail) == 2, f"{name}: no example"
    lines = [line.strip() for line in tail[1].strip().splitlines()]
    assert len(lines) == 1 and lines[0].startswith(f"meshsmooth {name} ")
    words = shlex.split(lines[0])
    words = words[:next((i for i, w in enumerate(words) if w in (">", "|", "<")), len(words))]
    args = build_parser().parse_args(words[1:])  # a valid command line of that command
    assert args.command == name and callable(args.func)
    # main() builds the parser of the named command alone: same arguments, same help
    alone = build_parser([name])
    assert vars(alone.parse_args(words[1:])) == vars(args)
    only = next(a for a in alone._actions if isinstance(a, argparse._SubParsersAction))
    assert list(only.choices) == [name] and only.choices[name].format_help() == text


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_with_a_default_shows_it(name):
    p = subparsers()[name]
    for action in p._actions:
        if (not action.option_strings or action.nargs == 0 or action.default is None
                or action.default == [] or action.help is argparse.SUPPRESS):
            continue
        shown = p._get_formatter()._expand_help(action)
        assert "default" in shown, f"{name} {action.option_strings[0]}: {shown!r}"
        if "(default: " in shown and "%(default)" not in (action.help or ""):
            assert f"(default: {action.default})" in shown  # the parser's own value


def test_the_help_of_a_command_shows_the_real_defaults():
    text = subparsers()["noise"].format_help()
    assert "(default: normal)" in " ".join(text.split())
    assert "(default: 1.0)" in text and "(default: gaussian)" in " ".join(text.split())


def test_version_is_the_package_metadata_and_pyprojects():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, "-m", "meshsmooth", "--version"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    installed = importlib.metadata.version("meshsmooth")
    assert out.stdout.strip() == f"meshsmooth {installed}"
    import meshsmooth

    assert meshsmooth.__version__ == installed
    with open(ROOT / "pyproject.toml", "rb") as fh:
        assert tomllib.load(fh)["project"]["version"] == installed


def test_without_metadata_the_version_is_read_from_pyproject(tmp_path):
    from meshsmooth._version import UNKNOWN, _from_pyproject

    (tmp_path / "pyproject.toml").write_text('[project]\nname = "meshsmooth"\nversion = "9.8.7"\n')
    assert _from_pyproject(tmp_path / "pyproject.toml") == "9.8.7"
    (tmp_path / "other.toml").write_text('[project]\nname = "other"\nversion = "1.0"\n')
    assert _from_pyproject(tmp_path / "other.toml") == UNKNOWN
    assert _from_pyproject(tmp_path / "missing.toml") == UNKNOWN
