"""Benchmark sections of the smoothing methods: meshsmooth and the peers on the same input.

Each section returns ``{"title", "rows", "targets", "notes"}``; a row is one implementation
of one task (seconds per iteration), a target one line of the issue's targets with the
measured value and whether it is met.
"""

from __future__ import annotations

import numpy as np

from . import peers
from .meshes import levels, noisy, subdivided
from .timing import time_cases

__all__ = ["taubin_uniform", "weighted", "mcf", "normal_mean", "windowed_sinc", "two_step",
           "methods_available"]

LAM, MU = 0.6307, -0.6732


def methods_available() -> bool:
    try:
        import meshsmooth.methods  # noqa: F401
    except ImportError:
        return False
    return True


def _rows(task, mesh, timings: dict, missing: dict, ours: str, *,
          diverged: dict | None = None) -> list[dict]:
    """Report rows of one task: the timed cases (ratios to ``ours`` when it was timed), then
    the ``missing`` peers and the ``diverged`` cases (label -> reason), untimed."""
    base = timings[ours]["median_s"] if ours in timings else None
    rows = []
    for label, t in timings.items():
        ratio = 1.0 if label == ours else (t["median_s"] / base if base else None)
        rows.append({"task": task, "implementation": label, "n_vertices": mesh.n_vertices,
                     "n_faces": mesh.n_faces, **t, "ratio": ratio, "note": ""})
    untimed = {label: f"missing: {why}" for label, why in missing.items()}
    untimed.update({label: why.split(";")[0] for label, why in (diverged or {}).items()})
    for label, note in untimed.items():
        rows.append({"task": task, "implementation": label, "n_vertices": mesh.n_vertices,
                     "n_faces": mesh.n_faces, "median_s": None, "min_s": None, "runs": 0,
                     "ratio": None, "note": note})
    return rows


def _peer_cases(adapters: dict, *args, units: int) -> tuple[dict, dict]:
    cases, missing = {}, {}
    for label, make in adapters.items():
        try:
            cases[label] = (make(*args), units)
        except peers.PeerMissing as exc:
            missing[label] = str(exc)
    return cases, missing


def _target(text: str, measured: float | None, goal: float, *, at_least: bool = True,
            unit: str = "x") -> dict:
    if measured is None:
        return {"target": text, "measured": "n/a (peer missing)", "met": None}
    met = measured >= goal if at_least else measured <= goal
    return {"target": text, "measured": f"{measured:.3g}{unit}", "met": bool(met)}


def _ratio(timings: dict, label: str, ours: str):
    if label not in timings:
        return None
    return timings[label]["median_s"] / timings[ours]["median_s"]


# -- the meshsmooth cases ---------------------------------------------------------------------
def _kernel_taubin(mesh, V, weights, k, *, reorder="rcm-degree", laplacian=False):
    """k iterations straight on the kernels (positions kept in the internal numbering)."""
    from meshsmooth.kernels import averaging as av
    from meshsmooth.kernels.connectivity import CompactTopology

    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices,
                           reorder=reorder)
    X0 = topo.to_internal(V)
    a, b = np.empty_like(X0), np.empty_like(X0)

    def run():
        np.copyto(a, X0)
        X = a
        for _ in range(k):
            other = b if X is a else a
            if laplacian:
                X = av.averaging_step(X, topo, weights, 0.5, out=other)
            else:  # as the smoother does: the mu step writes over X
                X = av.taubin_iteration(X, topo, weights, LAM, MU, work=other, out=X)
        return topo.to_external(X)

    return run, topo


def _smoother_run(mesh, V, method, weights, k, **params):
    import meshsmooth

    sm = meshsmooth.smoother(mesh, method, weights=weights, **params)
    return lambda: sm.run(V, k)


def floor_bytes(topo, passes: int) -> int:
    """Bytes a pass must move at least: the adjacency and the inverse degrees once, the
    positions read and written."""
    n = topo.n_vertices
    per_pass = (topo.indptr.nbytes + topo.indices.nbytes + topo.inverse_degree.nbytes
                + 2 * 24 * n)
    return passes * per_pass


