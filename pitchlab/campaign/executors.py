"""Where a campaign's runs are flown: a local process pool, or a dask.distributed cluster.

Both are the execution layer's (:mod:`pitchlab.execution`), given the campaign's worker
(:func:`.worker.initialise` once per process, :func:`.worker.execute` per run) and its record
of a run that never gave a result. Both call ``on_record(record)`` in the calling process as
each run ends, in completion order (which varies; the tables do not depend on it). A run whose
worker dies is retried once, then recorded as ``failed`` with the reason; every other run goes on.

- :class:`LocalExecutor` keeps ``workers`` spawned processes, each building its JSBSim models
  once and flying one run at a time through its own pipe, so the pool always knows which run a
  dead worker held (:class:`~pitchlab.execution.workers.WorkerPool`). A dead worker is replaced.
- :class:`DaskExecutor` submits every run to a ``distributed`` scheduler (an address, or a
  ``LocalCluster`` of ``workers`` single-threaded processes started here). Each dask worker
  process builds its models on first use and keeps them. Dask reschedules the runs of a worker
  that dies; the local cluster allows one such retry, after which the run is recorded as failed
  (:class:`~pitchlab.execution.dask.DaskRunner`).
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from pitchlab.campaign import worker
from pitchlab.execution.checks import LOCAL, check_request, default_workers
from pitchlab.execution.dask import CONNECT_TIMEOUT_S, DaskRunner
from pitchlab.execution.workers import RUN_TIMEOUT_S, WorkerPool


def failed_record(task, attempts, message: str) -> dict:
    """The record of a run that never gave a result (``attempts`` None: dask counted them)."""
    record = {"run_id": task.run_id, "status": "failed"}
    if attempts is not None:
        record["attempts"] = attempts
    record.update({"metric_sets": {}, "history_csv_gz": None, "message": message})
    return record


def cannot_start(exitcode, deaths: int) -> str:
    return (f"campaign worker processes die before finishing any run (exit code {exitcode}, "
            f"{deaths} in a row); a script that calls compare() needs an "
            "'if __name__ == \"__main__\":' guard (the workers are spawned)")


class LocalExecutor(WorkerPool):
    """A pool of ``workers`` spawned processes flying runs (see the module docstring)."""

    def __init__(self, workers: int = 2, root: Path | None = None, run_timeout_s: float = RUN_TIMEOUT_S):
        super().__init__(worker.execute, workers, worker.initialise, (root,), failed_record, run_timeout_s,
                         cannot_start)
        self.root = root


class DaskExecutor(DaskRunner):
    """Runs on a ``distributed`` scheduler at ``address``, or on a local cluster of ``workers``
    (``security``: a ``--scheduler-security`` file for a ``tls://`` address)."""

    def __init__(self, address: str | None = None, workers: int = 2, root: Path | None = None,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S, security: Path | None = None):
        super().__init__(worker.execute, (root,), failed_record, address, workers, security, connect_timeout_s)
        self.root = root


@contextmanager
def started(ex):
    """``ex`` with its workers started at once where it can start them ahead of its runs
    (:meth:`~pitchlab.execution.workers.WorkerPool.start`: the local pool), and those stopped on
    the way out if no run took them over. Another executor (dask, a caller's) starts as it runs."""
    start, stop = getattr(ex, "start", None), getattr(ex, "stop", None)
    if start is not None:
        start()
    try:
        yield ex
    finally:
        if stop is not None:
            stop()


def make_executor(kind: str, workers: int | None, scheduler: str | None = None, root: Path | None = None,
                  security: Path | None = None):
    """``local`` or ``dask`` (``scheduler``: a dask scheduler address, ``security``: its
    ``--scheduler-security`` file; dask only), refused first (:func:`~pitchlab.execution.checks.check_request`)."""
    check_request(kind, workers, scheduler, security)
    n = workers if workers is not None else default_workers()
    if kind == LOCAL:
        return LocalExecutor(n, root)
    return DaskExecutor(scheduler, n, root, security=security)
