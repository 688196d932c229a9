"""Timing protocol, memory bandwidth and machine description of the benchmarks.

Every timed case runs once as a warm-up (JIT compilation, caches), then ``repeats`` times;
the cases of one task are interleaved run by run, so that a burst of load from other
processes hits all of them alike. Reported: the median and the minimum.
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import numpy as np

__all__ = ["time_cases", "copy_bandwidth", "machine", "load_average"]


#: Calls shorter than this (seconds, their first timed run) are cheap: they run at least
#: :data:`CHEAP_REPEATS` times.
CHEAP_S = 0.25
CHEAP_REPEATS = 15


def time_cases(cases: dict, *, repeats: int = 5, failed: dict | None = None,
               expected: tuple = (), clock=time.perf_counter,
               cheap_repeats: int = CHEAP_REPEATS) -> dict:
    """Time callables side by side.

    Parameters
    ----------
    cases : dict
        label -> ``(callable, units)``: a callable taking no argument that does ``units``
        units of work (iterations); times are divided by ``units``.
    repeats : int
        Timed runs of each case (at least 5), after one warm-up run; a case whose first
        timed run took less than :data:`CHEAP_S` runs at least ``cheap_repeats`` times (a median
        of five short runs is at the mercy of one burst of load on a shared machine), the
        extra runs interleaved with those of the other cheap cases.
    failed : dict, optional
        Receives label -> message of the cases whose warm-up run raised one of the
        ``expected`` exception types; those cases are left out of the timing.
    expected : tuple of exception types
        Errors that end a case rather than the whole benchmark (a divergence check, say).
    clock : callable
        The seconds read before and after each run: wall time by default,
        ``time.process_time`` for the CPU time of every thread of the process (less
        sensitive to other processes on a loaded machine).
    cheap_repeats : int
        Timed runs of a cheap case (default :data:`CHEAP_REPEATS`): more for a ratio of two
        cheap cases that must hold from one run of the benchmark to the next.

    Returns
    -------
    dict
        label -> {"median_s", "min_s", "runs"} (seconds per unit of work).
    """
    repeats = max(5, int(repeats))
    labels = []
    for label, (fn, _) in cases.items():
        try:
            fn()
        except expected as exc:
            if failed is None:
                raise
            failed[label] = str(exc)
            continue
        labels.append(label)
    samples = {label: [] for label in labels}
    wanted = dict.fromkeys(labels, repeats)  # the cheap ones' count, once the first round ran
    r = 0
    while r < max(wanted.values(), default=0):
        for label in labels if r % 2 == 0 else labels[::-1]:
            if r >= wanted[label]:
                continue
            fn, units = cases[label]
            t0, w0 = clock(), time.perf_counter()
            fn()
            samples[label].append((clock() - t0) / units)
            if r == 0 and time.perf_counter() - w0 < CHEAP_S:
                wanted[label] = max(repeats, cheap_repeats)
        r += 1
    return {label: {"median_s": statistics.median(t), "min_s": min(t), "runs": len(t)}
            for label, t in samples.items()}


def copy_bandwidth(n_bytes: int = 512 * 2**20, repeats: int = 7) -> dict:
    """Measured copy bandwidth in bytes/s (bytes read + bytes written per second).

    Two copies of an array larger than the caches: numpy's (one thread) and a parallel
    numba loop over both cores; the larger is the machine's copy bandwidth.
    """
    from numba import njit, prange

    @njit(parallel=True, cache=False)
    def parallel_copy(a, b):
        for i in prange(len(a)):
            b[i] = a[i]

    a = np.ones(n_bytes // 8)
    b = np.empty_like(a)
    t = time_cases({"numpy": (lambda: np.copyto(b, a), 1),
                    "numba": (lambda: parallel_copy(a, b), 1)}, repeats=repeats)
    numpy_t, numba_t = t["numpy"], t["numba"]
    moved = 2 * a.nbytes
    numpy_bw = moved / numpy_t["median_s"]
    numba_bw = moved / numba_t["median_s"]
    return {"buffer_bytes": a.nbytes, "numpy_Bps": numpy_bw, "parallel_Bps": numba_bw,
            "Bps": max(numpy_bw, numba_bw)}


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "n/a"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _blas() -> str:
    try:
        from threadpoolctl import threadpool_info

        libs = [f"{i.get('internal_api')} {i.get('version')} ({i.get('num_threads')} threads)"
                for i in threadpool_info() if i.get("user_api") == "blas"]
        if libs:
            return "; ".join(libs)
    except ImportError:
        pass
    config = np.show_config(mode="dicts") if hasattr(np, "show_config") else {}
    try:
        blas = config["Build Dependencies"]["blas"]
        return f"{blas['name']} {blas.get('version', '')}".strip()
    except (KeyError, TypeError):
        return "unknown"


def machine() -> dict:
    """Cores, CPU, library versions and BLAS of this machine."""
    import numba
    import scipy

    numba_threads = numba.config.NUMBA_NUM_THREADS
    try:
        import numba.np.ufunc.parallel as par

        par._launch_threads()
        layer = numba.threading_layer()
    except (ImportError, ValueError):  # pragma: no cover
        layer = "unknown"
    return {
        "cores": os.cpu_count(),
        "cpu": _cpu_model(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": f"{numba.__version__} ({numba_threads} threads, {layer} layer)",
        "blas": _blas(),
        "platform": platform.platform(),
    }
