"""dask.distributed as an executor: one way to make the client, two ways to hand it work.

- :func:`dask_client`: a client on the scheduler at an address (TLS with a
  ``--scheduler-security`` file, :mod:`.dask_security`; refused in one line if it cannot be
  reached), or on a ``LocalCluster`` of single-threaded worker processes started here, which
  allows a task one retry when its worker dies (``distributed.scheduler.allowed-failures``).
- :class:`DaskRunner`: every item submitted at once, each record to ``on_record`` as it ends
  (completion order), like :class:`~pitchlab.execution.workers.WorkerPool`.
- :class:`DaskMapExecutor`: ``map(fn, items)`` in the order of ``items``, like
  :class:`~pitchlab.execution.pool.ProcessExecutor`; every worker runs the initializer as it
  joins (``client.run``).

Every task has dask's own (random) key (``pure=False``): two callers on one scheduler never
share a result; a result is released once read, so it leaves the cluster's memory.

dask is an optional dependency (``pip install 'pitchlab[dask]'``): it is imported inside the
functions that use it, never at the top of this module, so that pitchlab imports without it
and asking for ``--executor dask`` without it is refused in one line (:data:`DASK_NEEDED`).
"""

from __future__ import annotations

import threading
from pathlib import Path

from pitchlab.core.blas import BLAS_THREAD_VARIABLES
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.checks import DASK, check_workers
from pitchlab.execution.context import MapExecutor, run_initializer
from pitchlab.execution.dask_security import ClientTLS, check_scheduler_security
from pitchlab.execution.workers import MAX_ATTEMPTS, failed_item

DASK_NEEDED = "--executor dask needs dask.distributed: pip install 'pitchlab[dask]'"
CONNECT_TIMEOUT_S = 5.0
"""How long a scheduler at an address has to answer."""


def dask_client(address: str | None, workers: int, tls: ClientTLS | None = None,
                connect_timeout_s: float = CONNECT_TIMEOUT_S):
    """``(client, cluster)``: on the scheduler at ``address`` (``cluster`` None), or on a new
    ``LocalCluster`` of ``workers`` single-threaded processes (:func:`close_client` closes both)."""
    try:  # optional dependency: imported here, not at the top (module docstring)
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise PitchlabError(DASK_NEEDED) from None
    if address is None:
        with dask.config.set({"distributed.scheduler.allowed-failures": MAX_ATTEMPTS - 1,
                              "distributed.worker.daemon": False}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40,
                                   env={k: "1" for k in BLAS_THREAD_VARIABLES})
        return Client(cluster), cluster
    result: dict = {}

    def connect():  # under a hard deadline: a port that accepts but never answers hangs Client
        try:
            result["client"] = Client(address, timeout=f"{connect_timeout_s}s",
                                      security=None if tls is None else tls.security())
        except BaseException as exc:  # noqa: BLE001 - reported as one line below
            result["error"] = exc

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(connect_timeout_s + 5.0)
    if "client" in result:
        return result["client"], None
    exc = result.get("error")
    why = "no answer" if exc is None else f"{type(exc).__name__}: {(str(exc).splitlines() or ['no answer'])[0]}"
    hint = ""
    if type(exc).__name__.endswith("CommClosedError"):  # the scheduler hung up on us: most often TLS
        hint = ("; is this client's certificate (--scheduler-security) signed by the scheduler's CA?"
                if tls is not None else "; a TLS scheduler needs tls:// and --scheduler-security")
    raise PitchlabError(f"--scheduler {address}: cannot reach the dask scheduler ({why}){hint}")


def close_client(client, cluster) -> None:
    """Close what :func:`dask_client` made: the client, then its local cluster if any."""
    client.close()
    if cluster is not None:
        cluster.close()


def task_error(exc: BaseException) -> str:
    """A lost task's exception (KilledWorker and the like) as one line."""
    return f"dask: {type(exc).__name__}: {exc}".splitlines()[0]


class DaskCluster:
    """Where the work goes: the scheduler at ``address``, or a local cluster of ``workers``.

    ``security``: a ``--scheduler-security`` file for a ``tls://`` address, checked here, before
    anything is written (:mod:`.dask_security`).
    """

    name = DASK

    def __init__(self, address: str | None = None, workers: int = 2, security: Path | None = None,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S):
        check_workers(workers, allow_none=False)
        self.tls = check_scheduler_security(address, security)
        self.address = address
        self.workers = workers
        self.connect_timeout_s = connect_timeout_s

    def check(self) -> None:
        """Refuse an unreachable scheduler before any work (a local cluster is not started)."""
        if self.address is not None:
            client, _ = self.connect()
            client.close()

    def connect(self):
        """``(client, cluster)`` (:func:`dask_client`)."""
        return dask_client(self.address, self.workers, self.tls, self.connect_timeout_s)


class DaskRunner(DaskCluster):
    """``task(item, *args)`` for every item of :meth:`run`, each record to ``on_record`` as it
    ends. A task dask gives up on (its worker died twice, say) is recorded as
    ``failed(item, None, message)``."""

    def __init__(self, task, args=(), failed=failed_item, address: str | None = None, workers: int = 2,
                 security: Path | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S):
        super().__init__(address, workers, security, connect_timeout_s)
        self.task = task
        self.args = tuple(args)
        self.failed = failed

    def run(self, items, on_record) -> None:
        if not items:
            return
        from distributed import as_completed  # optional dependency (module docstring)

        client, cluster = self.connect()
        try:
            futures = {client.submit(self.task, item, *self.args, pure=False): item for item in items}
            for future in as_completed(list(futures)):
                item = futures.pop(future)
                try:
                    record = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and the like
                    record = self.failed(item, None, task_error(exc))
                future.release()
                on_record(record)
        finally:
            close_client(client, cluster)


class DaskMapExecutor(DaskCluster, MapExecutor):
    """``map(fn, items)`` on dask, in the order of ``items`` (module docstring); connects, and
    runs ``initializer(*initargs)`` on every worker, at construction. A lost task ends the
    ``map`` with one line, ``failure_hint`` after it."""

    def __init__(self, workers: int = 2, address: str | None = None, security: Path | None = None,
                 initializer=None, initargs=(), failure_hint: str = "",
                 connect_timeout_s: float = CONNECT_TIMEOUT_S):
        super().__init__(address, workers, security, connect_timeout_s)
        self.failure_hint = failure_hint
        self._client, self._cluster = self.connect()
        try:  # every worker builds what it needs once, before the first map
            self._client.run(run_initializer, initializer, tuple(initargs))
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
            hint = f"; {self.failure_hint}" if self.failure_hint else ""
            raise PitchlabError(task_error(exc) + hint) from None
        finally:
            for f in futures:
                f.release()

    def close(self) -> None:
        if self._client is not None:
            close_client(self._client, self._cluster)
            self._client = self._cluster = None
