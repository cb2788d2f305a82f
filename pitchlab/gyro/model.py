"""Behavioural MEMS vibratory gyroscope, and :func:`make_gyro`, where the loop gets its gyro.

The loop flies the physical model of :mod:`pitchlab.gyro.mems` (see :func:`make_gyro`); the
behavioural model below stood in for it first and stays as a compact reference with the same
interface and the same preset targets.

The model maps a true angular rate (rad/s) to the rate the gyro reports (rad/s, after its
nominal scale factor), in this order:

1. Scale factor: nominal 1, times the temperature factor below, times a turn-on
   repeatability draw, with the data sheet's asymmetry and a cubic non-linearity.
2. Temperature, thesis Eq. (3.32)-(3.35): E(T) = E0 (1 - kE (T - T0)) stiffens every spring,
   so the sense resonance moves, wn(T) = wn0 sqrt(1 - kE (T - T0)). The sense mode is driven
   at the fixed drive frequency wd, so its amplitude |H(wd / wn)| and phase arg H change:
   the scale factor follows the amplitude ratio, and the demodulator, whose reference phase
   was set at T0, lets part of the quadrature error through as bias (quadrature x sin of the
   phase change). H(r) = 1 / (1 - r^2 + j r / Q) is the sense resonator.
3. Bias: a constant, plus a turn-on repeatability draw, plus the temperature part above.
4. Noise, while switched on: first-order Gauss-Markov, Eq. (3.36)-(3.38), additive (rad/s)
   and on the scale factor (fractional), plus white noise of the data sheet's noise floor.
5. The read-out's low-pass filter (2nd order), saturation at the input range, and
   quantisation to the resolution.

Presets are named in :data:`pitchlab.gyro.presets.GYRO_PRESETS` (the one registry); their
behavioural parameters are in :data:`BEHAVIOURAL`. Where a number is not the thesis's, the field's docstring
names its source. Every random draw comes from the seed given to :class:`MemsGyro`.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace

import numpy as np

from pitchlab.blocks.lti import zoh
from pitchlab.blocks.noise import NoiseBlocks, NormalStream
from pitchlab.core.units import DEG, DEG_PER_HOUR

CALIBRATION_TEMPERATURE_K = 300.0
"""T0 of Eq. (3.32): the temperature at which the gyro is calibrated (thesis)."""


def sense_response(frequency_ratio: float, quality_factor: float) -> complex:
    """Normalised sense-resonator response H(r) = 1 / (1 - r^2 + j r / Q), r = wd / wn."""
    r = frequency_ratio
    return 1.0 / complex(1.0 - r * r, r / quality_factor)


def temperature_effect(params: "GyroParams", temperature_K: float) -> tuple[float, float]:
    """Scale-factor ratio and bias (rad/s) at ``temperature_K`` from the resonance shift.

    Returns ``(sf_ratio, bias_rad_s)``: the sense amplitude at T over that at T0 times the
    cosine of the phase change, and the quadrature error times its sine.
    """
    stiffness_ratio = 1.0 - params.kE_per_K * (temperature_K - params.reference_temperature_K)
    r0 = params.drive_to_sense_ratio
    r = r0 / math.sqrt(stiffness_ratio)
    h0 = sense_response(r0, params.sense_quality_factor)
    h = sense_response(r, params.sense_quality_factor)
    dphase = cmath.phase(h) - cmath.phase(h0)
    ratio = abs(h) / abs(h0)
    return ratio * math.cos(dphase), params.quadrature_dps * DEG * math.sin(dphase)


@dataclass(frozen=True)
class GyroParams:
    """Parameters of the behavioural gyro. Rates in deg/s or deg/h as named; SI inside.

    Attributes
    ----------
    name : str
        Preset name.
    bias_dph : float
        Constant bias, deg/h.
    bias_repeatability_dph : float
        Standard deviation of the turn-on bias draw, deg/h.
    scale_factor_repeatability_ppm : float
        Standard deviation of the turn-on scale-factor draw, ppm.
    asymmetry_pct : float
        Scale-factor difference between positive and negative rates, % (half each way).
    nonlinearity_pct_fs : float
        Worst deviation of a cubic error term from its best straight line, % of full scale.
    range_dps : float
        Input rate limit (saturation), deg/s. Table 2.1: 500.
    resolution_dps : float
        Output quantum, deg/s. Table 2.1: 0.008.
    bandwidth_hz : float
        Natural frequency of the read-out's 2nd-order low-pass, Hz.
    damping : float
        Damping ratio of that low-pass.
    reference_temperature_K : float
        T0, K.
    kE_per_K : float
        Temperature coefficient of Young's modulus, 1/K (Eq. 3.32).
    sense_quality_factor : float
        Q of the sense mode.
    drive_to_sense_ratio : float
        wd / wn of the sense mode at T0.
    quadrature_dps : float
        Quadrature error, as an equivalent rate, deg/s.
    gm_sigma_dps : float
        Additive Gauss-Markov noise, standard deviation, deg/s.
    gm_scale_sigma : float
        Gauss-Markov noise on the scale factor, standard deviation, fraction.
    gm_correlation_time_s : float
        1/beta of both Gauss-Markov processes, s.
    white_density_dph_rthz : float
        White noise floor, deg/h/sqrt(Hz) (angle random walk density).
    """

    name: str
    bias_dph: float = 0.0
    bias_repeatability_dph: float = 0.0
    scale_factor_repeatability_ppm: float = 0.0
    asymmetry_pct: float = 0.0
    nonlinearity_pct_fs: float = 0.0
    range_dps: float = 500.0
    resolution_dps: float = 0.0
    bandwidth_hz: float = 50.0
    damping: float = 0.69
    reference_temperature_K: float = CALIBRATION_TEMPERATURE_K
    kE_per_K: float = 0.0
    sense_quality_factor: float = 20.0
    drive_to_sense_ratio: float = 1.0
    quadrature_dps: float = 0.0
    gm_sigma_dps: float = 0.0
    gm_scale_sigma: float = 0.0
    gm_correlation_time_s: float = 0.02
    white_density_dph_rthz: float = 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first field that is not finite or out of range."""
        for field, value in self.__dict__.items():
            if field != "name" and not math.isfinite(value):
                raise ValueError(f"gyro preset {self.name!r}: {field} = {value} is not finite")
        for field in ("range_dps", "bandwidth_hz", "damping", "sense_quality_factor",
                      "drive_to_sense_ratio", "gm_correlation_time_s", "reference_temperature_K"):
            if getattr(self, field) <= 0.0:
                raise ValueError(f"gyro preset {self.name!r}: {field} must be positive")
        for field in ("resolution_dps", "gm_sigma_dps", "gm_scale_sigma", "white_density_dph_rthz",
                      "bias_repeatability_dph", "scale_factor_repeatability_ppm"):
            if getattr(self, field) < 0.0:
                raise ValueError(f"gyro preset {self.name!r}: {field} must not be negative")


