"""Metrics of the pitch response, after python-control's ``step_info``.

For a step of the command from the initial (trim) attitude y0 to the target r at t_step,
with A = r - y0 and the normalised response yn = (y - y0) / A:

- ``rise_time_s``: from the first time yn reaches 0.1 to the first time it reaches 0.9;
- ``overshoot_pct``: 100 max(yn - 1, 0);
- ``peak_time_s``: time of the largest yn, from the step;
- ``settling_time_s``: from the step to the last exit of the band |yn - 1| <= 0.02 (NaN if
  the response has not settled by the end of the window);
- ``slew_rate_dps``: the largest |dy/dt|, deg/s (y in deg);
- ``rmse_deg``: root mean square of y - command, deg.

Crossing times are interpolated linearly between samples. :func:`run_metrics` says which
window each metric uses: the step metrics are taken from the step to the first fault onset
(the faults are what the thesis asks the controllers to suppress, and ``+-5 %`` of noise would
otherwise keep any response out of a 2 % band), the RMSE from the step to the end, and
again in each fault phase.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd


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


def _first_change(series: pd.Series, base: float, tol: float = 1e-9) -> float | None:
    """Time of the first sample of ``series`` that differs from ``base``."""
    changed = np.nonzero(np.abs(series.to_numpy(dtype=float) - base) > tol)[0]
    return float(series.index[changed[0]]) if changed.size else None


def run_metrics(history: pd.DataFrame) -> dict:
    """Metrics of a run's time history (columns of :data:`pitchlab.run.CHANNEL_COLUMNS`).

    The step is the first time ``theta_cmd_deg`` leaves the initial attitude (the command
    at engagement, the trim attitude); y0 is the attitude just before it, the target the
    command then. The step metrics cover the step's window: from the step to the first fault
    onset or the next command change, whichever is first. Windows are given in the result (s).
    """
    cmd = history["theta_cmd_deg"]
    theta = history["theta_deg"]
    times = history.index.to_numpy()
    result: dict = {"step_time_s": math.nan}
    if len(history) < 3:
        return result
    t_step = _first_change(cmd, float(theta.iloc[0]), tol=1e-6)
    if t_step is None:
        return result
    i_step = int(np.searchsorted(times, t_step))
    y0 = float(theta.iloc[max(i_step - 1, 0)])
    target = float(cmd.iloc[i_step])
    onsets = [t for t in (_first_change(history["fault_temperature"], 0), _first_change(history["fault_noise"], 0))
              if t is not None and t > t_step]
    later = np.flatnonzero(np.abs(cmd.to_numpy()[i_step:] - target) > 1e-6)
    if later.size:  # a multi-step command: the next step ends the first one's window
        onsets.append(float(times[i_step + later[0]]))
    t_fault = min(onsets) if onsets else math.inf
    step_window = history[(history.index >= t_step) & (history.index < t_fault)]
    metrics = step_metrics(step_window.index.to_numpy(), step_window["theta_deg"].to_numpy(), target, y0)
    whole = history[history.index >= t_step]
    metrics["rmse_deg"] = float(np.sqrt(np.mean((whole["theta_deg"] - whole["theta_cmd_deg"]) ** 2)))
    result.update({"step_time_s": t_step, "initial_theta_deg": y0, "target_theta_deg": target,
                   "step_window_end_s": float(min(t_fault, times[-1])), "end_time_s": float(times[-1])})
    result.update(metrics)
    # each fault phase: fault-free, temperature only, temperature and noise
    phases = {"fault_free": (whole["fault_temperature"] == 0) & (whole["fault_noise"] == 0),
              "temperature": (whole["fault_temperature"] == 1) & (whole["fault_noise"] == 0),
              "noise": whole["fault_noise"] == 1}
    for phase, mask in phases.items():
        part = whole[mask]
        err = part["theta_deg"] - part["theta_cmd_deg"]
        result[f"rmse_{phase}_deg"] = float(np.sqrt(np.mean(err ** 2))) if len(part) else math.nan
    tail = history.iloc[int(len(history) * 0.9):]
    tail_err = (tail["theta_deg"] - tail["theta_cmd_deg"]).abs()
    result["final_10pct_max_error_deg"] = float(tail_err.max())
    result["final_10pct_mean_error_deg"] = float(tail_err.mean())
    return result
