"""Shared fixtures: flights are cached per session, since several tests read the same one, and
one dask cluster serves the tests of the dask executor's results.

The suite runs on every core with ``--dist loadgroup`` (pyproject.toml): a test is sent to any
worker on its own, except that the tests of one file sharing a module-scoped fixture of that
file go to one worker together, so the fixture is built once; the longest go first
(tests/scheduling.py, whose hooks these are).
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import subprocess
import tempfile

import pytest

from pitchlab.api import fly
from pitchlab.cli import main
from pitchlab.execution.dask import dask_client
from scheduling import (pytest_addoption, pytest_collection_modifyitems,  # noqa: F401 - hooks
                        pytest_configure)

if not os.environ.get("PITCHLAB_CACHE_DIR"):  # the session's design cache (pitchlab.core.cache), never the user's
    os.environ["PITCHLAB_CACHE_DIR"] = tempfile.mkdtemp(prefix="pitchlab-test-cache-")  # the CLI's subprocesses inherit it
    atexit.register(shutil.rmtree, os.environ["PITCHLAB_CACHE_DIR"], True)


@functools.lru_cache(maxsize=None)
def cached_flight(scenario: str, controller: str, plant: str | None = None, seed: int | None = None,
                  aircraft: str | None = None):
    return fly(scenario, controller=controller, plant=plant, seed=seed, aircraft=aircraft)


@pytest.fixture
def flight():
    return cached_flight


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of one local dask cluster (two single-threaded worker processes, made as
    ``--executor dask`` makes its own) that the tests of the dask executor's results share:
    each cluster costs its workers' start and imports (about 2 s each); the cluster a campaign
    starts for itself keeps its tests (``executor="dask"`` without a scheduler)."""
    pytest.importorskip("distributed")
    client, cluster = dask_client(None, 2)
    client.close()
    yield cluster.scheduler_address
    cluster.close()


@pytest.fixture
def cli_here(capsys, monkeypatch):
    """``pitchlab ARGS`` run by :func:`pitchlab.cli.main` in this process, in folder ``cwd`` with
    ``env`` added, as a ``CompletedProcess`` (exit status, stdout, stderr): the checks of a
    command's refusals without starting an interpreter each (each command keeps a subprocess
    test of its exit status)."""
    def run(*args, cwd=None, env=None):
        if cwd is not None:
            monkeypatch.chdir(cwd)
        for name, value in (env or {}).items():
            monkeypatch.setenv(name, value)
        capsys.readouterr()
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's refusals end the interpreter with their status
            code = exc.code
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(list(args), code, out, err)
    return run
