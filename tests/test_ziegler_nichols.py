"""The ultimate-gain search against an analytic loop: G(s) = 1/(s+1)^3 has Ku = 8, Pu = 2 pi/sqrt(3)."""

import math

import numpy as np
import pytest
from scipy import signal

from pitchlab.controllers.ziegler_nichols import (UltimateGain, find_ultimate_gain, held_by_limit, oscillation,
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


def _limited_response(kc, limit=3.0, mark=True, skip_s=25.0):
    # the same lag under u = clip(Kc e, +-limit), Euler at 2 ms (fine against the 1 s lags), 40 s
    dt, n = 2e-3, 20000
    a = np.array([[-1.0, 0, 0], [1, -1, 0], [0, 1, -1]])
    x = np.zeros(3)
    t = np.arange(n) * dt
    e = np.empty(n)
    u = np.empty(n)
    for k in range(n):
        e[k] = 1.0 - x[2]
        u[k] = min(limit, max(-limit, kc * e[k]))
        x = x + dt * (a @ x + np.array([u[k], 0, 0]))
    return t, (held_by_limit(t, e, u, limit, skip_s=skip_s) if mark else e)


def test_a_limited_output_does_not_hide_the_boundary():
    """With the output limited, a loop past Ku oscillates at constant amplitude: the swings stop
    growing, and the search read unmarked runs on far past Ku = 8 (here to about 200). Read
    through held_by_limit it finds the linear loop's Ku (2 % low: just below Ku the transient
    decays so slowly that it still touches the limit after the skipped 25 s)."""
    marked = find_ultimate_gain(_limited_response, kc_start=1.0, skip_s=25.0, bisections=10)
    assert marked.ku == pytest.approx(8.0, rel=0.03)
    unmarked = find_ultimate_gain(lambda kc: _limited_response(kc, mark=False), kc_start=1.0, skip_s=25.0,
                                  bisections=4, kc_max=1e4)
    assert unmarked.ku > 20.0
    t, e = _limited_response(5.0)
    assert np.isfinite(e).all()          # a stable trial that saturated only in its transient
    t, e = _limited_response(12.0)
    assert not np.isfinite(e[-1])        # one held at the limit


def test_held_by_limit_marks_only_late_saturation():
    t = np.linspace(0.0, 10.0, 101)
    e = np.zeros_like(t)
    early = np.where(t < 2.0, 1.0, 0.1)
    assert np.isfinite(held_by_limit(t, e, early, limit=1.0, skip_s=2.0)).all()
    late = np.where(t > 8.0, -1.0, 0.1)
    assert held_by_limit(t, e, late, limit=1.0, skip_s=2.0)[-1] == math.inf
