"""Metrics against python-control's step_info and analytic second-order results."""

import math

import control
import numpy as np
import pytest

from pitchlab.flight.metrics import step_metrics


@pytest.mark.parametrize("zeta,wn", [(0.3, 4.0), (0.5, 10.0), (0.7, 2.0), (1.2, 3.0)])
def test_against_step_info(zeta, wn):
    sys = control.tf([wn * wn], [1.0, 2 * zeta * wn, wn * wn])
    t = np.linspace(0, 12.0 / (zeta * wn) if zeta < 1 else 20.0 / wn, 20001)
    t, y = control.step_response(sys, t)
    ours = step_metrics(t, 12.5 * y, 12.5, 0.0)
    ref = control.step_info(sys, T=t, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    dt = t[1] - t[0]
    assert ours["rise_time_s"] == pytest.approx(ref["RiseTime"], abs=2 * dt)
    assert ours["settling_time_s"] == pytest.approx(ref["SettlingTime"], abs=2 * dt)
    assert ours["overshoot_pct"] == pytest.approx(ref["Overshoot"], abs=1e-3)
    if zeta < 1:
        assert ours["peak_time_s"] == pytest.approx(ref["PeakTime"], abs=2 * dt)


@pytest.mark.parametrize("zeta", [0.2, 0.45, 0.69])
def test_against_second_order_formulas(zeta):
    wn = 5.0
    wd = wn * math.sqrt(1 - zeta * zeta)
    t = np.linspace(0, 10, 100001)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta * zeta)
    m = step_metrics(t + 2.0, 3.0 + 10.0 * y, 13.0, 3.0)  # offset start and level
    assert m["overshoot_pct"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), rel=1e-4)
    assert m["peak_time_s"] == pytest.approx(math.pi / wd, abs=1e-3)
    # slew rate: the largest derivative of the analytic response
    dy = 10.0 * wn / math.sqrt(1 - zeta ** 2) * np.exp(-zeta * wn * t) * np.sin(wd * t)
    assert m["slew_rate_dps"] == pytest.approx(np.max(np.abs(dy)), rel=1e-3)


def test_rmse_of_a_known_error():
    t = np.linspace(0, 1, 1001)
    y = 5.0 + 0.5 * np.sin(2 * np.pi * 5 * t)
    m = step_metrics(t, y, 5.0, 0.0)
    assert m["rmse_deg"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-3)


def test_unsettled_response_has_no_settling_time():
    t = np.linspace(0, 5, 501)
    y = 1 - np.exp(-0.1 * t)
    assert math.isnan(step_metrics(t, y, 1.0, 0.0)["settling_time_s"])


def test_a_second_step_ends_the_first_steps_window():
    """Two commanded steps, first-order responses (tau 0.2 s): the first step's metrics are
    those of its own window, as if the second never came (exact rise time tau ln 9)."""
    import pandas as pd

    from pitchlab.flight.metrics import run_metrics

    t = np.round(np.arange(0.0, 6.0, 0.001), 6)
    tau = 0.2
    cmd = np.where(t < 1.0, 0.0, np.where(t < 3.0, 5.0, 12.0))
    theta = np.where(t < 1.0, 0.0, 5.0 * (1 - np.exp(-(t - 1.0) / tau)))
    theta = np.where(t < 3.0, theta, theta + 7.0 * (1 - np.exp(-(t - 3.0) / tau)))
    h = pd.DataFrame({"theta_cmd_deg": cmd, "theta_deg": theta, "fault_temperature": 0, "fault_noise": 0},
                     index=pd.Index(t, name="time_s"))
    m = run_metrics(h)
    assert m["target_theta_deg"] == 5.0 and m["step_window_end_s"] == pytest.approx(3.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9.0), rel=1e-3)
    assert m["overshoot_pct"] == pytest.approx(0.0, abs=1e-9)


# --- MATLAB's definitions (statelevels, risetime, slewrate, overshoot, settlingtime) ----------

