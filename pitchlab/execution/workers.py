"""A pool of spawned worker processes, each with its own pipe, for independent tasks of unknown
length: each task's result goes to ``on_record`` as it ends, in completion order.

Each worker runs the caller's ``initializer(*initargs)`` once (:mod:`.context`), then the
caller's ``task(item)`` for one item at a time, sent through its own pipe, so the pool always
knows which item a dead worker held:

- a worker that dies on an item is replaced and the item retried once (:data:`MAX_ATTEMPTS`),
  then recorded as failed (the caller's ``failed(item, attempts, message)`` makes the record);
  every other item goes on;
- a worker still on one item after ``run_timeout_s`` is taken as hung: killed, replaced, and
  its item retried once, then recorded as failed;
- a worker that dies idle is replaced at no cost to any item;
- :data:`START_DEATHS` workers in a row that exit with a status on their first item, before
  any item has finished, mean the workers cannot start at all (a script without a main guard,
  a broken install): the pool stops with the caller's ``cannot_start(exitcode, deaths)`` message
  instead of recording every item as failed.

Workers are spawned (a fresh interpreter) with single-threaded BLAS, like
:class:`~pitchlab.execution.pool.ProcessExecutor`, by the first :meth:`WorkerPool.run` or ahead of
it by :meth:`WorkerPool.start`; ``task``, ``initializer`` and the items must pickle.
"""

from __future__ import annotations

import multiprocessing
import time
from collections import deque
from multiprocessing.connection import wait

from pitchlab.core.blas import restore_environment, single_threaded_blas
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.checks import LOCAL, check_workers
from pitchlab.execution.context import run_initializer
from pitchlab.execution.isolation import describe_exit

MAX_ATTEMPTS = 2
"""An item is tried at most twice when its worker dies (retried once)."""
RUN_TIMEOUT_S = 900.0
"""A worker still on one item after this long is taken as hung, killed, and its item retried
once (a campaign's 120 s hold flies in about 1 s here)."""
START_DEATHS = 3
"""Workers that die on their first item, before any item has finished, in a row: the workers
cannot start, and the pool stops."""


def startup_failure(exitcode) -> bool:
    """Whether a worker that died on its first item may have failed to start at all (a script
    without a main guard exits with a status; a signal, SIGABRT from JSBSim included, is an
    item's fault or an outside kill, never a start-up one)."""
    return exitcode is not None and exitcode > 0


def failed_item(item, attempts, message: str) -> dict:
    """The default record of an item that never gave a result."""
    return {"status": "failed", "attempts": attempts, "message": message}


def cannot_start_message(exitcode, deaths: int) -> str:
    """The default message when the workers cannot start (:data:`START_DEATHS`)."""
    return (f"worker processes die before finishing any task (exit code {exitcode}, {deaths} in a row); "
            "a script that starts them needs an 'if __name__ == \"__main__\":' guard (the workers are spawned)")


def _worker_main(conn, task, initializer, initargs) -> None:
    run_initializer(initializer, initargs, worker=True)  # Ctrl-C is the caller's to report, in one line
    while True:
        try:
            item = conn.recv()
        except (EOFError, OSError):  # the caller is gone: so are we
            return
        if item is None:
            return
        record = task(item)
        try:
            conn.send(record)
        except (OSError, EOFError):  # BrokenPipeError: the caller was killed; leave quietly
            return


class _Worker:
    def __init__(self, ctx, task, initializer, initargs):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, task, initializer, initargs), daemon=True)
        self.process.start()
        child.close()
        self.item = None  # (index, item) while busy
        self.done = 0
        self.started = 0.0

    def stop(self, kill: bool = False) -> None:
        self.end(kill)
        self.join()

    def end(self, kill: bool = False) -> None:
        """Ask the worker to end (``kill``: kill it), without waiting for it."""
        try:
            if kill:
                self.process.kill()
            else:
                self.conn.send(None)
        except (OSError, ValueError):
            pass

    def join(self) -> None:
        """Wait for the worker to end (killed after 5 s)."""
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


