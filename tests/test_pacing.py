"""Real-time pacing: deadlines from the wall clock, overruns counted, and recorded in metrics.json."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from pitchlab import api
from pitchlab.cli import build_parser
from pitchlab.controllers.pid import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.pacing import Pacer
from pitchlab.outputs.flight_report import flight_summary


class FakeClock:
    """A wall clock the test moves: work advances it, the pacer's sleep advances it."""

    def __init__(self):
        self.now = 100.0
        self.slept = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.now += s


def test_frames_wait_for_their_deadline_and_late_ones_are_counted():
    clock = FakeClock()
    pacer = Pacer(2.0, clock=clock, sleep=clock.sleep)  # twice real time: 10 ms frames take 5 ms
    work = [0.001, 0.001, 0.008, 0.001, 0.001]  # the third frame's work takes longer than its 5 ms
    for k, w in enumerate(work):
        pacer.wait(k * 0.010)
        clock.now += w
    pacer.wait(len(work) * 0.010)
    # deadlines at 100 + 5 ms k: frame 3 starts at 100.018, 3 ms after its deadline; frame 4 is on
    # time again (the schedule stays absolute)
    assert clock.slept == pytest.approx([0.004, 0.004, 0.001, 0.004])
    report = pacer.report()
    assert (report.frames, report.overruns) == (6, 1)
    assert report.max_late_s == pytest.approx(0.003)


def test_the_factor_is_checked():
    for bad in (0, -1, float("nan"), float("inf"), 1e6, "x"):
        with pytest.raises(PitchlabError, match="--realtime"):
            Pacer(bad)


def test_a_paced_flight_takes_its_wall_clock_time_and_reports_its_overruns():
    sc = replace(api.load_scenario("thesis_12p5deg_bench"), end_s=0.5)
    gains = PIDGains(kp=1.0, ki=0.5, output_limit_v=0.548)
    free = api.fly(sc, gains=gains)
    t0 = time.perf_counter()
    paced = api.fly(sc, gains=gains, realtime=2.0)
    elapsed = time.perf_counter() - t0
    assert elapsed >= 0.25 * 0.95  # 0.5 s flown at twice real time
    report = paced.run.meta["realtime"]
    assert report["factor"] == 2.0 and report["frames"] == len(free.run.history)
    assert 0 <= report["overruns"] <= report["frames"]
    # pacing changes no number of the flight; metrics.json carries the report
    assert paced.run.history.equals(free.run.history)
    assert flight_summary(paced)["realtime"] == report and "realtime" not in flight_summary(free)


def test_fly_realtime_takes_an_optional_factor():
    parser = build_parser()
    assert parser.parse_args(["fly", "--realtime"]).realtime == 1.0
    assert parser.parse_args(["fly", "--realtime", "5"]).realtime == 5.0
    assert parser.parse_args(["fly"]).realtime is None
    assert parser.parse_args(["sitl", "--ardupilot", "--realtime", "0.5"]).realtime == 0.5
