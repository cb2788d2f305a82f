"""What every executor does in a process that evaluates: quiet Ctrl-C, run the initializer once,
keep what it returned (:func:`worker_context`).

An executor's ``initializer`` is a picklable callable (a module-level function) given by its
caller: the execution layer knows nothing of what it builds (a JSBSim model cache, fuzzy
surfaces). It runs once in each process that evaluates: a pool's workers, a dask cluster's
workers, or this process for a serial executor.
"""

from __future__ import annotations

import signal

_context = None


def quiet_signals() -> None:
    """In a worker process: ignore SIGINT (Ctrl-C reaches the whole process group; the main
    process reports it, in one line, and stops the workers), so a busy worker prints no traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_context():
    """What the executor's initializer returned in this process (None without one)."""
    return _context


def run_initializer(initializer, initargs=(), worker: bool = False) -> None:
    """Run ``initializer(*initargs)`` and keep its value for :func:`worker_context` (``worker``:
    this is a worker process, so quiet its signals first)."""
    global _context
    if worker:
        quiet_signals()
    _context = None if initializer is None else initializer(*initargs)


def clear_context() -> None:
    """Forget the initializer's value (a serial executor closing)."""
    global _context
    _context = None


class MapExecutor:
    """What every ``map`` executor shares: ``with`` closes it."""

    def close(self) -> None:
        """Stop its workers (nothing here)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
