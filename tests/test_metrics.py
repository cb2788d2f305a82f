"""Metrics against python-control's step_info and analytic second-order results."""

import math

import control
import numpy as np
import pytest

from pitchlab.metrics import step_metrics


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

    from pitchlab.metrics import run_metrics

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