from scipy.optimize import brentq  # noqa: E402

from pitchlab.core.errors import PitchlabError  # noqa: E402
from pitchlab.flight.metrics import (METRIC_SETS, matlab_step_metrics, metric_keys, run_metric_sets,  # noqa: E402
                              run_metrics, state_levels)


def test_matlab_hand_computed_histogram_and_metrics():
    """20 samples, 100 bins over [0, 10] (width 0.1), worked out by hand:

    bins: 0 (0 x4, 0.05), 30 (3.05), 60 (6.05), 90 (9.05), 96 (9.65), 97 (9.75), 98 (9.85 x8),
    99 (9.95, and 10, the maximum, clamped into the last bin). Lowest and highest non-empty bins
    0 and 99, split at 0 + 99 // 2 = 49: lower mode bin 0 (5 samples), upper mode bin 98 (8), so
    low = 0.05, high = 9.85, difference 9.8; levels 10 % 1.03, 50 % 4.95, 90 % 8.87.
    90 % crossing between t = 6 (6.05) and 7 (9.05): 6 + 2.82 / 3 = 6.94; the last 10 % crossing
    before it between t = 4 (0.05) and 5 (3.05): 4 + 0.98 / 3; rise 7.84 / 3 s; slew
    0.8 * 9.8 / (7.84 / 3) = 3 (the ramp's slope). Aberration region [6.94, 6.94 + 3 rise =
    14.78]: samples 7..14, maximum 10 at t = 8: overshoot 100 * 0.15 / 9.8. 50 % crossing
    5 + 1.9 / 3; band 9.85 +- 0.196: the last sample outside is t = 9 (9.65, 0.2 off), entering
    at 9 + (0.2 - 0.196) / 0.2 = 9.02: settling 9.02 - (5 + 1.9 / 3)."""
    y = np.array([0, 0, 0, 0, 0.05, 3.05, 6.05, 9.05, 10, 9.65, 9.85, 9.85, 9.85, 9.95, 9.85, 9.85, 9.85,
                  9.75, 9.85, 9.85])
    t = np.arange(20.0)
    low, high = state_levels(y)
    assert (low, high) == (pytest.approx(0.05), pytest.approx(9.85))
    m = matlab_step_metrics(t, y)
    assert m["state_low_deg"] == pytest.approx(0.05) and m["state_high_deg"] == pytest.approx(9.85)
    assert m["rise_time_s"] == pytest.approx(7.84 / 3)
    assert m["slew_rate_dps"] == pytest.approx(3.0)
    assert m["overshoot_pct"] == pytest.approx(100 * 0.15 / 9.8)
    assert m["overshoot_time_s"] == pytest.approx(8.0)
    assert m["settling_time_s"] == pytest.approx(9.02 - (5 + 1.9 / 3))
    # a seek window of 3 s ends at 8.633 s, on t = 8 (10, inside the band): entered between
    # t = 7 (9.05, 0.8 off) and 8 (0.15 off) at 7 + (0.8 - 0.196) / 0.65
    short = matlab_step_metrics(t, y, seek_duration_s=3.0)
    assert short["settling_time_s"] == pytest.approx(7 + 0.604 / 0.65 - (5 + 1.9 / 3))
    # 3.5 s ends at 9.133 s: t = 9 (9.65) is outside the band at the end of the seek window
    assert math.isnan(matlab_step_metrics(t, y, seek_duration_s=3.5)["settling_time_s"])
    # a seek window past the end of the signal: not judged
    assert math.isnan(matlab_step_metrics(t, y, seek_duration_s=20.0)["settling_time_s"])
    # a seek window shorter than a sample after the 50 % crossing: nothing to judge by
    assert math.isnan(matlab_step_metrics(t, y, seek_duration_s=0.1)["settling_time_s"])