IDEAL = GyroParams(name="ideal")
"""No error of any kind but the read-out filter: the fault-free reference."""

THESIS = GyroParams(
    name="thesis",
    # Read-out low-pass: 50 Hz (findings.md, demodulated step), damping 0.69 so that a step
    # overshoots 5 %, inside the 4.53-5.85 % Chapter 3 reports.
    bandwidth_hz=50.0,
    damping=0.69,
    # kE = 60 ppm/K (findings.md, an assumption for polysilicon); Q = 20, the sense Q in
    # air of findings.md's derived design. The frequency ratio is chosen so that the
    # 3084 m ISA temperature (268.1 K) raises the response by 0.05 %, as Chapter 3 reports:
    # the drive runs 0.066 % above the sense resonance (nearly mode-matched, the design's
    # flat point), so a stiffer (colder) structure moves the resonance onto the drive.
    kE_per_K=60e-6,
    sense_quality_factor=20.0,
    drive_to_sense_ratio=1.000658099,
    quadrature_dps=0.05,  # assumed; a 0.0019 deg/s bias shift at 268.1 K (0.015 % of 12.5 deg/s)
    # Noise proportional to the rate fits Chapter 3's +-5 % at both 12.5 and 33 deg/s
    # (findings.md): a 2.7 % Gauss-Markov scale-factor noise with 20 ms correlation, plus
    # 0.05 deg/s additive, keeps 95 % of output samples (after the read-out filter) within
    # +-5 % at both rates (5.0-5.3 % between 1 kHz and 120 Hz frames).
    gm_scale_sigma=0.027,
    gm_sigma_dps=0.05,
    gm_correlation_time_s=0.02,
)
"""The thesis's fault severity (Chapter 3): +0.05 % from temperature, +-5 % from noise."""

