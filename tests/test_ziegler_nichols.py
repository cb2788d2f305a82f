"""The ultimate-gain search against an analytic loop: G(s) = 1/(s+1)^3 has Ku = 8, Pu = 2 pi/sqrt(3)."""

import math

import numpy as np
import pytest
from scipy import signal

from pitchlab.tuning.ziegler_nichols import (UltimateGain, find_ultimate_gain, oscillation,
                                            ziegler_nichols_gains)


def _error_response(kc):
    # closed loop of Kc G(s): error = r - y with E(s)/R(s) = (s+1)^3 / ((s+1)^3 + Kc)
    den = np.polyadd([1, 3, 3, 1], [kc])
    t = np.linspace(0, 60, 6001)
    _, e = signal.step(signal.lti([1, 3, 3, 1], den), T=t)
    return t, e


def test_finds_ku_and_pu_of_a_third_order_lag():
    result = find_ultimate_gain(_error_response, kc_start=1.0, skip_s=5.0, bisections=14)
    assert result.ku == pytest.approx(8.0, rel=0.01)
    assert result.pu_s == pytest.approx(2 * math.pi / math.sqrt(3), rel=0.01)


def test_oscillation_growth_of_a_known_signal():
    t = np.linspace(0, 20, 20001)
    for sigma in (-0.1, 0.0, 0.1):
        growth, period = oscillation(t, np.exp(sigma * t) * np.sin(2 * np.pi * t / 1.5))
        assert growth == pytest.approx(math.exp(sigma * 0.75), rel=1e-3)
        assert period == pytest.approx(1.5, rel=1e-3)


def test_ziegler_nichols_table():
    u = UltimateGain(ku=2.0, pu_s=0.5)
    pi = ziegler_nichols_gains(u, "pi")
    pid = ziegler_nichols_gains(u, "pid")
    assert (pi.kp, pi.ki, pi.kd) == pytest.approx((0.9, 0.54 * 2.0 / 0.5, 0.0))
    assert (pid.kp, pid.ki, pid.kd) == pytest.approx((1.2, 1.2 * 2.0 / 0.5, 0.075 * 2.0 * 0.5))
