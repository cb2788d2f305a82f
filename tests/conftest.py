"""Shared fixtures: flights are cached per session, since several tests read the same one."""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import tempfile

import pytest

from pitchlab.api import fly

if not os.environ.get("PITCHLAB_CACHE_DIR"):  # the session's design cache (pitchlab.core.cache), never the user's
    os.environ["PITCHLAB_CACHE_DIR"] = tempfile.mkdtemp(prefix="pitchlab-test-cache-")  # the CLI's subprocesses inherit it
    atexit.register(shutil.rmtree, os.environ["PITCHLAB_CACHE_DIR"], True)


@functools.lru_cache(maxsize=None)
def cached_flight(scenario: str, controller: str, plant: str | None = None, seed: int | None = None):
    return fly(scenario, controller=controller, plant=plant, seed=seed)


@pytest.fixture
def flight():
    return cached_flight