# -- sections ---------------------------------------------------------------------------------
def taubin_uniform(size: str, bandwidth: dict, repeats: int = 5) -> dict:
    """Taubin and Laplacian iterations, uniform weights, on the main mesh."""
    mesh = subdivided(size, levels(size)["main"])
    V = noisy(mesh)
    k_fast, k_slow = (50, 3) if size == "full" else (5, 2)
    rows, targets = [], []
    notes = []
    ours = "meshsmooth Smoother.run" if methods_available() else "meshsmooth kernels (RCM)"
    for task, laplacian in (("Taubin λ|μ iteration, uniform", False),
                            ("Laplacian iteration, uniform", True)):
        cases = {}
        if methods_available():
            method = "laplacian" if laplacian else "taubin"
            params = {"lam": 0.5} if laplacian else {"lam": LAM, "mu": MU}
            cases[ours] = (_smoother_run(mesh, V, method, "uniform", k_fast, **params), k_fast)
        run, topo = _kernel_taubin(mesh, V, "uniform", k_fast, laplacian=laplacian)
        cases["meshsmooth kernels (RCM)"] = (run, k_fast)
        run, _ = _kernel_taubin(mesh, V, "uniform", k_fast, reorder=None, laplacian=laplacian)
        cases["meshsmooth kernels (input order)"] = (run, k_fast)
        adapters = peers.LAPLACIAN_PEERS if laplacian else peers.TAUBIN_PEERS
        missing = {}
        for k in (k_fast, k_slow):  # the cheap peers run as many iterations as meshsmooth
            chosen = {label: make for label, make in adapters.items()
                      if (label in peers.CHEAP_PEERS) == (k == k_fast)}
            args = (V, mesh.F, 0.5, k) if laplacian else (V, mesh.F, LAM, MU, k)
            peer_cases, peer_missing = _peer_cases(chosen, *args, units=k)
            cases.update(peer_cases)
            missing.update(peer_missing)
        # cheap cases: more runs, so that the medians resist bursts of load
        timings = time_cases(cases, repeats=max(repeats, 15))
        rows += _rows(task, mesh, timings, missing, ours)
        passes = 1 if laplacian else 2
        moved = floor_bytes(topo, passes)
        floor_s = moved / bandwidth["Bps"]
        ours_s = timings[ours]["median_s"]
        rows.append({"task": task, "implementation": "memory-traffic floor",
                     "n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces,
                     "median_s": floor_s, "min_s": floor_s, "runs": 0,
                     "ratio": floor_s / ours_s,
                     "note": f"{moved / 1e6:.1f} MB / {bandwidth['Bps'] / 1e9:.1f} GB/s"})
        notes.append(f"{task}: meshsmooth takes {ours_s / floor_s:.2f}x the memory-traffic "
                     f"floor ({passes} pass(es) over the 32-bit adjacency and the positions: "
                     f"{moved / 1e6:.1f} MB at the measured copy bandwidth).")
        short = "Taubin" if not laplacian else "Laplacian"
        for label, goal in ((next(iter(adapters)), 10), (list(adapters)[1], 40),
                            (list(adapters)[2], 40)):
            targets.append(_target(f"{short} uniform: >= {goal}x faster than {label}",
                                   _ratio(timings, label, ours), goal))
        targets.append(_target(f"{short} uniform: within 2x of the memory-traffic floor",
                               ours_s / floor_s, 2.0, at_least=False, unit="x floor"))
    return {"title": "Explicit iterations, uniform weights", "rows": rows, "targets": targets,
            "notes": notes}


