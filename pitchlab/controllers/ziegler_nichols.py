"""Ziegler-Nichols ultimate-gain tuning, as the thesis's steps i-v describe.

i. Proportional control only; ii. raise the gain Kc until the loop oscillates with constant
amplitude; iii. that gain is Ku and the oscillation's period Pu; iv-v. the controller gains
follow from Ziegler and Nichols's (1942) table:

=========  ============  ==============  ================
 control    Kp            Ki = Kp / Ti    Kd = Kp Td
=========  ============  ==============  ================
 P          0.5 Ku
 PI         0.45 Ku       0.54 Ku / Pu
 PID        0.6 Ku        1.2 Ku / Pu     0.075 Ku Pu
=========  ============  ==============  ================

The search is automatic and deterministic: each trial flies a small step with a P-only
controller and a fault-free gyro, and measures the growth of the oscillation (ratio of
successive half-cycle swings, > 1 growing). Kc is doubled until the oscillation grows, then
bisected (in log Kc) to the boundary. Any closed loop can be searched: the caller passes a
function from Kc to the error signal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pitchlab.controllers import PIDGains


@dataclass(frozen=True)
class UltimateGain:
    """Result of the search.

    Attributes
    ----------
    ku : float
        Ultimate gain, V/V.
    pu_s : float
        Ultimate period, s.
    trials : tuple of (kc, growth, period_s)
        Every trial, in order.
    """

    ku: float
    pu_s: float
    trials: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {"ku": self.ku, "pu_s": self.pu_s,
                "trials": [{"kc": k, "growth": g, "period_s": p} for k, g, p in self.trials]}


def oscillation(time_s, signal, skip_s: float = 0.0) -> tuple[float, float]:
    """Growth per half-cycle and period (s) of an oscillation in ``signal``.

    Extrema are the samples where the slope changes sign, after ``skip_s``. The swing of
    each half-cycle is the difference of successive extrema; growth is the geometric mean of
    the ratios of successive swings over the last few half-cycles (``inf`` for a signal that
    is not finite, 0 for one with fewer than three extrema: no oscillation).
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(signal, dtype=float)
    if not np.all(np.isfinite(x)):
        return math.inf, math.nan
    keep = t >= t[0] + skip_s
    t, x = t[keep], x[keep]
    dx = np.diff(x)
    nonzero = dx != 0.0
    idx = np.nonzero(nonzero)[0]
    if idx.size < 3:
        return 0.0, math.nan
    signs = np.sign(dx[idx])
    turns = idx[1:][signs[1:] != signs[:-1]]
    if turns.size < 4:
        return 0.0, math.nan
    extrema = x[turns]
    swings = np.abs(np.diff(extrema))
    swings = swings[-6:]
    if np.any(swings <= 0):
        return 0.0, math.nan
    ratios = swings[1:] / swings[:-1]
    growth = float(np.exp(np.mean(np.log(ratios))))
    period = float(2.0 * np.mean(np.diff(t[turns][-7:])))
    return growth, period


def held_by_limit(time_s, error, output, limit: float, skip_s: float = 0.0) -> np.ndarray:
    """The trial's error, marked past the boundary if the output reached its limit after ``skip_s``.

    The ultimate gain belongs to the linear loop. Above it, the oscillation of a loop with a
    limited output grows only until the limit holds it, and then keeps a constant amplitude: the
    swings stop growing, and the search would go on raising Kc far past the boundary (in
    c172x's 130 KCAS trim it found Ku = 181 where the linear loop's is 2.5). After the initial
    transient a stable trial decays inside the limit, so an output at the limit there means the
    loop has passed the boundary: the error is returned with ``inf`` appended, which
    :func:`find_ultimate_gain` reads as growth.

    Parameters
    ----------
    time_s, error, output : array_like
        The trial's time (s), error and controller output (V).
    limit : float
        The output limit, V.
    skip_s : float
        Initial transient ignored, s (the probe step itself may touch the limit).
    """
    t = np.asarray(time_s, dtype=float)
    e = np.asarray(error, dtype=float)
    u = np.asarray(output, dtype=float)
    late = t >= t[0] + skip_s
    if late.any() and np.max(np.abs(u[late])) >= limit * (1.0 - 1e-9):
        return np.append(e, math.inf)
    return e


