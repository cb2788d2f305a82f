"""Longitudinal modes: from the linearisation's eigenvalues, and identified from a doublet.

:func:`longitudinal_modes` takes the eigenvalues of the longitudinal rows and columns of the
linearisation's A (:data:`LONGITUDINAL_STATES`, picked by name) and names the oscillatory
pairs: the fastest is the short period, the slowest the phugoid.

:func:`doublet_modes` checks them against the nonlinear model: the trimmed aircraft is flown
open loop (wing leveler on) through an elevator doublet on ``pitchlab/servo/elevator-delta-rad``,
and damped sinusoids are fitted to the pitch rate just after the doublet (short period) and to
the pitch attitude over the following minutes (phugoid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pitchlab.core import jsbsim_properties as P
from pitchlab.core.errors import PitchlabError
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import AircraftKind
from pitchlab.core.units import DEG
from pitchlab.flight.run import make_plant

LONGITUDINAL_STATES = ("Vt", "Alpha", "Theta", "Q", "Alt")
"""The longitudinal states, JSBSim's FGLinearization names: airspeed, angle of attack, pitch
attitude, pitch rate, altitude; :func:`longitudinal_states` adds the engines' speeds (``Rpm0``,
...). c172x at 3084 m, 100 KCAS (docs/analysis.md): phugoid 0.1846 rad/s at damping 0.145 with
these, 0.1827 at 0.151 with the classical four (no altitude), 0.1844 at 0.138 from all 13 states."""

ENGINE_STATE_PREFIX = "Rpm"


def longitudinal_states(lin) -> tuple:
    """:data:`LONGITUDINAL_STATES` and the engine speed states of ``lin``, in ``lin``'s order."""
    return tuple(n for n in lin.state_names if n in LONGITUDINAL_STATES or n.startswith(ENGINE_STATE_PREFIX))


SHORT_PERIOD, PHUGOID = "short period", "phugoid"


@dataclass(frozen=True)
class Mode:
    """A second-order mode, eigenvalues -zeta wn +- j wn sqrt(1 - zeta^2).

    Attributes
    ----------
    name : str
        ``short period`` or ``phugoid``.
    natural_frequency_rad_s : float
        wn, rad/s: the eigenvalue's modulus.
    damping_ratio : float
        zeta: minus its real part over its modulus (negative: unstable).
    source : str
        ``linearisation`` or ``doublet``.
    """

    name: str
    natural_frequency_rad_s: float
    damping_ratio: float
    source: str = "linearisation"

    @property
    def damped_frequency_rad_s(self) -> float:
        """wd = wn sqrt(1 - zeta^2), rad/s."""
        return self.natural_frequency_rad_s * math.sqrt(max(0.0, 1.0 - self.damping_ratio ** 2))

    @property
    def period_s(self) -> float:
        """The oscillation's period, 2 pi / wd, s."""
        wd = self.damped_frequency_rad_s
        return 2.0 * math.pi / wd if wd > 0 else math.inf

    @classmethod
    def from_eigenvalue(cls, name: str, eigenvalue: complex, source: str = "linearisation") -> "Mode":
        wn = abs(eigenvalue)
        return cls(name, wn, -eigenvalue.real / wn, source)


def longitudinal_modes(lin, states=None) -> list[Mode]:
    """The short period and the phugoid of a :class:`~pitchlab.analysis.linearise.Linearisation`.

    Parameters
    ----------
    lin : Linearisation
    states : sequence of str
        State names of the longitudinal subsystem (default :func:`longitudinal_states`).

    Returns
    -------
    list of Mode
        ``[short period, phugoid]``: the oscillatory pairs of highest and lowest natural
        frequency. PitchlabError if there are fewer than two.
    """
    states = longitudinal_states(lin) if states is None else tuple(states)
    eig = np.linalg.eigvals(lin.subsystem(states))
    pairs = sorted((e for e in eig if e.imag > 1e-9 * max(1.0, abs(e))), key=abs)
    if len(pairs) < 2:
        raise PitchlabError(f"the longitudinal subsystem {tuple(states)} has {len(pairs)} oscillatory "
                            f"pair(s), not a short period and a phugoid: eigenvalues {eig}")
    return [Mode.from_eigenvalue(SHORT_PERIOD, complex(pairs[-1])), Mode.from_eigenvalue(PHUGOID, complex(pairs[0]))]


def modes_table(modes) -> pd.DataFrame:
    """The modes as a table indexed by (source, mode): wn (rad/s), zeta, wd (rad/s), period (s)."""
    rows = [{"source": m.source, "mode": m.name, "natural_frequency_rad_s": m.natural_frequency_rad_s,
             "damping_ratio": m.damping_ratio, "damped_frequency_rad_s": m.damped_frequency_rad_s,
             "period_s": m.period_s} for m in modes]
    return pd.DataFrame(rows).set_index(["source", "mode"])


# -- identification from the nonlinear model --------------------------------------------------

