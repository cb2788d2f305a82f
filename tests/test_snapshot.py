"""Flights forked from a trimmed plant held per condition (pitchlab.plants.snapshot) fly
bit-identically to today's path: a reset and trim before every flight."""

from __future__ import annotations

import atexit
import faulthandler
import os
import pickle
import resource
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pitchlab.controllers.boundary import UserCodeError
from pitchlab.controllers.pid import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.fork import ForkFailed, call_forked, fork_available, start_forked
from pitchlab.execution.isolation import ProcessDied, call_isolated
from pitchlab.flight import run
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import PLANTS
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.plants.snapshot import FORK_ENV, trimmed_plants

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the platform does not fork")


def _abort():
    faulthandler.disable()  # no traceback dump, no core file: the abort is the point
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    os.abort()


def _raise():
    raise PitchlabError("bad value in the child")


def test_a_forked_call_returns_its_value_and_raises_its_error():
    assert call_forked(lambda: {"x": np.arange(3.0)})["x"].tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(PitchlabError, match="bad value in the child"):
        call_forked(_raise)


def test_a_child_that_dies_or_hangs_is_named_and_reaped():
    with pytest.raises(ProcessDied, match="exit code 7"):
        call_forked(lambda: os._exit(7))
    with pytest.raises(ProcessDied, match=r"signal 6, SIGABRT"):
        call_forked(_abort)
    with pytest.raises(ProcessDied, match="longer than 0.2 s"):
        call_forked(lambda: time.sleep(30), timeout_s=0.2)


def _talks(progress):
    for line in ("one", "two"):
        progress(line)
    return {"answer": 42}


def test_a_forked_call_started_now_answers_later_with_its_progress_lines():
    """start_forked: the child's progress lines reach the parent's callable in order, then the
    answer; a cancelled child is killed and reaped (no zombie left)."""
    lines = []
    call = start_forked(_talks, with_progress=True)
    assert call.result(progress=lines.append) == {"answer": 42} and lines == ["one", "two"]
    with pytest.raises(RuntimeError, match="answered or cancelled"):
        call.result()
    slow = start_forked(lambda: time.sleep(30))
    slow.cancel()
    slow.cancel()  # twice: nothing more
    with pytest.raises(ChildProcessError):
        os.waitpid(slow.pid, os.WNOHANG)  # reaped already


def test_the_campaign_designs_in_a_forked_child_as_a_spawned_one_does(monkeypatch, tmp_path):
    """Where it may fork, compare designs in a forked child started before its workers: the
    same parameters, bit for bit, as the spawned child's; the same progress lines; and an abort
    there refuses the campaign in the same one line."""
    from pitchlab.campaign import runner

    cases = runner.resolve_cases(["thesis_12p5deg_bench", "thesis_12p5deg_aircraft"], None, None, None, None, None)
    controllers = ("pi", "pid", "fuzzy-pi")
    spawned_lines, forked_lines = [], []
    spawned = call_isolated(runner.design_specs, cases, controllers, None, progress=spawned_lines.append)
    monkeypatch.setattr(runner, "fork_available", lambda: True)
    forked = runner._start_design(cases, controllers, None, None).result(progress=forked_lines.append)
    assert pickle.dumps(forked) == pickle.dumps(spawned) and forked_lines == spawned_lines
    assert "designing the controllers on thesis_12p5deg_aircraft (aircraft, c172x)" in forked_lines
    monkeypatch.setattr(runner, "design_specs", lambda *args, **kwargs: _abort())
    monkeypatch.setattr(runner, "call_isolated", None)  # not used: the design is forked
    out = tmp_path / "c"
    with pytest.raises(PitchlabError) as caught:
        runner.compare(["thesis_12p5deg_bench"], controllers=("pi",), seeds=1, out=out, workers=1)
    message = str(caught.value)
    assert message.startswith("campaign refused, nothing was run: the process designing the controllers died")
    assert "signal 6" in message and "\n" not in message and not out.exists()


def test_a_child_runs_no_exit_handlers(tmp_path):
    marker = tmp_path / "atexit-ran"
    parent = os.getpid()

    def handler():
        if os.getpid() != parent:
            marker.write_text("child")

    atexit.register(handler)
    try:
        assert call_forked(lambda: os.getpid()) != parent
    finally:
        atexit.unregister(handler)
    assert not marker.exists()


