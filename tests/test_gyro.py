"""The behavioural gyro against the thesis's and the data sheet's figures."""

import math

import numpy as np
import pytest

from pitchlab.gyro.model import DATASHEET, IDEAL, THESIS, MemsGyro, temperature_effect
from pitchlab.core.isa import isa_temperature_K
from pitchlab.core.units import DEG, DEG_PER_HOUR

DT = 0.001


def _settled_output(gyro, rate, seconds=0.5):
    for _ in range(int(seconds / DT)):
        y = gyro.step(DT, rate)
    return y


def test_ideal_gyro_passes_a_constant_rate():
    g = MemsGyro(IDEAL)
    assert _settled_output(g, 12.5 * DEG) == pytest.approx(12.5 * DEG, rel=1e-9)


def test_readout_step_overshoot_is_second_order():
    """The read-out low-pass overshoots exp(-pi zeta / sqrt(1 - zeta^2)): 5.0 % at zeta 0.69,
    inside Chapter 3's 4.53-5.85 %."""
    g = MemsGyro(IDEAL)
    y = np.array([g.step(1e-5, 12.5 * DEG) for _ in range(4000)])
    z = IDEAL.damping
    expected = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert y.max() / (12.5 * DEG) - 1.0 == pytest.approx(expected, rel=0.01)
    assert 0.0453 <= expected <= 0.0585


def test_saturation_and_resolution():
    g = MemsGyro(DATASHEET, seed=1)
    assert _settled_output(g, 800 * DEG) == pytest.approx(500 * DEG)
    y = _settled_output(g, 3.3 * DEG)
    quantum = 0.008 * DEG
    assert y / quantum == pytest.approx(round(y / quantum), abs=1e-9)


def test_thesis_temperature_raises_the_response_by_0p05_percent():
    t_3084 = isa_temperature_K(3084.0)
    sf, _ = temperature_effect(THESIS, t_3084)
    assert sf == pytest.approx(1.0005, abs=1e-6)
    g = MemsGyro(THESIS, seed=1)
    cold = MemsGyro(THESIS, seed=1)
    cold.set_temperature(t_3084)
    for rate in (12.5, 33.0):
        ratio = _settled_output(cold, rate * DEG) / _settled_output(g, rate * DEG)
        assert 1.0004 < ratio < 1.0008


def test_datasheet_scale_factor_sensitivity_is_table_2_1():
    """1086 ppm/degC at T0, from kE through the resonance (central difference)."""
    h = 0.01
    up, _ = temperature_effect(DATASHEET, 300.0 + h)
    down, _ = temperature_effect(DATASHEET, 300.0 - h)
    assert (up - down) / (2 * h) == pytest.approx(1086e-6, rel=1e-3)


def test_temperature_is_the_resonance_shift():
    """No kE, no temperature effect; the effect reverses sign across the resonance."""
    from dataclasses import replace

    assert temperature_effect(replace(THESIS, kE_per_K=0.0), 250.0) == (1.0, 0.0)
    below, _ = temperature_effect(replace(THESIS, drive_to_sense_ratio=0.95), 268.1)
    above, _ = temperature_effect(replace(THESIS, drive_to_sense_ratio=1.05), 268.1)
    assert below < 1.0 < above


@pytest.mark.parametrize("rate_dps", [12.5, 33.0])
def test_thesis_noise_is_five_percent(rate_dps):
    """95 % of samples within +-5 % of the rate, as Chapter 3 reports for noise."""
    g = MemsGyro(THESIS, seed=4)
    _settled_output(g, rate_dps * DEG)
    g.set_noise(True)
    y = np.array([g.step(DT, rate_dps * DEG) for _ in range(40000)])
    relative = np.abs(y / (rate_dps * DEG) - 1.0)
    assert 0.045 < np.quantile(relative, 0.95) < 0.055


def test_datasheet_bias():
    g = MemsGyro(DATASHEET, seed=9)
    bias = _settled_output(g, 0.0) / DEG_PER_HOUR
    # constant bias plus one turn-on draw of 65.59 deg/h standard deviation
    assert abs(bias - 56.18) < 4 * 65.59
    g2 = MemsGyro(DATASHEET, seed=9)
    assert _settled_output(g2, 0.0) == _settled_output(MemsGyro(DATASHEET, seed=9), 0.0)


def test_noise_only_while_switched_on_and_seeded():
    g = MemsGyro(THESIS, seed=3)
    quiet = [g.step(DT, 0.1) for _ in range(2000)]
    assert np.ptp(quiet[1000:]) < 1e-12
    g.set_noise(True)
    noisy = np.array([g.step(DT, 0.1) for _ in range(2000)])
    assert noisy.std() > 1e-4
    again = MemsGyro(THESIS, seed=3)
    [again.step(DT, 0.1) for _ in range(2000)]
    again.set_noise(True)
    assert np.array_equal(noisy, [again.step(DT, 0.1) for _ in range(2000)])


def test_one_gyro_preset_registry_serves_the_channel_and_the_mems_tools():
    from pitchlab.gyro.model import BEHAVIOURAL
    from pitchlab.gyro.presets import make_gyro
    from pitchlab.gyro.presets import GYRO_PRESETS, gyro_preset
    from pitchlab.gyro.mems.presets import PRESET_NAMES, make_physical_gyro, physical_params
    from pitchlab.flight.settings import RunSettings

    assert tuple(GYRO_PRESETS) == PRESET_NAMES == tuple(BEHAVIOURAL)
    for name, preset in GYRO_PRESETS.items():
        assert preset.physical() is physical_params(name)
        assert preset.behavioural() is BEHAVIOURAL[name]
        a, b = make_gyro(name, seed=3), make_physical_gyro(name, seed=3)
        assert [a.step(1e-3, 0.2) for _ in range(50)] == [b.step(1e-3, 0.2) for _ in range(50)]
        assert RunSettings().with_text_values({"gyro_preset": name}, "test").gyro_preset == name
    with pytest.raises(KeyError, match="known: thesis, datasheet, ideal"):
        gyro_preset("shiny")