@dataclass(frozen=True)
class Doublet:
    """An elevator doublet: nose up ``amplitude_rad`` for ``width_s``, then nose down as long.

    Attributes
    ----------
    amplitude_rad : float
        Elevator deflection about trim, rad (1 deg: small enough to stay linear).
    width_s : float
        Duration of each half, s.
    start_s : float
        When it starts, s after engagement.
    """

    amplitude_rad: float = 1.0 * DEG
    width_s: float = 1.0
    start_s: float = 1.0

    @property
    def end_s(self) -> float:
        return self.start_s + 2.0 * self.width_s

    def delta_rad(self, t: float) -> float:
        """The elevator about trim, JSBSim sign (positive: trailing edge down, nose down)."""
        if self.start_s <= t < self.start_s + self.width_s:
            return -self.amplitude_rad
        if self.start_s + self.width_s <= t < self.end_s:
            return self.amplitude_rad
        return 0.0


def fly_doublet(scenario, doublet: Doublet = Doublet(), duration_s: float = 120.0, root=None,
                models=None) -> pd.DataFrame:
    """Fly the scenario's trimmed aircraft open loop through ``doublet``; wing leveler on.

    Returns
    -------
    pandas.DataFrame
        Indexed by ``time_s``: ``q_rad_s``, ``theta_rad``, ``delta_rad`` (the doublet, JSBSim
        sign), one row a frame (the scenario's dt) after the frame's step.
    """
    plant = make_plant(scenario, RunSettings(plant=AircraftKind.name), root, models)
    plant.engage()
    fdm = plant.fdm
    q_of = plant.node(P.Q_RAD_S)[0]
    theta_of = plant.node(P.THETA_RAD)[0]
    set_delta = plant.node(P.SERVO_ELEVATOR_DELTA_RAD)[1]
    dt = scenario.dt_s
    n = int(round(duration_s / dt))
    out = np.empty((n, 4))
    for i in range(n):
        t = i * dt
        delta = doublet.delta_rad(t)
        set_delta(delta)
        fdm.run()
        out[i] = (t + dt, q_of(), theta_of(), delta)
    set_delta(0.0)
    frame = pd.DataFrame(out[:, 1:], columns=["q_rad_s", "theta_rad", "delta_rad"], index=pd.Index(out[:, 0], name="time_s"))
    return frame


def fit_damped_sinusoid(t, y, wd_guesses) -> tuple[float, float]:
    """Fit y = e^(-sigma t) (a cos wd t + b sin wd t) + c0 + c1 t; returns (sigma, wd), 1/s, rad/s.

    Variable projection: scipy.optimize.least_squares over (sigma, wd), the four linear
    coefficients solved by linear least squares inside; started from every ``wd_guesses``
    (with sigma = wd / 2), the best fit kept.
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float) - float(t[0])
    y = np.asarray(y, dtype=float)

    def basis(p):
        sigma, wd = p
        e = np.exp(-sigma * t)
        return np.column_stack([e * np.cos(wd * t), e * np.sin(wd * t), np.ones_like(t), t])

    def residual(p):
        m = basis(p)
        coef, *_ = np.linalg.lstsq(m, y, rcond=None)
        return m @ coef - y

    best = None
    for wd in wd_guesses:
        fit = least_squares(residual, [0.5 * wd, wd], bounds=([-10.0 * wd, 1e-3 * wd], [10.0 * wd, 100.0 * wd]),
                            x_scale=[wd, wd], xtol=1e-12, ftol=1e-12)
        if best is None or fit.cost < best.cost:
            best = fit
    return float(best.x[0]), float(best.x[1])


def _mode(name, sigma, wd) -> Mode:
    wn = math.hypot(sigma, wd)
    return Mode(name, wn, sigma / wn, "doublet")


def identify_modes(history: pd.DataFrame, doublet: Doublet = Doublet(), short_window_s: float = 3.0,
                   phugoid_delay_s: float = 5.0) -> list[Mode]:
    """Short period and phugoid from a :func:`fly_doublet` history.

    The short period from q over ``short_window_s`` after the doublet ends; the phugoid from
    theta from ``phugoid_delay_s`` after it (the short period gone) to the end.
    """
    t = history.index.to_numpy()
    end = doublet.end_s
    sp = (t >= end) & (t <= end + short_window_s)
    ph = t >= end + phugoid_delay_s
    if sp.sum() < 20 or ph.sum() < 20:
        raise PitchlabError("the doublet history is too short to identify the modes")
    sigma, wd = fit_damped_sinusoid(t[sp], history["q_rad_s"].to_numpy()[sp], (2.0, 4.0, 6.0, 10.0, 15.0))
    short = _mode(SHORT_PERIOD, sigma, wd)
    sigma, wd = fit_damped_sinusoid(t[ph], history["theta_rad"].to_numpy()[ph], (0.05, 0.1, 0.2, 0.4))
    return [short, _mode(PHUGOID, sigma, wd)]


def doublet_modes(scenario, doublet: Doublet = Doublet(), duration_s: float = 120.0, root=None,
                  models=None) -> list[Mode]:
    """The short period and phugoid identified from a doublet flown in the nonlinear model
    (:func:`fly_doublet`, :func:`identify_modes`); ``[short period, phugoid]``."""
    return identify_modes(fly_doublet(scenario, doublet, duration_s, root, models), doublet)
