"""The loop's frequency responses measured in the nonlinear loop: an excitation injected into a flown run.

The run is :func:`pitchlab.flight.run.simulate` itself, with the channel wrapped
(:class:`InjectedChannel`): the scenario's trim held (its events removed, the command at the
trim attitude, no faults), and a :class:`~.excitation.Multisine` added either

- at the servo input (``SERVO``): ``Va = Ksa U + r``, the loop broken there. With ``e = Va``
  leaving the junction and ``v = -Ksa U`` coming back, ``e = r - v``, and the broken loop is
  the joint-input-output estimate ``L = S_rv / S_re`` (:func:`.identify.broken_loop`);
- or on the attitude command (``COMMAND``): the closed loop's ``theta / theta_cmd`` by the H1
  estimate ``S_r,theta / S_rr`` (:func:`.identify.identify`).

A run that leaves the neighbourhood of the trim is never taken as an identification:
:func:`check_small_signal` refuses (PitchlabError, one line) a run that ends in trouble, that
reaches the servo's stops, its rate or current limit, or the controller's output limit, or
whose attitude, angle of attack or airspeed moves further from the trim than
:data:`TRIM_NEIGHBOURHOOD` allows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pitchlab.flight.channel import PitchChannel
from pitchlab.core.errors import PitchlabError
from pitchlab.analysis.excitation import Multisine
from pitchlab.analysis.identify import Identified, broken_loop, identify
from pitchlab.flight.run import simulate
from pitchlab.plants.envelope import ERROR

SERVO, COMMAND = "servo input", "attitude command"
"""Where an excitation is injected."""

TRIM_NEIGHBOURHOOD = {"theta_deg": 5.0, "alpha_deg": 3.0, "cas_kts": 10.0}
"""Largest departure from the trim an identification run may make (deg, deg, kt; chosen: a
fifth of c172x's 15 deg from trim alpha to the stall, and small against the thesis's steps)."""


class InjectingAmplifier:
    """The servo amplifier with a signal added to its output, a value a frame (V)."""

    def __init__(self, inner, signal: np.ndarray):
        self.inner = inner
        self.signal = [float(x) for x in signal]
        self.gain = inner.gain
        self.limit_v = inner.limit_v
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self._k = 0
        self.output = 0.0

    def step(self, dt: float, u: float) -> float:
        v = self.inner.step(dt, u)
        k = self._k
        if k < len(self.signal):
            v += self.signal[k]
        self._k = k + 1
        self.output = v
        return v


class InjectedChannel(PitchChannel):
    """A built channel's blocks, with a signal at the servo input or on the command."""

    def __init__(self, base: PitchChannel, excitation: np.ndarray, where: str):
        if where not in (SERVO, COMMAND):
            raise ValueError(f"injection point {where!r}: allowed {SERVO!r}, {COMMAND!r}")
        self._command = [float(x) for x in excitation] if where == COMMAND else []
        amplifier = InjectingAmplifier(base.amplifier, excitation) if where == SERVO else base.amplifier
        super().__init__(base.gyro, base.pitch_transmitter, base.followup_transmitter, base.controller, amplifier,
                         base.servo, base.placement, base.controller_every, base.bus)

    def reset(self, theta0_rad: float = 0.0, theta_cmd0_rad: float | None = None) -> None:
        super().reset(theta0_rad, theta_cmd0_rad)
        self._k = 0

    def step(self, dt: float, theta_cmd: float, theta: float, q: float) -> float:
        k = self._k
        if k < len(self._command):
            theta_cmd += self._command[k]
        self._k = k + 1
        return super().step(dt, theta_cmd, theta, q)


@dataclass(frozen=True)
class InjectionRun:
    """A flown injection.

    Attributes
    ----------
    where : str
        :data:`SERVO` or :data:`COMMAND`.
    excitation : Multisine
    history : pandas.DataFrame
        The run's time history (:func:`pitchlab.flight.run.simulate`).
    r : numpy.ndarray
        The injected signal, a value a frame (V or rad).
    """

    where: str
    excitation: Multisine
    history: object
    r: np.ndarray


