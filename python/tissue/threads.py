"""How many threads the engine's parallel loops use: rayon's global pool, sized once per process.

The pool is built at the first parallel computation (any force, energy or stress evaluation)
with ``RAYON_NUM_THREADS`` threads, or one per core; after that it cannot be resized. So
:func:`set_num_threads` works before the first simulation of a process and raises
:class:`~tissue.errors.ThreadPoolError` after it (unless the pool already has that size).
Results never depend on it: force assembly is a gather, bitwise equal on any thread count.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from . import _core
from ._validate import positive_int
from .errors import ThreadPoolError

__all__ = ["set_num_threads"]


def set_num_threads(n: int) -> int:
    """Give the engine's thread pool ``n`` threads; returns ``n``.

    Call it before the first simulation of the process (``import tissue`` alone is fine). Once
    the pool exists (built by the first parallel loop with ``RAYON_NUM_THREADS`` threads or one
    per core) it cannot be resized: calling again with its size is a no-op, any other size
    raises ThreadPoolError naming the size it has. Worker processes of :func:`tissue.sweep.run`
    get their share of the cores automatically, and so do Dask workers (one thread per worker
    thread, :func:`dask_worker_plugin`).
    """
    n = positive_int("n", n)
    have = _core.set_num_threads(n)
    if have != n:
        raise ThreadPoolError(
            f"the engine's thread pool already has {have} threads and cannot be resized to n={n}: "
            "it is built at the first simulation of a process; call tissue.set_num_threads first "
            "(or set RAYON_NUM_THREADS before starting Python)"
        )
    return n


def dask_worker_plugin() -> Any:
    """A ``distributed.WorkerPlugin`` that sizes each Dask worker's thread pool to the worker's
    own thread count (``nthreads``), so that a worker never runs more engine threads than the
    cores it was given (without it every worker of a node starts one thread per core of the
    node). :func:`tissue.sweep.run` registers it on the client it is given. A worker whose
    ``RAYON_NUM_THREADS`` is set keeps that; one whose pool exists already (it ran a simulation
    before the plugin arrived) keeps its size and logs a warning."""
    from distributed import WorkerPlugin

    class RayonThreads(WorkerPlugin):
        name = "tissue-rayon-threads"

        def setup(self, worker: Any) -> None:
            if "RAYON_NUM_THREADS" in os.environ:
                return
            n = int(worker.state.nthreads)
            have = _core.set_num_threads(n)
            if have != n:
                logging.getLogger("tissue").warning(
                    "worker %s: the engine's thread pool already has %d threads, not the worker's %d",
                    worker.address,
                    have,
                    n,
                )

    return RayonThreads()
