"""Pitch handling-qualities criteria: bandwidth/phase delay, CAP/damping, Gibson dropback.

Sources (the numbers are flagged for checking against the documents' text in
docs/handling_qualities.md; none was copied from the documents in this session):

* MIL-STD-1797A (30 January 1990), 4.2.1.2 "Short-term pitch response" and its
  Appendix A guidance: the pitch-attitude bandwidth ``omega_BW`` and phase delay
  ``tau_p`` from the ``theta / F_s`` frequency response, with Level boundaries
  drawn (as commonly reproduced) as rectangles for Categories A and C;
* MIL-F-8785C (5 November 1980), 3.2.2.1.1 (short-period frequency and the
  control anticipation parameter ``CAP = omega_sp^2 / (n/alpha)``, Figures 1-3)
  and 3.2.2.1.2 (short-period damping, Table IV), carried into MIL-STD-1797A
  4.2.1.2 as the "CAP" alternative;
* Gibson, J. C., *The Definition, Understanding and Design of Aircraft Handling
  Qualities*, Delft University of Technology report LR-756 (1997), and
  *Development of a Methodology for Excellence in Handling Qualities Design for
  Fly-by-Wire Aircraft*, PhD thesis, TU Delft (1999): the attitude dropback
  ``DB / q_ss`` and ``q_peak / q_ss`` chart.

Levels are returned as 1, 2 or 3, or ``"beyond"`` where a criterion's Level 3
limit is exceeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pitchlab.analysis.frequency import _check, crossings, gain_db, interpolate, phase_deg

Level = int | str

#: Flight-phase categories (MIL-F-8785C 1.5 / MIL-STD-1797A 3.2): A non-terminal
#: rapid manoeuvring and precise tracking, B non-terminal gradual, C terminal.
CATEGORIES = ("A", "B", "C")


def _category(category: str) -> str:
    c = str(category).upper()
    if c not in CATEGORIES:
        raise ValueError(f"flight-phase category must be one of {CATEGORIES}, got {category!r}")
    return c


# --------------------------------------------------------------------------- bandwidth


@dataclass(frozen=True)
class Bandwidth:
    """The pitch-attitude bandwidth parameters (MIL-STD-1797A 4.2.1.2, Appendix A).

    Attributes
    ----------
    omega_bw : float
        Bandwidth, the lower of ``omega_bw_gain`` and ``omega_bw_phase``, rad/s.
    omega_bw_gain : float
        Gain bandwidth: below ``omega_180``, the frequency where the gain is 6 dB
        above the gain at ``omega_180`` (a 6 dB gain margin), rad/s (``inf`` when
        the gain never reaches it).
    omega_bw_phase : float
        Phase bandwidth: the frequency where the phase is -135 deg (a 45 deg phase
        margin), rad/s.
    omega_180 : float
        The first frequency where the phase is -180 deg, rad/s.
    tau_p : float
        Phase delay ``-(phase(2 omega_180) + 180 deg) / (2 omega_180)`` with the
        phase in rad, s (the standard writes the deg-to-rad factor as 57.3).
    """

    omega_bw: float
    omega_bw_gain: float
    omega_bw_phase: float
    omega_180: float
    tau_p: float


def pitch_bandwidth(omega: np.ndarray, response: np.ndarray) -> Bandwidth:
    """Bandwidth and phase delay from a pitch-attitude frequency response.

    Parameters
    ----------
    omega : array_like
        Frequencies, rad/s, positive and increasing, reaching at least
        ``2 omega_180``.
    response : array_like
        Complex ``theta / command`` response (attitude per stick force, or per
        attitude command for an attitude autopilot). The phase is unwrapped from
        the first sample, which must lie in (-180, 180] deg (an attitude response
        with one integrator starts near -90 deg).

    Returns
    -------
    Bandwidth
        See :class:`Bandwidth`. Crossings are interpolated in log-frequency.

    Raises
    ------
    ValueError
        When the phase never reaches -180 deg or the grid stops below
        ``2 omega_180``.
    """
    omega, response = _check(omega, response)
    g = gain_db(response)
    p = phase_deg(response)
    w180 = crossings(omega, p, -180.0)
    if w180.size == 0:
        raise ValueError("the phase never reaches -180 deg on this grid: omega_180 undefined")
    w180 = float(w180[0])
    if 2.0 * w180 > omega[-1]:
        raise ValueError(f"the grid must reach 2 omega_180 = {2 * w180:.4g} rad/s for the phase delay")
    w135 = crossings(omega, p, -135.0)
    w_phase = float(w135[0]) if w135.size else np.nan
    g180 = float(interpolate(omega, g, w180))
    below = omega <= w180
    wg = crossings(np.append(omega[below], w180), np.append(g[below], g180), g180 + 6.0)
    w_gain = float(wg[-1]) if wg.size else np.inf
    phase_2w180 = float(interpolate(omega, p, 2.0 * w180))
    tau_p = -np.radians(phase_2w180 + 180.0) / (2.0 * w180)
    return Bandwidth(
        omega_bw=float(np.nanmin([w_gain, w_phase])),
        omega_bw_gain=w_gain,
        omega_bw_phase=w_phase,
        omega_180=w180,
        tau_p=float(tau_p),
    )


#: Bandwidth Level boundaries as (omega_BW min rad/s, tau_p max s) for Levels 1
#: and 2, per category, drawn as rectangles. MIL-STD-1797A 4.2.1.2 Appendix A
#: (the pitch-attitude bandwidth figure, numbered as Figure 23 in the brief):
#: Category A Level 1 6.5 rad/s / 0.12 s and Category C Level 1 2.5 rad/s /
#: 0.12 s are the widely reproduced values; the Level 2 values (A 4.0 rad/s /
#: 0.20 s, C 1.5 rad/s / 0.17 s) are recalled, not read -- CHECK. The standard
#: gives no bandwidth boundaries for Category B (as recalled -- CHECK), so
#: category B is refused.
BANDWIDTH_LIMITS: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "A": ((6.5, 0.12), (4.0, 0.20)),
    "C": ((2.5, 0.12), (1.5, 0.17)),
}


def bandwidth_level(omega_bw: float, tau_p: float, category: str = "A") -> Level:
    """Level of a (bandwidth, phase delay) point.

    Parameters
    ----------
    omega_bw : float
        Pitch-attitude bandwidth, rad/s.
    tau_p : float
        Phase delay, s.
    category : {"A", "C"}
        Flight-phase category; B has no boundaries in the standard (see
        :data:`BANDWIDTH_LIMITS`).

    Returns
    -------
    int
        1 or 2 inside those boundaries (inclusive), else 3.
    """
    c = _category(category)
    if c not in BANDWIDTH_LIMITS:
        raise ValueError(f"no bandwidth boundaries for category {c} (MIL-STD-1797A gives A and C)")
    for level, (w_min, tau_max) in enumerate(BANDWIDTH_LIMITS[c], start=1):
        if omega_bw >= w_min and tau_p <= tau_max:
            return level
    return 3


# --------------------------------------------------------------------------- CAP and damping


def cap(omega_sp: float, n_alpha: float) -> float:
    """Control anticipation parameter ``omega_sp^2 / (n/alpha)``, 1/(s^2 g).

    Parameters
    ----------
    omega_sp : float
        Short-period undamped natural frequency, rad/s.
    n_alpha : float
        Steady normal-load-factor change per angle of attack, g/rad
        (``n/alpha = V / (g T_theta2)``).

    Returns
    -------
    float
        CAP, (rad/s^2)/g (the unit MIL-F-8785C's figures use: g^-1 s^-2).
    """
    if n_alpha <= 0:
        raise ValueError("n/alpha must be positive (g/rad)")
    return omega_sp**2 / n_alpha


#: CAP limits (min, max), (rad/s^2)/g, for Levels 1 and 2 per category, from
#: MIL-F-8785C 3.2.2.1.1 Figures 1 (A), 2 (B), 3 (C) as commonly tabulated; beyond
#: Level 2 is Level 3 (no CAP limit for Level 3). The accompanying minimum
#: omega_sp and n/alpha lines of those figures are not applied here. CHECK.
CAP_LIMITS: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "A": ((0.28, 3.6), (0.16, 10.0)),
    "B": ((0.085, 3.6), (0.038, 10.0)),
    "C": ((0.16, 3.6), (0.096, 10.0)),
}

#: Short-period damping limits (min, max) for Levels 1 and 2 and the Level 3
#: minimum, per category: MIL-F-8785C 3.2.2.1.2 Table IV (Categories A and C
#: share a column). Below the Level 3 minimum is "beyond". CHECK.
DAMPING_LIMITS: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "A": ((0.35, 1.30), (0.25, 2.00), 0.15),
    "B": ((0.30, 2.00), (0.20, 2.00), 0.15),
    "C": ((0.35, 1.30), (0.25, 2.00), 0.15),
}


def cap_level(cap_value: float, category: str = "A") -> Level:
    """Level of a CAP value (MIL-F-8785C 3.2.2.1.1).

    Parameters
    ----------
    cap_value : float
        ``omega_sp^2 / (n/alpha)``, (rad/s^2)/g.
    category : {"A", "B", "C"}
        Flight-phase category.

    Returns
    -------
    int
        1 or 2 inside those limits (inclusive), else 3.
    """
    for level, (lo, hi) in enumerate(CAP_LIMITS[_category(category)], start=1):
        if lo <= cap_value <= hi:
            return level
    return 3


def damping_level(zeta_sp: float, category: str = "A") -> Level:
    """Level of a short-period damping ratio (MIL-F-8785C 3.2.2.1.2, Table IV).

    Parameters
    ----------
    zeta_sp : float
        Short-period damping ratio, dimensionless.
    category : {"A", "B", "C"}
        Flight-phase category.

    Returns
    -------
    int or str
        1, 2 or 3 (Level 3 has a minimum only), or ``"beyond"`` below it.
    """
    l1, l2, l3_min = DAMPING_LIMITS[_category(category)]
    for level, (lo, hi) in enumerate((l1, l2), start=1):
        if lo <= zeta_sp <= hi:
            return level
    return 3 if zeta_sp >= l3_min else "beyond"


def short_period_level(omega_sp: float, zeta_sp: float, n_alpha: float, category: str = "A") -> Level:
    """The worse of :func:`cap_level` and :func:`damping_level`.

    Parameters
    ----------
    omega_sp : float
        Short-period natural frequency, rad/s.
    zeta_sp : float
        Short-period damping ratio.
    n_alpha : float
        Load factor per angle of attack, g/rad.
    category : {"A", "B", "C"}
        Flight-phase category.

    Returns
    -------
    int or str
        1, 2, 3 or ``"beyond"``.
    """
    levels = [cap_level(cap(omega_sp, n_alpha), category), damping_level(zeta_sp, category)]
    if "beyond" in levels:
        return "beyond"
    return max(levels)


# --------------------------------------------------------------------------- Gibson dropback


@dataclass(frozen=True)
class Dropback:
    """Gibson's attitude-dropback parameters.

    Attributes
    ----------
    q_ss : float
        Steady pitch rate of the step response (its last sample), rad/s.
    q_peak_ratio : float
        ``q_peak / q_ss``, dimensionless.
    dropback_ratio : float
        ``DB / q_ss``, s: ``(theta_release - theta_final) / q_ss`` after a step held
        to steady state is released; positive when the attitude drops back below
        its value at release, negative (sluggish) when it keeps rising. It equals
        the lead of the attitude ramp's asymptote, ``integral (q/q_ss - 1) dt``,
        which for the classical ``q`` response ``(1 + T_theta2 s) / (s^2/w^2 +
        2 zeta s/w + 1)`` is ``T_theta2 - 2 zeta / omega_sp`` (Gibson 1997).
    peak_dropback_ratio : float
        ``(theta_peak - theta_final) / q_ss`` after release, s, the fall from the
        attitude's peak (>= 0; it counts the small rise just after release).
    """

    q_ss: float
    q_peak_ratio: float
    dropback_ratio: float
    peak_dropback_ratio: float


def dropback(t: np.ndarray, q: np.ndarray) -> Dropback:
    """Dropback and rate overshoot from a pitch-rate step response.

    The attitude after releasing a step held until steady state is, by
    superposition, ``theta_release + D(tau)`` with ``D(tau) = integral_0^tau
    (q_ss - q_step(s)) ds``, ``tau`` s after release.

    Parameters
    ----------
    t : array_like
        Sample times from the step, s (uniform or not).
    q : array_like
        Pitch-rate response to a step command, rad/s (any consistent unit),
        settled by the last sample.

    Returns
    -------
    Dropback
        See :class:`Dropback`; the integral is trapezoidal.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    q_ss = float(q[-1])
    if q_ss == 0:
        raise ValueError("the step response has no steady pitch rate")
    deficit = q_ss - q
    d = np.concatenate(([0.0], np.cumsum(0.5 * (deficit[1:] + deficit[:-1]) * np.diff(t))))
    return Dropback(
        q_ss=q_ss,
        q_peak_ratio=float(np.max(q / q_ss)),
        dropback_ratio=float(-d[-1] / q_ss),
        peak_dropback_ratio=float((np.max(d) - d[-1]) / q_ss),
    )


#: Gibson's satisfactory region for precise tracking (Category A), as commonly
#: quoted from the dropback chart (Gibson 1997, 1999): 0 <= DB/q_ss <= 0.25 s and
#: q_peak/q_ss <= 3.0. CHECK (the chart's boundary is not a rectangle in every
#: reproduction, and the landing-approach region is wider).
GIBSON_DROPBACK_MAX = 0.25  # s
GIBSON_Q_PEAK_RATIO_MAX = 3.0


def dropback_level(dropback_ratio: float, q_peak_ratio: float) -> Level:
    """Whether a point lies in Gibson's satisfactory dropback region.

    Gibson's chart grades regions (satisfactory; sluggish; abrupt/bobble), not
    MIL-STD Levels; this returns 1 inside the satisfactory region and
    ``"beyond"`` outside it, with no Level 2/3 split.

    Parameters
    ----------
    dropback_ratio : float
        ``DB / q_ss``, s.
    q_peak_ratio : float
        ``q_peak / q_ss``.

    Returns
    -------
    int or str
        1 or ``"beyond"``.
    """
    if 0.0 <= dropback_ratio <= GIBSON_DROPBACK_MAX and q_peak_ratio <= GIBSON_Q_PEAK_RATIO_MAX:
        return 1
    return "beyond"
