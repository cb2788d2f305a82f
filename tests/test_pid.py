"""The PI/PID block against its equations."""

import pytest

from pitchlab.controllers import PIDController, PIDGains


def test_proportional_and_integral():
    c = PIDController(PIDGains(kp=2.0, ki=3.0, output_limit_v=1e9))
    for _ in range(100):
        u = c.step(0.01, 0.5)
    assert u == pytest.approx(2.0 * 0.5 + 3.0 * 0.5 * 1.0, rel=1e-12)


def test_filtered_derivative_of_a_ramp():
    """On e = a t the filtered derivative settles at Kd a (filter Tf)."""
    c = PIDController(PIDGains(kp=0.0, ki=0.0, kd=0.4, derivative_filter_s=0.01, output_limit_v=1e9))
    dt = 0.001
    for k in range(2000):
        u = c.step(dt, 1.5 * k * dt)
    assert u == pytest.approx(0.4 * 1.5, rel=1e-6)


def test_output_limit_and_anti_windup():
    c = PIDController(PIDGains(kp=1.0, ki=10.0, output_limit_v=2.0))
    for _ in range(1000):
        assert c.step(0.01, 5.0) <= 2.0
    # the integrator did not wind up: a reversed error takes the output off the limit at once
    assert c.integral <= 2.0
    assert c.step(0.01, -1.0) < 2.0


def test_gains_validate():
    with pytest.raises(ValueError, match="kp"):
        PIDGains(kp=float("nan"), ki=1.0).validate()
    with pytest.raises(ValueError, match="positive"):
        PIDGains(kp=1.0, ki=1.0, output_limit_v=0.0).validate()
