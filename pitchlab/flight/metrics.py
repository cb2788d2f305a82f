"""Metrics of the pitch response: two sets of definitions, python-control's and MATLAB's.

Metric sets (:data:`METRIC_SETS`, one :class:`MetricSet` each) say how a step window is
measured; everything else (the windows, the RMSE) is common to all of them. Each key's label,
unit, display scale and format, resolution and better direction, and the sets that give it,
are one entry of :data:`pitchlab.flight.metric_catalogue.CATALOGUE`; this module computes the
values and takes its key lists (:data:`STEP_KEYS`, :data:`COMMON_KEYS`, :data:`RUN_KEYS`, each
set's ``run_keys``) from there.

``python-control`` (:func:`step_metrics`, after python-control's ``step_info``): for a step of
the command from the initial (trim) attitude y0 to the target r at t_step, with A = r - y0 and
the normalised response yn = (y - y0) / A:

- ``rise_time_s``: from the first time yn reaches 0.1 to the first time it reaches 0.9;
- ``overshoot_pct``: 100 max(yn - 1, 0);
- ``peak_time_s``: time of the largest yn, from the step;
- ``settling_time_s``: from the step to the last exit of the band |yn - 1| <= 0.02 (NaN if
  the response has not settled by the end of the window);
- ``slew_rate_dps``: the largest |dy/dt|, deg/s (y in deg);
- ``rmse_deg``: root mean square of y - command, deg.

``matlab`` (:func:`matlab_step_metrics`, the Signal Processing Toolbox's ``statelevels``,
``risetime``, ``slewrate``, ``overshoot`` and ``settlingtime``): the levels come from the
signal's histogram, not from the command; rise time between the 10 % and 90 % reference
levels; slew rate the average slope between them; overshoot over 3 rise times after the 90 %
crossing, not clamped at 0; settling time from the 50 % crossing, 2 % of the level difference;
``peak_time_s`` the instant of the overshoot (MATLAB's ``osinst``), from the step.

Crossing times are interpolated linearly between samples.

Windows (:func:`run_metrics`), the same for every set:

- the step is the first sample where ``theta_cmd_deg`` leaves the initial attitude; y0 is the
  attitude just before it, r the command then;
- the step window runs from the step to the first fault onset (temperature or noise) or the
  next command change, whichever is first (the sample at that instant excluded): the faults are
  what the thesis asks the controllers to suppress, and +-5 % of noise would otherwise keep any
  response out of a 2 % band. The step metrics (rise, overshoot, peak, settling, slew) are
  measured on it, MATLAB's with the seek duration running to the end of the window;
- ``rmse_deg``: theta - command from the step to the end of the run; ``rmse_fault_free_deg``,
  ``rmse_temperature_deg``, ``rmse_noise_deg`` within each fault phase (after the step);
  ``rmse_noise_pct`` = 100 ``rmse_noise_deg`` / |r - y0| (the noise's cost relative to the
  step, comparable across amplitudes);
- ``final_10pct_max_error_deg``, ``final_10pct_mean_error_deg``: |theta - command| over the
  last 10 % of the run's samples;
- ``matlab`` only, what a Simulink scope over the whole run sees: ``scope_rise_time_s``,
  ``scope_overshoot_pct``, ``scope_settling_time_s``, ``scope_slew_rate_dps``,
  ``state_low_deg``, ``state_high_deg``, from :func:`matlab_step_metrics` on every sample from
  the run's start to its end (faults included), the seek duration to the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

from pitchlab.core.errors import PitchlabError
from pitchlab.flight.metric_catalogue import CATALOGUE, COMMON, STEP, WINDOW, keys, metric, whole_run_keys


def _crossing(t: np.ndarray, yn: np.ndarray, level: float) -> float:
    above = np.nonzero(yn >= level)[0]
    if above.size == 0:
        return math.nan
    i = above[0]
    if i == 0:
        return float(t[0])
    y1, y2 = yn[i - 1], yn[i]
    return float(t[i - 1] + (level - y1) / (y2 - y1) * (t[i] - t[i - 1]))


def step_metrics(time_s, y, target: float, y0: float | None = None, settling_band: float = 0.02,
                 rise_limits: tuple[float, float] = (0.1, 0.9)) -> dict:
    """Step-response metrics of ``y`` (deg) sampled at ``time_s`` (s, starting at the step).

    Parameters
    ----------
    time_s, y : array_like
        Samples from the step onwards.
    target : float
        The commanded final value r.
    y0 : float, optional
        Initial value; defaults to ``y[0]``.
    settling_band : float
        Half-width of the settling band as a fraction of the step.
    rise_limits : (float, float)
        Fractions of the step between which the rise time is measured.

    Returns
    -------
    dict
        ``rise_time_s``, ``overshoot_pct``, ``peak_time_s``, ``settling_time_s``,
        ``slew_rate_dps``, ``rmse_deg`` (NaN where undefined).
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(y, dtype=float)
    y0 = float(y[0]) if y0 is None else float(y0)
    amplitude = target - y0
    out = {"rise_time_s": math.nan, "overshoot_pct": math.nan, "peak_time_s": math.nan,
           "settling_time_s": math.nan, "slew_rate_dps": math.nan, "rmse_deg": math.nan}
    if t.size < 2:
        return out
    t_rel = t - t[0]
    out["slew_rate_dps"] = float(np.max(np.abs(np.gradient(y, t))))
    out["rmse_deg"] = float(np.sqrt(np.mean((y - target) ** 2)))
    if amplitude == 0.0:
        return out
    yn = (y - y0) / amplitude
    out["rise_time_s"] = _crossing(t_rel, yn, rise_limits[1]) - _crossing(t_rel, yn, rise_limits[0])
    peak = int(np.argmax(yn))
    out["overshoot_pct"] = float(max(yn[peak] - 1.0, 0.0) * 100.0)
    out["peak_time_s"] = float(t_rel[peak])
    outside = np.nonzero(np.abs(yn - 1.0) > settling_band)[0]
    if outside.size == 0:
        out["settling_time_s"] = 0.0
    elif outside[-1] + 1 < t.size:
        i = outside[-1]
        # interpolate the last exit from the band
        e1, e2 = abs(yn[i] - 1.0), abs(yn[i + 1] - 1.0)
        frac = (e1 - settling_band) / (e1 - e2) if e1 != e2 else 1.0
        out["settling_time_s"] = float(t_rel[i] + frac * (t_rel[i + 1] - t_rel[i]))
    return out


