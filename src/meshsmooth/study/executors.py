"""Where sweep tasks run: local processes, or a Dask cluster, behind the
``concurrent.futures`` interface.

Dask is optional (``pip install 'meshsmooth[dask]'``) and imported only here, only when a
Dask executor is asked for.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

from ..errors import MissingDependencyError

__all__ = ["local_executor", "dask_executor", "single_threaded_worker"]


def single_threaded_worker() -> None:
    """Process initializer: one compute thread per worker process (no oversubscription)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"


def local_executor(workers: int | None = None) -> ProcessPoolExecutor:
    """A pool of ``workers`` local processes (default: one per core).

    Worker processes are started with the ``spawn`` method, so that they do not inherit
    locks or thread pools of the driver.
    """
    import multiprocessing

    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=single_threaded_worker)


class DaskExecutor:
    """A ``concurrent.futures`` executor on a Dask ``distributed.Client``.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:port``).
    workers : int, optional
        Without a scheduler: start a ``LocalCluster`` of this many single-threaded worker
        processes.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise MissingDependencyError("distributed", "dask", "Dask sweeps") from None
        self.cluster = None
        if scheduler:
            self.client = Client(scheduler)
        else:
            single_threaded_worker()  # inherited by the worker processes
            self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                        threads_per_worker=1, processes=True,
                                        dashboard_address=None)
            self.client = Client(self.cluster)
        self._executor = self.client.get_executor(pure=False)

    def submit(self, fn, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        try:
            self._executor.shutdown(wait=wait and not cancel_futures)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown(cancel_futures=exc[0] is not None)


def dask_executor(scheduler: str | None = None, workers: int | None = None) -> DaskExecutor:
    """A :class:`DaskExecutor` on ``scheduler``, or on a new local cluster of ``workers``."""
    return DaskExecutor(scheduler, workers)
