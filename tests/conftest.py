"""Shared fixtures: flights are cached per session, since several tests read the same one."""

from __future__ import annotations

import functools

import pytest

from pitchlab.api import fly


@functools.lru_cache(maxsize=None)
def cached_flight(scenario: str, controller: str, plant: str | None = None, seed: int | None = None):
    return fly(scenario, controller=controller, plant=plant, seed=seed)


@pytest.fixture
def flight():
    return cached_flight
