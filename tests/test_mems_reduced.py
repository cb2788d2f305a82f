"""The in-loop reduced model: against the full simulation, the phasor solve, and its interface."""

import math

import numpy as np
import pytest

from pitchlab.blocks.lti import zoh
from pitchlab.gyro.mems.device import Device
from pitchlab.gyro.mems.fullsim import simulate, step_input
from pitchlab.gyro.mems.lumped import phasor_response
from pitchlab.gyro.mems.presets import THESIS_TEMPERATURE_K, make_physical_gyro, physical_params
from pitchlab.gyro.mems.reduced import ReducedGyro, _discrete_one_mode, envelope_closed_form
from pitchlab.core.units import DEG


@pytest.fixture(scope="module")
def thesis():
    return physical_params("thesis")


@pytest.mark.parametrize("T", [300.0, THESIS_TEMPERATURE_K, 330.0])
def test_closed_form_envelope_equals_modal_decomposition(thesis, T):
    dev = Device(thesis)
    env = dev.at(T).envelope()
    lam, beta, gamma, d_c, d_q = envelope_closed_form(dev, T)
    assert lam == pytest.approx(complex(env["lam"][0]), rel=1e-12)
    assert beta == pytest.approx(complex(env["beta"][0]), rel=1e-12)
    assert gamma == pytest.approx(complex(env["gamma"][0]), rel=1e-12)
    assert (d_c, d_q) == pytest.approx((env["d_c"], env["d_q"]), rel=1e-10)


def test_closed_form_discretisation_equals_van_loan(thesis):
    g = ReducedGyro(thesis)
    dev = g.device
    lam, beta, gamma, d_c, d_q = envelope_closed_form(dev, 280.0)
    dt = 1 / 120
    g._set_dt(dt)
    coef = np.array(_discrete_one_mode(lam, beta, gamma, d_c, d_q, g._lpf, dt)).reshape(4, 6)
    A, B = g._continuous([lam], [beta], [gamma], d_c, d_q)
    phi, gam = zoh(A, B, dt)
    ref = np.hstack([phi, gam])
    assert np.allclose(coef, ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("T", [300.0, THESIS_TEMPERATURE_K])
def test_steady_state_equals_three_dof_phasor(thesis, T):
    """The settled reduced output is the in-phase part of the full 3-DoF phasor solve."""
    dev = Device(thesis)
    op = dev.at(T)
    rate = 25.0 * DEG
    Z = phasor_response(op.model, op.wd, rate)[0][op.model.detect_index]
    expected = (dev.calibration.kappa_per_m * Z).real
    g = ReducedGyro(thesis)
    g.set_temperature(T)
    for _ in range(300):
        g.step(1e-3, rate)
    assert g.filtered_rate == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("rate_dps", [12.5, 33.0])
@pytest.mark.parametrize("T", [None, THESIS_TEMPERATURE_K])
def test_reduced_matches_full_simulation_within_half_a_percent(thesis, rate_dps, T):
    """Issue 3 'done when': within 0.5 % of the input rate on the steps, with and without the
    3084 m temperature, at every phase of the drive at which the step can fall; and on
    average over the phase (what a frame-rate model can know) within 0.05 %."""
    dev = Device(thesis)
    rate = rate_dps * DEG
    frame = 1.0 / 120.0
    k_step, n = 3, 18
    g = ReducedGyro(thesis, device=dev)
    if T is not None:
        g.set_temperature(T)
    red = np.array([g.output] + [g.step(frame, rate if k >= k_step else 0.0) for k in range(n)])
    t = np.arange(n + 1) * frame
    period = 2 * math.pi / dev.reference.wd
    fulls = []
    for j in range(4):
        shift = j * period / 4
        res = simulate(dev, n * frame + shift, *step_input(k_step * frame + shift, rate), temperature_K=T)
        fulls.append(np.interp(t + shift, res.time_s, res.output_rad_s))
        assert np.max(np.abs(red - fulls[-1])) / rate < 0.005
    assert np.max(np.abs(red - np.mean(fulls, axis=0))) / rate < 0.0005


def test_interface_and_reproducibility(thesis):
    g = make_physical_gyro("thesis", seed=7)
    assert g.params.reference_temperature_K == 300.0
    assert g.temperature_K == 300.0
    g.reset(0.2)
    assert g.output == pytest.approx(0.2, rel=1e-12)

    def run(gyro):
        gyro.reset(0.0)
        gyro.set_noise(True, 1.0)
        out = [gyro.step(1 / 120, 0.2) for _ in range(200)]
        gyro.set_temperature(268.1)
        out += [gyro.step(1 / 120, 0.2) for _ in range(200)]
        return out

    a, b = run(g), run(make_physical_gyro("thesis", seed=7))
    assert a == b
    assert run(g) == a                      # reset restarts every draw
    assert run(make_physical_gyro("thesis", seed=8)) != a
    g.set_noise(False)
    assert g.output == a[-1]


def test_noise_scale_and_switching(thesis):
    g = make_physical_gyro("thesis")
    quiet = [g.step(1e-3, 0.2) for _ in range(500)]
    assert np.ptp(quiet[100:]) < 1e-9
    runs = {}
    for scale in (1.0, 2.0):
        g.reset(0.2)
        g.set_noise(True, scale)
        runs[scale] = np.array([g.step(1e-3, 0.2) for _ in range(4000)])
    # the same draws at twice the amplitude: the deviations from the rate scale by 2 exactly
    assert np.allclose(runs[2.0] - 0.2, 2.0 * (runs[1.0] - 0.2), rtol=1e-9, atol=1e-15)
    g.reset(0.2)
    assert g.step(1e-3, 0.2) == pytest.approx(0.2, rel=1e-12)   # reset switches the noise off


def test_temperature_resolution(thesis):
    g = make_physical_gyro("thesis")
    g.step(1e-3, 0.0)
    coef = g._coef
    half = 0.5 * g.TEMPERATURE_RESOLUTION_K
    g.set_temperature(300.0 + half)
    assert g._coef is coef and g.temperature_K == 300.0
    g.set_temperature(300.0 + 2 * half)
    assert g._coef is not coef and g.temperature_K == 300.0 + 2 * half


def test_general_path_equals_fast_path(thesis):
    fast = ReducedGyro(thesis)
    slow = ReducedGyro(thesis)
    slow._one_mode = False
    slow.reset()
    for gyro in (fast, slow):
        gyro.set_noise(True)
    a = [fast.step(1e-3, 0.3 if k > 10 else 0.0) for k in range(300)]
    b = [slow.step(1e-3, 0.3 if k > 10 else 0.0) for k in range(300)]
    assert np.allclose(a, b, rtol=1e-9, atol=1e-12)
