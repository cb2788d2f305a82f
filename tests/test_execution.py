"""The execution layer: the one check of an executor request, and the executors built from it."""

from __future__ import annotations

from pathlib import Path

import pytest

from pitchlab.campaign.executors import DaskExecutor, LocalExecutor
from pitchlab.campaign.executors import make_executor as make_campaign_executor
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.checks import EXECUTORS, check_request, check_workers, default_workers
from pitchlab.execution.pool import ProcessExecutor, SerialExecutor, make_executor
from pitchlab.tuning.flight_executors import make_flight_executor
from pitchlab.tuning.robust import check_set_request
from pitchlab.tuning.tune import check_request as check_tune_request


@pytest.mark.parametrize("kind, workers, scheduler, security, message", [
    ("slurm", None, None, None, "unknown executor 'slurm'; allowed: local, dask"),
    ("local", None, "tcp://127.0.0.1:8786", None, "--scheduler needs --executor dask"),
    ("local", None, None, Path("security.toml"), "--scheduler-security needs --executor dask"),
    ("local", 0, None, None, "--workers 0: a whole number of at least 1"),
    ("dask", -2, None, None, "--workers -2: a whole number of at least 1"),
    ("local", 1.5, None, None, "--workers 1.5: a whole number of at least 1"),
    ("local", True, None, None, "--workers True: a whole number of at least 1"),
    ("local", "2", None, None, "--workers 2: a whole number of at least 1"),
])
def test_every_refusal_of_an_executor_request(kind, workers, scheduler, security, message):
    with pytest.raises(PitchlabError) as refused:
        check_request(kind, workers, scheduler, security)
    assert str(refused.value) == message


def test_the_refusals_come_in_order_name_scheduler_security_workers():
    with pytest.raises(PitchlabError, match="unknown executor"):
        check_request("nosuch", 0, "tcp://x:1", Path("s.toml"))
    with pytest.raises(PitchlabError, match="--scheduler needs"):
        check_request("local", 0, "tcp://x:1", Path("s.toml"))
    with pytest.raises(PitchlabError, match="--scheduler-security needs"):
        check_request("local", 0, None, Path("s.toml"))


@pytest.mark.parametrize("kind, workers, scheduler, security", [
    ("local", None, None, None), ("local", 1, None, None), ("local", 3, None, None),
    ("dask", None, None, None), ("dask", 2, "tcp://127.0.0.1:8786", None),
    ("dask", 2, "tls://127.0.0.1:8786", Path("security.toml")),  # the file is read where the client is made
])
def test_requests_that_can_run_pass(kind, workers, scheduler, security):
    assert kind in EXECUTORS
    check_request(kind, workers, scheduler, security)


def test_workers_none_is_the_default_only_where_allowed():
    check_workers(None)
    with pytest.raises(PitchlabError, match="--workers None: a whole number of at least 1"):
        check_workers(None, allow_none=False)
    assert 1 <= default_workers() <= 2


@pytest.mark.parametrize("refuse", [
    lambda: make_executor(0),
    lambda: make_executor(2, kind="slurm"),
    lambda: make_campaign_executor("local", 0),
    lambda: make_campaign_executor("local", 2, scheduler="tcp://127.0.0.1:8786"),
    lambda: make_flight_executor("local", 2, security=Path("s.toml")),
    lambda: check_set_request("fuzzy-pi", "pso", "mean", executor="slurm"),
    lambda: check_tune_request("fuzzy-pi", "pso", "flight", 0),
    lambda: LocalExecutor(workers=0),
    lambda: DaskExecutor(workers=0),
])
def test_campaigns_tunings_and_robust_tunings_refuse_through_the_one_check(refuse):
    with pytest.raises(PitchlabError) as refused:
        refuse()
    assert str(refused.value) in {"--workers 0: a whole number of at least 1",
                                  "unknown executor 'slurm'; allowed: local, dask",
                                  "--scheduler needs --executor dask", "--scheduler-security needs --executor dask"}


def _square(x):
    return x * x


def test_the_map_executors_keep_the_order_of_their_items():
    with make_executor(None) as serial:
        assert isinstance(serial, SerialExecutor) and serial.map(_square, [3, 1, 2]) == [9, 1, 4]
    with make_executor(2) as pool:
        assert isinstance(pool, ProcessExecutor) and pool.map(_square, [3, 1, 2]) == [9, 1, 4]


def test_the_worker_pool_flies_any_module_level_task():
    from pitchlab.execution.workers import WorkerPool

    records = []
    WorkerPool(_square, workers=2).run([3, 1, 2], records.append)
    assert sorted(records) == [1, 4, 9]


def _pid(_):
    import os

    return os.getpid()


def test_workers_started_ahead_are_the_ones_that_run_and_stop_ends_them():
    from pitchlab.execution.workers import WorkerPool

    pool = WorkerPool(_pid, workers=2)
    pool.start()
    ahead = [w.process for w in pool._started]
    assert all(p.is_alive() for p in ahead)
    records = []
    pool.run(list(range(6)), records.append)
    assert set(records) <= {p.pid for p in ahead} and len(records) == 6  # no worker spawned afresh
    pool.stop()
    assert not any(p.is_alive() for p in ahead)
    unused = WorkerPool(_pid, workers=1)
    unused.start()
    process = unused._started[0].process
    unused.stop()  # started, never run (a campaign refused in its design step): stopped all the same
    assert not process.is_alive()


def test_the_execution_layer_imports_only_core_and_itself():
    import ast

    for path in (Path(__file__).parents[1] / "pitchlab" / "execution").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                if name.startswith("pitchlab"):
                    assert name.startswith(("pitchlab.core", "pitchlab.execution")), f"{path.name} imports {name}"
