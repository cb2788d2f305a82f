"""Overlapping Allan deviation: against a direct definition and the analytic noise laws."""

import math

import numpy as np
import pytest

from pitchlab.gyro.mems import allan
from pitchlab.gyro.mems.faults import (FLICKER_PROCESSES, IEEE_BIAS_INSTABILITY_FACTOR, Faults,
                                  flicker_allan_ratio, gauss_markov_allan_ratio)


def _direct(y, tau0, m):
    """Cluster means of m samples at every start; half the mean squared difference of
    adjacent clusters (IEEE Std 952 overlapping estimator, written out)."""
    means = np.array([y[k:k + m].mean() for k in range(len(y) - m + 1)])
    d = means[m:] - means[:-m]
    return math.sqrt(0.5 * np.mean(d * d))


def test_matches_direct_definition():
    rng = np.random.default_rng(2)
    y = rng.standard_normal(600) + np.cumsum(rng.standard_normal(600)) * 0.05
    tau, sig = allan.overlapping_allan_deviation(y, 0.01, cluster_sizes=[1, 2, 5, 17, 60, 150])
    for t, s in zip(tau, sig):
        assert s == pytest.approx(_direct(y, 0.01, int(round(t / 0.01))), rel=1e-10)


def test_white_noise_slope_minus_half_and_density():
    rng = np.random.default_rng(3)
    N, tau0 = 2.0e-4, 1e-3
    y = N / math.sqrt(tau0) * rng.standard_normal(400000)
    tau, sig = allan.overlapping_allan_deviation(y, tau0)
    keep = (tau >= 0.01) & (tau <= 10.0)
    assert allan.fit_slope(tau[keep], sig[keep]) == pytest.approx(-0.5, abs=0.02)
    assert allan.angle_random_walk(tau, sig) == pytest.approx(N, rel=0.03)
    _, _, reached = allan.bias_instability(tau, sig)
    assert not reached


def test_rate_random_walk_slope_plus_half():
    rng = np.random.default_rng(4)
    K, tau0 = 1e-3, 1e-2
    y = np.cumsum(K * math.sqrt(tau0) * rng.standard_normal(200000))
    tau, sig = allan.overlapping_allan_deviation(y, tau0)
    keep = (tau >= 1.0) & (tau <= 100.0)
    assert allan.fit_slope(tau[keep], sig[keep]) == pytest.approx(0.5, abs=0.06)
    # sigma = K sqrt(tau / 3)
    i = np.argmin(abs(tau - 10.0))
    assert sig[i] == pytest.approx(K * math.sqrt(tau[i] / 3), rel=0.2)


def test_gauss_markov_formula_against_simulation():
    rng = np.random.default_rng(5)
    tc, tau0, n = 0.5, 0.01, 400000
    phi = math.exp(-tau0 / tc)
    w = rng.standard_normal(n) * math.sqrt(1 - phi * phi)
    from scipy.signal import lfilter
    x = lfilter([1.0], [1.0, -phi], w)
    tau, sig = allan.overlapping_allan_deviation(x, tau0, cluster_sizes=[50, 95, 200])
    for t, s in zip(tau, sig):
        assert s == pytest.approx(gauss_markov_allan_ratio(t / tc), rel=0.06)


def test_bias_instability_read_off_recovers_the_input():
    assert IEEE_BIAS_INSTABILITY_FACTOR == pytest.approx(0.6643, abs=1e-4)
    f = Faults(bias_instability_dph=10.0, bias_instability_correlation_s=30.0)
    # the plateau of the realised flicker noise is 0.6643 B within its ripple
    for x in (0.03, 0.1, 0.3, 1.0):
        level = flicker_allan_ratio(x) * f.bias_instability_sigma_dph
        assert level == pytest.approx(IEEE_BIAS_INSTABILITY_FACTOR * 10.0, rel=0.15)
    assert FLICKER_PROCESSES == 3
