"""Full simulation: exact stepping against an independent integrator and a plain loop."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from pitchlab.gyro.mems.design import DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN
from pitchlab.gyro.mems.device import Device, PhysicalParams
from pitchlab.gyro.mems.faults import Faults
from pitchlab.gyro.mems.fullsim import (MechanicalStepper, fine_step, matrix_powers, simulate, steady_state, step_input,
                                   system_matrix)
from pitchlab.core.units import DEG


def _device(design):
    return Device(PhysicalParams("t", design, faults=Faults(quadrature_dps=0.05)))


def test_matrix_powers_by_doubling():
    rng = np.random.default_rng(1)
    phi = rng.standard_normal((5, 5)) * 0.3
    P = matrix_powers(phi, 37)
    ref = np.eye(5)
    for j in range(38):
        assert np.allclose(P[j], ref, rtol=1e-12, atol=1e-14)
        ref = ref @ phi


@pytest.mark.parametrize("design", [DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN], ids=lambda d: d.topology)
def test_stepping_matches_solve_ivp_through_a_rate_step(design):
    dev = _device(design)
    model = dev.reference.model
    dt = fine_step(dev)
    rate = 20.0 * DEG
    n0, n1 = 400, 1600  # 10 and 40 drive periods
    x0 = steady_state(model, 0.0)
    rows = list(range(2 * model.n))
    rec, _ = MechanicalStepper(model, dt, block=256).run(x0, [n0, n1], [0.0, rate], rows)
    A0, A1 = system_matrix(model, 0.0), system_matrix(model, rate)
    t0, t1 = n0 * dt, (n0 + n1) * dt
    s0 = solve_ivp(lambda t, x: A0 @ x, (0, t0), x0, method="DOP853", rtol=1e-12, atol=1e-22)
    s1 = solve_ivp(lambda t, x: A1 @ x, (t0, t1), s0.y[:, -1], method="DOP853", rtol=1e-12, atol=1e-22,
                   t_eval=np.arange(n0, n0 + n1 + 1) * dt)
    ref = s1.y[rows].T
    got = rec[n0:]
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(got - ref) / scale) < 1e-7


def test_block_stepping_equals_plain_loop():
    dev = _device(DEFAULT_DESIGN)
    model = dev.reference.model
    dt = fine_step(dev)
    x = steady_state(model, 0.1)
    phi = expm(system_matrix(model, 0.3) * dt)
    rec, _ = MechanicalStepper(model, dt, block=64).run(x, [1000], [0.3], [1, 2])
    for k in range(1000):
        x = phi @ x
    assert np.allclose(rec[-1], x[[1, 2]], rtol=1e-10, atol=0)


def test_steady_state_is_periodic():
    dev = _device(DEFAULT_DESIGN)
    model = dev.reference.model
    dt = fine_step(dev, 40)
    x0 = steady_state(model, 0.5)
    rec, x_end = MechanicalStepper(model, dt).run(x0, [40 * 25], [0.5], [0])
    assert np.allclose(x_end, x0, rtol=0, atol=1e-9 * np.max(np.abs(x0)))


def test_demodulated_output_settles_on_the_rate():
    dev = _device(DEFAULT_DESIGN)
    res = simulate(dev, 0.2, *step_input(0.02, 12.5 * DEG))
    tail = res.time_s > 0.15
    # the output is normalised by the T0 calibration: exactly the rate, but for the 2 wd ripple
    assert np.mean(res.filtered_rad_s[tail]) == pytest.approx(12.5 * DEG, rel=2e-4)
    assert res.dt_s == pytest.approx(2 * math.pi / dev.reference.wd / 40)
    with pytest.raises(ValueError):
        fine_step(dev, 20)