def test_matlab_first_order_step_with_a_dwell():
    """y = 1 - exp(-(t - 1)) after a 1 s dwell: bins of width M / 100 (M the maximum, 1 - e^-20),
    low = 0.005 M, high = 0.995 M (the dwell and the tail fill the end bins), so the 10/50/90 %
    levels are 0.104 M, 0.5 M, 0.896 M and each crossing is t - 1 = -ln(1 - level)."""
    t = np.linspace(0.0, 21.0, 21001)
    y = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0)))
    M = 1.0 - math.exp(-20.0)
    low, high = 0.005 * M, 0.995 * M
    diff = high - low
    l10, l50, l90 = low + 0.1 * diff, low + 0.5 * diff, low + 0.9 * diff
    rise = math.log((1 - l10) / (1 - l90))
    m = matlab_step_metrics(t, y)
    assert (m["state_low_deg"], m["state_high_deg"]) == (pytest.approx(low), pytest.approx(high))
    assert m["rise_time_s"] == pytest.approx(rise, abs=1e-6)
    assert m["slew_rate_dps"] == pytest.approx(0.8 * diff / rise, rel=1e-6)
    # the aberration region ends 3 rise times after the 90 % crossing, where y is still rising
    y_end = 1 - (1 - l90) * math.exp(-3 * rise)
    assert m["overshoot_pct"] == pytest.approx(100 * (y_end - high) / diff, abs=1e-4)
    assert 0 < m["overshoot_pct"] < 50 / 99
    # settling: from the 50 % crossing into the band high - 2 % of diff
    enter = -math.log(1 - (high - 0.02 * diff))
    assert m["settling_time_s"] == pytest.approx(enter - (-math.log(1 - l50)), abs=1e-6)


@pytest.mark.parametrize("zeta", [0.3, 0.45, 0.6, 0.7])
def test_matlab_underdamped_second_order_step_with_a_dwell(zeta):
    """y = 1 - exp(-zeta wn t)(cos wd t + zeta / sqrt(1 - zeta^2) sin wd t) after a 2 s dwell.
    The maximum is 1 + Mp, Mp = exp(-pi zeta / sqrt(1 - zeta^2)), so the bins are w = (1 + Mp) / 100
    wide; the long tail at 1 makes the upper mode bin j = floor(100 / (1 + Mp)), high = (j + 0.5) w,
    and the dwell's bin 0 gives low = 0.5 w. MATLAB's overshoot is then
    100 (100 w - (j + 0.5) w) / (j w) = 100 (99.5 - j) / j, within a bin (100 / j %) of 100 Mp."""
    wn = 1.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    mp = math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))

    def response(s):
        return 1 - math.exp(-zeta * wn * s) * (math.cos(wd * s) + zeta / math.sqrt(1 - zeta ** 2) * math.sin(wd * s))

    t = np.round(np.arange(0.0, 62.0, 0.001), 9)
    s = np.clip(t - 2.0, 0.0, None)
    y = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * s))
    w = (1 + mp) / 100
    j = math.floor(100 / (1 + mp))
    low, high = 0.5 * w, (j + 0.5) * w
    diff = high - low
    m = matlab_step_metrics(t, y)
    assert (m["state_low_deg"], m["state_high_deg"]) == (pytest.approx(low, rel=1e-6), pytest.approx(high, rel=1e-6))
    expected_os = 100 * (99.5 - j) / j
    assert m["overshoot_pct"] == pytest.approx(expected_os, abs=1e-3)
    assert abs(m["overshoot_pct"] - 100 * mp) < 100 / j
    assert m["overshoot_time_s"] == pytest.approx(2.0 + math.pi / wd, abs=2e-3)
    # crossings of the analytic response (before the peak at pi / wd)
    tp = math.pi / wd
    t10 = brentq(lambda x: response(x) - (low + 0.1 * diff), 0.0, tp)
    t50 = brentq(lambda x: response(x) - (low + 0.5 * diff), 0.0, tp)
    t90 = brentq(lambda x: response(x) - (low + 0.9 * diff), 0.0, tp)
    assert m["rise_time_s"] == pytest.approx(t90 - t10, abs=1e-5)
    assert m["slew_rate_dps"] == pytest.approx(0.8 * diff / (t90 - t10), rel=1e-5)
    # the extrema are at k tp, 1 - (-Mp)^k: the last one outside the band high +- 2 % of diff
    # is left between it and the next one, through the band's edge on its side
    band = 0.02 * diff
    k = max(i for i in range(1, 40) if abs(1 - (-mp) ** i - high) > band)
    edge = high + band if 1 - (-mp) ** k > high else high - band
    exit_ = brentq(lambda x: response(x) - edge, k * tp, (k + 1) * tp)
    assert m["settling_time_s"] == pytest.approx(exit_ - t50, abs=1e-5)


