"""The excitation injected into the loop for identification: a periodic Schroeder multisine.

One period is ``N`` frames (a power of two); its lines are harmonics ``k`` of ``1 / (N dt)``,
log-spaced over the band and at least two harmonics apart. Flown for ``settle + periods``
periods, the first ``settle`` discarded (the loop's transient), and analysed by Welch with
one period per segment (Hann window, 50 % overlap): each line then falls on a bin, and a Hann
window's leakage from a line reaches only its neighbouring bins, so no line's estimate mixes
with another's. The estimates are kept at the lines.

:func:`design` refuses (PitchlabError, one line) a band the frame rate does not allow: its
top above a quarter of the controller's Nyquist frequency (``pi / (4 T)``, T the controller's
period), or its bottom so low that a period would exceed :data:`MAX_PERIOD_FRAMES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.core.errors import PitchlabError

LINES_PER_DECADE = 16
"""Lines per decade of the band (fewer where harmonics run out at the bottom)."""
MAX_PERIOD_FRAMES = 2 ** 17
"""Longest period, frames (18 min at 120 Hz, 131 s at 1 kHz)."""
NYQUIST_FRACTION = 0.25
"""The band's top may reach this fraction of the controller's Nyquist frequency."""
MIN_LINES = 3


@dataclass(frozen=True)
class Multisine:
    """A periodic multisine.

    Attributes
    ----------
    dt : float
        Frame, s.
    period_frames : int
        N, frames per period.
    harmonics : tuple of int
        The lines, as harmonics of ``1 / (N dt)``.
    amplitude : float
        Each line's amplitude (the signal's units: V at the servo input, rad on the command).
    periods : int
        Periods analysed.
    settle_periods : int
        Periods flown first and discarded.
    """

    dt: float
    period_frames: int
    harmonics: tuple
    amplitude: float = 1.0
    periods: int = 3
    settle_periods: int = 1

    @property
    def omega(self) -> np.ndarray:
        """The lines' frequencies, rad/s."""
        return 2.0 * np.pi * np.asarray(self.harmonics, dtype=float) / (self.period_frames * self.dt)

    @property
    def frames(self) -> int:
        """Frames flown: settle and analysed periods."""
        return self.period_frames * (self.periods + self.settle_periods)

    @property
    def first_frame(self) -> int:
        """The first analysed frame."""
        return self.period_frames * self.settle_periods

    @property
    def rms(self) -> float:
        """The signal's RMS, ``amplitude sqrt(lines / 2)``."""
        return self.amplitude * math.sqrt(len(self.harmonics) / 2.0)

    def scaled(self, amplitude: float) -> "Multisine":
        """A copy with each line's amplitude ``amplitude``."""
        return Multisine(self.dt, self.period_frames, self.harmonics, float(amplitude), self.periods,
                         self.settle_periods)

    def signal(self) -> np.ndarray:
        """The whole excitation, one value a frame, ``frames`` long (Schroeder phases
        ``-pi k (k - 1) / n`` over the lines, as :func:`.identify.multisine`)."""
        k = np.arange(self.period_frames)
        n = len(self.harmonics)
        phases = -np.pi * np.arange(1, n + 1) * np.arange(n) / n
        h = np.asarray(self.harmonics, dtype=float)
        one = self.amplitude * np.cos(2.0 * np.pi * np.outer(k, h) / self.period_frames + phases).sum(axis=1)
        return np.tile(one, self.periods + self.settle_periods)


def design(dt: float, band_rad_s: tuple[float, float], controller_dt: float | None = None,
           periods: int = 3, settle_periods: int = 1, lines_per_decade: int = LINES_PER_DECADE) -> Multisine:
    """The multisine for ``band_rad_s`` at the frame ``dt`` (unit amplitude).

    Parameters
    ----------
    dt : float
        Frame, s.
    band_rad_s : (float, float)
        Lowest and highest line, rad/s.
    controller_dt : float, optional
        The controller's period, s (default ``dt``): the band's top must lie below
        :data:`NYQUIST_FRACTION` of its Nyquist frequency.
    periods, settle_periods : int
        Periods analysed, and flown first.
    lines_per_decade : int

    Returns
    -------
    Multisine

    Raises
    ------
    PitchlabError
        For a band the frame rate does not allow (module docstring).
    """
    lo, hi = (float(x) for x in band_rad_s)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise PitchlabError(f"frequency band {lo:g}-{hi:g} rad/s: need 0 < low < high")
    t_c = dt if controller_dt is None else controller_dt
    top = NYQUIST_FRACTION * math.pi / t_c
    if hi > top:
        raise PitchlabError(f"frequency band {lo:g}-{hi:g} rad/s: its top is above what the frame rate allows "
                            f"({top:.4g} rad/s, a quarter of the {1.0 / t_c:g} Hz controller's Nyquist frequency)")
    need = 4.0 * math.pi / (lo * dt)  # the lowest line at harmonic 2 or above
    n = 1 << max(6, math.ceil(math.log2(need)))
    if n > MAX_PERIOD_FRAMES:
        lowest = 4.0 * math.pi / (MAX_PERIOD_FRAMES * dt)
        raise PitchlabError(f"frequency band {lo:g}-{hi:g} rad/s: its bottom is below what a record of "
                            f"{MAX_PERIOD_FRAMES} frames a period resolves at {1.0 / dt:g} Hz ({lowest:.3g} rad/s)")
    df = 2.0 * math.pi / (n * dt)
    count = max(MIN_LINES, int(math.ceil(lines_per_decade * math.log10(hi / lo))) + 1)
    wanted = np.unique(np.round(np.geomspace(lo, hi, count) / df).astype(int))
    harmonics = []
    for k in wanted:
        k = max(int(k), 2)
        if harmonics and k < harmonics[-1] + 2:
            k = harmonics[-1] + 2
        if k * df <= hi * (1.0 + 1e-9) or not harmonics:
            harmonics.append(k)
    if len(harmonics) < MIN_LINES:
        raise PitchlabError(f"frequency band {lo:g}-{hi:g} rad/s holds fewer than {MIN_LINES} lines")
    return Multisine(dt, n, tuple(harmonics), 1.0, int(periods), int(settle_periods))
