"""The one check of an execution request: which executor, which scheduler, how many workers.

Campaigns (``pitchlab compare``), tunings (``pitchlab tune``) and robust tunings
(``pitchlab tune --design-set``) all ask for their executor in the same words (``--executor``,
``--scheduler``, ``--scheduler-security``, ``--workers``), so they are refused in the same
words, here, before anything is flown or written. The TLS file itself is checked where the
dask client is made (:func:`pitchlab.execution.dask_security.check_scheduler_security`).
"""

from __future__ import annotations

import os
from pathlib import Path

from pitchlab.core.errors import PitchlabError

LOCAL, DASK = "local", "dask"
EXECUTORS = (LOCAL, DASK)
"""The executor names: ``local`` (this machine's processes) or ``dask`` (a ``distributed`` cluster)."""


def default_workers() -> int:
    """Workers when none are asked for: 2, or the CPU count if lower."""
    return min(2, os.cpu_count() or 1)


def check_workers(workers, allow_none: bool = True) -> None:
    """PitchlabError unless ``workers`` is a whole number of at least 1 (or None, the default,
    where ``allow_none``)."""
    if workers is None and allow_none:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise PitchlabError(f"--workers {workers}: a whole number of at least 1")


def check_request(kind: str, workers: int | None = None, scheduler: str | None = None,
                  security: Path | None = None) -> None:
    """PitchlabError for an executor request that cannot run: an unknown ``kind``, a
    ``scheduler`` or ``security`` file without ``dask``, ``workers`` not a whole number >= 1."""
    if kind not in EXECUTORS:
        raise PitchlabError(f"unknown executor {kind!r}; allowed: {', '.join(EXECUTORS)}")
    if scheduler is not None and kind != DASK:
        raise PitchlabError("--scheduler needs --executor dask")
    if security is not None and kind != DASK:
        raise PitchlabError("--scheduler-security needs --executor dask")
    check_workers(workers)