def test_matlab_monotone_step_reads_the_half_bin_floor():
    """A ramp that reaches its final value and holds it: the maximum (bin 99's top) is in the
    aberration region and the high level is bin 99's centre, so the overshoot is half a bin over
    the 99 bins between the levels: 0.5 / 99 * 100 = 0.505 %."""
    t = np.round(np.arange(0.0, 10.0, 0.001), 9)
    y = 12.5 * np.clip(t - 1.0, 0.0, 1.0)
    m = matlab_step_metrics(t, y)
    assert m["overshoot_pct"] == pytest.approx(0.5 / 99 * 100, rel=1e-9)
    assert (m["state_low_deg"], m["state_high_deg"]) == (pytest.approx(0.0625), pytest.approx(12.4375))
    # the ramp's slope, whatever the levels
    assert m["slew_rate_dps"] == pytest.approx(12.5, rel=1e-9)


def test_matlab_overshoot_of_a_creeping_response_is_negative():
    """A fast rise to 0.9, then a creep to 1.0 over 50 s and a hold: the levels are 0.005 and
    0.995 (the dwell's and the hold's bins), and 3 rise times after the 90 % crossing the
    response is still far below the high level."""
    tau = 0.1

    def response(s):
        return 0.9 * (1 - math.exp(-s / tau)) + 0.1 * min(s / 50.0, 1.0)

    t = np.round(np.arange(0.0, 151.0, 0.001), 9)
    s = np.clip(t - 1.0, 0.0, None)
    y = 0.9 * (1 - np.exp(-s / tau)) + 0.1 * np.minimum(s / 50.0, 1.0)
    top = float(np.max(y))
    low, high = 0.005 * top, 0.995 * top
    diff = high - low
    t10 = brentq(lambda x: response(x) - (low + 0.1 * diff), 0.0, 50.0)
    t90 = brentq(lambda x: response(x) - (low + 0.9 * diff), 0.0, 50.0)
    rise = t90 - t10
    m = matlab_step_metrics(t, y)
    assert m["rise_time_s"] == pytest.approx(rise, abs=1e-5)
    assert m["overshoot_pct"] == pytest.approx(100 * (response(t90 + 3 * rise) - high) / diff, abs=1e-3)
    assert m["overshoot_pct"] < -5.0


def test_matlab_settling_is_nan_outside_the_band_at_the_end():
    """An oscillation that has not died out by the end of the signal (or of the seek window)."""
    t = np.round(np.arange(0.0, 10.0, 0.001), 9)
    s = np.clip(t - 1.0, 0.0, None)
    y = 1 - np.exp(-0.05 * s) * np.cos(3.0 * s)
    m = matlab_step_metrics(t, y)
    assert math.isfinite(m["rise_time_s"]) and math.isnan(m["settling_time_s"])