# --- MATLAB's pulse and transition metrics ---------------------------------------------------

HISTOGRAM_BINS = 100
"""``statelevels``' default number of histogram bins."""
REFERENCE_LEVELS_PCT = (10.0, 50.0, 90.0)
"""``PercentReferenceLevels`` [10 90] and ``MidPercentReferenceLevel`` 50 (MATLAB's defaults)."""
STATE_TOLERANCE_PCT = 2.0
"""``Tolerance``: half-width of the settling band, % of the difference between the state levels."""
SEEK_FACTOR = 3.0
"""``SeekFactor`` of ``overshoot``: the post-transition region lasts this many transition durations."""


def state_levels(y, nbins: int = HISTOGRAM_BINS) -> tuple[float, float]:
    """Low and high state levels of ``y`` by MATLAB's histogram method (``statelevels``, mode).

    The histogram has ``nbins`` equal bins from min(y) to max(y) (the maximum falls in the
    last bin). It is split at the bin halfway between the lowest and highest non-empty bins
    into a lower and an upper sub-histogram (both hold that middle bin); each level is the
    centre of its sub-histogram's fullest bin (the first, on a tie). MathWorks, *statelevels*,
    Algorithms (Signal Processing Toolbox).

    Examples
    --------
    A clean step's levels are the centres of the end bins, half a bin inside its ends:

    >>> [round(v, 6) for v in state_levels(np.r_[np.zeros(50), np.ones(50)])]
    [0.005, 0.995]
    """
    y = np.asarray(y, dtype=float)
    lo, hi = float(np.min(y)), float(np.max(y))
    if not hi > lo:
        return lo, hi
    width = (hi - lo) / nbins
    index = np.minimum(((y - lo) / width).astype(int), nbins - 1)
    counts = np.bincount(index, minlength=nbins)
    nonzero = np.flatnonzero(counts)
    i_low, i_high = int(nonzero[0]), int(nonzero[-1])
    i_mid = i_low + (i_high - i_low) // 2
    low_mode = i_low + int(np.argmax(counts[i_low:i_mid + 1]))
    high_mode = i_mid + int(np.argmax(counts[i_mid:i_high + 1]))
    return lo + (low_mode + 0.5) * width, lo + (high_mode + 0.5) * width