def weighted(size: str, repeats: int = 5) -> dict:
    """Taubin with inverse-distance and cotangent weights recomputed at every step."""
    mesh = subdivided(size, levels(size)["main"])
    V = noisy(mesh)
    # 25 iterations: a run long enough for the smoother to renumber its vertices, as the
    # kernel rows are (meshsmooth.methods.laplacian.reordering: inverse-distance weights
    # keep the input numbering below 12 Taubin iterations and take "rcm-degree", the kernel
    # rows' numbering, from 25; cotangent weights renumber breadth-first from 2)
    k_fast, k_slow = (25, 2) if size == "full" else (3, 1)
    rows, targets = [], []
    peer_cases, missing = _peer_cases(peers.WEIGHTED_PEERS, V, mesh.F, LAM, MU, k_slow,
                                      units=k_slow)
    open3d = next(iter(peers.WEIGHTED_PEERS))
    for weights in ("inverse-distance", "cotangent"):
        task = f"Taubin λ|μ iteration, {weights} (recomputed each step)"
        cases = {}
        if methods_available():
            ours = "meshsmooth Smoother.run"
            cases[ours] = (_smoother_run(mesh, V, "taubin", weights, k_fast, lam=LAM, mu=MU),
                           k_fast)
        else:
            ours = "meshsmooth kernels (RCM)"
        cases["meshsmooth kernels (RCM)"] = (_kernel_taubin(mesh, V, weights, k_fast)[0],
                                             k_fast)
        cases.update(peer_cases)
        timings = time_cases(cases, repeats=repeats)
        rows += _rows(task, mesh, timings, missing, ours)
        targets.append(_target(f"Taubin {weights}: >= 5x faster than {open3d}",
                               _ratio(timings, open3d, ours), 5))
    return {"title": "Explicit iterations, weights recomputed each step", "rows": rows,
            "targets": targets, "notes": []}


def mcf(size: str, repeats: int = 5) -> dict:
    """One implicit mean curvature flow step on the 139k-vertex mesh."""
    mesh = subdivided(size, levels(size)["medium"])
    V = noisy(mesh)
    task = "implicit MCF step (operators rebuilt, system factored)"
    if not methods_available():
        return {"title": "Implicit mean curvature flow", "rows": [], "targets": [
            {"target": "MCF step: >= 1.5x faster than libigl + splu", "measured":
             "n/a (meshsmooth.methods not available)", "met": None}], "notes": []}
    import meshsmooth

    sm = meshsmooth.smoother(mesh, "mcf", fix_boundary=False)
    dt_rel = sm.params["dt"]
    dt = sm.time_step
    cases, missing = {}, {}
    recipe = "libigl cotmatrix + massmatrix + scipy splu"
    try:
        cases[recipe] = (peers.mcf_recipe(V, mesh.F, dt), 1)
    except peers.PeerMissing as exc:
        missing[recipe] = str(exc)
    rows, targets = [], []
    ours = "meshsmooth Smoother.step"
    cases[ours] = (lambda: sm.step(V), 1)
    timings = time_cases(cases, repeats=repeats)
    rows += _rows(task, mesh, timings, missing, ours)
    targets.append(_target("implicit MCF step: >= 1.5x faster than " + recipe,
                           _ratio(timings, recipe, ours), 1.5))
    return {"title": "Implicit mean curvature flow", "rows": rows, "targets": targets,
            "notes": [f"dt = {dt_rel} h^2 (meshsmooth's default; h the mean edge length) in "
                      "both; no fixed vertices in either (the recipe has none)."]}


def normal_mean(size: str, repeats: int = 5) -> dict:
    """One iteration of the normal mean filter on the 139k-vertex mesh."""
    mesh = subdivided(size, levels(size)["medium"])
    V = noisy(mesh)
    task = "normal-mean iteration (Step 1 + Step 2)"
    peer = "PyMeshLab apply_coord_two_steps_smoothing (1 step)"
    cases, missing = {}, {}
    try:
        cases[peer] = (peers.pymeshlab_two_step(V, mesh.F), 1)
    except peers.PeerMissing as exc:
        missing[peer] = str(exc)
    if not methods_available():
        return {"title": "Normal mean filter", "rows": [], "targets": [
            {"target": "normal-mean: >= 3x faster than " + peer, "measured":
             "n/a (meshsmooth.methods not available)", "met": None}], "notes": []}
    import meshsmooth

    ours = "meshsmooth Smoother.step"
    sm = meshsmooth.smoother(mesh, "normal-mean")
    cases[ours] = (lambda: sm.step(V), 1)
    timings = time_cases(cases, repeats=repeats)
    rows = _rows(task, mesh, timings, missing, ours)
    targets = [_target("normal-mean iteration: >= 3x faster than " + peer,
                       _ratio(timings, peer, ours), 3)]
    return {"title": "Normal mean filter", "rows": rows, "targets": targets,
            "notes": [f"meshsmooth with its defaults (cg_steps={sm.params['cg_steps']})."]}


