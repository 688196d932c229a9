"""Measurements that need a fresh process: peak memory and cold start.

Run as ``python -m benchmarks.probes memory MESH.npz ITERATIONS``,
``python -m benchmarks.probes oneshot-memory LIBRARY MESH.npz ITERATIONS`` (``meshsmooth`` or
``trimesh``) or ``python -m benchmarks.probes coldstart``; each prints one JSON object on
stdout.
"""

from __future__ import annotations

import json
import resource
import sys
import time


def _peak_rss_bytes() -> int:
    """Peak resident set size of this process.

    ``getrusage``'s ``ru_maxrss`` survives ``execve`` on Linux: a child started by a large
    parent reports at least the parent's peak. The high-water mark of the process's own
    address space (``VmHWM`` of ``/proc/self/status``) does not, so it is used where it
    exists.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return _rusage_peak_bytes()


def _rusage_peak_bytes() -> int:
    # ru_maxrss is in kilobytes on Linux, bytes on macOS
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak if sys.platform == "darwin" else peak * 1024


def memory(path: str, iterations: int) -> dict:
    """Peak RSS of loading a mesh and running Taubin iterations on it."""
    import numpy as np

    data = np.load(path)
    V, F = data["V"], data["F"]
    import meshsmooth

    after_load = _peak_rss_bytes()
    t0 = time.perf_counter()
    mesh = meshsmooth.Mesh(V, F)
    del V, F, data
    try:
        import meshsmooth.methods  # noqa: F401

        sm = meshsmooth.smoother(mesh, "taubin", weights="uniform")
        setup = time.perf_counter() - t0
        t1 = time.perf_counter()
        out = sm.run(mesh.V, iterations)
        how = "Smoother.run"
    except ImportError:
        from meshsmooth.kernels import averaging as av
        from meshsmooth.kernels.connectivity import CompactTopology

        topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices)
        setup = time.perf_counter() - t0
        t1 = time.perf_counter()
        X = topo.to_internal(mesh.V)
        a, b, w = np.empty_like(X), np.empty_like(X), np.empty_like(X)
        for i in range(iterations):
            X = av.taubin_iteration(X, topo, "uniform", 0.6307, -0.6732, work=w,
                                    out=a if i % 2 == 0 else b)
        out = topo.to_external(X)
        how = "kernels"
    seconds = time.perf_counter() - t1
    return {"n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces, "iterations": iterations,
            "how": how, "peak_rss_bytes": _peak_rss_bytes(), "rss_after_load_bytes": after_load,
            "rusage_peak_bytes": _rusage_peak_bytes(),
            "setup_s": setup, "iterations_s": seconds, "finite": bool(np.isfinite(out).all())}


def oneshot_memory(library: str, path: str, iterations: int) -> dict:
    """Peak RSS of one one-shot uniform Taubin call from arrays: ``meshsmooth.smooth`` or
    trimesh's ``filter_taubin`` with its Laplacian built inside, as a user calls them."""
    import numpy as np

    data = np.load(path)
    V, F = data["V"], data["F"]
    del data
    if library == "meshsmooth":
        import meshsmooth
        import meshsmooth.methods  # noqa: F401

        def call():
            return meshsmooth.smooth(V, F, method="taubin", iterations=iterations)
    elif library == "trimesh":
        import trimesh
        import trimesh.smoothing

        def call():
            mesh = trimesh.Trimesh(V, F, process=False)
            trimesh.smoothing.filter_taubin(mesh, lamb=0.6307, nu=0.6732,
                                            iterations=2 * iterations)
            return np.asarray(mesh.vertices)
    else:
        raise SystemExit(f"unknown library {library!r}; valid: meshsmooth, trimesh")
    after_load = _peak_rss_bytes()
    t0 = time.perf_counter()
    out = call()
    seconds = time.perf_counter() - t0
    return {"n_vertices": len(V), "n_faces": len(F), "iterations": iterations,
            "peak_rss_bytes": _peak_rss_bytes(), "rss_after_load_bytes": after_load,
            "seconds": seconds, "finite": bool(np.isfinite(out).all())}


def coldstart() -> dict:
    """Time of the first kernel calls in this process against the same calls repeated."""
    t0 = time.perf_counter()
    import meshsmooth
    from meshsmooth.kernels import averaging as av
    from meshsmooth.kernels.connectivity import CompactTopology

    imports = time.perf_counter() - t0
    mesh = meshsmooth.models.icosphere(3)

    def calls():
        topo = CompactTopology(mesh.topology)
        X = topo.to_internal(mesh.V)
        for weights in ("uniform", "inverse-distance", "cotangent"):
            X = av.taubin_iteration(X, topo, weights, 0.6, -0.65)
        return topo.to_external(X)

    t1 = time.perf_counter()
    calls()
    first = time.perf_counter() - t1
    t2 = time.perf_counter()
    calls()
    second = time.perf_counter() - t2
    extra = {}
    try:
        import meshsmooth.methods  # noqa: F401

        t3 = time.perf_counter()
        for method in ("laplacian", "taubin", "bilaplacian", "mcf", "normal-mean"):
            meshsmooth.smoother(mesh, method).step(mesh.V)
        extra["methods_first_s"] = time.perf_counter() - t3
        t4 = time.perf_counter()
        for method in ("laplacian", "taubin", "bilaplacian", "mcf", "normal-mean"):
            meshsmooth.smoother(mesh, method).step(mesh.V)
        extra["methods_second_s"] = time.perf_counter() - t4
    except ImportError:
        pass
    return {"imports_s": imports, "first_s": first, "second_s": second, **extra}


if __name__ == "__main__":
    kind = sys.argv[1]
    if kind == "memory":
        result = memory(sys.argv[2], int(sys.argv[3]))
    elif kind == "oneshot-memory":
        result = oneshot_memory(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    elif kind == "coldstart":
        result = coldstart()
    else:
        raise SystemExit(f"unknown probe {kind!r}; valid: memory, oneshot-memory, coldstart")
    print(json.dumps(result))