def _crossing_after(t: np.ndarray, y: np.ndarray, level: float, start: int = 0) -> tuple[float, int]:
    """First upward crossing of ``level`` at or after sample ``start``: (interpolated time, index of
    the first sample at or above it); (NaN, -1) if none."""
    above = np.flatnonzero(y[start:] >= level)
    if above.size == 0:
        return math.nan, -1
    i = start + int(above[0])
    if i == 0 or y[i - 1] >= level:
        return float(t[i]), i
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1])), i


def _last_crossing_before(t: np.ndarray, y: np.ndarray, level: float, end: int) -> float:
    """Last upward crossing of ``level`` before sample ``end`` (interpolated), NaN if none."""
    below = np.flatnonzero(y[:end] < level)
    if below.size == 0:
        return float(t[0])
    i = int(below[-1])
    if i + 1 >= y.size:
        return math.nan
    return float(t[i] + (level - y[i]) / (y[i + 1] - y[i]) * (t[i + 1] - t[i]))


def matlab_step_metrics(time_s, y, seek_duration_s: float | None = None, nbins: int = HISTOGRAM_BINS,
                        tolerance_pct: float = STATE_TOLERANCE_PCT, seek_factor: float = SEEK_FACTOR) -> dict:
    """The first transition of ``y`` measured as MATLAB's pulse and transition metrics do.

    Levels come from the signal itself, not from the command (:func:`state_levels`); a
    negative-going transition is measured on ``-y`` (as ``falltime`` mirrors ``risetime``).
    References: MathWorks, Signal Processing Toolbox, *statelevels*, *risetime*, *slewrate*,
    *overshoot*, *settlingtime* (R2019a onwards); IEEE Std 181-2003.

    - ``rise_time_s``: from the last upward crossing of the 10 % reference level before the
      first crossing of the 90 % level, to that crossing (``risetime``; crossings interpolated);
    - ``slew_rate_dps``: (90 % level - 10 % level) / rise time (``slewrate``: the average slope
      between the reference levels, not the peak slope), deg/s for ``y`` in deg;
    - ``overshoot_pct``: 100 (max y - high) / (high - low) over the post-transition aberration
      region, which starts at the 90 % crossing and lasts ``seek_factor`` rise times (truncated
      at the end of the signal). Not clamped: a response that creeps up to its level reads
      negative, and a monotone step about +0.505 % (half a bin over 99 bins);
    - ``overshoot_time_s``: the instant of that maximum (``overshoot``'s ``osinst``), in the
      units and origin of ``time_s``;
    - ``settling_time_s``: from the 50 % crossing to the instant the signal enters, and then
      stays in, the band high +- ``tolerance_pct`` % of (high - low) until the end of the seek
      window [50 % crossing, + ``seek_duration_s``] (``settlingtime``: NaN when the signal is
      outside the band at the end of that window, or the signal ends before it);
    - ``state_low_deg``, ``state_high_deg``: the state levels (of ``y`` as given).

    Parameters
    ----------
    time_s, y : array_like
        Samples of the window measured (a Simulink scope's view).
    seek_duration_s : float, optional
        ``settlingtime``'s seek duration, s; default: to the end of the signal.
    nbins, tolerance_pct, seek_factor : optional
        ``statelevels``' bins, the state-level tolerance (%) and ``overshoot``'s seek factor.

    Returns
    -------
    dict
        NaN where a metric is undefined (no transition, a flat signal).

    Examples
    --------
    A first-order step at t = 1 s, 1 - exp(-(t - 1)): the levels sit half a bin inside its ends,
    0.005 and 0.995, so the rise time is ln(0.896 / 0.104) = 2.1535 s, not ln 9, and the monotone
    step reads just under MATLAB's floor of 0.5 / 99 = 0.505 % (its aberration region ends
    3 rise times after the 90 % crossing, before the signal reaches its maximum).

    >>> t = np.linspace(0.0, 21.0, 21001)
    >>> m = matlab_step_metrics(t, np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0))))
    >>> round(m["rise_time_s"], 3), round(m["overshoot_pct"], 3)
    (2.154, 0.489)
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(y, dtype=float)
    out = {"rise_time_s": math.nan, "overshoot_pct": math.nan, "overshoot_time_s": math.nan,
           "settling_time_s": math.nan, "slew_rate_dps": math.nan, "state_low_deg": math.nan,
           "state_high_deg": math.nan}
    if t.size < 3 or not np.all(np.isfinite(y)):
        return out
    low, high = state_levels(y, nbins)
    # the transition's direction: where the signal starts against where it ends
    rising = abs(y[0] - low) <= abs(y[0] - high)
    out["state_low_deg"], out["state_high_deg"] = low, high
    if not high > low:
        return out
    v = y if rising else -y
    lo, hi = (low, high) if rising else (-high, -low)
    diff = hi - lo
    l10, l50, l90 = (lo + p / 100.0 * diff for p in REFERENCE_LEVELS_PCT)
    t90, i90 = _crossing_after(t, v, l90)
    if i90 < 0:
        return out
    t10 = _last_crossing_before(t, v, l10, i90)
    rise = t90 - t10
    out["rise_time_s"] = rise
    out["slew_rate_dps"] = (l90 - l10) / rise if rise > 0 else math.inf
    region = (t >= t90) & (t <= t90 + seek_factor * rise)
    if region.any():
        peak = int(np.flatnonzero(region)[np.argmax(v[region])])
        out["overshoot_pct"] = float(100.0 * (v[peak] - hi) / diff)
        out["overshoot_time_s"] = float(t[peak])
    t50, i50 = _crossing_after(t, v, l50)
    end = t[-1] if seek_duration_s is None else t50 + seek_duration_s
    if end > t[-1] + 1e-12:
        return out
    window = np.flatnonzero((t >= t50) & (t <= end + 1e-12))
    if window.size == 0:  # a seek duration shorter than a sample: nothing to judge by
        return out
    band = tolerance_pct / 100.0 * diff
    outside = np.abs(v[window] - hi) > band
    if outside[-1]:
        return out
    last_out = window[np.flatnonzero(outside)[-1]] if outside.any() else max(i50 - 1, 0)
    k = last_out
    if k + 1 < v.size:
        e1, e2 = abs(v[k] - hi), abs(v[k + 1] - hi)
        frac = (e1 - band) / (e1 - e2) if e1 != e2 else 1.0
        out["settling_time_s"] = float(t[k] + frac * (t[k + 1] - t[k]) - t50)
    return out


# --- metric sets --------------------------------------------------------------------------

STEP_KEYS = keys(STEP)
"""What every metric set measures on the step window, in this order (the catalogue's
:data:`~pitchlab.flight.metric_catalogue.STEP` entries: rise, overshoot, peak, settling, slew)."""


def _python_control_step(time_s: np.ndarray, y: np.ndarray, target: float, y0: float) -> dict:
    m = step_metrics(time_s, y, target, y0)
    return {k: m[k] for k in STEP_KEYS}


def _matlab_step(time_s: np.ndarray, y: np.ndarray, target: float, y0: float) -> dict:
    m = matlab_step_metrics(time_s, y)  # the levels are the signal's own: target and y0 unused
    peak = m["overshoot_time_s"] - float(time_s[0]) if len(time_s) else math.nan
    return {"rise_time_s": m["rise_time_s"], "overshoot_pct": m["overshoot_pct"], "peak_time_s": peak,
            "settling_time_s": m["settling_time_s"], "slew_rate_dps": m["slew_rate_dps"]}


def _matlab_scope(time_s: np.ndarray, y: np.ndarray) -> dict:
    m = matlab_step_metrics(time_s, y)
    return {"scope_rise_time_s": m["rise_time_s"], "scope_overshoot_pct": m["overshoot_pct"],
            "scope_settling_time_s": m["settling_time_s"], "scope_slew_rate_dps": m["slew_rate_dps"],
            "state_low_deg": m["state_low_deg"], "state_high_deg": m["state_high_deg"]}


@dataclass(frozen=True)
class MetricSet:
    """A set of definitions of the step metrics.

    Attributes
    ----------
    name : str
        Its key in :data:`METRIC_SETS` (``--metric-set``).
    description : str
        One line: whose definitions, for captions and summaries.
    step : callable
        ``step(time_s, y, target, y0) -> dict`` of :data:`STEP_KEYS`, on the step window
        (samples from the step to the window's end).
    whole_run : callable, optional
        ``whole_run(time_s, y) -> dict`` of :attr:`run_keys`, on every sample of the run.
    run_keys : tuple of str, optional
        The keys ``whole_run`` adds; by default the catalogue's whole-run metrics of this set
        (:func:`pitchlab.flight.metric_catalogue.whole_run_keys`, entries with
        ``sets=(name,)``). Each must be a whole-run entry of the catalogue that names this set.
    references : tuple of str
        Where the definitions come from.
    """

    name: str
    description: str
    step: Callable[[np.ndarray, np.ndarray, float, float], dict] = field(repr=False)
    whole_run: Callable[[np.ndarray, np.ndarray], dict] | None = field(default=None, repr=False)
    run_keys: tuple[str, ...] | None = None
    references: tuple[str, ...] = ()

    def __post_init__(self):
        if self.run_keys is None:
            object.__setattr__(self, "run_keys", whole_run_keys(self.name))
        for key in self.run_keys:
            entry = metric(key)  # PitchlabError when the catalogue has no entry
            if entry.sets is None or self.name not in entry.sets:
                raise PitchlabError(f"metric set {self.name!r}: {key!r} is not one of its whole-run metrics in "
                                    "the catalogue (its entry's sets)")
        if self.run_keys and self.whole_run is None:
            raise PitchlabError(f"metric set {self.name!r} has whole-run keys and no whole_run function")


METRIC_SETS: dict[str, MetricSet] = {
    "python-control": MetricSet(
        "python-control",
        "python-control's step_info: levels y0 and the command r, rise 10-90 % of r - y0, overshoot "
        "clamped at 0, settling (2 % of the step) from the step, slew rate the peak |dtheta/dt|",
        _python_control_step,
        references=("python-control, control.step_info",)),
    "matlab": MetricSet(
        "matlab",
        "MATLAB Signal Processing Toolbox: state levels from the signal's 100-bin histogram, rise "
        "10-90 % of the levels, overshoot over 3 rise times after the 90 % crossing (not clamped), "
        "settling (2 % of the levels) from the 50 % crossing, slew rate the mean slope 10-90 %",
        _matlab_step, _matlab_scope,
        references=("https://www.mathworks.com/help/signal/ref/statelevels.html",
                    "https://www.mathworks.com/help/signal/ref/risetime.html",
                    "https://www.mathworks.com/help/signal/ref/slewrate.html",
                    "https://www.mathworks.com/help/signal/ref/overshoot.html",
                    "https://www.mathworks.com/help/signal/ref/settlingtime.html")),
}
"""The metric sets, by name (``--metric-set``); tables list them in this order."""
DEFAULT_METRIC_SET = "python-control"
"""What :func:`run_metrics` (and so ``Flight.metrics`` and metrics.json's ``metrics``) measures."""
RUN_KEYS = keys(WINDOW)
"""The run's windows and levels (the catalogue's :data:`~pitchlab.flight.metric_catalogue.WINDOW`
entries), first in :func:`run_metrics`'s result."""
COMMON_KEYS = keys(COMMON)
"""Measured alike by every set (the RMSE and the final errors: the catalogue's
:data:`~pitchlab.flight.metric_catalogue.COMMON` entries), beside :data:`STEP_KEYS`."""


def metric_set_named(metric_set: str | MetricSet) -> MetricSet:
    """The registered set ``metric_set`` (or the set itself); PitchlabError naming the allowed ones."""
    if isinstance(metric_set, MetricSet):
        return metric_set
    try:
        return METRIC_SETS[metric_set]
    except (KeyError, TypeError):
        raise PitchlabError(f"unknown metric set {metric_set!r}; allowed: {', '.join(METRIC_SETS)}") from None


def metric_keys(metric_set: str | MetricSet) -> tuple[str, ...]:
    """The keys :func:`run_metrics` gives for ``metric_set`` (a run with a step), in order."""
    ms = metric_set_named(metric_set)
    return RUN_KEYS + STEP_KEYS + COMMON_KEYS + ms.run_keys


def table_keys() -> tuple[str, ...]:
    """Every key some registered set gives, in the catalogue's order (metrics.csv's columns):
    the window, step and common metrics, and each set's whole-run metrics."""
    return tuple(m.key for m in CATALOGUE.values() if m.sets is None or any(s in METRIC_SETS for s in m.sets))


def _first_change(times: np.ndarray, values: np.ndarray, base: float, tol: float = 1e-9) -> float | None:
    """Time of the first sample of ``values`` (at ``times``) that differs from ``base``."""
    changed = np.nonzero(np.abs(values.astype(float) - base) > tol)[0]
    return float(times[changed[0]]) if changed.size else None


def _mean(x: np.ndarray) -> float:
    """The mean as pandas' ``Series.mean`` gives it, bit for bit: NaN left out (summed as 0, not
    counted), NaN when nothing is left."""
    nan = np.isnan(x)
    missing = int(np.count_nonzero(nan))
    count = x.size - missing
    if count == 0:
        return math.nan
    return float((np.where(nan, 0.0, x) if missing else x).sum() / float(count))


def _max(x: np.ndarray) -> float:
    """The largest value, NaN left out (pandas' ``Series.max``); NaN when nothing is left."""
    nan = np.isnan(x)
    if nan.all():
        return math.nan
    return float((np.where(nan, -np.inf, x) if nan.any() else x).max())


def run_metrics(history: pd.DataFrame, metric_set: str | MetricSet = DEFAULT_METRIC_SET) -> dict:
    """Metrics of a run's time history (columns of :data:`pitchlab.flight.run.CHANNEL_COLUMNS`).

    The windows are the module docstring's: the step metrics of ``metric_set`` (a name of
    :data:`METRIC_SETS`) on the step window, from the step to the first fault onset or the next
    command change, whichever is first; the RMSE and the final error as every set measures them;
    then the set's whole-run metrics, if any. The windows' ends are given in the result (s).
    A run without a step gives only ``step_time_s`` (NaN). Computed on the columns' arrays; the
    means and maxima leave NaN out, as pandas' do.
    """
    return _in_set(_shared(history), metric_set_named(metric_set))


def _shared(history: pd.DataFrame) -> tuple[dict, tuple | None]:
    """What every metric set measures alike on ``history``: the windows (the result's first
    keys) and, after the set's step metrics, the RMSEs and final errors; with the step window's
    times and attitude, the target and initial attitude, and the whole run's times and attitude
    for the set's own metrics (None: no step)."""
    cmd = history["theta_cmd_deg"].to_numpy(dtype=float)
    theta = history["theta_deg"].to_numpy(dtype=float)
    times = history.index.to_numpy()
    result: dict = {"step_time_s": math.nan}
    if len(history) < 3:
        return result, None
    t_step = _first_change(times, cmd, float(theta[0]), tol=1e-6)
    if t_step is None:
        return result, None
    fault_temperature = history["fault_temperature"].to_numpy()
    fault_noise = history["fault_noise"].to_numpy()
    i_step = int(np.searchsorted(times, t_step))
    y0 = float(theta[max(i_step - 1, 0)])
    target = float(cmd[i_step])
    onsets = [t for t in (_first_change(times, fault_temperature, 0), _first_change(times, fault_noise, 0))
              if t is not None and t > t_step]
    later = np.flatnonzero(np.abs(cmd[i_step:] - target) > 1e-6)
    if later.size:  # a multi-step command: the next step ends the first one's window
        onsets.append(float(times[i_step + later[0]]))
    t_fault = min(onsets) if onsets else math.inf
    in_window = (times >= t_step) & (times < t_fault)
    whole = times >= t_step
    result.update({"step_time_s": t_step, "initial_theta_deg": y0, "target_theta_deg": target,
                   "step_window_end_s": float(min(t_fault, times[-1])), "end_time_s": float(times[-1])})
    error = theta - cmd
    common = {"rmse_deg": float(np.sqrt(_mean(error[whole] ** 2)))}
    # each fault phase: fault-free, temperature only, temperature and noise
    phases = {"fault_free": whole & (fault_temperature == 0) & (fault_noise == 0),
              "temperature": whole & (fault_temperature == 1) & (fault_noise == 0),
              "noise": whole & (fault_noise == 1)}
    for phase, mask in phases.items():
        common[f"rmse_{phase}_deg"] = float(np.sqrt(_mean(error[mask] ** 2))) if mask.any() else math.nan
    amplitude = abs(target - y0)
    common["rmse_noise_pct"] = 100.0 * common["rmse_noise_deg"] / amplitude if amplitude > 0 else math.nan
    tail_err = np.abs(error[int(len(history) * 0.9):])
    common["final_10pct_max_error_deg"] = _max(tail_err)
    common["final_10pct_mean_error_deg"] = _mean(tail_err)
    step = (times[in_window].astype(float), theta[in_window], target, y0)
    return result, (step, common, times.astype(float), theta)


def _in_set(shared: tuple[dict, tuple | None], ms: MetricSet) -> dict:
    """:func:`run_metrics`' result in ``ms`` from :func:`_shared`'s (each set's functions are
    given arrays of their own)."""
    head, rest = shared
    result = dict(head)
    if rest is None:
        return result
    (t, y, target, y0), common, times, theta = rest
    step = ms.step(t.copy(), y.copy(), target, y0)
    result.update({k: float(step[k]) for k in STEP_KEYS})
    result.update(common)
    if ms.whole_run is not None:
        extra = ms.whole_run(times.copy(), theta.copy())
        result.update({k: float(extra[k]) for k in ms.run_keys})
    return result


def run_metric_sets(history: pd.DataFrame) -> dict[str, dict]:
    """:func:`run_metrics` of ``history`` in every set of :data:`METRIC_SETS`, by name (registry
    order); what the sets measure alike is measured once."""
    shared = _shared(history)
    return {name: _in_set(shared, ms) for name, ms in METRIC_SETS.items()}
