"""Gauss-Markov statistics (thesis Eq. 3.36-3.38) and white-noise density."""

import math

import numpy as np
import pytest

from pitchlab.blocks.noise import GaussMarkov, NoiseBlocks, WhiteNoise


def _autocorrelation(x, lag):
    x = x - x.mean()
    return float(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x))


def test_gauss_markov_variance_and_autocorrelation():
    sigma, tau, dt = 0.3, 0.05, 0.001
    gm = GaussMarkov(sigma, tau, seed=11)
    x = np.array([gm.step(dt) for _ in range(400_000)])
    # 400 s of a 50 ms process: ~4000 correlation times, so ~2-3 % on the variance
    assert x.std() == pytest.approx(sigma, rel=0.05)
    for lag_s in (0.01, 0.05, 0.1):
        lag = int(round(lag_s / dt))
        assert _autocorrelation(x, lag) == pytest.approx(math.exp(-lag_s / tau), abs=0.03)


def test_noise_blocks_match_the_scalar_recursion():
    """The block generator is the same process as the scalar one: same statistics, any dt."""
    sigma, tau, dt = 1.0, 0.02, 1.0 / 120.0
    blocks = NoiseBlocks([("gm", sigma, tau, 5)], block=1000)
    blocks.reset(dt)
    x = []
    for _ in range(300):
        x.extend(blocks.blocks[0])
        blocks.refill()
    x = np.array(x)
    assert x.std() == pytest.approx(sigma, rel=0.03)
    assert _autocorrelation(x, 1) == pytest.approx(math.exp(-dt / tau), abs=0.01)
    assert _autocorrelation(x, 3) == pytest.approx(math.exp(-3 * dt / tau), abs=0.01)


def test_white_noise_density():
    density, dt = 0.01, 0.002
    w = WhiteNoise(density, seed=2)
    x = np.array([w.step(dt) for _ in range(200_000)])
    assert x.std() == pytest.approx(density / math.sqrt(dt), rel=0.01)
    assert abs(_autocorrelation(x, 1)) < 0.01


def test_seeded_and_reproducible():
    a = GaussMarkov(1.0, 0.1, seed=7)
    b = GaussMarkov(1.0, 0.1, seed=7)
    c = GaussMarkov(1.0, 0.1, seed=8)
    xa = [a.step(0.01) for _ in range(100)]
    assert xa == [b.step(0.01) for _ in range(100)]
    assert xa != [c.step(0.01) for _ in range(100)]
    a.reset()
    assert xa == [a.step(0.01) for _ in range(100)]