def test_matlab_falling_step_is_measured_on_the_mirror():
    t = np.linspace(0.0, 21.0, 21001)
    up = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0)))
    rising, falling = matlab_step_metrics(t, 5.0 + 2.0 * up), matlab_step_metrics(t, 5.0 - 2.0 * up)
    for key in ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps"):
        assert falling[key] == pytest.approx(rising[key], rel=1e-9)
    assert falling["state_low_deg"] == pytest.approx(10.0 - rising["state_high_deg"])


def _history(t, theta, cmd, temperature_on=None, noise_on=None):
    import pandas as pd

    temp = np.zeros_like(t) if temperature_on is None else (t >= temperature_on).astype(float)
    noise = np.zeros_like(t) if noise_on is None else (t >= noise_on).astype(float)
    return pd.DataFrame({"theta_cmd_deg": cmd, "theta_deg": theta, "fault_temperature": temp, "fault_noise": noise},
                        index=pd.Index(t, name="time_s"))


def test_run_metric_sets_windows_and_keys():
    """A 2 deg trim, a step to 14.5 deg at 1 s (tau 0.2 s), the temperature fault at 4 s, a
    0.05 deg-amplitude ripple once the noise is on at 6 s: MATLAB's step metrics on the step
    window (1 s to 4 s), its scope metrics on the whole run, the RMSE alike in both sets."""
    t = np.round(np.arange(0.0, 10.0, 0.001), 6)
    tau, y0, r = 0.2, 2.0, 14.5
    cmd = np.where(t < 1.0, y0, r)
    theta = np.where(t < 1.0, y0, y0 + (r - y0) * (1 - np.exp(-(t - 1.0) / tau)))
    theta = theta + np.where(t >= 6.0, 0.05 * np.sin(2 * np.pi * 7 * t), 0.0)
    h = _history(t, theta, cmd, temperature_on=4.0, noise_on=6.0)
    sets = run_metric_sets(h)
    assert list(sets) == list(METRIC_SETS) == ["python-control", "matlab"]
    pc, ml = sets["python-control"], sets["matlab"]
    assert pc == run_metrics(h) and ml == run_metrics(h, "matlab")
    assert tuple(pc) == metric_keys("python-control") and tuple(ml) == metric_keys("matlab")
    assert ml["step_window_end_s"] == pytest.approx(4.0)
    for key in ("rmse_deg", "rmse_fault_free_deg", "rmse_temperature_deg", "rmse_noise_deg", "rmse_noise_pct",
                "final_10pct_max_error_deg", "final_10pct_mean_error_deg"):
        assert pc[key] == ml[key]
    noise = (t >= 6.0)
    rmse_noise = math.sqrt(np.mean((theta[noise] - cmd[noise]) ** 2))
    assert pc["rmse_noise_deg"] == pytest.approx(rmse_noise)
    assert pc["rmse_noise_pct"] == pytest.approx(100 * rmse_noise / 12.5)
    # python-control: rise tau ln 9 of the command's step
    assert pc["rise_time_s"] == pytest.approx(tau * math.log(9.0), rel=1e-3)
    # MATLAB: the step window alone, as matlab_step_metrics sees it, seek to the window's end
    window = (t >= 1.0) & (t < 4.0)
    alone = matlab_step_metrics(t[window], theta[window])
    for key in ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps"):
        assert ml[key] == alone[key]
    assert ml["peak_time_s"] == pytest.approx(alone["overshoot_time_s"] - 1.0)
    # the scope: every sample of the run
    scope = matlab_step_metrics(t, theta)
    for key in ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps"):
        assert ml[f"scope_{key}"] == scope[key]
    assert (ml["state_low_deg"], ml["state_high_deg"]) == (scope["state_low_deg"], scope["state_high_deg"])
    assert ml["slew_rate_dps"] == pytest.approx(0.8 * (alone["state_high_deg"] - alone["state_low_deg"])
                                                / ml["rise_time_s"])
    assert not any(k.startswith(("scope_", "state_")) for k in pc)
    with pytest.raises(PitchlabError, match="allowed: python-control, matlab"):
        run_metrics(h, "simulink")