def test_a_spawned_worker_may_fork():
    """Campaign and tuning workers are spawned, single-threaded processes."""
    assert call_isolated(fork_available)


@pytest.fixture(autouse=True)
def _forks_under_xdist(monkeypatch):
    """Let this test process fork although pytest-xdist's worker holds its execnet thread.

    That thread is idle while a test runs and the forked child never touches it (it flies and
    ends with ``os._exit``); the real workers are single-threaded, which
    :func:`test_a_spawned_worker_may_fork` checks with the true rule.
    """
    monkeypatch.setattr(run, "fork_available", lambda: hasattr(os, "fork"))


def _fly_both(monkeypatch, scenario, settings, gains, seeds):
    """Each seed flown with a fresh trim, and forked from one held trim (after the warm flight)."""
    forks = []

    def counting(fly):
        forks.append(1)
        return call_forked(fly)

    monkeypatch.setattr(run, "call_forked", counting)
    monkeypatch.delenv(FORK_ENV, raising=False)
    fresh = [run.simulate(scenario, replace(settings, seed=s), gains, models=ModelCache()) for s in seeds]
    monkeypatch.setenv(FORK_ENV, "1")
    models = ModelCache()
    forked = [run.simulate(scenario, replace(settings, seed=s), gains, models=models) for s in seeds]
    assert len(forks) == len(seeds) - 1 and len(trimmed_plants(models)) == 1  # the first flight warms this process
    return fresh, forked


def _assert_identical(fresh, forked):
    for a, b in zip(fresh, forked):
        assert a.history.columns.tolist() == b.history.columns.tolist()
        assert np.array_equal(a.history.to_numpy(), b.history.to_numpy(), equal_nan=True)
        assert np.array_equal(a.history.index.to_numpy(), b.history.index.to_numpy())
        assert (a.status, a.status_time_s, a.message, a.excursions, a.meta) == \
               (b.status, b.status_time_s, b.message, b.excursions, b.meta)


def test_forked_aircraft_flights_are_bit_identical_to_a_fresh_trim(monkeypatch):
    sc = load_scenario("turbulence_12p5deg_aircraft")
    sc = replace(sc, end_s=sc.start_s + 4.0)
    fresh, forked = _fly_both(monkeypatch, sc, RunSettings(plant="aircraft", controller="pid"),
                              PIDGains(kp=2.0, ki=0.5, kd=0.1), seeds=(1, 2, 3))
    _assert_identical(fresh, forked)
    assert not np.array_equal(fresh[1].history["theta_deg"], fresh[2].history["theta_deg"])  # the seed acts


def test_forked_bench_flights_are_bit_identical(monkeypatch):
    monkeypatch.setattr(PLANTS["bench"], "engages_by_trim", True)
    sc = load_scenario("thesis_12p5deg_bench")
    sc = replace(sc, end_s=sc.start_s + 2.0)
    fresh, forked = _fly_both(monkeypatch, sc, RunSettings(plant="bench", controller="pi", gyro_preset="thesis"),
                              PIDGains(kp=1.0, ki=1.0), seeds=(1, 2))
    _assert_identical(fresh, forked)


def test_a_flight_whose_child_dies_is_a_run_error(monkeypatch):
    monkeypatch.setenv(FORK_ENV, "1")
    monkeypatch.setattr(PLANTS["bench"], "engages_by_trim", True)
    sc = replace(load_scenario("thesis_12p5deg_bench"), end_s=0.5)
    settings, gains, models = RunSettings(plant="bench", controller="pi"), PIDGains(kp=1.0, ki=1.0), ModelCache()
    assert run.simulate(sc, settings, gains, models=models).ok  # flown here: warms this process
    monkeypatch.setattr(run, "_fly", lambda *args: os._exit(7))
    result = run.simulate(sc, settings, gains, models=models)
    assert result.status == "error" and "the flight's process died: exit code 7" in result.message
    assert result.failure and len(result.history) == 0


def test_a_trim_that_fails_fails_every_forked_flight_the_same(monkeypatch, tmp_path):
    """A held trim that failed is raised again in each child: the run's error as a fresh trim gives it."""
    sc = load_scenario("thesis_12p5deg_aircraft")
    sc = replace(sc, end_s=sc.start_s + 1.0, ic_overrides=(("ic/vc-kts", 300.0),))
    settings, gains = RunSettings(plant="aircraft", controller="pi"), PIDGains(kp=1.0, ki=0.5)
    fresh, forked = _fly_both(monkeypatch, sc, settings, gains, seeds=(1, 2))
    assert fresh[0].status == "error" and "cannot trim" in fresh[0].message
    _assert_identical(fresh, forked)


