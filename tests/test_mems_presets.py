"""The physical presets keep the behavioural presets' targets, checked on the models."""

import numpy as np
import pytest

from pitchlab.gyro.mems import allan
from pitchlab.gyro.mems.device import Device
from pitchlab.gyro.mems.fullsim import simulate, step_input
from pitchlab.gyro.mems.presets import (PRESET_NAMES, THESIS_TEMPERATURE_K, make_physical_gyro, physical_params)
from pitchlab.flight.metrics import step_metrics
from pitchlab.core.units import DEG, DEG_PER_HOUR, RAD_TO_DEG


def _settled_full(dev, rate, T):
    res = simulate(dev, 0.2, *step_input(0.01, rate), temperature_K=T)
    tail = res.time_s > 0.15
    return float(np.mean(res.filtered_rad_s[tail])), res


def test_all_presets_exist_and_unknown_is_refused():
    for name in PRESET_NAMES:
        g = make_physical_gyro(name, seed=3)
        assert g.params.name == name and g.params.reference_temperature_K == 300.0
    with pytest.raises(KeyError, match="known: thesis, datasheet, ideal"):
        make_physical_gyro("nosuch")


def test_thesis_temperature_raises_the_response_by_0p05_percent():
    """Chapter 3: +0.05 % at the 3084 m ISA temperature; measured on the full simulation."""
    dev = Device(physical_params("thesis"))
    for rate_dps in (12.5, 33.0):
        rate = rate_dps * DEG
        hot, _ = _settled_full(dev, rate, None)
        cold, _ = _settled_full(dev, rate, THESIS_TEMPERATURE_K)
        cold -= dev.at(THESIS_TEMPERATURE_K).bias_rad_s
        assert 100 * (cold / hot - 1) == pytest.approx(0.05, abs=0.005)
    assert THESIS_TEMPERATURE_K == pytest.approx(268.1, abs=0.01)


def test_thesis_step_overshoot_inside_chapter_3_range():
    dev = Device(physical_params("thesis"))
    for rate_dps in (12.5, 33.0):
        _, res = _settled_full(dev, rate_dps * DEG, None)
        k = res.time_s >= 0.01
        m = step_metrics(res.time_s[k] - 0.01, res.output_rad_s[k] * RAD_TO_DEG, rate_dps, y0=0.0)
        assert 4.53 <= m["overshoot_pct"] <= 5.85
        assert m["settling_time_s"] < 0.05


def test_thesis_noise_keeps_95_percent_within_5_percent():
    fractions = []
    for rate_dps in (12.5, 33.0):
        g = make_physical_gyro("thesis", seed=11)
        rate = rate_dps * DEG
        g.reset(rate)
        g.set_noise(True)
        y = np.array([g.step(1e-3, rate) for _ in range(40000)])
        fractions.append(np.mean(np.abs(y / rate - 1) <= 0.05))
    assert all(0.92 <= f <= 0.975 for f in fractions), fractions
    assert np.mean(fractions) == pytest.approx(0.95, abs=0.015)


def test_datasheet_bias_and_temperature_sensitivity():
    p = physical_params("datasheet")
    g = make_physical_gyro("datasheet")
    for _ in range(2000):
        g.step(1e-3, 0.0)
    # Table 2.1's 56.18 deg/h, from quadrature through the demodulator phase error
    assert g.filtered_rate / DEG_PER_HOUR == pytest.approx(56.18, rel=1e-6)
    assert p.readout.resolution_dps == 0.008 and p.readout.range_dps == 500.0
    # the output stage quantises to 0.008 deg/s and clips at 500 deg/s
    g.reset(600 * DEG)
    assert g.step(1e-3, 600 * DEG) == pytest.approx(500 * DEG)
    q = 0.008 * DEG
    out = g.step(1e-3, 12.345 * DEG)
    assert abs(out / q - round(out / q)) < 1e-6
    # 1086.01 ppm/K, measured on the full simulation at T0 -+ 2 K (bias removed)
    dev = Device(p)
    lo, _ = _settled_full(dev, 12.5 * DEG, 298.0)
    hi, _ = _settled_full(dev, 12.5 * DEG, 302.0)
    lo -= dev.at(298.0).bias_rad_s
    hi -= dev.at(302.0).bias_rad_s
    assert 1e6 * (hi / lo - 1) / 4.0 == pytest.approx(1086.01, rel=0.01)


def test_datasheet_angle_random_walk_from_allan():
    g = make_physical_gyro("datasheet", seed=5)
    g.set_noise(True)
    y = np.array([g.step(1e-3, 0.0) for _ in range(100000)])
    tau, sig = allan.overlapping_allan_deviation(y, 1e-3)
    arw = allan.angle_random_walk(tau, sig, tau_range=(0.05, 1.0)) / DEG_PER_HOUR
    assert arw == pytest.approx(13.72, rel=0.10)


def test_ideal_has_no_faults():
    g = make_physical_gyro("ideal")
    g.set_temperature(THESIS_TEMPERATURE_K)
    g.set_noise(True)
    y = [g.step(1e-3, 0.3) for _ in range(1000)]
    assert y[-1] == pytest.approx(0.3, rel=1e-12)
    g.reset()
    assert g.step(1e-3, 0.0) == 0.0
