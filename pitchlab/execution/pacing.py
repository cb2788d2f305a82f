"""Real-time pacing: frames held to the wall clock, for hardware and people in the loop.

A :class:`Pacer` is given to a run loop (:func:`pitchlab.flight.run.simulate` through its
``live`` hook, :mod:`pitchlab.flight.sitl`); the numerics never see it. Frame ``k`` at
simulated time ``t`` is due at ``wall0 + (t - t0) / factor``: the pacer sleeps until then. A
frame that reaches its deadline late is an overrun; the schedule stays absolute (a late frame
is not given a new origin), so the run catches up when the work allows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from pitchlab.core.errors import PitchlabError

MAX_FACTOR = 1000.0
"""The fastest pacing asked for, times real time (faster is not pacing: fly without it)."""


def check_factor(factor: float) -> float:
    """``factor`` as a float; PitchlabError unless it is finite and in (0, :data:`MAX_FACTOR`]."""
    try:
        value = float(factor)
    except (TypeError, ValueError):
        raise PitchlabError(f"--realtime {factor!r}: give a number, times real time (1: the wall clock)") from None
    if not (math.isfinite(value) and 0.0 < value <= MAX_FACTOR):
        raise PitchlabError(f"--realtime {factor!r}: allowed 0 < FACTOR <= {MAX_FACTOR:g} (1: the wall clock, "
                            "2: twice as fast)")
    return value


@dataclass
class PacingReport:
    """What a paced run measured: frames paced, overruns (frames that reached their deadline
    late), the worst lateness, s."""

    factor: float
    frames: int
    overruns: int
    max_late_s: float

    def as_dict(self) -> dict:
        return {"factor": self.factor, "frames": self.frames, "overruns": self.overruns,
                "max_late_s": round(self.max_late_s, 6)}


class Pacer:
    """Sleeps until each frame's deadline and counts the frames that missed it.

    Parameters
    ----------
    factor : float
        Simulated seconds per wall-clock second (1: real time).
    clock, sleep : callable, optional
        The wall clock (s) and the sleep (s); the tests give their own.
    """

    def __init__(self, factor: float = 1.0, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep):
        self.factor = check_factor(factor)
        self._clock, self._sleep = clock, sleep
        self._origin = None
        self.frames = 0
        self.overruns = 0
        self.max_late_s = 0.0

    def restart(self) -> None:
        """Forget the schedule: the next :meth:`wait` starts a new one (an SITL restart). The
        counts go on: they cover every session."""
        self._origin = None

    def wait(self, sim_time_s: float) -> None:
        """Return at the wall-clock time simulated time ``sim_time_s`` is due."""
        now = self._clock()
        if self._origin is None:
            self._origin = (now, sim_time_s)
        wall0, t0 = self._origin
        deadline = wall0 + (sim_time_s - t0) / self.factor
        self.frames += 1
        late = now - deadline
        if late >= 0.0:
            if late > 0.0 and self.frames > 1:
                self.overruns += 1
                self.max_late_s = max(self.max_late_s, late)
            return
        self._sleep(-late)

    def report(self) -> PacingReport:
        return PacingReport(self.factor, self.frames, self.overruns, self.max_late_s)
