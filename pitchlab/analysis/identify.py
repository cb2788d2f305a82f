"""Excitation signals and non-parametric frequency-response identification.

The estimates are Welch-averaged spectral ratios (Bendat & Piersol, *Random Data*,
4th ed., 2010, chapter 9; Tischler & Remple, *Aircraft and Rotorcraft System
Identification*, 2nd ed., 2012, chapters 7-9):

* open loop, the H1 estimator ``H = S_uy / S_uu`` with the coherence
  ``|S_uy|^2 / (S_uu S_yy)``; unbiased by output noise, biased by input noise;
* closed loop, the joint-input-output method: with an external injection ``r``
  uncorrelated with the loop's noise, ``L = S_rv / S_re`` removes the bias that
  noise fed back round the loop puts on ``S_ev / S_ee``.

scipy.signal's ``csd(x, y)`` is ``E[conj(X) Y]``, so ``csd(u, y) / welch(u)`` is
``Y/U``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Identified:
    """A non-parametric frequency-response estimate.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies, rad/s (the Welch bins above 0 Hz).
    response : numpy.ndarray
        Complex response estimate at ``omega``.
    coherence : numpy.ndarray
        Magnitude-squared coherence at ``omega`` (between the input and the output
        for :func:`identify`; for :func:`broken_loop` the lower of the injection's
        coherence with ``e`` and with ``v``), 0 to 1.
    """

    omega: np.ndarray
    response: np.ndarray
    coherence: np.ndarray


def log_chirp(t: np.ndarray, f0_hz: float, f1_hz: float, amplitude: float = 1.0) -> np.ndarray:
    """A logarithmic (exponential) frequency sweep.

    Parameters
    ----------
    t : array_like
        Sample times, s, starting at 0.
    f0_hz, f1_hz : float
        Instantaneous frequency at ``t[0]`` and at ``t[-1]``, Hz.
    amplitude : float, optional
        Peak amplitude, in the units of the signal.

    Returns
    -------
    numpy.ndarray
        ``amplitude cos(phi(t))``, with ``f(t) = f0 (f1/f0)^(t/T)`` (scipy.signal.chirp,
        ``method="logarithmic"``), so equal time is spent per decade.
    """
    # imported here: a measured start-up cost, scipy.signal is 1.05 s of pitchlab.cli's 1.96 s
    from scipy import signal

    t = np.asarray(t, dtype=float)
    if not (0 < f0_hz < f1_hz):
        raise ValueError("need 0 < f0_hz < f1_hz")
    return amplitude * signal.chirp(t, f0=f0_hz, t1=t[-1], f1=f1_hz, method="logarithmic")


def multisine(t: np.ndarray, frequencies_hz: np.ndarray, rms: float = 1.0) -> np.ndarray:
    """A sum of equal-amplitude sines with Schroeder phases.

    Parameters
    ----------
    t : array_like
        Sample times, s.
    frequencies_hz : array_like
        Component frequencies, Hz, ``N`` of them. For a periodic signal with no
        leakage choose integer multiples of ``1 / record length``.
    rms : float, optional
        RMS of the sum; each component has amplitude ``rms sqrt(2 / N)``.

    Returns
    -------
    numpy.ndarray
        ``sum_k a cos(2 pi f_k t + phi_k)`` with ``phi_k = -pi k (k - 1) / N``,
        ``k = 1..N`` (Schroeder 1970, IEEE Trans. Inf. Theory 16(1) 85-89), which
        keeps the crest factor low for a flat spectrum.
    """
    t = np.asarray(t, dtype=float)
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    n = f.size
    k = np.arange(1, n + 1)
    phases = -np.pi * k * (k - 1) / n
    a = rms * np.sqrt(2.0 / n)
    return a * np.cos(2.0 * np.pi * np.outer(t, f) + phases).sum(axis=1)


def _welch_args(n: int, nperseg: int | None) -> dict:
    if nperseg is None:
        nperseg = min(n, 4096)
    return dict(nperseg=int(nperseg), window="hann", detrend="constant")


def identify(u: np.ndarray, y: np.ndarray, dt: float, nperseg: int | None = None) -> Identified:
    """H1 estimate of ``Y/U`` with its coherence.

    Parameters
    ----------
    u, y : array_like
        Input and output records, same length, sampled every ``dt`` s.
    dt : float
        Sample interval, s.
    nperseg : int, optional
        Welch segment length, samples (Hann window, 50 % overlap, mean removed);
        the frequency resolution is ``2 pi / (nperseg dt)`` rad/s. Default
        ``min(len(u), 4096)``.

    Returns
    -------
    Identified
        ``S_uy / S_uu`` and ``|S_uy|^2 / (S_uu S_yy)`` above 0 Hz.
    """
    # imported here: a measured start-up cost, scipy.signal is 1.05 s of pitchlab.cli's 1.96 s
    from scipy import signal

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape:
        raise ValueError("u and y must have the same shape")
    fs = 1.0 / dt
    kw = _welch_args(u.size, nperseg)
    f, s_uu = signal.welch(u, fs=fs, **kw)
    _, s_uy = signal.csd(u, y, fs=fs, **kw)
    _, coh = signal.coherence(u, y, fs=fs, **kw)
    keep = f > 0
    return Identified(omega=2.0 * np.pi * f[keep], response=s_uy[keep] / s_uu[keep], coherence=coh[keep])


def broken_loop(r: np.ndarray, e: np.ndarray, v: np.ndarray, dt: float, nperseg: int | None = None) -> Identified:
    """Broken-loop response from a closed-loop injection (joint-input-output).

    The loop is broken at a summing junction where ``r`` is injected: ``e`` is the
    signal leaving the junction into the loop, ``v`` the signal arriving back at it,
    and the junction closes the loop as ``e = r - v`` (negative feedback), so that
    ``v = L e`` and ``L = S_rv / S_re``. For a junction that adds (``e = r + v``),
    negate the result.

    Parameters
    ----------
    r, e, v : array_like
        Injection, loop input and loop output records, sampled every ``dt`` s.
    dt : float
        Sample interval, s.
    nperseg : int, optional
        Welch segment length, samples (see :func:`identify`).

    Returns
    -------
    Identified
        ``S_rv / S_re`` and ``min(coh(r, e), coh(r, v))`` above 0 Hz.
    """
    # imported here: a measured start-up cost, scipy.signal is 1.05 s of pitchlab.cli's 1.96 s
    from scipy import signal

    r, e, v = (np.asarray(x, dtype=float) for x in (r, e, v))
    if not (r.shape == e.shape == v.shape):
        raise ValueError("r, e and v must have the same shape")
    fs = 1.0 / dt
    kw = _welch_args(r.size, nperseg)
    f, s_re = signal.csd(r, e, fs=fs, **kw)
    _, s_rv = signal.csd(r, v, fs=fs, **kw)
    _, coh_e = signal.coherence(r, e, fs=fs, **kw)
    _, coh_v = signal.coherence(r, v, fs=fs, **kw)
    coh = np.minimum(coh_e, coh_v)
    keep = f > 0
    return Identified(omega=2.0 * np.pi * f[keep], response=s_rv[keep] / s_re[keep], coherence=coh[keep])
