"""How the kernels are compiled and launched: numba, multi-threaded, cached on disk.

Every kernel of :mod:`meshsmooth.kernels` is compiled with :func:`kernel`:

* ``cache=True``: the machine code is written beside the module (``__pycache__``) the first
  time, so that a new process loads it instead of compiling again. Where the package folder
  is not writable (a system-wide install), numba falls back on its per-user cache folder;
  ``NUMBA_CACHE_DIR`` chooses another one. numba checks a cached kernel against its
  source file (time stamp and size) and its code, *not* against the options below: after
  changing them, delete the cached files (``__pycache__/*.nbi``, ``*.nbc``), or the modules
  whose source did not change keep loading code compiled with the old options. (A new
  install starts with no cache.)
* ``parallel=True`` for the loops over vertices or faces (``numba.prange``). Every parallel
  loop writes each output element from one iteration only and sums in a fixed order, so
  results do not depend on the number of threads; reductions over the whole mesh sum fixed
  blocks of :data:`BLOCK` items, then the blocks in order.
* ``error_model="numpy"``, no bounds checks, and of ``fastmath`` only ``contract``: a product
  followed by a sum may become one fused multiply-add (one rounding instead of two; the
  explicit steps ``y + lam * (s * w - y)`` run about 15 % faster). Sums are still evaluated
  in the written order, with no reassociation and no assumption about NaN or infinity, so the
  results agree with the numpy references to rounding and do not change between runs.

Threads on a busy machine
-------------------------
A parallel loop ends when its slowest thread does: when other processes hold the cores, a
thread that is not scheduled stalls the whole pass, and two threads ran 4 to 20 times slower
than one. Hence, unless the user chose otherwise:

* the ``omp`` threading layer is preferred (``tbb``, then ``workqueue`` where it is missing):
  a pass on one thread then runs on the calling thread, with no hand-over to a worker;
* OpenMP's own wait policy (``OMP_WAIT_POLICY`` is left as the user set it): with GNU
  OpenMP (libgomp, the omp layer's runtime on Linux wheels and here) an idle worker spins
  for a moment, then sleeps, so that the passes of one run, launched back to
  back, find it awake, and a busy machine, where the launches run on the calling thread
  (below), does not wake it. ``PASSIVE`` (sleep at once, the choice until 2026-12-17) cost
  about 0.13 ms per uniform Laplacian pass at 556k vertices on a quiet machine (1.77–1.91
  against 1.64–1.76 ms an iteration, three alternating processes each) and gained nothing
  beside CPU-bound processes (the ``busy`` benchmark);
* every launch (:func:`launch`) picks its thread count: one below :data:`SERIAL_BELOW` items
  (waking threads costs more than it saves), else numba's count capped by the CPUs this
  process may run on (``os.sched_getaffinity``) minus the tasks of other processes running
  right now (the running-task count of ``/proc/loadavg`` less this process's own running
  threads, read at most every :data:`LOAD_PERIOD` seconds: counting our own threads, e.g. a
  BLAS pool spinning after a call, made a quiet machine look busy). With one CPU-bound process per core beside it, a pass runs on one thread.
  ``MESHSMOOTH_ADAPT_THREADS=0`` (or :data:`ADAPT_THREADS` = False) keeps numba's count.

Kernels are launched under one lock, so that calling them from several Python threads at once
is safe whatever numba's threading layer is.

First run
---------
A kernel is compiled the first time it is called with no machine code in the cache (after a
new install or an upgrade), and only the kernels a command calls are: each method compiles
its own on first use (about 1 to 3 s of CPU per kernel, more for the parallel ones). Each
compilation is announced on stderr, as it starts and with its duration (``meshsmooth:
compiling kernels, once: averaging._uniform_step ... 2.1 s``), so that a first run does not
look hung; ``MESHSMOOTH_COMPILE_NOTICES=0`` silences this.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time

import numba
import numba.core.event

_LAYERS = "omp tbb workqueue"
if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
    # before the first parallel launch loads a layer; the variable survives numba's reloads
    os.environ["NUMBA_THREADING_LAYER_PRIORITY"] = _LAYERS
    numba.config.THREADING_LAYER_PRIORITY = _LAYERS.split()

__all__ = ["kernel", "serial_kernel", "launch", "launch_threads", "available_cpus",
           "LAUNCH_LOCK", "SERIAL_BELOW", "BLOCK", "ADAPT_THREADS", "LOAD_PERIOD", "n_blocks"]

#: Held while a parallel kernel runs (numba's ``workqueue`` layer is not re-entrant);
#: reentrant, since preparing the arguments of a kernel may launch another one.
LAUNCH_LOCK = threading.RLock()

#: Items per block of the deterministic block reductions.
BLOCK = 4096

#: Inputs smaller than this (vertices or faces) run on one thread.
SERIAL_BELOW = 20_000


#: Whether launches cap their thread count by the CPUs other processes leave free.
ADAPT_THREADS = os.environ.get("MESHSMOOTH_ADAPT_THREADS", "1").strip().lower() not in (
    "0", "false", "no", "off")

#: Seconds for which a reading of the machine's load is reused.
LOAD_PERIOD = 0.1

_affinity = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else (os.cpu_count() or 1))
_load = {"time": -1.0, "cpus": _affinity}


def _running_threads(task_dir: str = "/proc/self/task") -> int:
    """Threads of this process that are running or runnable now (the caller among them).

    Read from the state field of each ``<task_dir>/<tid>/stat``; 1 where that folder cannot
    be read.
    """
    running = 0
    try:
        tids = os.listdir(task_dir)
    except OSError:
        return 1
    for tid in tids:
        try:
            with open(os.path.join(task_dir, tid, "stat"), "rb") as f:
                stat = f.read()
        except OSError:  # the thread ended meanwhile
            continue
        # the state follows the command name, which may hold spaces and parentheses
        if stat[stat.rfind(b")") + 2:stat.rfind(b")") + 3] == b"R":
            running += 1
    return max(1, running)


def _running_elsewhere(path: str = "/proc/loadavg", task_dir: str = "/proc/self/task") -> int:
    """Tasks of other processes running or runnable on the machine now.

    The running-task count of ``path`` less this process's running threads: our own threads
    (numba's, a BLAS pool spinning after a call, a peer library's OpenMP pool) do not take
    cores from a launch the way another process does.
    """
    try:
        with open(path, "rb") as f:
            running = int(f.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        try:
            return int(os.getloadavg()[0])
        except (OSError, AttributeError):
            return 0
    return max(0, running - _running_threads(task_dir))


def available_cpus() -> int:
    """CPUs this process may use that no other task is running on (at least 1).

    The affinity mask of the process less the running tasks of other processes
    (:func:`_running_elsewhere`; the one-minute load average where ``/proc/loadavg`` does not
    exist); cached for :data:`LOAD_PERIOD`
    seconds.
    """
    now = time.monotonic()
    if now - _load["time"] > LOAD_PERIOD:
        _load["cpus"] = max(1, _affinity - _running_elsewhere())
        _load["time"] = now
    return _load["cpus"]


def launch_threads(size: int) -> int:
    """Threads a launch on ``size`` items runs on (module notes)."""
    if size < SERIAL_BELOW:
        return 1
    threads = numba.get_num_threads()
    if ADAPT_THREADS:
        threads = min(threads, _affinity, available_cpus())
    return threads


@contextlib.contextmanager
def launch(size: int):
    """Context of a kernel launch on ``size`` items: the launch lock, and the thread count of
    :func:`launch_threads` (numba's count is restored after)."""
    with LAUNCH_LOCK:
        before = numba.get_num_threads()
        threads = launch_threads(size)
        if threads == before:
            yield
            return
        numba.set_num_threads(threads)
        try:
            yield
        finally:
            numba.set_num_threads(before)


class _CompileNotices(numba.core.event.Listener):
    """Writes on stderr the compilation of each meshsmooth kernel (module notes): its name as
    it starts, its duration when it ends (on the same line unless another one started)."""

    def __init__(self):
        self.started = {}
        self.open_line = None  # the kernel whose line awaits its duration

    @staticmethod
    def _name(event):
        fn = getattr(event.data["dispatcher"], "py_func", None)
        module = getattr(fn, "__module__", "") or ""
        if not module.startswith(__package__ + "."):
            return None
        return f"{module.rsplit('.', 1)[-1]}.{fn.__name__}"

    def _write(self, text):
        sys.stderr.write(text)
        sys.stderr.flush()

    def on_start(self, event):
        name = self._name(event)
        if name is None or not COMPILE_NOTICES:
            return
        key = id(event.data["dispatcher"])
        if self.open_line is not None:
            self._write("\n")
        self._write(f"meshsmooth: compiling kernels, once: {name} ...")
        self.open_line = key
        self.started[key] = time.perf_counter()

    def on_end(self, event):
        key = id(event.data["dispatcher"])
        start = self.started.pop(key, None)
        if start is None:
            return
        took = f"{time.perf_counter() - start:.1f} s"
        if self.open_line == key:
            self._write(f" {took}\n")
        else:
            if self.open_line is not None:
                self._write("\n")
            self._write(f"meshsmooth: compiled {self._name(event)} in {took}\n")
        self.open_line = None


#: Whether compilations of kernels are announced on stderr (module notes).
COMPILE_NOTICES = os.environ.get("MESHSMOOTH_COMPILE_NOTICES", "1").strip().lower() not in (
    "0", "false", "no", "off")

numba.core.event.register("numba:compile", _CompileNotices())


def kernel(fn=None, /, *, parallel: bool = True, inline: str = "never",
           contract: bool = True):
    """Compile ``fn`` with the kernels' settings (see the module notes); ``contract=False``
    keeps every product rounded before a sum (where a fused multiply-add would turn an exact
    cancellation, such as the cross product of two equal edges, into a rounding residue)."""
    options = dict(
        cache=True, nogil=True, parallel=parallel, error_model="numpy",
        boundscheck=False, fastmath={"contract"} if contract else False, inline=inline,
    )
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)


def serial_kernel(fn=None, /, *, inline: str = "never", contract: bool = True):
    """Compile ``fn`` like :func:`kernel`, without parallel loops (helpers called by kernels)."""
    return kernel(fn, parallel=False, inline=inline, contract=contract)


def n_blocks(n_items: int) -> int:
    """Number of :data:`BLOCK`-sized blocks covering ``n_items`` (at least 1)."""
    return max(1, -(-int(n_items) // BLOCK))
