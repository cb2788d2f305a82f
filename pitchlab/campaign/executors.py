"""Where a campaign's runs are flown: a local process pool, or a dask.distributed cluster.

Both call ``on_record(record)`` in the calling process as each run ends, in completion order
(which varies; the tables do not depend on it). A run whose worker dies is retried once, then
recorded as ``failed`` with the reason; every other run goes on.

- :class:`LocalExecutor` keeps ``workers`` spawned processes, each building its JSBSim models
  once (:func:`.worker.initialise`) and flying one run at a time through its own pipe, so the
  pool always knows which run a dead worker held. A dead worker is replaced.
- :class:`DaskExecutor` submits every run to a ``distributed`` scheduler (an address, or a
  ``LocalCluster`` of ``workers`` single-threaded processes started here). Each dask worker
  process builds its models on first use and keeps them. Dask reschedules the runs of a worker
  that dies; the local cluster allows one such retry (``distributed.scheduler.allowed-failures``
  = 1), after which the run is recorded as failed.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections import deque
from multiprocessing.connection import wait
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.blas import BLAS_THREAD_VARIABLES, restore_environment, single_threaded_blas
from pitchlab.execution.isolation import describe_exit
from pitchlab.campaign import worker
from pitchlab.execution.dask_security import check_scheduler_security

MAX_ATTEMPTS = 2
"""A run is flown at most twice when its worker dies (retried once)."""
RUN_TIMEOUT_S = 900.0
"""A local worker still on one run after this long is taken as hung, killed, and its run
retried once (a 120 s hold flies in about 1 s here)."""
START_DEATHS = 3
"""Workers that die on their first run, before any run of the campaign has finished, in a row:
the workers cannot start (a script without a main guard, a broken install), and the campaign
stops instead of recording every run as failed."""
EXECUTORS = ("local", "dask")


def _died_record(task, attempts: int, exitcode) -> dict:
    return {"run_id": task.run_id, "status": "failed", "attempts": attempts, "metric_sets": {}, "history_csv_gz": None,
            "message": f"worker process died ({describe_exit(exitcode)}) on each of {attempts} attempts"}


def _worker_main(conn, root) -> None:
    worker.quiet_signals()  # Ctrl-C is the campaign's to report, in one line
    worker.initialise(root)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):  # the campaign is gone: so are we
            return
        if task is None:
            return
        record = worker.execute(task)
        try:
            conn.send(record)
        except (OSError, EOFError):  # BrokenPipeError: the campaign was killed; leave quietly
            return


class _Worker:
    def __init__(self, ctx, root):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, root), daemon=True)
        self.process.start()
        child.close()
        self.task = None
        self.done = 0
        self.started = 0.0

    def stop(self, kill: bool = False) -> None:
        try:
            if kill:
                self.process.kill()
            else:
                self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


class LocalExecutor:
    """A pool of ``workers`` spawned processes (see the module docstring)."""

    name = "local"

    def __init__(self, workers: int = 2, root: Path | None = None, run_timeout_s: float = RUN_TIMEOUT_S):
        if workers < 1:
            raise PitchlabError(f"--workers {workers}: must be at least 1")
        self.workers = workers
        self.root = root
        self.run_timeout_s = run_timeout_s

    def check(self) -> None:
        """Nothing to check before a campaign: the pool starts with the first run."""

    def pids(self) -> list[int]:
        """Process ids of the live workers (for tests that kill one)."""
        return [w.process.pid for w in getattr(self, "_pool", []) if w.process.is_alive()]

    def run(self, tasks, on_record) -> None:
        ctx = multiprocessing.get_context("spawn")
        saved = single_threaded_blas()
        pending = deque(tasks)
        attempts: dict[str, int] = {}
        state = {"finished": 0, "start_deaths": 0}
        self._pool = []

        def replace(w):
            w.stop(kill=True)
            self._pool[self._pool.index(w)] = _Worker(ctx, self.root)

        def died(w, exitcode, hung: bool = False) -> None:
            task, w.task = w.task, None
            first_run = w.done == 0
            replace(w)
            if hung:
                if attempts[task.run_id] < MAX_ATTEMPTS:
                    pending.appendleft(task)
                else:
                    record = _died_record(task, attempts[task.run_id], exitcode)
                    record["message"] = (f"no result after {self.run_timeout_s:g} s on each of "
                                         f"{attempts[task.run_id]} attempts (worker killed)")
                    on_record(record)
                return
            if first_run and state["finished"] == 0 and worker.startup_failure(exitcode):
                state["start_deaths"] += 1
                if state["start_deaths"] >= START_DEATHS:
                    raise PitchlabError(
                        f"campaign worker processes die before finishing any run (exit code {exitcode}, "
                        f"{START_DEATHS} in a row); a script that calls compare() needs an "
                        "'if __name__ == \"__main__\":' guard (the workers are spawned)")
            if attempts[task.run_id] < MAX_ATTEMPTS:
                pending.appendleft(task)
            else:
                on_record(_died_record(task, attempts[task.run_id], exitcode))

        try:
            self._pool = [_Worker(ctx, self.root) for _ in range(min(self.workers, max(len(pending), 1)))]
            while pending or any(w.task is not None for w in self._pool):
                for w in list(self._pool):
                    if w.task is not None or not pending:
                        continue
                    if not w.process.is_alive():  # died idle: costs no attempt
                        replace(w)
                        continue
                    task = pending.popleft()
                    try:
                        w.conn.send(task)
                    except (OSError, ValueError):  # died idle, between the check and the send
                        pending.appendleft(task)
                        replace(w)
                        continue
                    w.task = task
                    w.started = time.monotonic()
                    attempts[task.run_id] = attempts.get(task.run_id, 0) + 1
                busy = [w for w in self._pool if w.task is not None]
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
                        w.task = None
                        w.done += 1
                        state["finished"] += 1
                        on_record(record)
                        continue
                    if w.process.is_alive() and w.conn not in ready:
                        continue
                    w.process.join(timeout=5)
                    died(w, w.process.exitcode)
        finally:
            for w in self._pool:
                w.stop(kill=w.task is not None)
            self._pool = []
            restore_environment(saved)


def _dask_execute(task, root):
    return worker.execute(task, root)


class DaskExecutor:
    """Runs on a ``distributed`` scheduler at ``address``, or on a local cluster of ``workers``.

    ``security``: a ``--scheduler-security`` file for a ``tls://`` address, checked here, before
    anything is written (:mod:`.dask_security`).
    """

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2, root: Path | None = None,
                 connect_timeout_s: float = 5.0, security: Path | None = None):
        if workers < 1:
            raise PitchlabError(f"--workers {workers}: must be at least 1")
        self.tls = check_scheduler_security(address, security)
        self.address = address
        self.workers = workers
        self.root = root
        self.connect_timeout_s = connect_timeout_s

    def check(self) -> None:
        """Refuse an unreachable scheduler before the campaign starts (a local cluster is not started)."""
        if self.address is not None:
            client, _ = self._client()
            client.close()

    def _client(self):
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise PitchlabError("--executor dask needs dask.distributed: pip install 'pitchlab[dask]'") from None
        if self.address is None:
            with dask.config.set({"distributed.scheduler.allowed-failures": MAX_ATTEMPTS - 1,
                                  "distributed.worker.daemon": False}):
                cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40,
                                       env={k: "1" for k in BLAS_THREAD_VARIABLES})
            return Client(cluster), cluster
        import threading

        result: dict = {}

        def connect():  # under a hard deadline: a port that accepts but never answers hangs Client
            try:
                result["client"] = Client(self.address, timeout=f"{self.connect_timeout_s}s",
                                          security=None if self.tls is None else self.tls.security())
            except BaseException as exc:  # noqa: BLE001 - reported as one line below
                result["error"] = exc

        thread = threading.Thread(target=connect, daemon=True)
        thread.start()
        thread.join(self.connect_timeout_s + 5.0)
        if "client" in result:
            return result["client"], None
        exc = result.get("error")
        why = "no answer" if exc is None else f"{type(exc).__name__}: {(str(exc).splitlines() or ['no answer'])[0]}"
        hint = ""
        if type(exc).__name__.endswith("CommClosedError"):  # the scheduler hung up on us: most often TLS
            hint = ("; is this client's certificate (--scheduler-security) signed by the scheduler's CA?"
                    if self.tls is not None else "; a TLS scheduler needs tls:// and --scheduler-security")
        raise PitchlabError(f"--scheduler {self.address}: cannot reach the dask scheduler ({why}){hint}")

    def run(self, tasks, on_record) -> None:
        if not tasks:
            return
        from distributed import as_completed

        client, cluster = self._client()
        try:
            # keys are dask's own (random): two campaigns on one scheduler never share a result
            futures = {client.submit(_dask_execute, t, self.root, pure=False): t for t in tasks}
            for future in as_completed(list(futures)):
                task = futures.pop(future)
                try:
                    record = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and the like
                    record = {"run_id": task.run_id, "status": "failed", "metric_sets": {}, "history_csv_gz": None,
                              "message": f"dask: {type(exc).__name__}: {exc}".splitlines()[0]}
                future.release()  # the history leaves the cluster's memory
                on_record(record)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def make_executor(kind: str, workers: int | None, scheduler: str | None = None, root: Path | None = None,
                  security: Path | None = None):
    """``local`` or ``dask`` (``scheduler``: a dask scheduler address, ``security``: its
    ``--scheduler-security`` file; dask only)."""
    if kind not in EXECUTORS:
        raise PitchlabError(f"unknown executor {kind!r}; allowed: {', '.join(EXECUTORS)}")
    if scheduler is not None and kind != "dask":
        raise PitchlabError("--scheduler needs --executor dask")
    if security is not None and kind != "dask":
        raise PitchlabError("--scheduler-security needs --executor dask")
    n = workers if workers is not None else min(2, os.cpu_count() or 1)
    if kind == "local":
        return LocalExecutor(n, root)
    return DaskExecutor(scheduler, n, root, security=security)