def _against_peer(size, title, task, peer, adapter, goal, make_cases, note, *,
                  repeats: int = 5, also_against: tuple = ()) -> dict:
    """A section of one meshsmooth method against one peer on the main mesh.

    ``make_cases(mesh, V)`` returns the meshsmooth cases (the first one is compared with the
    peer, and so are those named in ``also_against``), ``adapter(V, F)`` the peer's callable
    doing one iteration.
    """
    target = f"{task}: >= {goal}x faster than {peer}"
    if not methods_available():
        return {"title": title, "rows": [], "targets": [
            {"target": target, "measured": "n/a (meshsmooth.methods not available)",
             "met": None}], "notes": []}
    mesh = subdivided(size, levels(size)["main"])
    V = noisy(mesh)
    cases = make_cases(mesh, V)
    ours = next(iter(cases))
    peer_cases, missing = _peer_cases({peer: adapter}, V, mesh.F, units=1)
    cases.update(peer_cases)
    timings = time_cases(cases, repeats=repeats)
    targets = [_target(target, _ratio(timings, peer, ours), goal)]
    for label in also_against:
        targets.append(_target(f"{task}, {label}: >= {goal}x faster than {peer}",
                               _ratio(timings, peer, label), goal))
    return {"title": title, "rows": _rows(task, mesh, timings, missing, ours),
            "targets": targets, "notes": [note]}


def windowed_sinc(size: str, repeats: int = 5) -> dict:
    """One application of the degree-20 windowed sinc filter on the main mesh, against VTK."""
    import meshsmooth

    def cases(mesh, V):
        sm = meshsmooth.smoother(mesh, "windowed-sinc", degree=20)
        return {"meshsmooth Smoother.run": (lambda: sm.run(V, 1), 1),
                "meshsmooth smooth() (setup included)": (lambda: meshsmooth.smooth(
                    V, mesh.F, method="windowed-sinc", iterations=1), 1)}

    return _against_peer(
        size, "Windowed sinc filter (degree 20, pass band 0.1, Nuttall)",
        "windowed-sinc application (20 passes)", "VTK vtkWindowedSincPolyDataFilter",
        lambda V, F: peers.vtk_windowed_sinc(V, F, 20), 5, cases,
        "Both fix the boundary and normalize the coordinates; VTK redoes its topology "
        "analysis at every run (its API has no other way), the smoother does its setup once "
        "(the `smooth()` row includes it).", repeats=repeats)


def two_step(size: str, repeats: int = 5) -> dict:
    """One iteration of MeshLab's two-step smoothing (20 + 20 steps) on the main mesh."""
    import meshsmooth

    def cases(mesh, V):
        out = {}
        for ring in ("meshlab", "full"):
            sm = meshsmooth.smoother(mesh, "two-step", ring=ring, fix_boundary=False)
            out[f"meshsmooth Smoother.step (ring={ring})"] = (lambda sm=sm: sm.step(V), 1)
        return out

    return _against_peer(
        size, "Two-step smoothing (20 normal steps, 20 fit steps, 60 degrees)",
        "two-step iteration", "PyMeshLab apply_coord_two_steps_smoothing (1 step)",
        peers.pymeshlab_two_step, 40, cases,
        "ring=meshlab gives PyMeshLab's results (the same job: the ratios are against it); "
        "ring=full (meshsmooth's default) averages each face's normal over all faces sharing "
        "a vertex with it, about twice the faces PyMeshLab's loop visits, and has its own "
        "target line; boundary vertices move in all rows, as in PyMeshLab.", repeats=repeats,
        also_against=("meshsmooth Smoother.step (ring=full)",))
