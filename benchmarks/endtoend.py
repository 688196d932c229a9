"""Benchmark sections of what a user waits for: setup, one-shot calls, file I/O, the command
line end to end, and kernels beside other CPU-bound processes.

* ``setup``: everything ``smooth(V, F, ...)`` does before its first iteration
  (``smooth(..., iterations=0)``: validation, topology, fixed vertices, the kernels'
  connectivity, positions in and out), at each size of the ladder, beside one stable
  ``np.argsort`` of the packed half-edge keys (both directions) and the former edge build
  (``np.unique`` of the packed edge keys); and what renumbering the vertices costs and saves
  per weighting, which justifies :data:`meshsmooth.methods.laplacian.RENUMBER_AFTER`.
* ``one-shot``: one ``smooth(V, F, method=..., iterations=k)`` call against the peers doing
  the same from arrays (their mesh object and Laplacian built inside the timing).
* ``io``: ``meshsmooth.load``/``save`` of binary PLY, OBJ and binary STL against trimesh and
  Open3D.
* ``cli``: ``meshsmooth smooth in out --method taubin --iterations 10`` in a new process
  against a plain trimesh script doing the same, and the split of meshsmooth's time.
* ``busy``: a Taubin iteration on the kernels with the machine as it is, then with one
  CPU-bound process per core beside it: on one thread, on numba's threads, and with the
  launch rule of :mod:`meshsmooth.kernels.jit`.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import peers
from .meshes import levels, subdivided
from .process import child_env
from .smoothing import LAM, MU, _kernel_taubin, _rows, _target
from .timing import time_cases

__all__ = ["setup", "one_shot", "io", "cli", "busy"]

EXPLICIT = (("laplacian", "uniform"), ("taubin", "uniform"), ("bilaplacian", "uniform"),
            ("taubin", "inverse-distance"), ("taubin", "cotangent"))


def _arrays(mesh):
    return np.asarray(mesh.V), np.asarray(mesh.F)


def _halfedge_keys(F: np.ndarray, n: int) -> np.ndarray:
    a, b = F.ravel(), np.roll(F, -1, axis=1).ravel()
    return np.concatenate([a * np.int64(n) + b, b * np.int64(n) + a])


def _edge_keys(F: np.ndarray, n: int) -> np.ndarray:
    a, b = F.ravel(), np.roll(F, -1, axis=1).ravel()
    return np.minimum(a, b) * np.int64(n) + np.maximum(a, b)


def _smooth(V, F, method, weights, k):
    import meshsmooth

    return lambda: meshsmooth.smooth(V, F, method=method, weights=weights, iterations=k)


def setup(size: str, repeats: int) -> dict:
    from meshsmooth import Mesh

    rows, targets = [], []
    for level in levels(size)["ladder"]:
        mesh = subdivided(size, level)
        V, F = _arrays(mesh)
        n = len(V)
        keys, ekeys = _halfedge_keys(F, n), _edge_keys(F, n)
        cases = {
            "np.argsort of the packed half-edge keys (stable)":
                (lambda: np.argsort(keys, kind="stable"), 1),
            "np.unique of the packed edge keys (former edge build)":
                (lambda: np.unique(ekeys, return_inverse=True, return_counts=True), 1),
            "Mesh(V, F) + topology edges, boundary, adjacency":
                (lambda: Mesh(V, F).topology.vertex_adjacency, 1),
        }
        for method, w in EXPLICIT:
            cases[f"setup of smooth(): {method}, {w}"] = (_smooth(V, F, method, w, 0), 1)
        t = time_cases(cases, repeats=repeats)
        ours = "Mesh(V, F) + topology edges, boundary, adjacency"
        rows += _rows("setup (everything before the first iteration)", mesh, t, {}, ours)
        sort = t["np.argsort of the packed half-edge keys (stable)"]["median_s"]
        worst = max(v["median_s"] for k, v in t.items() if k.startswith("setup of"))
        targets.append(_target(f"setup at {n:,} vertices: at most 1/4 of one stable argsort "
                               "of the packed half-edge keys (worst explicit method)",
                               worst / sort, 0.25, at_least=False, unit=" of the sort"))
        if n > 500_000 and n < 600_000:
            targets.append(_target(f"setup at {n:,} vertices: <= 100 ms for every explicit "
                                   "method", worst * 1e3, 100, at_least=False, unit=" ms"))
    rows += renumbering_payback(size, repeats)
    return {"title": "Setup", "rows": rows, "targets": targets, "notes": [
        "`setup of smooth()` is `smooth(V, F, ..., iterations=0)`: validation and copy, "
        "topology, fixed vertices, the kernels' connectivity and the positions mapped in and "
        "out; weights other than uniform build their face tables in the first iteration. "
        "`peer / meshsmooth` is relative to the topology build row.",
        "Renumbering rows: the extra build time of the renumbered connectivity "
        "(breadth-first, or RCM with blocks sorted by degree) over the input order, and the "
        "time it saves per Taubin iteration (positions mapped in and out included); `pays "
        "after` is their ratio, what `RENUMBER_AFTER` and `RCM_AFTER` are set from."]}


def renumbering_payback(size: str, repeats: int) -> list[dict]:
    """Rows of what each renumbering (breadth-first; RCM with blocks sorted by degree) costs
    once and saves per Taubin iteration, per weighting."""
    from meshsmooth.kernels.connectivity import CompactTopology

    mesh = subdivided(size, levels(size)["main"])
    V, _ = _arrays(mesh)
    topo, fixed = mesh.topology, mesh.topology.boundary_vertices
    topo.vertex_faces  # noqa: B018 - shared by both builds, outside the timing

    def build(reorder, weights):
        def run():
            c = CompactTopology(topo, fixed=fixed, reorder=reorder)
            if weights == "cotangent":  # the face window of the recomputed weights' pass
                c.face_window  # noqa: B018
            elif weights != "uniform":
                c.vertex_corners  # noqa: B018
        return run

    rows = []
    for w in ("uniform", "inverse-distance", "cotangent"):
        k = 10
        cases = {}
        for reorder in (None, "bfs", "rcm-degree"):
            cases[f"build, {reorder}"] = (build(reorder, w), 1)
            cases[f"iteration, {reorder}"] = (_kernel_taubin(mesh, V, w, k, reorder=reorder)[0], k)
        t = time_cases(cases, repeats=repeats)
        for reorder, label in (("bfs", "breadth-first"), ("rcm-degree", "RCM, blocks by degree")):
            cost = t[f"build, {reorder}"]["median_s"] - t["build, None"]["median_s"]
            gain = t["iteration, None"]["median_s"] - t[f"iteration, {reorder}"]["median_s"]
            rows.append({"task": f"renumbering ({label}), Taubin {w}",
                         "implementation": "meshsmooth", "n_vertices": mesh.n_vertices,
                         "n_faces": mesh.n_faces, "median_s": cost,
                         "note": f"saves {gain * 1e3:.3g} ms per iteration: pays after "
                                 f"{cost / gain:.3g} iterations" if gain > 0 else
                                 "saves nothing"})
    return rows


# -- one-shot calls ---------------------------------------------------------------------------
def _trimesh_oneshot(V, F, k, kind):
    trimesh = peers._import("trimesh")
    import trimesh.smoothing

    def run():
        mesh = trimesh.Trimesh(np.array(V), np.array(F), process=False)
        lap = trimesh.smoothing.laplacian_calculation(mesh, equal_weight=True)
        if kind == "taubin":
            trimesh.smoothing.filter_taubin(mesh, lamb=LAM, nu=-MU, iterations=2 * k,
                                            laplacian_operator=lap)
        elif kind == "laplacian":
            trimesh.smoothing.filter_laplacian(mesh, lamb=0.5, iterations=k,
                                               implicit_time_integration=False,
                                               volume_constraint=False, laplacian_operator=lap)
        else:  # bilaplacian with trimesh's operator and scipy: x <- x - lam (A - I)^2 x
            X = np.array(mesh.vertices)
            for _ in range(k):
                LX = lap @ X - X
                X = X - 0.25 * (lap @ LX - LX)
        return mesh

    return run


def _pymeshlab_oneshot(V, F, k, kind):
    pymeshlab = peers._import("pymeshlab")

    def run():
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(np.array(V), np.array(F, dtype=np.int32)))
        if kind == "taubin":
            ms.apply_coord_taubin_smoothing(lambda_=LAM, mu=MU, stepsmoothnum=k)
        else:
            ms.apply_coord_laplacian_smoothing(stepsmoothnum=k, cotangentweight=False)
        return ms.current_mesh().vertex_matrix()

    return run


def _open3d_oneshot(V, F, k, kind):
    o3d = peers._import("open3d")

    def run():
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array(V)),
                                         o3d.utility.Vector3iVector(np.array(F, dtype=np.int32)))
        if kind == "taubin":
            mesh = mesh.filter_smooth_taubin(number_of_iterations=k, lambda_filter=LAM, mu=MU)
        else:
            mesh = mesh.filter_smooth_laplacian(number_of_iterations=k, lambda_filter=0.5)
        return np.asarray(mesh.vertices)

    return run


def _libigl_cotangent_oneshot(V, F, k):
    """Taubin with the frozen cotangent averaging Laplacian ``K / -diag(K)`` of libigl's
    ``cotmatrix`` and scipy mat-vecs (libigl moves the boundary too)."""
    igl = peers._import("igl")
    import scipy.sparse as sp

    def run():
        K = igl.cotmatrix(np.asarray(V, dtype=np.float64), np.asarray(F))
        d = -K.diagonal()
        L = sp.diags(np.divide(1.0, d, out=np.zeros_like(d), where=d > 0)) @ K
        X = np.array(V)
        for _ in range(k):
            X = X + LAM * (L @ X)
            X = X + MU * (L @ X)
        return X

    return run


def _smooth_frozen(V, F, k):
    import meshsmooth

    return lambda: meshsmooth.smooth(V, F, method="taubin", weights="cotangent",
                                     freeze_weights=True, iterations=k)


def cotangent_iterations(size: str, repeats: int) -> tuple[list, list]:
    """A Taubin iteration with cotangent weights, frozen and recomputed, against a uniform
    one (kernels, one process, interleaved)."""
    from .smoothing import _smoother_run

    mesh = subdivided(size, levels(size)["main"])
    V, _ = _arrays(mesh)
    k = 10
    t = time_cases({
        "uniform": (_smoother_run(mesh, V, "taubin", "uniform", k), k),
        "cotangent, frozen": (_smoother_run(mesh, V, "taubin", "cotangent", k,
                                            freeze_weights=True), k),
        "cotangent, recomputed": (_smoother_run(mesh, V, "taubin", "cotangent", k), k),
    }, repeats=repeats)
    rows = _rows("Taubin iteration, cotangent weights (Smoother.run)", mesh, t, {}, "uniform")
    u = t["uniform"]["median_s"]
    targets = [_target("cotangent Taubin iteration, frozen weights: <= 1.5x uniform",
                       t["cotangent, frozen"]["median_s"] / u, 1.5, at_least=False),
               _target("cotangent Taubin iteration, recomputed weights: <= 3x uniform",
                       t["cotangent, recomputed"]["median_s"] / u, 3.0, at_least=False)]
    return rows, targets


def one_shot(size: str, repeats: int, *, iterations=(1, 10, 100)) -> dict:
    from meshsmooth.methods.base import SmoothingError

    mesh = subdivided(size, levels(size)["main"])
    V, F = _arrays(mesh)
    rows, targets = [], []
    for k in iterations:
        for method, w in EXPLICIT:
            ours = f"meshsmooth smooth({method}, {w})"
            adapters = {}
            if w == "uniform":
                adapters[f"trimesh ({method}, operator built inside)"] = \
                    lambda V, F, k, m=method: _trimesh_oneshot(V, F, k, m)
                if method != "bilaplacian" and k <= 10:  # 100 of theirs take minutes
                    adapters[f"PyMeshLab ({method})"] = \
                        lambda V, F, k, m=method: _pymeshlab_oneshot(V, F, k, m)
                    adapters[f"Open3D ({method}, inverse-distance)"] = \
                        lambda V, F, k, m=method: _open3d_oneshot(V, F, k, m)
            if w == "cotangent":
                adapters[f"libigl cotmatrix + scipy (frozen, {method})"] = \
                    lambda V, F, k: _libigl_cotangent_oneshot(V, F, k)
            cases, missing = {ours: (_smooth(V, F, method, w, k), 1)}, {}
            if w == "cotangent":
                cases["meshsmooth smooth(taubin, cotangent, freeze_weights=True)"] = \
                    (_smooth_frozen(V, F, k), 1)
            for label, make in adapters.items():
                try:
                    cases[label] = (make(V, F, k), 1)
                except peers.PeerMissing as exc:
                    missing[label] = str(exc)
            diverged = {}  # cotangent weights: obtuse triangles make them negative
            t = time_cases(cases, repeats=repeats, failed=diverged, expected=(SmoothingError,))
            rows += _rows(f"one-shot, {k} iteration(s)", mesh, t, missing, ours,
                          diverged=diverged)
            if k == 10 and w == "uniform":
                for label, goal in ((f"trimesh ({method}, operator built inside)", 10),
                                    (f"PyMeshLab ({method})", 40),
                                    (f"Open3D ({method}, inverse-distance)", 40)):
                    if label in cases or label in missing:
                        r = t[label]["median_s"] / t[ours]["median_s"] if label in t else None
                        targets.append(_target(f"one-shot {method} (10 iterations): >= {goal}x "
                                               f"{label.split(' (')[0]}", r, goal))
    cot_rows, cot_targets = cotangent_iterations(size, repeats)
    return {"title": "One-shot calls", "rows": rows + cot_rows,
            "targets": targets + cot_targets, "notes": [
        "Each run starts from arrays: meshsmooth validates, builds its topology and "
        "smooths; the peers build their mesh object and Laplacian, then filter. PyMeshLab "
        "and Open3D are left out at 100 iterations (minutes per run).",
        "libigl's cotangent rows build `cotmatrix` once and apply the frozen averaging "
        "Laplacian `K / -diag(K)` with scipy: the peer of `freeze_weights=True` (meshsmooth "
        "recomputes the weights from the current positions by default)."]}


# -- files --------------------------------------------------------------------------------------
_NEW_FILE = ", new file"


def _to_new_file(save, folder: Path, ext: str):
    """A case that saves with ``save(path)`` to a file that does not exist yet (removed after,
    in the timing: a fresh file costs one unlink, which writes nothing back)."""
    count = iter(range(10**9))

    def run():
        path = folder / f"new-{next(count)}.{ext}"
        save(path)
        path.unlink()
    return run


def _io_peers(path: Path, ext: str, V, F):
    out = {}
    try:
        trimesh = peers._import("trimesh")
        out["trimesh load"] = lambda: trimesh.load(path, process=False)
        if ext == "stl":  # like with like: its default load merges the corners too
            out["trimesh load, merging corners (process=True)"] = lambda: trimesh.load(path)
        V_, F_ = np.array(V), np.array(F)

        def export(to):  # a mesh whose vertices just changed: its cache holds nothing yet
            trimesh.Trimesh(V_, F_, process=False).export(to)

        tm = trimesh.Trimesh(V_, F_, process=False)
        out["trimesh save"] = lambda: export(path.with_name(f"trimesh.{ext}"))
        out["trimesh save" + _NEW_FILE] = _to_new_file(export, path.parent, ext)
        out["trimesh save, one Trimesh (its cache kept)"] = lambda: tm.export(
            path.with_name(f"trimesh-kept.{ext}"))
    except peers.PeerMissing:
        pass
    try:
        o3d = peers._import("open3d")
        out["Open3D load"] = lambda: o3d.io.read_triangle_mesh(str(path))
        om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array(V)),
                                       o3d.utility.Vector3iVector(F.astype(np.int32)))
        om.compute_triangle_normals()  # its STL writer needs them
        out["Open3D save"] = lambda: o3d.io.write_triangle_mesh(
            str(path.with_name(f"open3d.{ext}")), om, write_ascii=ext == "obj")
    except peers.PeerMissing:
        pass
    return out


def _operation(label: str) -> str:
    """``load``, ``save`` or ``save, new file`` of a case label (``"trimesh load, merging
    corners (process=True)"`` is a load)."""
    if label.endswith(_NEW_FILE):
        return label.split(" ")[1].rstrip(",") + _NEW_FILE
    return label.split(" ")[1].rstrip(",")


def io(size: str, repeats: int) -> dict:
    import warnings

    import meshsmooth

    mesh = subdivided(size, levels(size)["main"])
    V, F = _arrays(mesh)
    rows, targets = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for ext in ("ply", "obj", "stl"):
            path = Path(tmp) / f"mesh.{ext}"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # STL: float32 coordinates, merged corners
                meshsmooth.save(mesh, path)

                def load(path=path):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        return meshsmooth.load(path)

                out = path.with_name(f"out.{ext}")
                cases = {"meshsmooth load": (load, 1),
                         "meshsmooth save": (lambda out=out: meshsmooth.save(mesh, out), 1),
                         "meshsmooth save" + _NEW_FILE: (_to_new_file(
                             lambda p: meshsmooth.save(mesh, p), path.parent, ext), 1)}
                for label, fn in _io_peers(path, ext, V, F).items():
                    cases[label] = (fn, 1)
                t = time_cases(cases, repeats=repeats)
            for op in ("load", "save", "save" + _NEW_FILE):
                sub = {k: v for k, v in t.items() if _operation(k) == op}
                verb, _, fresh = op.partition(",")
                task = f"{verb} {ext.upper()}{'' if ext == 'obj' else ' (binary)'}"
                rows += _rows(task + ("," + fresh if fresh else ""), mesh, sub, {},
                              f"meshsmooth {op}")
                for peer, goal in (("trimesh", 2), ("Open3D", 1)):
                    # STL: meshsmooth merges the corners, so its peer is trimesh's merging load
                    label = (f"{peer} load, merging corners (process=True)"
                             if (ext, op, peer) == ("stl", "load", "trimesh") else f"{peer} {op}")
                    if label in sub:
                        targets.append(_target(
                            f"{verb} {ext.upper()}{',' + fresh if fresh else ''}: >= {goal}x "
                            f"{label}",
                            sub[label]["median_s"] / sub[f"meshsmooth {op}"]["median_s"], goal))
    return {"title": "Loading and saving", "rows": rows, "targets": targets, "notes": [
        "meshsmooth's load validates the file (finite coordinates, indices in range, no "
        "repeated corner) and, for STL, merges the bit-equal corners of the triangle soup "
        "(3.3M corners into 556k vertices, one pass of a hash table); trimesh is called with "
        "`process=False` (no merging, no validation), and for STL also with its default "
        "`process=True`, which merges the corners (rounded to its tolerance, then "
        "`unique_rows`): the like-with-like peer of meshsmooth's STL load and its target. "
        "Open3D's STL reader keeps the soup (one vertex per corner, as `process=False`).",
        "trimesh's `save` rows export a `Trimesh` made in the call from the arrays "
        "(`process=False`), as an export after a smoothing that moved the vertices does: "
        "its export computes what it writes (for STL the face normals, as meshsmooth's "
        "save does). `one Trimesh (its cache kept)` exports the same object every time, "
        "whose cache keeps the face normals and triangles from its first export.",
        "Binary PLY and STL records are read and written by the byte-moving kernels of "
        "`meshsmooth.kernels.records` (a plain binary PLY straight into the mesh's arrays, "
        "`meshsmooth.io.ply_plain`); OBJ coordinates are parsed by `numpy.loadtxt`, its face "
        "lines parsed and printed by `meshsmooth.kernels.decimal_rows`.",
        "`save` overwrites the file the previous run wrote, `save, new file` writes one that "
        "does not exist yet. meshsmooth writes a temporary file and renames it over the "
        "target (an interrupted save never leaves a partial file); on ext4 a rename over an "
        "existing file makes the kernel allocate and start writing back the new file's "
        "blocks before the rename returns (`auto_da_alloc`, which keeps a crash from leaving "
        "an empty file), as trimesh's truncate-and-rewrite does when it closes: that "
        "write-back, not the encoding, is most of an overwriting save of a large file."]}


# -- the command line ------------------------------------------------------------------------
_TRIMESH_SCRIPT = """
import sys, trimesh, trimesh.smoothing
m = trimesh.load(sys.argv[1], process=False)
trimesh.smoothing.filter_taubin(m, lamb={lam}, nu={nu}, iterations=20)
m.export(sys.argv[2])
"""

_SPLIT_SCRIPT = """
import json, sys, time
t0 = time.perf_counter()
import meshsmooth
from meshsmooth.kernels import averaging  # noqa: F401  (what the command imports)
t1 = time.perf_counter()
mesh = meshsmooth.load(sys.argv[1])
t2 = time.perf_counter()
sm = meshsmooth.smoother(mesh, "taubin")
sm.run(mesh.V, 0)
t3 = time.perf_counter()
V = sm.run(mesh.V, 10)
t4 = time.perf_counter()
meshsmooth.save(mesh.with_vertices(V), sys.argv[2])
t5 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "load": t2 - t1, "setup": t3 - t2,
                  "iterations": t4 - t3, "save": t5 - t4}))
"""


def _process(args) -> None:
    subprocess.run([sys.executable, *args], env=child_env(), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def cli(size: str, repeats: int) -> dict:
    import meshsmooth

    mesh = subdivided(size, levels(size)["main"])
    rows, targets = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for ext in ("ply", "obj") if size != "tiny" else ("ply",):
            src, out = Path(tmp) / f"in.{ext}", Path(tmp) / f"out.{ext}"
            meshsmooth.save(mesh, src)
            cases = {
                "meshsmooth smooth (new process)": (lambda src=src, out=out: _process(
                    ["-m", "meshsmooth", "smooth", str(src), str(out), "--method", "taubin",
                     "--iterations", "10"]), 1),
                "python -c 'pass' (interpreter start)": (lambda: _process(["-c", "pass"]), 1),
            }
            try:
                peers._import("trimesh")
                script = _TRIMESH_SCRIPT.format(lam=LAM, nu=-MU)
                cases["trimesh script (new process)"] = (lambda src=src, out=out: _process(
                    ["-c", script, str(src), str(out)]), 1)
            except peers.PeerMissing:
                pass
            t = time_cases(cases, repeats=repeats)
            rows += _rows(f"CLI taubin, 10 iterations, {ext.upper()} in and out", mesh, t, {},
                          "meshsmooth smooth (new process)")
            split = subprocess.run([sys.executable, "-c", _SPLIT_SCRIPT, str(src), str(out)],
                                   env=child_env(), capture_output=True, text=True, check=True)
            parts = json.loads(split.stdout.strip().splitlines()[-1])
            rows.append({"task": f"CLI taubin, 10 iterations, {ext.upper()}: split",
                         "implementation": "meshsmooth (one run)",
                         "n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces,
                         "note": ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in parts.items())})
            if "trimesh script (new process)" in t:
                targets.append(_target(
                    f"CLI taubin 10 iterations ({ext.upper()}): >= 5x a trimesh script",
                    t["trimesh script (new process)"]["median_s"]
                    / t["meshsmooth smooth (new process)"]["median_s"], 5))
    return {"title": "Command line end to end", "rows": rows, "targets": targets, "notes": [
        "Wall time of a new process, interpreter start included (its own row). The split "
        "comes from one run of the same steps in a child process (imports, load, setup, "
        "iterations, save)."]}


# -- beside CPU-bound processes ------------------------------------------------------------------
@contextlib.contextmanager
def _cpu_hogs(count: int):
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        time.sleep(0.5)
        yield
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait()


#: Runs of each case of the busy-machine section (at least).
BUSY_REPEATS = 21


def busy(size: str, repeats: int) -> dict:
    import numba

    from meshsmooth.kernels import jit

    mesh = subdivided(size, levels(size)["main"])
    V, _ = _arrays(mesh)
    k = 10
    runner = _kernel_taubin(mesh, V, "uniform", k)[0]
    threads = numba.get_num_threads()

    def policy(count, adapt):
        def run():
            jit.ADAPT_THREADS = adapt
            numba.set_num_threads(count)
            try:
                runner()
            finally:
                jit.ADAPT_THREADS = True
                numba.set_num_threads(threads)
        return run

    cases = {"1 thread": (policy(1, False), k),
             f"{threads} threads, not adapted": (policy(threads, False), k),
             "launch rule (default)": (policy(threads, True), k)}
    rows, targets = [], []
    hogs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    for label, context in (("machine as it is", contextlib.nullcontext()),
                           (f"{hogs} CPU-bound processes beside it", _cpu_hogs(hogs))):
        with context:
            load = open("/proc/loadavg").read().split()[3] if os.path.exists("/proc/loadavg") \
                else "n/a"
            # many interleaved runs: beside CPU-bound processes single runs vary 2x
            t = time_cases(cases, repeats=max(repeats, BUSY_REPEATS))
        task = f"Taubin iteration (kernels), {label}"
        part = _rows(task, mesh, t, {}, "launch rule (default)")
        for r in part:
            r["note"] = f"running tasks at start: {load}"
        rows += part
        if "beside" in label:
            targets.append(_target("busy machine: a kernel iteration no slower than on one "
                                   "thread", t["1 thread"]["median_s"]
                                   / t["launch rule (default)"]["median_s"], 0.95))
    return {"title": "Busy machine", "rows": rows, "targets": targets, "notes": [
        "The CPU-bound processes are plain Python loops, one per CPU of the affinity mask. "
        "`peer / meshsmooth` is relative to the default launch rule; the target allows 5 % "
        f"of noise. Each case runs {BUSY_REPEATS} times at least, interleaved with the others."]}