DATASHEET = GyroParams(
    name="datasheet",
    # Table 2.1 throughout, but for the resonator and the correlation time.
    bias_dph=56.18,
    bias_repeatability_dph=65.59,
    scale_factor_repeatability_ppm=14.36,
    asymmetry_pct=0.039,
    nonlinearity_pct_fs=0.5,
    range_dps=500.0,
    resolution_dps=0.008,
    white_density_dph_rthz=13.72,
    # Table 2.1's 1086 ppm/degC scale-factor sensitivity, through the resonance: kE as in
    # the thesis preset, a vacuum-packaged sense mode (Q = 2000, findings.md) driven 2.65 %
    # below resonance, so that the scale factor falls as the device cools (-3.3 % at 268.1 K).
    kE_per_K=60e-6,
    sense_quality_factor=2000.0,
    drive_to_sense_ratio=0.9734723345,
    quadrature_dps=1.0,  # assumed, as in the thesis preset
    # The data sheet gives no correlated-noise figure: the Gauss-Markov part is off.
    gm_sigma_dps=0.0,
    gm_scale_sigma=0.0,
)
"""Table 2.1's typical data sheet."""

BEHAVIOURAL: dict[str, GyroParams] = {p.name: p for p in (THESIS, DATASHEET, IDEAL)}
"""The behavioural parameters of each preset of :data:`pitchlab.gyro.presets.GYRO_PRESETS`."""
PRESETS = BEHAVIOURAL
"""Kept for callers of the behavioural model; the preset names come from
:data:`pitchlab.gyro.presets.GYRO_PRESETS`."""


