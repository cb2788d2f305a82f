"""Where a robust tuning's flights are flown: in this process, a local pool, or dask.

Each executor has ``map(fn, items)`` returning the results in the order of ``items``, so the
search sees the same costs whichever flies them (:mod:`.set_objective`). One executor serves a
whole tuning: its workers (and their JSBSim models) are started once.

- ``local``: one worker, this process (:class:`~pitchlab.execution.pool.SerialExecutor`);
  more, a pool of spawned processes with single-threaded BLAS
  (:class:`~pitchlab.execution.pool.ProcessExecutor`), one flight per task.
- ``dask``: a ``distributed`` client on a ``LocalCluster`` of ``workers`` single-threaded
  processes, or on the scheduler at ``scheduler`` (TLS with ``security``: as campaigns,
  docs/campaigns.md). Every worker warms up as it joins the tuning (``client.run``); each flight
  is a task with dask's own key (``pure=False``); a generation is gathered in order, then released.
"""

from __future__ import annotations

import os
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.execution.pool import ProcessExecutor, SerialExecutor
from pitchlab.tuning.set_objective import warm_worker

FLIGHT_EXECUTORS = ("local", "dask")


class DaskFlightExecutor:
    """``map`` over a dask cluster (module docstring)."""

    name = "dask"

    def __init__(self, workers: int = 2, scheduler: str | None = None, root: Path | None = None,
                 security: Path | None = None):
        from pitchlab.campaign.executors import DaskExecutor

        self.workers = workers
        self._campaign = DaskExecutor(scheduler, workers, root, security=security)
        self._client, self._cluster = self._campaign._client()
        try:  # every worker builds its models and fuzzy surfaces once, before the first generation
            self._client.run(warm_worker, root)
        except BaseException:
            self.close()
            raise

    def map(self, fn, items) -> list:
        items = list(items)
        if not items:
            return []
        futures = self._client.map(fn, items, pure=False)
        try:
            return self._client.gather(futures)
        except Exception as exc:  # noqa: BLE001 - KilledWorker and the like: one line
            raise PitchlabError(f"dask: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}; "
                                "rerun the same command to resume from the last checkpoint") from None
        finally:
            for f in futures:
                f.release()

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            if self._cluster is not None:
                self._cluster.close()
            self._client = self._cluster = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def check_executor(kind: str, workers: int | None, scheduler: str | None = None, security: Path | None = None) -> None:
    """PitchlabError for an executor request that cannot run (before anything is flown)."""
    if kind not in FLIGHT_EXECUTORS:
        raise PitchlabError(f"unknown executor {kind!r}; allowed: {', '.join(FLIGHT_EXECUTORS)}")
    if scheduler is not None and kind != "dask":
        raise PitchlabError("--scheduler needs --executor dask")
    if security is not None and kind != "dask":
        raise PitchlabError("--scheduler-security needs --executor dask")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise PitchlabError(f"--workers {workers}: a whole number of at least 1")


def make_flight_executor(kind: str = "local", workers: int | None = 1, scheduler: str | None = None,
                         root: Path | None = None, security: Path | None = None):
    """The executor ``kind`` (``local`` or ``dask``) with ``workers`` processes (``local`` and
    None: 1; ``dask`` and None: 2 or the CPU count if lower)."""
    check_executor(kind, workers, scheduler, security)
    if kind == "dask":
        n = workers if workers is not None else min(2, os.cpu_count() or 1)
        return DaskFlightExecutor(n, scheduler, root, security)
    if not workers or workers == 1:
        return SerialExecutor(warm_worker, (root,))
    return ProcessExecutor(workers, warm_worker, (root,))
