"""Fault and imperfection parameters of a gyroscope, where they act physically.

- Quadrature: an anisoelastic stiffness between the drive coordinate and the Coriolis
  coordinate (a spring, so scaled by E(T)); given as its rate equivalent at T0,
  ``Wq = kxy / (2 m wd)``. It reaches the output through the demodulator's phase: a phase
  error at T0 gives a constant bias, a temperature-driven sense phase shift a bias change.
- Scale-factor noise: fluctuation of the drive amplitude, on which the Coriolis force
  depends linearly; first-order Gauss-Markov, Eq. (3.36)-(3.38), as a fraction.
- Additive noise: force noise on the sense mass (Brownian and electronic feed-through),
  referred to the input rate: a Gauss-Markov part, Eq. (3.36)-(3.38), plus the white noise
  floor of the data sheet (angle random walk density), plus optional bias instability (a
  slow Gauss-Markov process, the thesis's "random bias instability" future-work fault).
- Turn-on repeatability: a drive-amplitude (scale-factor) draw and an offset draw at each
  power-up (Table 2.1's repeatabilities).
- Output non-linearity and asymmetry of the read-out (Table 2.1).

All noise is referred to the input rate: the in-loop model adds it to the rate before the
sense dynamics, which is where a Coriolis-like force would enter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

IEEE_BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""0.6643: the Allan-deviation floor of flicker noise is this times the bias instability
(IEEE Std 952-1997, Annex C)."""


def gauss_markov_allan_ratio(tau_over_tc: float) -> float:
    """Allan deviation of a first-order Gauss-Markov process over its sigma, at tau / Tc.

    sigma_A^2 = (2 sigma^2 Tc / tau) [1 - (Tc / (2 tau)) (3 - 4 e^(-tau/Tc) + e^(-2 tau/Tc))]
    (IEEE Std 952-1997, Annex C, exponentially correlated noise with q = 2 sigma^2 / Tc).
    """
    x = tau_over_tc
    return math.sqrt((2.0 / x) * (1.0 - (3.0 - 4.0 * math.exp(-x) + math.exp(-2.0 * x)) / (2.0 * x)))


@lru_cache(maxsize=1)
def gauss_markov_allan_peak() -> tuple[float, float]:
    """(tau / Tc, sigma_A / sigma) at the peak of a Gauss-Markov Allan deviation (1.89, 0.6174)."""
    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda x: -gauss_markov_allan_ratio(x), bounds=(0.1, 20.0), method="bounded",
                          options={"xatol": 1e-10})
    return float(res.x), float(-res.fun)


FLICKER_PROCESSES = 3
"""Gauss-Markov processes, a decade apart in correlation time, that approximate flicker noise."""


def flicker_allan_ratio(tau_over_tc_longest: float) -> float:
    """Allan deviation over the common sigma of :data:`FLICKER_PROCESSES` equal Gauss-Markov
    processes with correlation times Tc, Tc/10, Tc/100, at tau / Tc."""
    return math.sqrt(sum(gauss_markov_allan_ratio(tau_over_tc_longest * 10.0 ** i) ** 2
                         for i in range(FLICKER_PROCESSES)))


@lru_cache(maxsize=1)
def flicker_plateau_ratio() -> float:
    """Geometric mean of :func:`flicker_allan_ratio` over its plateau, from 1.89 times the
    shortest to 1.89 times the longest correlation time (ripple about +-7 %)."""
    x_peak = gauss_markov_allan_peak()[0]
    xs = np.logspace(math.log10(x_peak / 10.0 ** (FLICKER_PROCESSES - 1)), math.log10(x_peak), 201)
    return float(np.exp(np.mean([math.log(flicker_allan_ratio(x)) for x in xs])))


@dataclass(frozen=True)
class Faults:
    """Imperfections and noise, rate figures in deg/s or deg/h as named (SI inside the models).

    Attributes
    ----------
    quadrature_dps : float
        Quadrature error as a rate, deg/s, at T0.
    bias_repeatability_dph : float
        Standard deviation of the turn-on offset draw, deg/h.
    scale_factor_repeatability_ppm : float
        Standard deviation of the turn-on drive-amplitude (scale-factor) draw, ppm.
    asymmetry_pct : float
        Difference of the scale factor between positive and negative rates, % (half each way).
    nonlinearity_pct_fs : float
        Worst deviation of the cubic output term from its best straight line, % of full scale.
    gm_scale_sigma : float
        Gauss-Markov drive-amplitude noise, standard deviation, fraction.
    gm_sigma_dps : float
        Gauss-Markov additive rate noise, standard deviation, deg/s.
    gm_correlation_time_s : float
        1/beta of both Gauss-Markov processes, s (3.36)-(3.38).
    white_density_dph_rthz : float
        White noise floor (angle random walk density), deg/h/sqrt(Hz).
    bias_instability_dph : float
        Bias instability B, deg/h (0: off). Realised as flicker noise over a range of
        averaging times: three equal Gauss-Markov processes a decade apart in correlation
        time, scaled so that their Allan deviation's plateau sits at 0.6643 B, the flicker
        floor that defines B.
    bias_instability_correlation_s : float
        The longest of those correlation times, s (the plateau spans about 0.02-2 times it).
    """

    quadrature_dps: float = 0.0
    bias_repeatability_dph: float = 0.0
    scale_factor_repeatability_ppm: float = 0.0
    asymmetry_pct: float = 0.0
    nonlinearity_pct_fs: float = 0.0
    gm_scale_sigma: float = 0.0
    gm_sigma_dps: float = 0.0
    gm_correlation_time_s: float = 0.02
    white_density_dph_rthz: float = 0.0
    bias_instability_dph: float = 0.0
    bias_instability_correlation_s: float = 30.0

    def problems(self) -> list[str]:
        out = []
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                out.append(f"{name}: {value} is not finite")
            elif name.endswith("correlation_time_s") or name.endswith("correlation_s"):
                if value <= 0.0:
                    out.append(f"{name}: {value} must be positive")
            elif value < 0.0:
                out.append(f"{name}: {value} must not be negative")
        return out

    @property
    def bias_instability_sigma_dph(self) -> float:
        """Standard deviation of each bias-instability Gauss-Markov process, deg/h."""
        return IEEE_BIAS_INSTABILITY_FACTOR * self.bias_instability_dph / flicker_plateau_ratio()

    @property
    def has_bias_instability(self) -> bool:
        return self.bias_instability_dph > 0.0