class MemsGyro:
    """The in-loop gyro: true rate in, reported rate out, both rad/s.

    Parameters
    ----------
    params : GyroParams
    seed : int
        Seeds every random draw of this gyro (turn-on errors and all noise streams).
    """

    TEMPERATURE_RESOLUTION_K = 0.1
    """Changes smaller than this keep the scale factor and bias (saves work every frame)."""

    def __init__(self, params: GyroParams, seed: int = 0):
        params.validate()
        self.params = params
        self.seed = int(seed)
        streams = np.random.SeedSequence(self.seed).spawn(4)
        self._turn_on = NormalStream(streams[0])
        self._noise = NoiseBlocks([
            ("gm", params.gm_sigma_dps * DEG, params.gm_correlation_time_s, streams[1]),
            ("gm", params.gm_scale_sigma, params.gm_correlation_time_s, streams[2]),
            ("white", params.white_density_dph_rthz * DEG_PER_HOUR, 0.0, streams[3]),
        ])
        self._range = params.range_dps * DEG
        self._quantum = params.resolution_dps * DEG
        full_scale = params.range_dps * DEG
        # max |x^3 - 3/4 x| on [-1, 1] is 1/4: the cubic's best-line deviation.
        self._cubic = 4.0 * params.nonlinearity_pct_fs / 100.0 / full_scale ** 2
        self._asymmetry = params.asymmetry_pct / 200.0
        self._dt = None
        self.reset()

    # -- operating conditions -------------------------------------------------------------
    def set_temperature(self, temperature_K: float) -> None:
        """Set the device temperature, K. Recomputes scale factor and bias when it changes."""
        if not abs(temperature_K - self.temperature_K) < self.TEMPERATURE_RESOLUTION_K:
            self.temperature_K = temperature_K
            sf, bias = temperature_effect(self.params, temperature_K)
            sf *= self._sf_turn_on
            self._sf_positive = sf * (1.0 + self._asymmetry)
            self._sf_negative = sf * (1.0 - self._asymmetry)
            self._bias_total = self._bias + bias

    def set_noise(self, on: bool, scale: float = 1.0) -> None:
        """Switch the noise fault on or off; ``scale`` multiplies every noise amplitude."""
        self._noise_gain = scale if on else 0.0

    # -- block interface --------------------------------------------------------------------
    def reset(self, initial_rate: float = 0.0) -> None:
        """Return to the turn-on state, the read-out filter settled on ``initial_rate`` (rad/s)."""
        p = self.params
        self._turn_on.reset()
        self._bias_turn_on = p.bias_repeatability_dph * DEG_PER_HOUR * self._turn_on.next()
        self._sf_turn_on = 1.0 + p.scale_factor_repeatability_ppm * 1e-6 * self._turn_on.next()
        self._bias = p.bias_dph * DEG_PER_HOUR + self._bias_turn_on
        self.temperature_K = math.nan
        self.set_temperature(p.reference_temperature_K)
        self.set_noise(False)
        self._dt = None
        sf = self._sf_positive if initial_rate >= 0.0 else self._sf_negative
        self._x1 = sf * initial_rate + self._cubic * initial_rate ** 3 + self._bias_total
        self._x2 = 0.0
        self.output = self._x1

    def _prepare(self, dt: float) -> None:
        wn = 2.0 * math.pi * self.params.bandwidth_hz
        z = self.params.damping
        phi, gamma = zoh([[0.0, 1.0], [-wn * wn, -2.0 * z * wn]], [0.0, wn * wn], dt)
        (self._f11, self._f12), (self._f21, self._f22) = phi.tolist()
        self._g1, self._g2 = gamma[:, 0].tolist()
        self._dt = dt
        # the noise streams restart with the step: they run whether or not they are switched
        # on, so the noise after switching on depends only on the seed and the time
        self._noise.reset(dt)
        self._additive, self._scale, self._white = self._noise.blocks
        self._index = 0

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with true rate ``u`` (rad/s); return the reported rate (rad/s)."""
        if dt != self._dt:
            self._prepare(dt)
        i = self._index
        if i == self._noise.block:
            self._noise.refill()
            self._additive, self._scale, self._white = self._noise.blocks
            i = 0
        self._index = i + 1
        g = self._noise_gain
        sf = self._sf_positive if u >= 0.0 else self._sf_negative
        sensed = sf * u + self._bias_total
        if g:
            sensed += g * (sf * u * self._scale[i] + self._additive[i] + self._white[i])
        if self._cubic:
            sensed += self._cubic * u * u * u
        x1, x2 = self._x1, self._x2
        y = self._f11 * x1 + self._f12 * x2 + self._g1 * sensed
        self._x1 = y
        self._x2 = self._f21 * x1 + self._f22 * x2 + self._g2 * sensed
        if y > self._range:
            y = self._range
        elif y < -self._range:
            y = -self._range
        if self._quantum:
            y = self._quantum * round(y / self._quantum)
        self.output = y
        return y


def with_overrides(params: GyroParams, **changes) -> GyroParams:
    """A copy of ``params`` with some fields changed (validated)."""
    new = replace(params, **changes)
    new.validate()
    return new


