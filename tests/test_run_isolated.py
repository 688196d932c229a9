"""``tests/run_isolated.py``, the suite's command: one process per file, and a failure in any
file makes the whole run fail."""

from __future__ import annotations

import importlib.util
from pathlib import Path

HERE = Path(__file__).resolve().parent

spec = importlib.util.spec_from_file_location("run_isolated", HERE / "run_isolated.py")
run_isolated = importlib.util.module_from_spec(spec)
spec.loader.exec_module(run_isolated)


def test_every_test_file_and_the_package_doctests_are_run():
    got = run_isolated.targets()
    assert got[-1] == "src/meshsmooth"
    assert got[:-1] == sorted(f"tests/{p.name}" for p in HERE.glob("test_*.py"))
    assert "tests/test_run_isolated.py" in got


def test_one_failing_file_fails_the_run_and_its_output_is_shown(tmp_path, monkeypatch, capsys):
    good, bad = tmp_path / "test_good.py", tmp_path / "test_bad.py"
    good.write_text("def test_ok():\n    assert 1 + 1 == 2\n")
    bad.write_text("def test_wrong():\n    assert 1 + 1 == 3, 'arithmetic'\n")
    monkeypatch.setattr(run_isolated, "targets", lambda: [str(good), str(bad)])
    assert run_isolated.main(["-q", "-p", "no:cacheprovider"]) == 1
    out = capsys.readouterr().out
    assert f"ok   {good}" in out and f"FAIL {bad}" in out
    assert "arithmetic" in out  # the failing file's whole output
    assert out.strip().splitlines()[-1].startswith("1 of 2 test processes passed in ")
    monkeypatch.setattr(run_isolated, "targets", lambda: [str(good)])
    assert run_isolated.main(["-q", "-p", "no:cacheprovider"]) == 0
