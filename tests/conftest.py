"""Shared fixtures: flights are cached per session, since several tests read the same one.

The suite runs on every core with ``--dist loadgroup`` (pyproject.toml): a test is sent to any
worker on its own, except that the tests of one file sharing a module-scoped fixture of that
file go to one worker together (:func:`pytest_collection_modifyitems`), so the fixture is built
once and the long files spread over the workers.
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

WIDE_SCOPES = ("module", "package", "session")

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
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(list(args), code, out, err)
    return run


def shared_fixtures(item) -> tuple[str, ...]:
    """The module-scoped fixtures of ``item``'s own file that ``item`` uses (directly or not)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return ()
    module = item.nodeid.split("::")[0]
    return tuple(sorted(name for name, defs in info.name2fixturedefs.items()
                        if defs and defs[-1].scope in WIDE_SCOPES and defs[-1].baseid == module))


def pytest_collection_modifyitems(config, items):
    """An ``xdist_group`` per file and set of tests linked by shared fixtures (two tests using a
    common one are in the same group): one worker builds each such fixture once."""
    owner: dict[tuple[str, str], str] = {}  # (file, fixture) -> a group's first fixture, union-find

    def find(key):
        while owner[key] != key[1]:
            key = (key[0], owner[key])
        return key[1]

    used = {}
    for item in items:
        module, shared = item.nodeid.split("::")[0], shared_fixtures(item)
        used[item.nodeid] = (module, shared)
        for name in shared:
            owner.setdefault((module, name), name)
        roots = sorted({find((module, name)) for name in shared})
        for root in roots[1:]:
            owner[(module, root)] = roots[0]
    for item in items:
        module, shared = used[item.nodeid]
        if shared:
            item.add_marker(pytest.mark.xdist_group(f"{module}:{find((module, shared[0]))}"))
