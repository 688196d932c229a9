"""The ``info`` and ``models`` commands, run as a user runs them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from meshsmooth import load, models
from meshsmooth.methods import registry

SRC = Path(__file__).resolve().parents[1] / "src"
INFO_KEYS = [
    "vertices", "faces", "boundary_edges", "non_manifold_edges", "degenerate_faces",
    "unreferenced_vertices", "components", "mean_edge_length", "bbox_diagonal",
]  # fmt: skip


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run([sys.executable, "-m", "meshsmooth", *map(str, args)], env=env,
                          capture_output=True, text=True, cwd=cwd, timeout=120)  # fmt: skip


def independent_summary(path: Path) -> dict:
    """The info figures of an OBJ of triangles, computed here from the text with numpy."""
    lines = [s.split() for s in path.read_text().splitlines()]
    V = np.array([[float(x) for x in w[1:4]] for w in lines if w[:1] == ["v"]])
    F = np.array([[int(c.split("/")[0]) - 1 for c in w[1:]] for w in lines if w[:1] == ["f"]])
    edges, counts = np.unique(np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1),
                              axis=0, return_counts=True)  # fmt: skip
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    longest2 = np.max([((b - a) ** 2).sum(1), ((c - b) ** 2).sum(1), ((a - c) ** 2).sum(1)], axis=0)
    used = np.unique(F)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(V), len(V)))
    n_parts = connected_components(graph, directed=False)[0] - (len(V) - len(used))
    return {
        "vertices": len(V),
        "faces": len(F),
        "boundary_edges": int((counts == 1).sum()),
        "non_manifold_edges": int((counts > 2).sum()),
        "degenerate_faces": int((area <= 1e-12 * longest2).sum()),
        "unreferenced_vertices": len(V) - len(used),
        "components": int(n_parts),
        "mean_edge_length": float(np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1).mean()),
        "bbox_diagonal": float(np.linalg.norm(V.max(0) - V.min(0))),
    }


@pytest.mark.shared
def test_info_json_on_fandisk(shared_meshes):
    path = shared_meshes / "fandisk.obj"
    load(path).topology.edges  # the kernels compiled and cached: a warm run says nothing
    run = cli("info", path, "--json")
    assert run.returncode == 0 and run.stderr == ""
    got = json.loads(run.stdout)
    assert list(got) == INFO_KEYS
    expected = independent_summary(path)
    assert (got["vertices"], got["faces"]) == (6475, 12946)  # the shared README's figures
    for key in INFO_KEYS:
        assert got[key] == pytest.approx(expected[key], rel=1e-12), key
    assert got["boundary_edges"] == 0 and got["components"] == 1  # fandisk is closed


def test_info_on_a_built_in_model():
    run = cli("info", "sphere", "--json")
    assert run.returncode == 0
    got = json.loads(run.stdout)
    assert (got["vertices"], got["faces"], got["boundary_edges"], got["components"]) == (
        2562,
        5120,
        0,
        1,
    )
    text = cli("info", "cad-part")
    assert text.returncode == 0
    first = text.stdout.splitlines()[0].split()
    assert first[0] == "vertices" and int(first[1]) == models.get("cad-part").n_vertices


@pytest.mark.parametrize("ext", ["ply", "obj", "off"])
def test_models_writes_a_file_that_loads_back_the_same(tmp_path, ext):
    out = tmp_path / f"sphere.{ext}"
    run = cli("models", "sphere", out)
    assert run.returncode == 0 and run.stderr == ""
    assert "2562 vertices" in run.stdout
    back, original = load(out), models.get("sphere")
    assert np.array_equal(back.V, original.V) and np.array_equal(back.F, original.F)


def test_models_lists_the_built_in_models():
    run = cli("models")
    assert run.returncode == 0
    assert [line.split()[0] for line in run.stdout.splitlines()] == models.names()


def test_warnings_are_one_line_each_and_do_not_fail(tmp_path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    run = cli("info", tmp_path / "quad.obj", "--json")
    assert run.returncode == 0 and json.loads(run.stdout)["faces"] == 2
    assert run.stderr.splitlines() == [
        f"meshsmooth: warning: {tmp_path / 'quad.obj'}: triangulated 1 faces with more than 3 "
        "sides (fan from the first corner): 1 faces became 2 triangles"
    ]


def test_usage_errors_are_one_line(tmp_path):
    run = cli("models", "sphere")
    assert run.returncode == 2 and run.stderr.splitlines() == [
        "meshsmooth: error: give an output file to write model 'sphere' to"
    ]
    run = cli("models", "sphere", tmp_path / "nowhere" / "s.ply")
    assert run.returncode == 2 and len(run.stderr.splitlines()) == 1
    assert "does not exist" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("args,message", [
    (("compare", "--max-iterations", "abc"),
     "meshsmooth compare: error: argument --max-iterations: invalid int value: 'abc' "
     "(see meshsmooth compare --help)"),
    (("smooth",), "meshsmooth smooth: error: the following arguments are required: IN, OUT, "
                  "--method, --iterations (see meshsmooth smooth --help)"),
    (("compare", "sphere", "--max-iterations", "0"),
     "meshsmooth: error: --max-iterations must be at least 1, got 0"),
    (("reproduce", "--max-iterations", "-1"),
     "meshsmooth: error: --max-iterations must be at least 1, got -1"),
    # method parameters are checked by the methods' definitions before any work
    (("compare", "--param", "taubin.lam=-1"),
     "meshsmooth: error: taubin: parameter 'lam' must be a finite number > 0, got '-1'"),
    (("compare", "--param", "taubin.beta=1"),
     "meshsmooth: error: taubin: unknown parameter 'beta'; valid: lam, mu, freeze_weights, "
     "fix_boundary"),
    (("compare", "--methods", "laplacian", "--param", "taubin.lam=0.5"),
     "meshsmooth: error: --param taubin.*: taubin is not among the compared methods"),
    (("reproduce", "--param", "mcf.dt=0"),
     "meshsmooth: error: mcf: parameter 'dt' must be a finite number > 0, got '0'"),
    (("reproduce", "--param", "lam=0.5"),
     "meshsmooth: error: --param expects METHOD.NAME=VALUE, got 'lam=0.5'"),
    (("reproduce", "--param", "fairing.lam=0.5"),
     "meshsmooth: error: unknown method 'fairing'; valid: " + ", ".join(registry.names())),
])
def test_argument_errors_are_one_line_and_come_before_any_work(args, message):
    run = cli(*args)
    assert run.returncode == 2 and run.stderr.splitlines() == [message]


def test_an_output_folder_that_is_a_file_is_refused_before_any_work(tmp_path):
    target = tmp_path / "in.obj"
    target.write_text("keep me\n")
    for command in ("compare", "reproduce"):
        run = cli(command, "--out", target, "--quiet")
        assert run.returncode == 2
        assert run.stderr.splitlines() == [f"meshsmooth: error: --out {target}: exists and is "
                                           "not a folder"]
        assert target.read_text() == "keep me\n"


def test_a_noisy_mesh_of_other_connectivity_is_compared_with_a_warning(tmp_path):
    assert cli("models", "blob", tmp_path / "blob.obj").returncode == 0
    run = cli("compare", "sphere", "--noisy", tmp_path / "blob.obj", "--methods", "laplacian",
              "--max-iterations", "2", "--no-figures", "--quiet", "--out", tmp_path / "out")
    assert run.returncode == 0
    assert run.stderr.splitlines() == [
        f"meshsmooth: warning: {tmp_path / 'blob.obj'} has 3447 vertices and 6890 faces, the "
        "reference 2562 and 5120: not a noisy copy of it (the metrics still compare the surfaces)"
    ]


def test_info_on_overflowing_coordinates_warns_once_and_prints_strict_json(tmp_path):
    path = tmp_path / "big.obj"
    path.write_text("v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n")
    run = cli("info", path, "--json")
    assert run.returncode == 0
    assert run.stderr.splitlines() == [f"meshsmooth: warning: {path}: coordinates up to 1e+300 "
                                       "overflow float64 in the edge lengths and sizes"]
    def reject(constant):
        raise AssertionError(f"not strict JSON: {constant}")

    info = json.loads(run.stdout, parse_constant=reject)  # no Infinity or NaN
    assert info["mean_edge_length"] is None and info["bbox_diagonal"] is None
    assert info["vertices"] == 3


@pytest.mark.parametrize("error, code", [
    (__import__("meshsmooth").errors.UnknownNameError("unknown model 'cube'"), 2),
    (FileNotFoundError(2, "No such file or directory", "x.obj"), 2),
])
def test_expected_errors_are_one_line_exit_2(monkeypatch, capsys, error, code):
    from meshsmooth import cli
    from meshsmooth.cli import methods as methods_command

    def fail(args):
        raise error

    monkeypatch.setattr(methods_command, "run", fail)
    assert cli.main(["methods"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("meshsmooth: error: ")
    assert "unknown model 'cube'" in err or "x.obj" in err
    assert "\"" not in err  # the message itself, not a quoted KeyError representation


def test_a_key_error_is_a_bug_and_shows_as_one(monkeypatch):
    from meshsmooth import cli
    from meshsmooth.cli import methods as methods_command

    def fail(args):
        return {}["missing"]

    monkeypatch.setattr(methods_command, "run", fail)
    with pytest.raises(KeyError, match="missing"):
        cli.main(["methods"])


def test_an_unknown_model_is_a_one_line_error():
    r = cli("models", "cube", "out.obj")
    assert r.returncode == 2
    assert r.stderr == ("meshsmooth: error: unknown model 'cube'; built-in models: sphere, "
                        "cad-part, blob, remeshed, small-sphere, irregular-bunny\n")
