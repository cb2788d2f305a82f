"""State feedback: a pitch-rate damper inside an attitude PI loop, in one file.

The classic pitch-attitude autopilot (Blakelock, *Automatic Control of Aircraft and Missiles*,
2nd ed., 1991, ch. 2; Stevens, Lewis and Johnson, 3rd ed., sec. 4.5): an inner loop feeds the
measured pitch rate back to the elevator, damping the short period, and an outer PI loop acts
on the attitude error. In the channel's voltages::

    U = Kp V_e + Ki integral(V_e) dt - Kq Ktr q_meas

with q_meas the gyro's measured rate (rad/s) and Ktr the transmitters' gain (V/rad). For a
constant command the rate term is exactly the PID's derivative of the error, Kd dV_e/dt =
-Kd Ktr q, so with Kq = Kd this is the plant's Ziegler-Nichols PID with its derivative moved
from the error to the measurement: no derivative kick when the command steps. It reads the
measurement bus's ``q_meas_rad_s``, which only the ``feedback`` gyro placement (the aircraft's
default) gives.

Fly it::

    pitchlab fly thesis_12p5deg_aircraft --controller examples/pitch_damper.py:PitchDamperAttitudeHold
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pitchlab.controllers.pid import limit_with_conditional_integration


@dataclass(frozen=True)
class PitchDamperAttitudeHold:
    """Gains of the attitude loop and the rate damper.

    Attributes
    ----------
    kp : float
        Attitude-error gain, V/V.
    ki : float
        Integral gain, 1/s.
    kq_s : float
        Rate-damper gain, s (V per V/s of Ktr q).
    transmitter_gain_v_per_rad : float
        Ktr, V/rad: turns the measured rate into the error's volts.
    output_limit_v : float
        Output limit, V.
    """

    name = "pitch-damper"
    signals = ("q_meas_rad_s",)
    bounds = (0.0, 4.0)

    kp: float
    ki: float
    kq_s: float
    transmitter_gain_v_per_rad: float
    output_limit_v: float

    def __post_init__(self):
        for field in ("kp", "ki", "kq_s", "transmitter_gain_v_per_rad", "output_limit_v"):
            value = getattr(self, field)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{field} = {value!r} must be a non-negative finite number")

    @classmethod
    def design(cls, plant) -> "PitchDamperAttitudeHold":
        """The plant's PID gains, the derivative moved onto the measured rate (Kq = Kd)."""
        g = plant.pid_gains("pid")
        return cls(g.kp, g.ki, g.kd, plant.transmitter_gain_v_per_rad, g.output_limit_v)

    def build(self) -> "PitchDamperController":
        return PitchDamperController(self)

    def as_dict(self) -> dict:
        return {"type": self.name, "kp": self.kp, "ki": self.ki, "kq_s": self.kq_s,
                "transmitter_gain_v_per_rad": self.transmitter_gain_v_per_rad, "output_limit_v": self.output_limit_v}

    @classmethod
    def from_dict(cls, data: dict) -> "PitchDamperAttitudeHold":
        return cls(*(float(data[k]) for k in ("kp", "ki", "kq_s", "transmitter_gain_v_per_rad", "output_limit_v")))

    def to_vector(self) -> np.ndarray:
        return np.array([self.kp, self.ki, self.kq_s])

    def from_vector(self, x) -> "PitchDamperAttitudeHold":
        kp, ki, kq = (float(v) for v in np.asarray(x, dtype=float).ravel())
        return replace(self, kp=kp, ki=ki, kq_s=kq)


class PitchDamperController:
    """Error voltage (V) in, output (V) out; the measured rate read from the bus."""

    def __init__(self, params: PitchDamperAttitudeHold):
        self.params = params
        self.bus = None
        self.reset()

    def bind(self, bus) -> None:
        self.bus = bus

    def reset(self) -> None:
        self.integral = 0.0
        self.output = 0.0

    def step(self, dt: float, u: float) -> float:
        p = self.params
        q = self.bus.q_meas_rad_s if self.bus is not None else 0.0
        q = 0.0 if math.isnan(q) else q
        candidate = self.integral + p.ki * u * dt
        unclipped = p.kp * u + candidate - p.kq_s * p.transmitter_gain_v_per_rad * q
        self.output, self.integral = limit_with_conditional_integration(unclipped, candidate, self.integral, u,
                                                                        p.output_limit_v)
        return self.output
