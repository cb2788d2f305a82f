"""PI and PID pitch controllers, thesis Eq. (4.20)-(4.21), in discrete time.

    U = Kp e + Ki integral(e) dt + Kd de/dt

with e the error voltage V_e (V) and U the controller's output (V). The derivative is
filtered, D(s) = Kd s / (1 + Tf s), discretised by backward Euler, so a step in the command
gives a bounded kick. The output is limited to +-``output_limit_v``; the integrator stops
integrating while the output is saturated in the direction the error pushes (conditional
integration, Astrom and Hagglund 2006, sec. 3.5), so it does not wind up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, asdict


@dataclass(frozen=True)
class PIDGains:
    """PID gains on the error voltage.

    Attributes
    ----------
    kp : float
        Proportional gain, V/V.
    ki : float
        Integral gain, 1/s.
    kd : float
        Derivative gain, s (0 for PI).
    derivative_filter_s : float
        Tf of the derivative filter, s (chosen 0.01 s, ten times faster than the loop).
    output_limit_v : float
        Output limit, V.
    """

    kp: float
    ki: float
    kd: float = 0.0
    derivative_filter_s: float = 0.01
    output_limit_v: float = 10.0

    def validate(self) -> None:
        """Raise ValueError naming the first field that is not finite or is out of range."""
        for field, value in asdict(self).items():
            if not math.isfinite(value):
                raise ValueError(f"controller gain {field} = {value} is not finite")
        if self.kp < 0 or self.ki < 0 or self.kd < 0:
            raise ValueError("controller gains kp, ki, kd must not be negative")
        if self.derivative_filter_s <= 0 or self.output_limit_v <= 0:
            raise ValueError("derivative_filter_s and output_limit_v must be positive")

    def as_dict(self) -> dict:
        return asdict(self)

    def build(self) -> "PIDController":
        """A fresh controller with these gains."""
        return PIDController(self)


def limit_with_conditional_integration(unclipped: float, candidate: float, integral: float, error: float,
                                       limit: float) -> tuple[float, float]:
    """The output limit and its anti-windup, shared by every controller with an integral.

    Returns ``(output, integral)``: the output clipped to +-``limit`` (V), and the integral
    advanced to ``candidate`` unless the output is saturated in the direction the ``error``
    pushes (conditional integration).
    """
    if unclipped > limit:
        return limit, candidate if error < 0.0 else integral
    if unclipped < -limit:
        return -limit, candidate if error > 0.0 else integral
    return unclipped, candidate


TABLE_4_1_PI = PIDGains(kp=0.207, ki=2.067)
"""Table 4.1, PI (Ziegler-Nichols on the thesis's servo)."""
TABLE_4_1_PID = PIDGains(kp=0.207, ki=2.067, kd=1.7e-3)
"""Table 4.1, PID."""


class PIDController:
    """Error voltage (V) in, controller output (V) out."""

    def __init__(self, gains: PIDGains):
        gains.validate()
        self.gains = gains
        # the gains as plain attributes: read every frame
        self._kp, self._ki, self._kd = gains.kp, gains.ki, gains.kd
        self._tf, self._limit = gains.derivative_filter_s, gains.output_limit_v
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.derivative = 0.0
        self._previous_error = None
        self.output = 0.0

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with error ``u`` (V); return the output (V)."""
        e = u
        previous = self._previous_error
        if previous is None:
            previous = e
        if self._kd > 0.0:
            tf = self._tf
            self.derivative = (tf * self.derivative + self._kd * (e - previous)) / (tf + dt)
        self._previous_error = e
        candidate = self.integral + self._ki * e * dt
        out, self.integral = limit_with_conditional_integration(
            self._kp * e + candidate + self.derivative, candidate, self.integral, e, self._limit)
        self.output = out
        return out
