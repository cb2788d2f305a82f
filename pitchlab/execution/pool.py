"""Where a generation is evaluated with ``map``: in this process, a pool of processes, or dask.

Both executors take an ``initializer``: a picklable callable run once in each process that
evaluates (the pool's workers, or this process for :class:`SerialExecutor`), whose return value
:func:`worker_context` then gives back there. That is where a worker builds an expensive object
once, such as its JSBSim instance::

    def make_fdm(dt_s):              # module level, so it pickles
        return new_fdm(dt_s=dt_s)

    def flight_cost(x):              # module level too
        fdm = worker_context()
        ...

    with ProcessExecutor(workers=2, initializer=make_fdm, initargs=(1 / 120,)) as ex:
        result = pso(flight_cost, dim, bounds, seed=1, executor=ex)

``map`` keeps the order of its items, so a deterministic objective gives the same results in
either executor. The pool starts its workers with the ``spawn`` method (a fresh interpreter:
no JSBSim or BLAS state inherited from the parent) and with ``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` set to 1 (findings.md: a multithreaded OpenBLAS
slowed small least-squares 20x when the other core was busy). Those variables are set in this
process's environment while the pool is open, since spawned workers read them before any
initializer could, and restored on :meth:`ProcessExecutor.close`. Scripts that use the pool
need the usual ``if __name__ == "__main__":`` guard.

On dask the same ``map`` and initializer serve (:class:`~pitchlab.execution.dask.DaskMapExecutor`);
:func:`make_executor` picks one of the three from an executor request (:mod:`.checks`).
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from pitchlab.core.blas import restore_environment, single_threaded_blas
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.checks import DASK, LOCAL, check_request, default_workers
from pitchlab.execution.context import MapExecutor, clear_context, run_initializer, worker_context
from pitchlab.execution.dask import DaskMapExecutor

__all__ = ["SerialExecutor", "ProcessExecutor", "make_executor", "worker_context"]


class SerialExecutor(MapExecutor):
    """Evaluates in this process, in order. The initializer runs once, at construction."""

    def __init__(self, initializer=None, initargs=()):
        run_initializer(initializer, tuple(initargs))

    def map(self, fn, items) -> list:
        return [fn(item) for item in items]

    def close(self) -> None:
        clear_context()


class ProcessExecutor(MapExecutor):
    """A pool of ``workers`` processes; each generation is one ``map`` over the pool.

    Parameters
    ----------
    workers : int
        Number of processes (default: the CPU count).
    initializer, initargs
        Run once in each worker; see the module docstring.
    chunksize : int
        Positions sent to a worker per task (1: best balance for costly objectives; raise it
        for cheap ones, since each task costs about 1 ms of overhead, findings.md).
    start_method : str
        ``multiprocessing`` start method; ``spawn`` by default.
    """

    def __init__(self, workers: int | None = None, initializer=None, initargs=(), chunksize: int = 1,
                 start_method: str = "spawn", failure_hint: str = ""):
        workers = workers or os.cpu_count() or 1
        if workers < 1 or chunksize < 1:
            raise ValueError("workers and chunksize must be at least 1")
        self.workers = int(workers)
        self.chunksize = int(chunksize)
        self.failure_hint = failure_hint
        self._saved_env = single_threaded_blas()
        try:
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context(start_method),
                                             initializer=run_initializer, initargs=(initializer, tuple(initargs), True))
        except BaseException:
            self._pool = None
            restore_environment(self._saved_env)
            raise

    def map(self, fn, items) -> list:
        try:
            return list(self._pool.map(fn, items, chunksize=self.chunksize))
        except BrokenProcessPool:  # a worker died (os._exit, a signal, an abort): one line
            raise PitchlabError("a worker process died while evaluating: it ended abruptly (os._exit, a signal or an abort in the "
                                "code it ran, such as a user's controller); nothing of this result was written" + (f"; {self.failure_hint}" if self.failure_hint else "")) from None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            restore_environment(self._saved_env)


def make_executor(workers: int | None, initializer=None, initargs=(), kind: str = LOCAL,
                  scheduler: str | None = None, security: Path | None = None, failure_hint: str = ""):
    """The ``map`` executor of an executor request (refused first, :func:`.checks.check_request`).

    ``local``: a :class:`SerialExecutor` for ``workers`` None or 1, else a :class:`ProcessExecutor`;
    ``dask``: a :class:`~pitchlab.execution.dask.DaskMapExecutor` on ``scheduler`` (TLS with
    ``security``) or a local cluster of ``workers`` (None: :func:`.checks.default_workers`);
    ``failure_hint`` ends its one-line error when a task is lost.
    """
    check_request(kind, workers, scheduler, security)
    if kind == DASK:
        return DaskMapExecutor(workers if workers is not None else default_workers(), scheduler, security,
                               initializer, initargs, failure_hint)
    if not workers or workers == 1:
        return SerialExecutor(initializer, initargs)
    return ProcessExecutor(workers, initializer, initargs, failure_hint=failure_hint)
