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

from pitchlab.controllers.kinds import GROUP_BASE, ControllerKind, DesignContext, _pid_text
from pitchlab.controllers.small_signal import SmallSignal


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

    def small_signal(self):
        """The controller itself as a :class:`.small_signal.SmallSignal` (exact: the law is linear
        inside its output limit, about any point where the limit is not reached)."""
        return SmallSignal(self.kp, self.ki, self.kd, self.derivative_filter_s, exact=True,
                           operating_point={"error_v": 0.0, "output_v": 0.0},
                           note="PI/PID: the law itself (inside its output limit)")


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
TABLE_4_1 = {"pi": TABLE_4_1_PI, "pid": TABLE_4_1_PID}
"""Table 4.1's rows by variant."""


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


class PIDKind(ControllerKind):
    """PI or PID (thesis Eq. 4.20-4.21) on the plant's own gains: Table 4.1 on the bench,
    Ziegler-Nichols in the aircraft (:meth:`DesignContext.pid_gains`)."""

    params_type = PIDGains
    group = GROUP_BASE

    def __init__(self, variant: str, rank: int):
        self.name = self.variant = self.family = variant
        self.rank = rank

    def design(self, ctx: DesignContext) -> PIDGains:
        return ctx.pid_gains(self.variant)

    def from_dict(self, data: dict) -> PIDGains:
        fields = {k: v for k, v in data.items() if k != "type"}
        for key, value in fields.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"pid {key} = {value!r} is not a number")
        try:
            gains = PIDGains(**fields)
        except TypeError as exc:
            raise ValueError(f"pid gains: {exc}") from None
        gains.validate()
        return gains

    def matches(self, spec) -> bool:
        return (spec.kd > 0.0) == (self.variant == "pid")

    def reads_dict(self, data: dict) -> bool:
        kind = data.get("type")
        return self.variant == "pid" and (kind == "pid" or kind is None and {"kp", "ki"} <= set(data))

    def describe(self, spec) -> str:
        return _pid_text(spec)


KINDS = (PIDKind("pi", 1), PIDKind("pid", 2))
