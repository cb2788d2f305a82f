"""Envelope monitors: what ends a run in trouble, and what is only reported.

Ending a run (its status, with the time):

- ``diverged``: a non-finite state, |theta| or |phi| beyond 80 deg, or a load factor
  beyond the normal-category limits (+3.8 g / -1.52 g, 14 CFR 23.337);
- ``stalled``: angle of attack above the stall angle, or calibrated airspeed below the
  stall speed;
- ``ground contact``: height above ground below zero.

Reported only (an *excursion*, with first time, worst value and time spent): the elevator
or servo at a travel stop, and the angle of attack within 2 deg of the stall angle. A plant
may bound how long its servo may sit at a stop (``stop_hold_limit_s``): the bench, whose servo
angle is the attitude, has lost control when it holds a stop for 0.5 s, and that run ends
``diverged``.

c172x's lift table peaks at alpha = 0.28 rad (16.0 deg), the stall angle; the Cessna 172P
Information Manual (1982) gives 44-51 KCAS clean stall speeds by weight and CG: 48 KCAS is
taken.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pitchlab.core.units import DEG

OK = "ok"
DIVERGED = "diverged"
STALLED = "stalled"
GROUND_CONTACT = "ground contact"
ERROR = "error"
STATUSES = (OK, DIVERGED, STALLED, GROUND_CONTACT, ERROR)


@dataclass(frozen=True)
class EnvelopeLimits:
    """Limits, SI but for speeds in kt where the source states them."""

    alpha_stall_rad: float = 0.28
    alpha_margin_rad: float = 2.0 * DEG
    stall_speed_kcas: float = 48.0
    load_factor_max_g: float = 3.8
    load_factor_min_g: float = -1.52
    attitude_max_rad: float = 80.0 * DEG


@dataclass
class Excursion:
    """A limit approached or reached without ending the run."""

    name: str
    first_time_s: float
    worst_value: float
    unit: str
    duration_s: float = 0.0

    def as_dict(self) -> dict:
        return {"name": self.name, "first_time_s": self.first_time_s, "worst_value": self.worst_value,
                "unit": self.unit, "duration_s": self.duration_s}


@dataclass
class EnvelopeMonitor:
    """Checks every frame; ``status`` turns from ok at the first trouble and stays."""

    limits: EnvelopeLimits = field(default_factory=EnvelopeLimits)
    dt_s: float = 0.0
    time_s: float = 0.0
    status: str = OK
    status_time_s: float | None = None
    message: str = ""
    excursions: dict = field(default_factory=dict)
    stop_hold_s: float = 0.0
    _last_stop_time_s: float = -math.inf

    def fail(self, status: str, message: str) -> None:
        if self.status == OK:
            self.status, self.status_time_s, self.message = status, self.time_s, message

    def note(self, name: str, value: float, unit: str, worse_is_larger: bool = True) -> None:
        ex = self.excursions.get(name)
        if ex is None:
            self.excursions[name] = Excursion(name, self.time_s, value, unit, self.dt_s)
        else:
            ex.duration_s += self.dt_s
            if (value > ex.worst_value) == worse_is_larger and value != ex.worst_value:
                ex.worst_value = value

    def check_servo(self, at_stop: bool, angle_deg: float, hold_limit_s: float = math.inf) -> None:
        """The servo at a travel stop this frame: an excursion, and a failure once it has been held
        there without a break for ``hold_limit_s`` (s)."""
        if not at_stop:
            return
        self.note("servo at travel stop", angle_deg, "deg", worse_is_larger=angle_deg > 0)
        if self.time_s - self._last_stop_time_s > 1.5 * self.dt_s:
            self.stop_hold_s = 0.0
        else:
            self.stop_hold_s += self.dt_s
        self._last_stop_time_s = self.time_s
        if self.stop_hold_s >= hold_limit_s:
            self.fail(DIVERGED, f"servo held at its travel stop ({angle_deg:+.0f} deg) for {hold_limit_s:g} s: "
                                "the loop has lost control")

    def check_bench(self, theta_rad: float, q_rad_s: float) -> None:
        if not (math.isfinite(theta_rad) and math.isfinite(q_rad_s)):
            self.fail(DIVERGED, "non-finite servo state")

    def check_aircraft(self, theta_rad: float, phi_rad: float, alpha_rad: float, vc_kts: float,
                       nz_g: float, h_agl_m: float, elevator_rad: float, elevator_limits_rad) -> None:
        lim = self.limits
        values = (theta_rad, phi_rad, alpha_rad, vc_kts, nz_g, h_agl_m)
        if not all(math.isfinite(v) for v in values):
            self.fail(DIVERGED, "non-finite aircraft state")
            return
        if h_agl_m <= 0.0:
            self.fail(GROUND_CONTACT, f"height above ground {h_agl_m:.1f} m")
        if abs(theta_rad) > lim.attitude_max_rad or abs(phi_rad) > lim.attitude_max_rad:
            self.fail(DIVERGED, f"attitude beyond {lim.attitude_max_rad / DEG:.0f} deg "
                                f"(theta {theta_rad / DEG:.1f}, phi {phi_rad / DEG:.1f} deg)")
        if nz_g > lim.load_factor_max_g or nz_g < lim.load_factor_min_g:
            self.fail(DIVERGED, f"load factor {nz_g:.2f} g beyond {lim.load_factor_min_g}/+{lim.load_factor_max_g} g")
        if alpha_rad > lim.alpha_stall_rad:
            self.fail(STALLED, f"angle of attack {alpha_rad / DEG:.1f} deg above the stall angle "
                               f"{lim.alpha_stall_rad / DEG:.1f} deg")
        elif alpha_rad > lim.alpha_stall_rad - lim.alpha_margin_rad:
            self.note("angle of attack near stall", alpha_rad / DEG, "deg")
        if vc_kts < lim.stall_speed_kcas:
            self.fail(STALLED, f"calibrated airspeed {vc_kts:.1f} kt below the stall speed "
                               f"{lim.stall_speed_kcas:.0f} kt")
        low, high = elevator_limits_rad
        if elevator_rad <= low + 1e-9 or elevator_rad >= high - 1e-9:
            self.note("elevator at travel stop", elevator_rad / DEG, "deg", worse_is_larger=elevator_rad > 0)

    def excursion_list(self) -> list[dict]:
        return [ex.as_dict() for ex in self.excursions.values()]
