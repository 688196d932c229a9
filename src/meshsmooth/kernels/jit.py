"""How the kernels are compiled: numba, multi-threaded, cached on disk.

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

Kernels are launched through :func:`launch`: under one lock, so that calling them from
several Python threads at once is safe whatever numba's threading layer is, and on one
thread for small inputs (below :data:`SERIAL_BELOW` items), where waking the other threads
costs more than it saves (and much more on a loaded machine).
"""

from __future__ import annotations

import contextlib
import threading

import numba

__all__ = ["kernel", "serial_kernel", "launch", "LAUNCH_LOCK", "SERIAL_BELOW", "BLOCK",
           "n_blocks"]

#: Held while a parallel kernel runs (numba's ``workqueue`` layer is not re-entrant);
#: reentrant, since preparing the arguments of a kernel may launch another one.
LAUNCH_LOCK = threading.RLock()

#: Items per block of the deterministic block reductions.
BLOCK = 4096

#: Inputs smaller than this (vertices or faces) run on one thread.
SERIAL_BELOW = 20_000


@contextlib.contextmanager
def launch(size: int):
    """Context of a kernel launch on ``size`` items: the launch lock, one thread if small."""
    with LAUNCH_LOCK:
        if size >= SERIAL_BELOW:
            yield
            return
        before = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            yield
        finally:
            numba.set_num_threads(before)


def kernel(fn=None, /, *, parallel: bool = True, inline: str = "never"):
    """Compile ``fn`` with the kernels' settings (see the module notes)."""
    options = dict(
        cache=True, nogil=True, parallel=parallel, error_model="numpy",
        boundscheck=False, fastmath={"contract"}, inline=inline,
    )
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)


def serial_kernel(fn=None, /, *, inline: str = "never"):
    """Compile ``fn`` like :func:`kernel`, without parallel loops (helpers called by kernels)."""
    return kernel(fn, parallel=False, inline=inline)


def n_blocks(n_items: int) -> int:
    """Number of :data:`BLOCK`-sized blocks covering ``n_items`` (at least 1)."""
    return max(1, -(-int(n_items) // BLOCK))