class WorkerPool:
    """``workers`` spawned processes flying ``task`` over the items of :meth:`run` (module docstring).

    Parameters
    ----------
    task : callable
        ``task(item) -> record``, run in a worker; module level, so it pickles.
    workers : int
        Processes (a whole number >= 1).
    initializer, initargs
        Run once in each worker (:func:`~pitchlab.execution.context.run_initializer`).
    failed : callable
        ``failed(item, attempts, message) -> record`` for an item that never gave a result.
    run_timeout_s : float
        How long one item may take before its worker is taken as hung.
    cannot_start : callable
        ``cannot_start(exitcode, deaths) -> str``: the message when the workers cannot start.
    """

    name = LOCAL

    def __init__(self, task, workers: int = 2, initializer=None, initargs=(), failed=failed_item,
                 run_timeout_s: float = RUN_TIMEOUT_S, cannot_start=cannot_start_message):
        check_workers(workers, allow_none=False)
        self.task = task
        self.workers = workers
        self.initializer = initializer
        self.initargs = tuple(initargs)
        self.failed = failed
        self.run_timeout_s = run_timeout_s
        self.cannot_start = cannot_start
        self._started: list[_Worker] | None = None
        self._ended: list[_Worker] = []
        """Workers a run asked to end: :meth:`stop` or the next run waits for them."""

    def check(self) -> None:
        """Nothing to check before the items: the pool starts with :meth:`start` or the first one."""

    def start(self) -> None:
        """Spawn the workers now, ahead of :meth:`run`, so that their start-up (a campaign
        worker's imports are about 0.45 s, pandas among them, and 0.9 s through its first
        flight, JSBSim and scipy.linalg with it) overlaps what the caller does meanwhile (a
        campaign's design step). :meth:`run` takes them over and stops them at its
        end; :meth:`stop` stops them if it never comes. A second call does nothing."""
        if self._started is None:
            saved = single_threaded_blas()  # read by a spawned interpreter as it starts
            try:
                ctx = multiprocessing.get_context("spawn")
                self._started = [_Worker(ctx, self.task, self.initializer, self.initargs) for _ in range(self.workers)]
            finally:
                restore_environment(saved)

    def stop(self) -> None:
        """Stop the workers :meth:`start` spawned and no :meth:`run` took over (killed: they
        hold nothing, and may still be starting), and wait for those a run ended."""
        started, self._started = self._started or [], None
        for w in started:
            w.end(kill=True)
        self._join_ended(started)

    def _join_ended(self, more=()) -> None:
        ended, self._ended = self._ended + list(more), []
        for w in ended:
            w.join()

    def pids(self) -> list[int]:
        """Process ids of the live workers (for tests that kill one)."""
        return [w.process.pid for w in getattr(self, "_pool", []) if w.process.is_alive()]

    def run(self, items, on_record) -> None:
        """``on_record(record)`` in this process for each item as it ends (module docstring)."""
        self._join_ended()
        ctx = multiprocessing.get_context("spawn")
        saved = single_threaded_blas()
        pending = deque(enumerate(items))
        attempts: dict[int, int] = {}
        state = {"finished": 0, "start_deaths": 0}
        self._pool = []

        def new_worker():
            return _Worker(ctx, self.task, self.initializer, self.initargs)

        def replace(w):
            w.stop(kill=True)
            self._pool[self._pool.index(w)] = new_worker()

        def died(w, exitcode, hung: bool = False) -> None:
            (index, item), w.item = w.item, None
            first_run = w.done == 0
            replace(w)
            if not hung and first_run and state["finished"] == 0 and startup_failure(exitcode):
                state["start_deaths"] += 1
                if state["start_deaths"] >= START_DEATHS:
                    raise PitchlabError(self.cannot_start(exitcode, START_DEATHS))
            if attempts[index] < MAX_ATTEMPTS:
                pending.appendleft((index, item))
            elif hung:
                on_record(self.failed(item, attempts[index], f"no result after {self.run_timeout_s:g} s on each of "
                                                             f"{attempts[index]} attempts (worker killed)"))
            else:
                on_record(self.failed(item, attempts[index], f"worker process died ({describe_exit(exitcode)}) "
                                                             f"on each of {attempts[index]} attempts"))

        try:
            started, self._started = self._started, None
            self._pool = started or [new_worker() for _ in range(min(self.workers, max(len(pending), 1)))]
            while pending or any(w.item is not None for w in self._pool):
                for w in list(self._pool):
                    if w.item is not None or not pending:
                        continue
                    if not w.process.is_alive():  # died idle: costs no attempt
                        replace(w)
                        continue
                    index, item = pending.popleft()
                    try:
                        w.conn.send(item)
                    except (OSError, ValueError):  # died idle, between the check and the send
                        pending.appendleft((index, item))
                        replace(w)
                        continue
                    w.item = (index, item)
                    w.started = time.monotonic()
                    attempts[index] = attempts.get(index, 0) + 1
                busy = [w for w in self._pool if w.item is not None]
                if not busy:
                    continue
                deadline = min(w.started for w in busy) + self.run_timeout_s
                ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy],
                                 timeout=max(0.0, deadline - time.monotonic())))
                for w in busy:
                    if w.conn not in ready and w.process.sentinel not in ready:
                        if time.monotonic() - w.started >= self.run_timeout_s:
                            died(w, None, hung=True)
                        continue
                    record = None
                    try:
                        if w.conn.poll():
                            record = w.conn.recv()
                    except (EOFError, OSError):
                        record = None
                    if record is not None:
                        w.item = None
                        w.done += 1
                        state["finished"] += 1
                        on_record(record)
                        continue
                    if w.process.is_alive() and w.conn not in ready:
                        continue
                    w.process.join(timeout=5)
                    died(w, w.process.exitcode)
        finally:  # the workers end while the caller goes on (a campaign's tables); stop() waits for them
            for w in self._pool:
                w.end(kill=w.item is not None)
            self._ended += self._pool
            self._pool = []
            restore_environment(saved)
