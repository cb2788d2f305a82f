"""First-order Gauss-Markov noise, thesis Eq. (3.36)-(3.38), and white noise, from explicit seeds.

Autocorrelation R(tau) = sigma^2 exp(-beta |tau|). The exact discrete form is
``x_k = exp(-beta dt) x_(k-1) + w_k`` with ``w_k`` zero-mean Gaussian of variance
``sigma^2 (1 - exp(-2 beta dt))``, so the process is stationary with variance sigma^2 at
any step ``dt``. The first sample is drawn from the stationary distribution.

Normal deviates are drawn from ``numpy.random.Generator`` in blocks and handed out one at
a time: the same seed gives the same sequence whatever the block size or step count.
"""

from __future__ import annotations

import math

import numpy as np

_BLOCK = 4096


class NormalStream:
    """Standard normal deviates from one seeded generator, one per call, cheap per call."""

    def __init__(self, seed: int | np.random.SeedSequence):
        self._seed = seed
        self.reset()

    def reset(self) -> None:
        """Restart the sequence from the seed."""
        self._rng = np.random.default_rng(self._seed)
        self._buffer: list[float] = []
        self._index = 0

    def next(self) -> float:
        """The next standard normal deviate."""
        if self._index >= len(self._buffer):
            self._buffer = self._rng.standard_normal(_BLOCK).tolist()
            self._index = 0
        value = self._buffer[self._index]
        self._index += 1
        return value


class GaussMarkov:
    """First-order Gauss-Markov process of standard deviation ``sigma`` and rate ``beta`` (1/s).

    Parameters
    ----------
    sigma : float
        Stationary standard deviation, in the unit of the signal.
    correlation_time_s : float
        1/beta, s. Must be positive.
    seed : int or numpy.random.SeedSequence
        Seed of the driving white noise.
    """

    def __init__(self, sigma: float, correlation_time_s: float, seed):
        if not correlation_time_s > 0.0:
            raise ValueError("correlation_time_s must be positive")
        self.sigma = float(sigma)
        self.beta = 1.0 / correlation_time_s
        self._normals = NormalStream(seed)
        self._dt = None
        self.reset()

    def reset(self) -> None:
        self._normals.reset()
        self.output = self.sigma * self._normals.next()

    def _coefficients(self, dt: float) -> None:
        self._dt = dt
        self._phi = math.exp(-self.beta * dt)
        self._w_sigma = self.sigma * math.sqrt(1.0 - self._phi * self._phi)

    def step(self, dt: float, u: float = 0.0) -> float:
        """Advance by ``dt`` s (``u`` is unused: the process has no input)."""
        if dt != self._dt:
            self._coefficients(dt)
        self.output = self._phi * self.output + self._w_sigma * self._normals.next()
        return self.output


class WhiteNoise:
    """Band-limited white noise of one-sided density ``density`` (unit/sqrt(Hz)).

    Sampled every ``dt`` s its standard deviation is ``density / sqrt(dt)``, the convention
    under which the Allan deviation at averaging time tau is ``density / sqrt(tau)``
    (IEEE Std 952-1997, angle random walk).
    """

    def __init__(self, density: float, seed):
        self.density = float(density)
        self._normals = NormalStream(seed)
        self._dt = None
        self.reset()

    def reset(self) -> None:
        self._normals.reset()
        self.output = 0.0

    def step(self, dt: float, u: float = 0.0) -> float:
        if dt != self._dt:
            self._dt = dt
            self._sigma = self.density / math.sqrt(dt)
        self.output = self._sigma * self._normals.next()
        return self.output


class NoiseBlocks:
    """Gauss-Markov and white noise precomputed a block at a time, for per-frame reads.

    Each call of :meth:`refill` advances every stream by ``block`` samples of step ``dt``
    (the Gauss-Markov recursion by ``scipy.signal.lfilter``, its state carried across
    blocks), so a step in the loop costs a list index. ``streams`` are (kind, sigma or
    density, correlation time, seed) with kind ``"gm"`` or ``"white"``; :attr:`blocks`
    holds one list per stream.
    """

    def __init__(self, streams, block: int = _BLOCK):
        self.streams = tuple(streams)
        self.block = block
        self.dt = None

    def reset(self, dt: float) -> None:
        """Restart every stream from its seed, for steps of ``dt`` s."""
        self.dt = dt
        self._rngs = [np.random.default_rng(seed) for _, _, _, seed in self.streams]
        self._state = [None] * len(self.streams)
        self.refill()

    def refill(self) -> None:
        # imported here: a measured start-up cost, scipy.signal is 1.05 s of pitchlab.cli's 1.96 s
        # (it loads scipy.stats, scipy.ndimage, ...); only the behavioural MemsGyro refills these
        # blocks, not the loop's gyro (the reduced physical model), so a flight never pays it
        from scipy.signal import lfilter

        blocks = []
        for j, ((kind, size, tau, _), rng) in enumerate(zip(self.streams, self._rngs)):
            normals = rng.standard_normal(self.block)
            if kind == "white":
                values = normals * (size / math.sqrt(self.dt))
            else:
                phi = math.exp(-self.dt / tau)
                w_sigma = size * math.sqrt(1.0 - phi * phi)
                previous = self._state[j]
                if previous is None:  # first sample from the stationary distribution
                    first = size * normals[0]
                    rest = lfilter([w_sigma], [1.0, -phi], normals[1:], zi=[phi * first])[0]
                    values = np.concatenate(([first], rest))
                else:
                    values = lfilter([w_sigma], [1.0, -phi], normals, zi=[phi * previous])[0]
                self._state[j] = float(values[-1])
            blocks.append(values.tolist())
        self.blocks = blocks
