"""The DC servo's exact discretisation against scipy's continuous simulation, and its limits."""

import math

import numpy as np
import pytest
from scipy import signal

from pitchlab.blocks.lti import zoh
from pitchlab.blocks.servo import DCServo, ServoParams, state_space
from pitchlab.core.units import DEG


def _simulate(servo, dt, voltages):
    return np.array([servo.step(dt, v) for v in voltages])


@pytest.mark.parametrize("load", [0.0, 11.42, 300.0])
def test_zoh_matches_lsim_of_continuous_model(load):
    params = ServoParams()
    dt = 1.0 / 120.0
    n = 240
    rng = np.random.default_rng(3)
    voltages = np.repeat(rng.uniform(-5, 5, n // 12), 12)  # piecewise constant
    servo = DCServo(params, load)
    ours = _simulate(servo, dt, voltages)
    a, b, c = state_space(params, load)
    # lsim with a zero-order hold of the input, on a fine grid: the continuous reference
    fine = 50
    t_fine = np.arange(n * fine + 1) * dt / fine
    u_fine = np.append(np.repeat(voltages, fine), voltages[-1])
    _, y, _ = signal.lsim((a, b, c, np.zeros((1, 1))), u_fine, t_fine, interp=False)
    reference = y[fine::fine][:n]
    scale = np.max(np.abs(reference))
    assert np.max(np.abs(ours - reference)) < 1e-3 * scale


def test_zoh_is_exact_at_frame_times():
    """lsim's own ZOH discretisation on the frame grid gives the same samples to 1e-9."""
    params = ServoParams()
    dt = 0.01
    voltages = np.concatenate([np.full(50, 3.0), np.full(50, -2.0)])
    ours = _simulate(DCServo(params, 20.0), dt, voltages)
    a, b, c = state_space(params, 20.0)
    t = np.arange(len(voltages) + 1) * dt
    _, y, _ = signal.lsim((a, b, c, np.zeros((1, 1))), np.append(voltages, 0.0), t, interp=False)
    np.testing.assert_allclose(ours, y[1:], rtol=1e-9, atol=1e-12)


def test_static_gain_against_torque_balance():
    """At rest KT Va / Ra = k theta / N, so theta = N KT Va / (Ra k)."""
    p = ServoParams()
    k = 11.42
    servo = DCServo(p, k)
    for _ in range(4000):
        theta = servo.step(0.001, 2.0)
    expected = p.gear_ratio * p.torque_n_m_per_a * 2.0 / (p.resistance_ohm * k)
    assert theta == pytest.approx(expected, rel=1e-6)


def test_no_load_speed_against_back_emf():
    """Without load the motor runs at Va KT / (KT Kb + Ra B)."""
    p = ServoParams(travel_min_deg=-1e6, travel_max_deg=1e6)
    servo = DCServo(p, 0.0)
    for _ in range(3000):
        servo.step(0.001, 6.0)
    omega = 6.0 * p.torque_n_m_per_a / (p.torque_n_m_per_a * p.back_emf_v_s_per_rad
                                         + p.resistance_ohm * p.viscous_n_m_s_per_rad)
    assert servo.rate * p.gear_ratio == pytest.approx(omega, rel=1e-6)


def test_travel_stop_and_rate_limit():
    p = ServoParams(travel_min_deg=-10.0, travel_max_deg=5.0, rate_limit_dps=30.0)
    servo = DCServo(p, 0.0)
    angles = _simulate(servo, 0.001, np.full(2000, 12.0))
    assert np.max(angles) == pytest.approx(5.0 * DEG)
    assert servo.at_stop
    assert np.max(np.diff(angles)) <= 30.0 * DEG * 0.001 * (1 + 1e-9)


def test_current_limit_bounds_static_deflection():
    """A current limit caps the torque: theta <= N KT I_max / k."""
    p = ServoParams(current_limit_a=0.5)
    servo = DCServo(p, 11.42)
    # in current limit the back-EMF no longer damps the motor: only B does (zeta ~ 0.03)
    for _ in range(30000):
        theta = servo.step(0.001, 24.0)
    assert abs(servo.current_a) <= 0.5 + 1e-6
    assert theta == pytest.approx(p.gear_ratio * p.torque_n_m_per_a * 0.5 / 11.42, rel=1e-4)


def test_rediscretises_when_the_load_changes():
    servo = DCServo(ServoParams(), 10.0)
    reference = DCServo(ServoParams(), 20.0)
    servo.step(0.01, 1.0)
    reference.step(0.01, 1.0)
    servo.reset(), reference.reset()
    servo.set_load_stiffness(20.0)
    assert servo.step(0.01, 1.0) == reference.step(0.01, 1.0)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="gear_ratio"):
        ServoParams(gear_ratio=-1.0).validate()
    with pytest.raises(ValueError, match="inertia_kg_m2"):
        ServoParams(inertia_kg_m2=math.nan).validate()


FRICTION = 0.004   # N m at the motor, about the bench's


def test_dry_friction_holds_the_motor_below_breakaway():
    """A stalled motor's torque KT V / Ra below Tc never moves it (Karnopp's stuck phase)."""
    p = ServoParams(coulomb_friction_n_m=FRICTION)
    v = 0.9 * FRICTION * p.resistance_ohm / p.torque_n_m_per_a
    servo = DCServo(p)
    out = _simulate(servo, 1e-3, [v] * 1000)
    assert np.all(out == 0.0) and servo.stuck
    assert servo.current_a == pytest.approx(v / p.resistance_ohm, rel=1e-9)


def test_dry_friction_no_load_speed_against_torque_balance():
    """Above breakaway the unloaded motor settles where KT ia = B omega + Tc, ia = (V - Kb omega) / Ra."""
    p = ServoParams(coulomb_friction_n_m=FRICTION)
    v = 3.0
    servo = DCServo(p)
    _simulate(servo, 1e-3, [v] * 400)      # 23 time constants, short of the 60 deg stop
    expected = (p.torque_n_m_per_a * v / p.resistance_ohm - FRICTION) / (
        p.viscous_n_m_s_per_rad + p.torque_n_m_per_a * p.back_emf_v_s_per_rad / p.resistance_ohm)
    assert servo.rate * p.gear_ratio == pytest.approx(expected, rel=1e-6)
    reverse = DCServo(p)
    _simulate(reverse, 1e-3, [-v] * 400)
    assert reverse.rate == pytest.approx(-servo.rate, rel=1e-9)


def test_dry_friction_leaves_a_dead_band_against_the_load():
    """Released from a deflection, the load spring pulls the output back only until its torque,
    (k / N^2) theta_m, falls to Tc: the output comes to rest at the edge of |theta| <= Tc N / k
    (overdamped by the back-emf, it creeps onto that edge), short of zero."""
    load = 10.7
    p = ServoParams(coulomb_friction_n_m=FRICTION)
    servo = DCServo(p, load)
    _simulate(servo, 1e-3, [6.0] * 300 + [0.0] * 3000)
    band = FRICTION * p.gear_ratio / load
    assert abs(servo.rate) < 1e-6
    assert servo.output == pytest.approx(band, rel=1e-6)


def test_no_friction_is_the_linear_servo():
    """Tc = 0 steps the exact discretisation alone (bit-identical to a servo built without the field)."""
    rng = np.random.default_rng(8)
    voltages = np.repeat(rng.uniform(-5, 5, 30), 10).tolist()
    a = _simulate(DCServo(ServoParams(), 11.0), 1e-3, voltages)
    b = _simulate(DCServo(ServoParams(coulomb_friction_n_m=0.0), 11.0), 1e-3, voltages)
    assert np.array_equal(a, b) and not DCServo(ServoParams()).stuck


def test_rediscretisation_is_the_zoh_of_the_state_space_bit_for_bit():
    """The kept scaled matrix with only the load entry changed gives what zoh() of the whole
    state space gives at that load, bit for bit, across loads and a change of frame step."""
    params = ServoParams(coulomb_friction_n_m=1e-4)
    servo = DCServo(params, 0.0)
    for dt in (1.0 / 120.0, 0.01):
        for load in (0.0, 0.37, 11.42, 300.0, 4.5e3):
            servo.load_stiffness = load
            servo._discretise(dt)
            a, b, _ = state_space(params, load)
            torque = np.array([[0.0], [0.0], [1.0 / params.inertia_kg_m2]])
            phi, gamma = zoh(a, np.hstack([b, torque]), dt)
            assert servo._coefficients == tuple(phi.ravel().tolist()) + tuple(gamma[:, 0].tolist())
            assert servo._torque_gains == tuple(gamma[:, 1].tolist())
            assert servo._stuck_decay == math.exp(-params.resistance_ohm / params.inductance_h * dt)