def hold_scenario(scenario, frames: int):
    """The scenario's trim held for ``frames`` frames: its events removed (no command step, no
    faults)."""
    return replace(scenario, name=f"{scenario.name} (identification)", events=(),
                   end_s=scenario.start_s + (frames - 1) * scenario.dt_s)


def fly_injection(scenario, settings, spec, excitation: Multisine, where: str, root=None, models=None,
                  progress=None) -> InjectionRun:
    """Fly ``excitation`` injected at ``where`` with the controller ``spec`` about the trim."""
    r = excitation.signal()
    run = simulate(hold_scenario(scenario, excitation.frames), settings, spec, root=root, models=models,
                   progress=progress, channel_wrapper=lambda ch: InjectedChannel(ch, r, where))
    if run.status == ERROR:  # the run failed (a controller, JSBSim), not the envelope
        raise PitchlabError(f"the identification flight with the injection at the {where} failed at "
                            f"t = {run.status_time_s:g} s: {run.message}")
    if not run.ok:
        raise PitchlabError(f"the injection at the {where} drives the run out of the envelope: {run.status} at "
                            f"t = {run.status_time_s:g} s ({run.message}); not an identification: use a smaller "
                            "injection")
    return InjectionRun(where, excitation, run.history, r[:len(run.history)])


def check_small_signal(run: InjectionRun, limits: dict) -> None:
    """PitchlabError unless ``run`` stayed in the small-signal neighbourhood of the trim.

    Parameters
    ----------
    run : InjectionRun
    limits : dict
        ``controller_output_v`` (the controller's limit, V), ``ksa`` (V/V), ``rate_limit_dps``
        and ``travel_deg`` (low, high) of the servo.
    """
    h = run.history
    trouble = []
    u = h["controller_output_v"].to_numpy()
    if np.any(np.abs(u) >= limits["controller_output_v"] * (1.0 - 1e-9)):
        trouble.append(f"the controller's output reaches its {limits['controller_output_v']:.3g} V limit")
    if run.where == SERVO:
        asked = limits["ksa"] * u + run.r
        if np.any(np.abs(h["servo_voltage_v"].to_numpy() - asked) > 1e-9 * (1.0 + np.abs(asked))):
            trouble.append("the servo's current limit acts")
    rate = np.abs(h["servo_rate_dps"].to_numpy())
    if np.isfinite(limits["rate_limit_dps"]) and np.any(rate >= limits["rate_limit_dps"] * (1.0 - 1e-6)):
        trouble.append(f"the servo reaches its {limits['rate_limit_dps']:g} deg/s rate limit")
    low, high = limits["travel_deg"]
    angle = h["servo_angle_deg"].to_numpy()
    if np.any(angle <= low) or np.any(angle >= high):
        trouble.append("the servo reaches a stop")
    for column, allowed in TRIM_NEIGHBOURHOOD.items():
        if column in h:
            values = h[column].to_numpy()
            moved = float(np.max(np.abs(values - values[0])))
            if moved > allowed:
                trouble.append(f"{column} moves {moved:.3g} from the trim (at most {allowed:g})")
    if trouble:
        raise PitchlabError(f"the injection at the {run.where} takes the run out of the small-signal neighbourhood "
                            f"of the trim: {trouble[0]}; not an identification: use a smaller injection")


def identified(run: InjectionRun, ksa: float) -> Identified:
    """The spectral estimate of ``run`` at the excitation's lines: the broken loop (servo input)
    or ``theta / theta_cmd`` (command), with the coherence."""
    x = run.excitation
    h = run.history
    first = x.first_frame
    if len(h) < x.frames:
        raise PitchlabError(f"the identification run ended after {len(h)} of {x.frames} frames")
    r = run.r[first:x.frames]
    if run.where == SERVO:
        u = h["controller_output_v"].to_numpy()[first:x.frames]
        v = -ksa * u
        est = broken_loop(r, r - v, v, x.dt, nperseg=x.period_frames)
    else:
        theta = np.radians(h["theta_deg"].to_numpy()[first:x.frames])
        est = identify(r, theta, x.dt, nperseg=x.period_frames)
    index = np.asarray(x.harmonics) - 1  # the estimates start at the first bin above 0 Hz
    return Identified(omega=est.omega[index], response=est.response[index], coherence=est.coherence[index])
