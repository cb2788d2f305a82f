"""Stability margins and closed-loop bandwidth from sampled frequency responses.

Everything here works on a frequency response given as arrays: ``omega`` (rad/s,
strictly increasing, positive) and the complex response at those frequencies. The
crossings are interpolated linearly in log-frequency: the gain in dB and the phase
unwrapped along the grid, so the result converges to the analytic crossing as the
grid is refined (second order in the log-frequency step).

Definitions (the usual ones, e.g. Franklin, Powell & Emami-Naeini, *Feedback
Control of Dynamic Systems*, section 6.4; the same as python-control's
``stability_margins``):

* gain crossover ``w_gc``: ``|L(j w)| = 1``; phase margin ``PM = 180 deg + arg L``
  wrapped to (-180, 180] deg; with several crossovers the one with the smallest
  ``|PM|`` (the nearest to instability) is reported;
* phase crossover ``w_pc``: ``arg L = -180 deg (mod 360)``; gain margin
  ``GM = 1/|L|`` (ratio) or ``-20 log10 |L|`` dB; with several the one with the
  smallest ``|GM in dB|`` (the nearest to instability) is reported;
* delay margin ``DM = PM (rad) / w_gc`` s, the smallest over the crossovers with
  positive PM.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Margins:
    """Stability margins of a broken loop ``L(j w)``.

    Attributes
    ----------
    gain_margin : float
        Gain margin as a ratio (``inf`` when the phase never crosses -180 deg).
    gain_margin_db : float
        Gain margin, dB (``inf`` when undefined).
    phase_crossover : float
        Frequency of the reported gain margin, rad/s (``nan`` when undefined).
    phase_margin_deg : float
        Phase margin, deg (``inf`` when the gain never crosses 0 dB).
    gain_crossover : float
        Frequency of the reported phase margin, rad/s (``nan`` when undefined).
    delay_margin : float
        Smallest ``PM (rad) / w_gc`` over the crossovers with positive margin, s
        (``inf`` when there is no gain crossover).
    """

    gain_margin: float
    gain_margin_db: float
    phase_crossover: float
    phase_margin_deg: float
    gain_crossover: float
    delay_margin: float


def frequency_response(
    system: tuple[np.ndarray, np.ndarray] | Callable[[np.ndarray], np.ndarray],
    omega: np.ndarray,
    delay: float = 0.0,
) -> np.ndarray:
    """Evaluate a transfer function on ``s = j omega``.

    Parameters
    ----------
    system : (num, den) or callable
        Polynomial coefficients in descending powers of ``s``, or a callable taking
        the complex array ``s`` and returning the response.
    omega : array_like
        Frequencies, rad/s.
    delay : float, optional
        Pure time delay, s, applied as ``exp(-s delay)``.

    Returns
    -------
    numpy.ndarray
        Complex response, same shape as ``omega``.
    """
    s = 1j * np.asarray(omega, dtype=float)
    if callable(system):
        response = np.asarray(system(s), dtype=complex)
    else:
        num, den = system
        response = np.polyval(np.atleast_1d(num), s) / np.polyval(np.atleast_1d(den), s)
    return response * np.exp(-s * delay)


def _check(omega: np.ndarray, response: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    omega = np.asarray(omega, dtype=float)
    response = np.asarray(response, dtype=complex)
    if omega.ndim != 1 or omega.shape != response.shape or omega.size < 2:
        raise ValueError("omega and the response must be 1-D arrays of the same length (>= 2)")
    if np.any(omega <= 0) or np.any(np.diff(omega) <= 0):
        raise ValueError("omega must be positive and strictly increasing (rad/s)")
    return omega, response


def crossings(omega: np.ndarray, values: np.ndarray, level: float) -> np.ndarray:
    """Frequencies where a real sampled curve crosses ``level``.

    Linear interpolation in ``log10(omega)``; a sample exactly on the level counts
    once.

    Parameters
    ----------
    omega : array_like
        Frequencies, rad/s, positive and increasing.
    values : array_like
        The curve (e.g. gain in dB, or unwrapped phase in deg).
    level : float
        The level to cross, in the units of ``values``.

    Returns
    -------
    numpy.ndarray
        The crossing frequencies, rad/s, increasing.
    """
    x = np.log10(np.asarray(omega, dtype=float))
    d = np.asarray(values, dtype=float) - level
    out = []
    for k in range(d.size - 1):
        if d[k] == 0.0:
            out.append(x[k])
        elif d[k] * d[k + 1] < 0.0:
            out.append(x[k] - d[k] * (x[k + 1] - x[k]) / (d[k + 1] - d[k]))
    if d[-1] == 0.0:
        out.append(x[-1])
    return 10.0 ** np.asarray(out, dtype=float)


def interpolate(omega: np.ndarray, values: np.ndarray, at: float | np.ndarray) -> np.ndarray:
    """Linear interpolation of a real sampled curve in ``log10(omega)``.

    Parameters
    ----------
    omega : array_like
        Frequencies, rad/s.
    values : array_like
        Real samples at ``omega``.
    at : float or array_like
        Query frequencies, rad/s, inside ``[omega[0], omega[-1]]``.

    Returns
    -------
    numpy.ndarray
        Interpolated values.
    """
    return np.interp(np.log10(at), np.log10(omega), values)


def gain_db(response: np.ndarray) -> np.ndarray:
    """Gain, dB (``20 log10 |response|``)."""
    return 20.0 * np.log10(np.abs(response))


def phase_deg(response: np.ndarray) -> np.ndarray:
    """Phase unwrapped along the frequency grid, deg.

    The first sample is taken in (-180, 180] deg; the grid must be fine enough that
    the phase changes by less than 180 deg between neighbouring samples.
    """
    return np.degrees(np.unwrap(np.angle(response)))


def lines_phase_deg(response: np.ndarray) -> np.ndarray:
    """Phase of identified lines with no linear curve to place them by, deg: unwrapped along
    the lines, moved by whole turns so the first lies in [-360, 0) (a lagging loop's range)."""
    p = phase_deg(response)
    return p - 360.0 * np.floor(p[0] / 360.0 + 1.0)


def margins(omega: np.ndarray, response: np.ndarray) -> Margins:
    """Gain, phase and delay margins of a broken-loop response.

    Parameters
    ----------
    omega : array_like
        Frequencies, rad/s, positive and strictly increasing.
    response : array_like
        Complex broken-loop response ``L(j omega)`` (negative feedback assumed,
        i.e. the closed loop is ``L / (1 + L)``).

    Returns
    -------
    Margins
        See :class:`Margins`; the crossings are interpolated in log-frequency.
    """
    omega, response = _check(omega, response)
    g = gain_db(response)
    p = phase_deg(response)

    # Gain margin: every -180 + 360 k crossing of the unwrapped phase.
    gm_w, gm_db = [], []
    for k in range(int(np.floor((p.min() + 180.0) / 360.0)), int(np.ceil((p.max() + 180.0) / 360.0)) + 1):
        for w in crossings(omega, p, -180.0 + 360.0 * k):
            gm_w.append(w)
            gm_db.append(-float(interpolate(omega, g, w)))
    if gm_w:
        i = int(np.argmin(np.abs(gm_db)))
        gm_db_out, w_pc = gm_db[i], gm_w[i]
        gm_out = 10.0 ** (gm_db_out / 20.0)
    else:
        gm_db_out, gm_out, w_pc = np.inf, np.inf, np.nan

    # Phase margin and delay margin: every 0 dB crossing of the gain.
    w_gc_all = crossings(omega, g, 0.0)
    if w_gc_all.size:
        pm = (interpolate(omega, p, w_gc_all) + 180.0 + 180.0) % 360.0 - 180.0
        pm = np.where(pm == -180.0, 180.0, pm)
        i = int(np.argmin(np.abs(pm)))
        pm_out, w_gc = float(pm[i]), float(w_gc_all[i])
        positive = pm > 0
        dm = float(np.min(np.radians(pm[positive]) / w_gc_all[positive])) if positive.any() else 0.0
    else:
        pm_out, w_gc, dm = np.inf, np.nan, np.inf
    return Margins(
        gain_margin=float(gm_out),
        gain_margin_db=float(gm_db_out),
        phase_crossover=float(w_pc),
        phase_margin_deg=pm_out,
        gain_crossover=w_gc,
        delay_margin=dm,
    )


def closed_loop_bandwidth(omega: np.ndarray, response: np.ndarray, drop_db: float = 3.0) -> float:
    """The frequency where ``|T|`` first falls ``drop_db`` below its low-frequency value.

    Parameters
    ----------
    omega : array_like
        Frequencies, rad/s, positive and increasing; ``omega[0]`` should be well
        below the bandwidth (its gain is taken as the low-frequency value).
    response : array_like
        Complex closed-loop response ``T(j omega)``.
    drop_db : float, optional
        The drop, dB (3 dB by default, the usual -3 dB bandwidth).

    Returns
    -------
    float
        Bandwidth, rad/s, interpolated in log-frequency on the gain in dB; ``inf``
        when the gain never falls that far within the grid.
    """
    omega, response = _check(omega, response)
    g = gain_db(response)
    w = crossings(omega, g, g[0] - drop_db)
    below = w[w > omega[0]] if w.size else w
    return float(below[0]) if below.size else float(np.inf)
