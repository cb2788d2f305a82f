"""Overlapping Allan deviation of a rate record, and the read-offs of IEEE Std 952-1997.

For rate samples ``y_i`` at interval ``tau0`` the angle is ``theta_k = tau0 * sum_{i<k} y_i``
(k = 0..N) and, at ``tau = m tau0``,

    sigma^2(tau) = sum_{k=0}^{N-2m} (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (N - 2m + 1))

(every overlapping pair of adjacent clusters of m samples). White rate noise of density N
gives ``sigma(tau) = N / sqrt(tau)``, slope -1/2: the angle random walk is ``N``, read off
the -1/2 line at tau = 1 s. Flicker noise gives a flat floor at ``0.6643 B``: the bias
instability B is the minimum of the curve over 0.6643.
"""

from __future__ import annotations

import math

import numpy as np

from pitchlab.gyro.mems.faults import IEEE_BIAS_INSTABILITY_FACTOR


def log_spaced_cluster_sizes(n_samples: int, per_decade: int = 10, max_fraction: float = 0.1) -> np.ndarray:
    """Distinct integer cluster sizes m from 1 to ``max_fraction * n``, about log-spaced (the
    default stops at a tenth of the record, where ten clusters still fit)."""
    top = max(1, int(n_samples * max_fraction))
    m = np.unique(np.round(np.logspace(0.0, math.log10(top), int(per_decade * math.log10(top)) + 1)))
    return m.astype(np.int64)


def overlapping_allan_deviation(rate, tau0_s: float, cluster_sizes=None) -> tuple[np.ndarray, np.ndarray]:
    """(tau_s, sigma) of the overlapping Allan deviation of ``rate`` sampled every ``tau0_s``."""
    y = np.asarray(rate, dtype=float)
    n = y.size
    if n < 3:
        raise ValueError("need at least 3 samples")
    m_all = log_spaced_cluster_sizes(n) if cluster_sizes is None else np.asarray(cluster_sizes, dtype=np.int64)
    m_all = m_all[(m_all >= 1) & (2 * m_all <= n - 1)]
    theta = np.concatenate([[0.0], np.cumsum(y)]) * tau0_s
    sig = np.empty(m_all.size)
    for j, m in enumerate(m_all):
        d = theta[2 * m:] - 2.0 * theta[m:n + 1 - m] + theta[:n + 1 - 2 * m]
        tau = m * tau0_s
        sig[j] = math.sqrt(np.sum(d * d) / (2.0 * tau * tau * d.size))
    return m_all * tau0_s, sig


def log_slopes(tau, sigma) -> np.ndarray:
    """Local slopes d log sigma / d log tau between consecutive points."""
    lt, ls = np.log(np.asarray(tau)), np.log(np.asarray(sigma))
    return np.diff(ls) / np.diff(lt)


def fit_slope(tau, sigma) -> float:
    """Least-squares slope of log sigma against log tau."""
    return float(np.polyfit(np.log(tau), np.log(sigma), 1)[0])


def angle_random_walk(tau, sigma, tau_range: tuple[float, float] | None = None) -> float:
    """The white-noise density N (unit of the rate / sqrt(Hz)): the -1/2 line through the
    points in ``tau_range`` (default: the longest run of points whose local slope lies within
    -0.5 +- 0.1), evaluated at tau = 1 s: N = exp(mean(log sigma + log(tau) / 2))."""
    tau, sigma = np.asarray(tau), np.asarray(sigma)
    if tau_range is not None:
        keep = (tau >= tau_range[0]) & (tau <= tau_range[1])
    else:
        ok = np.abs(log_slopes(tau, sigma) + 0.5) <= 0.1
        best, start = (0, 0), None
        for i, flag in enumerate(ok):
            if flag:
                start = i if start is None else start
                if i - start + 1 > best[1] - best[0]:
                    best = (start, i + 1)
            else:
                start = None
        keep = np.zeros(tau.size, dtype=bool)
        keep[best[0]:best[1] + 1] = True
    if keep.sum() < 2:
        raise ValueError("no white-noise region found in the Allan deviation")
    return float(np.exp(np.mean(np.log(sigma[keep]) + 0.5 * np.log(tau[keep]))))


def bias_instability(tau, sigma) -> tuple[float, float, bool]:
    """(B, tau at the minimum, floor reached): B = min sigma / 0.6643.

    ``floor reached`` is False when the last decade of the curve still falls like white noise
    (fitted slope below -0.25): the record then shows no floor and B is only an upper bound.
    """
    tau, sigma = np.asarray(tau), np.asarray(sigma)
    i = int(np.argmin(sigma))
    tail = tau >= tau[-1] / 10.0
    reached = tail.sum() < 3 or fit_slope(tau[tail], sigma[tail]) > -0.25
    return float(sigma[i] / IEEE_BIAS_INSTABILITY_FACTOR), float(tau[i]), bool(reached)