def test_campaign_histories_from_held_trims_are_byte_identical(monkeypatch, tmp_path):
    """A campaign flown and designed as today, then again with its runs forked from held trims and
    its design from the cache: the same tables and histories, byte for byte."""
    from pitchlab.campaign import compare

    root = Path(__file__).parents[1]
    text = (root / "scenarios" / "thesis_12p5deg_aircraft.xml").read_text().replace('end="11.0"', 'end="4.0"')
    scenario = tmp_path / "short.xml"
    scenario.write_text(text)
    monkeypatch.setenv("PITCHLAB_CACHE_DIR", str(tmp_path / "cache"))  # searched first, then from the cache
    out = {}
    for mode in ("", "1"):
        monkeypatch.setenv(FORK_ENV, mode)
        folder = tmp_path / f"c{mode or 0}"
        compare([str(scenario)], controllers=("pi",), seeds=1, workers=1, out=folder)
        out[mode] = {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
                     if p.is_file() and p.suffix in (".csv", ".parquet")}
    assert out[""] and out[""] == out["1"]
    assert len(list((tmp_path / "cache" / "designs").glob("*.json"))) == 1


def test_a_model_cache_is_filled_and_its_reuse_is_bit_identical():
    """An empty ModelCache passed in is the one used (it was falsy once: every flight loaded its model)."""
    settings, gains = RunSettings(plant="aircraft", controller="pid", seed=5), PIDGains(kp=2.0, ki=0.5, kd=0.1)
    cases = [replace(load_scenario(name), end_s=3.0) for name in ("turbulence_12p5deg_aircraft", "thesis_12p5deg_aircraft")]
    fresh = [run.simulate(sc, settings, gains) for sc in cases]
    models = ModelCache()
    reused = [run.simulate(sc, settings, gains, models=models) for sc in cases + cases]
    assert len(models) == 1  # both cases fly the same condition
    _assert_identical(fresh + fresh, reused)


def test_a_failed_flight_empties_the_model_cache():
    sc = load_scenario("thesis_12p5deg_aircraft")
    settings, gains, models = RunSettings(plant="aircraft", controller="pi"), PIDGains(kp=1.0, ki=0.5), ModelCache()
    assert run.simulate(replace(sc, end_s=0.5), settings, gains, models=models).ok and len(models) == 1
    bad = replace(sc, end_s=0.5, ic_overrides=(("ic/vc-kts", 300.0),))
    assert run.simulate(bad, settings, gains, models=models).status == "error"
    assert len(models) == 0


def test_a_fork_that_fails_flies_in_this_process(monkeypatch):
    monkeypatch.setenv(FORK_ENV, "1")
    monkeypatch.setattr(PLANTS["bench"], "engages_by_trim", True)
    sc = replace(load_scenario("thesis_12p5deg_bench"), end_s=0.5)
    settings, gains, models = RunSettings(plant="bench", controller="pi"), PIDGains(kp=1.0, ki=1.0), ModelCache()
    first = run.simulate(sc, settings, gains, models=models)

    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    open_fds = len(os.listdir("/proc/self/fd"))
    again = run.simulate(sc, settings, gains, models=models)
    _assert_identical([first], [again])
    assert len(os.listdir("/proc/self/fd")) == open_fds  # the pipe made for the child is closed
    with pytest.raises(ForkFailed, match="cannot fork: Resource temporarily unavailable"):
        call_forked(lambda: 1)


def test_what_the_child_raises_reaches_the_parent_as_it_was():
    """An OSError of the flight itself is not a failed fork (simulate flies again only after a
    ForkFailed); an exception with two arguments (a user's controller failing) survives the pickle."""
    with pytest.raises(FileNotFoundError, match="no such peer") as raised:
        call_forked(_raise_os)
    assert not isinstance(raised.value, ForkFailed)
    with pytest.raises(UserCodeError, match="step\\(\\) raised") as caught:
        call_forked(_raise_user)
    assert caught.value.reason == "step() raised RuntimeError"


def _raise_os():
    raise FileNotFoundError(2, "no such peer")


def _raise_user():
    raise UserCodeError("controller x.py:C: step() raised RuntimeError: boom", "step() raised RuntimeError")