def find_ultimate_gain(error_response: Callable[[float], tuple[np.ndarray, np.ndarray]],
                       kc_start: float = 1.0, skip_s: float = 0.0, bisections: int = 12,
                       kc_max: float = 1e6, progress: Callable[[int, float], None] | None = None) -> UltimateGain:
    """Search Ku and Pu of a loop.

    Parameters
    ----------
    error_response : callable
        ``kc -> (time_s, error)`` of the loop under proportional control with gain ``kc``.
        A run that ends in trouble should return a non-finite error.
    kc_start : float
        First gain tried.
    skip_s : float
        Initial transient ignored when measuring the oscillation.
    bisections : int
        Bisection steps after the bracket is found (each halves log(kc_hi / kc_lo)).
    kc_max : float
        Give up (ValueError) above this gain.
    progress : callable, optional
        Called with (trial number, kc).
    """
    trials: list[tuple[float, float, float]] = []

    def trial(kc):
        if progress is not None:
            progress(len(trials) + 1, kc)
        t, e = error_response(kc)
        growth, period = oscillation(t, e, skip_s)
        trials.append((kc, growth, period))
        return growth, period

    kc = kc_start
    growth, period = trial(kc)
    if growth >= 1.0:
        hi, hi_period = kc, period
        lo = kc
        while growth >= 1.0:
            lo /= 2.0
            if lo < kc_start * 1e-6:
                raise ValueError("the loop oscillates at any gain tried")
            growth, period = trial(lo)
            if growth >= 1.0:
                hi, hi_period = lo, period
    else:
        lo = kc
        hi = kc
        while growth < 1.0:
            hi *= 2.0
            if hi > kc_max:
                raise ValueError(f"no sustained oscillation up to Kc = {kc_max:g}")
            growth, period = trial(hi)
            if growth < 1.0:
                lo = hi
        hi_period = period
    periods = {hi: hi_period}
    for _ in range(bisections):
        mid = math.sqrt(lo * hi)
        growth, period = trial(mid)
        if growth >= 1.0:
            hi = mid
            periods[hi] = period
        else:
            lo = mid
            if math.isfinite(period):
                periods[lo] = period
    ku = math.sqrt(lo * hi)
    finite = [periods[k] for k in (hi, lo) if k in periods and math.isfinite(periods[k])]
    pu = float(np.mean(finite)) if finite else math.nan
    return UltimateGain(ku=ku, pu_s=pu, trials=tuple(trials))


ZIEGLER_NICHOLS_RULES = {"pi": (0.45, 0.54, 0.0), "pid": (0.6, 1.2, 0.075)}
"""The Ziegler-Nichols table (ultimate-gain method) as (a, b, c): Kp = a Ku, Ki = b Ku / Pu,
Kd = c Ku Pu (PI: Kp = 0.45 Ku, Ti = Pu / 1.2; PID: Kp = 0.6 Ku, Ti = Pu / 2, Td = Pu / 8)."""


def ziegler_nichols_gains(ultimate: UltimateGain, controller: str, base: PIDGains | None = None) -> PIDGains:
    """PI or PID gains from Ku and Pu by the Ziegler-Nichols table.

    ``base`` supplies the derivative filter and output limit.
    """
    ku, pu = ultimate.ku, ultimate.pu_s
    if not (math.isfinite(ku) and math.isfinite(pu) and pu > 0):
        raise ValueError(f"Ziegler-Nichols needs a finite Ku and Pu (got {ku}, {pu})")
    base = base or PIDGains(kp=0.0, ki=0.0)
    if controller not in ZIEGLER_NICHOLS_RULES:
        raise ValueError(f"Ziegler-Nichols gives PI or PID gains, not {controller!r}")
    a, b, c = ZIEGLER_NICHOLS_RULES[controller]
    kp, ki, kd = a * ku, b * ku / pu, (c * ku * pu if c else 0.0)
    return PIDGains(kp=kp, ki=ki, kd=kd, derivative_filter_s=base.derivative_filter_s,
                    output_limit_v=base.output_limit_v)
