"""Benchmark section of the peer libraries' filters: each as a meshsmooth method against the
peer that ships it, per iteration, side by side on the main mesh (556k vertices at full size).

Every case does the same job as its peer: boundary vertices move (``fix_boundary=False``),
the peers' defaults where meshsmooth matches them. The peers' operators are built once,
outside the timing, where their API allows (trimesh's ``laplacian_operator``); the filters
work in place on the peer's own mesh, so that repeated runs keep smoothing (the time of an
iteration does not depend on the positions).
"""

from __future__ import annotations

import numpy as np

from .meshes import levels, noisy, subdivided
from .peers import _import, _trimesh_setup
from .smoothing import _peer_cases, _ratio, _rows, _target, methods_available
from .timing import time_cases

__all__ = ["filters", "TASKS"]


# -- peer adapters: a callable doing k iterations ---------------------------------------------
def _trimesh_filter(name: str, *, prebuilt: bool = True, **params):
    """Adapter of trimesh's ``smoothing.<name>`` with ``params``: with its operator built once
    outside the timing (``prebuilt``), or the whole call as a user makes it (trimesh then
    builds its Laplacian inside)."""

    def adapter(V, F, k):
        trimesh, mesh, lap, start = _trimesh_setup(V, F)
        fn = getattr(trimesh.smoothing, name)
        operator = {"laplacian_operator": lap} if prebuilt else {}

        def run():
            mesh.vertices = start
            fn(mesh, iterations=k, **operator, **params)

        return run

    return adapter


trimesh_humphrey = _trimesh_filter("filter_humphrey", alpha=0.1, beta=0.5)
trimesh_humphrey_call = _trimesh_filter("filter_humphrey", prebuilt=False, alpha=0.1, beta=0.5)
trimesh_mut_dif = _trimesh_filter("filter_mut_dif_laplacian", lamb=0.5, volume_constraint=True)
trimesh_laplacian_volume = _trimesh_filter("filter_laplacian", lamb=0.5, volume_constraint=True)


def _meshlab(V, F):
    pymeshlab = _import("pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.array(V), np.array(F, dtype=np.int32)))
    return pymeshlab, ms


def pymeshlab_hc(V, F, k):
    _, ms = _meshlab(V, F)

    def run():
        for _ in range(k):  # one call is one iteration (the filter has no step count)
            ms.apply_coord_hc_laplacian_smoothing()

    return run


def pymeshlab_scale_dependent(V, F, k, D):
    pymeshlab, ms = _meshlab(V, F)

    def run():
        ms.apply_coord_laplacian_smoothing_scale_dependent(stepsmoothnum=k,
                                                           delta=pymeshlab.PureValue(D))

    return run


def open3d_simple(V, F, k):
    o3d = _import("open3d")
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array(V)),
                                     o3d.utility.Vector3iVector(np.array(F, dtype=np.int32)))

    def run():
        mesh.filter_smooth_simple(number_of_iterations=k)

    return run


#: Label prefix of the rows that time a whole call (setup included) on both sides: the peer's
#: against ``meshsmooth smooth()``.
WHOLE_CALL = "whole call: "

#: task -> (meshsmooth method, its parameters, {peer label: (adapter, goal)})
TASKS = {
    "HC Laplacian iteration": ("hc-laplacian", {}, {
        "trimesh filter_humphrey": (trimesh_humphrey, 10),
        "PyMeshLab apply_coord_hc_laplacian_smoothing": (pymeshlab_hc, 40),
        WHOLE_CALL + "trimesh filter_humphrey": (trimesh_humphrey_call, 10)}),
    "mutable diffusion iteration (volume constraint)": ("mutable-diffusion", {}, {
        "trimesh filter_mut_dif_laplacian": (trimesh_mut_dif, 10)}),
    "Laplacian iteration with volume constraint": ("laplacian", {"volume_constraint": True}, {
        "trimesh filter_laplacian(volume_constraint=True)": (trimesh_laplacian_volume, 10)}),
    "simple averaging iteration": ("simple", {}, {
        "Open3D filter_smooth_simple": (open3d_simple, 40)}),
    "scale-dependent Laplacian iteration": ("laplacian-scale-dependent", {}, {
        "PyMeshLab apply_coord_laplacian_smoothing_scale_dependent": (
            pymeshlab_scale_dependent, 40)}),
}


def filters(size: str, repeats: int = 5) -> dict:
    """One row per (task, implementation) on the main mesh, and the issue's speed goals."""
    mesh = subdivided(size, levels(size)["main"])
    V = noisy(mesh)
    k_fast, k_slow = (20, 3) if size == "full" else (3, 1)
    rows, targets, notes = [], [], []
    if not methods_available():
        return {"title": "Filters of the peer libraries", "rows": [], "targets": [
            {"target": "peer filters", "measured": "n/a (meshsmooth.methods not available)",
             "met": None}], "notes": []}
    import meshsmooth

    ours = "meshsmooth Smoother.run"
    for task, (method, params, peers) in TASKS.items():
        sm = meshsmooth.smoother(mesh, method, fix_boundary=False, **params)
        cases = {ours: ((lambda sm=sm: sm.run(V, k_fast)), k_fast)}
        whole = WHOLE_CALL + "meshsmooth smooth()"
        if any(label.startswith(WHOLE_CALL) for label in peers):
            cases[whole] = ((lambda method=method, params=params: meshsmooth.smooth(
                V, mesh.F, method=method, iterations=k_fast, fix_boundary=False, **params)),
                k_fast)
        extra = ()
        if method == "laplacian-scale-dependent":
            extra = (sm.step_size,)
        missing = {}
        for label, (adapter, _) in peers.items():
            k = k_fast if "trimesh" in label else k_slow
            got, lost = _peer_cases({label: adapter}, V, mesh.F, k, *extra, units=k)
            cases.update(got)
            missing.update(lost)
        timings = time_cases(cases, repeats=repeats)
        task_rows = _rows(task, mesh, timings, missing, ours)
        for row in task_rows:  # whole calls against the whole call
            if row["implementation"].startswith(WHOLE_CALL) and row["median_s"] is not None:
                row["ratio"] = row["median_s"] / timings[whole]["median_s"]
        rows += task_rows
        for label, (_, goal) in peers.items():
            if label.startswith(WHOLE_CALL):
                text = (f"{method}, {WHOLE_CALL}smooth() (setup included): >= {goal}x faster "
                        f"than {label[len(WHOLE_CALL):]} (operator built in the call)")
                targets.append(_target(text, _ratio(timings, label, whole), goal))
            else:
                targets.append(_target(f"{method}: >= {goal}x faster than {label}",
                                       _ratio(timings, label, ours), goal))
    notes.append(
        f"meshsmooth and trimesh run {k_fast} iterations per timed call, PyMeshLab and Open3D "
        f"{k_slow} (their per-call costs, a copy of the mesh and its normals, are then shared "
        "by fewer iterations: their rows may be slower per iteration by that much). Every "
        "case moves the "
        "boundary (fix_boundary=False in meshsmooth). trimesh gets its uniform operator "
        "built once, outside the timing, as the smoother's setup is; its mutable diffusion "
        "recomputes its vertex normals every iteration (from the unchanged input), which "
        f"meshsmooth does once. The `{WHOLE_CALL}` rows time what a user waits for, "
        f"{k_fast} iterations in one call with the setup included on both sides (trimesh "
        "builds its Laplacian, meshsmooth its connectivity and renumbering), per iteration; "
        "their target compares the two whole calls.")
    return {"title": "Filters of the peer libraries", "rows": rows, "targets": targets,
            "notes": notes}

