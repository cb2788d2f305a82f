"""Where a robust tuning's flights are flown: in this process, a local pool, or dask.

The executors are the execution layer's ``map`` executors (:func:`pitchlab.execution.pool.make_executor`):
``map(fn, items)`` returns the results in the order of ``items``, so the search sees the same
costs whichever flies them (:mod:`.set_objective`). One executor serves a whole tuning: its
workers (and their JSBSim models, built by :func:`.set_objective.warm_worker`) are started once.

- ``local``: one worker, this process (:class:`~pitchlab.execution.pool.SerialExecutor`);
  more, a pool of spawned processes with single-threaded BLAS
  (:class:`~pitchlab.execution.pool.ProcessExecutor`), one flight per task.
- ``dask``: a ``distributed`` client on a ``LocalCluster`` of ``workers`` single-threaded
  processes, or on the scheduler at ``scheduler`` (TLS with ``security``: as campaigns,
  docs/campaigns.md) (:class:`~pitchlab.execution.dask.DaskMapExecutor`). Every worker warms up
  as it joins the tuning; a lost flight ends the tuning in one line that says how to resume.
"""

from __future__ import annotations

from pathlib import Path

from pitchlab.execution.pool import make_executor
from pitchlab.tuning.set_objective import warm_worker

RESUME_HINT = "rerun the same command to resume from the last checkpoint"


def make_flight_executor(kind: str = "local", workers: int | None = 1, scheduler: str | None = None,
                         root: Path | None = None, security: Path | None = None):
    """The executor ``kind`` (``local`` or ``dask``) with ``workers`` processes (``local`` and
    None: 1; ``dask`` and None: 2 or the CPU count if lower), refused first
    (:func:`pitchlab.execution.checks.check_request`)."""
    return make_executor(workers, warm_worker, (root,), kind, scheduler, security, RESUME_HINT)
