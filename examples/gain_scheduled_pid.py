"""A PID gain-scheduled on dynamic pressure: a pitchlab controller in one file.

The elevator's pitching moment per radian grows with dynamic pressure qbar, so a loop whose
gains were found at one speed is sluggish below it and loose above it. This PID divides its
gains by qbar / qbar_design, the textbook schedule on qbar (Stevens, Lewis and Johnson,
*Aircraft Control and Simulation*, 3rd ed., 2016, sec. 4.7), clipped to [0.5, 2]. It starts
from the plant's own Ziegler-Nichols PID gains at the design scenario's trim, so at the design
point it flies exactly as pitchlab's ``pid``. The integral accumulates the scheduled term, so a
change of schedule moves the output without a jump.

It reads one signal of the measurement bus, the aircraft's dynamic pressure ``qbar_pa``
(the bench has none, and refuses it).

Fly it, compare it, tune it::

    pitchlab fly thesis_12p5deg_aircraft --controller examples/gain_scheduled_pid.py:QbarScheduledPID
    pitchlab compare sweep_airspeed --controllers pid,examples/gain_scheduled_pid.py:QbarScheduledPID
    pitchlab tune --controller examples/gain_scheduled_pid.py:QbarScheduledPID --optimiser pso \\
        --scenario thesis_12p5deg_aircraft --population 6 --iterations 3
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pitchlab.controllers import PIDGains
from pitchlab.controllers.pid import limit_with_conditional_integration


@dataclass(frozen=True)
class QbarScheduledPID:
    """PID gains at the design point and the dynamic pressure there.

    Attributes
    ----------
    gains : PIDGains
        Kp (V/V), Ki (1/s), Kd (s), derivative filter (s) and output limit (V) at the design point.
    qbar_design_pa : float
        Dynamic pressure of the design point, Pa.
    schedule_min, schedule_max : float
        Limits of the schedule factor qbar_design / qbar.
    """

    name = "qbar-scheduled-pid"
    signals = ("qbar_pa",)
    bounds = (0.0, 4.0)

    gains: PIDGains
    qbar_design_pa: float
    schedule_min: float = 0.5
    schedule_max: float = 2.0

    def __post_init__(self):
        self.gains.validate()
        if not (math.isfinite(self.qbar_design_pa) and self.qbar_design_pa > 0):
            raise ValueError(f"qbar_design_pa = {self.qbar_design_pa} must be a positive finite number")
        if not (0 < self.schedule_min <= 1 <= self.schedule_max):
            raise ValueError("the schedule limits must satisfy 0 < schedule_min <= 1 <= schedule_max")

    @classmethod
    def design(cls, plant) -> "QbarScheduledPID":
        """The plant's PID gains at its trim's dynamic pressure (a plant without air data refuses)."""
        trim = plant.trim()
        if "qbar_pa" not in trim:
            raise ValueError(f"it schedules on dynamic pressure, which the {plant.plant} does not have")
        return cls(plant.pid_gains("pid"), float(trim["qbar_pa"]))

    def build(self) -> "ScheduledPIDController":
        return ScheduledPIDController(self)

    def as_dict(self) -> dict:
        return {"type": self.name, "gains": self.gains.as_dict(), "qbar_design_pa": self.qbar_design_pa,
                "schedule_min": self.schedule_min, "schedule_max": self.schedule_max}

    @classmethod
    def from_dict(cls, data: dict) -> "QbarScheduledPID":
        gains = PIDGains(**{k: float(v) for k, v in data["gains"].items()})
        return cls(gains, float(data["qbar_design_pa"]), float(data.get("schedule_min", 0.5)),
                   float(data.get("schedule_max", 2.0)))

    # the tunable view: the design-point gains
    def to_vector(self) -> np.ndarray:
        return np.array([self.gains.kp, self.gains.ki, self.gains.kd])

    def from_vector(self, x) -> "QbarScheduledPID":
        kp, ki, kd = (float(v) for v in np.asarray(x, dtype=float).ravel())
        return replace(self, gains=replace(self.gains, kp=kp, ki=ki, kd=kd))


class ScheduledPIDController:
    """Error voltage (V) in, output (V) out; the schedule read from the bus each step."""

    def __init__(self, params: QbarScheduledPID):
        self.params = params
        self.bus = None
        self.reset()

    def bind(self, bus) -> None:
        self.bus = bus

    def reset(self) -> None:
        self.integral = 0.0
        self.derivative = 0.0
        self._previous = None
        self.output = 0.0

    def schedule(self) -> float:
        """qbar_design / qbar, clipped; 1 before the bus has a dynamic pressure."""
        qbar = self.bus.qbar_pa if self.bus is not None else math.nan
        if not (qbar > 0):
            return 1.0
        p = self.params
        return min(max(p.qbar_design_pa / qbar, p.schedule_min), p.schedule_max)

    def step(self, dt: float, u: float) -> float:
        g, f = self.params.gains, self.schedule()
        previous = u if self._previous is None else self._previous
        if g.kd > 0.0:
            self.derivative = (g.derivative_filter_s * self.derivative + f * g.kd * (u - previous)) / (
                g.derivative_filter_s + dt)
        self._previous = u
        candidate = self.integral + f * g.ki * u * dt
        self.output, self.integral = limit_with_conditional_integration(
            f * g.kp * u + candidate + self.derivative, candidate, self.integral, u, g.output_limit_v)
        return self.output
