"""The "thesis", "datasheet" and "ideal" gyroscopes as physical parameter sets.

Each preset is the default design (:data:`.design.DEFAULT_DESIGN`) with a package, a drive
frequency, a read-out and a fault set. Where a preset must reproduce a figure, the physical
parameter that produces it is *solved for* from that figure (deterministically, at first use),
not typed in:

``thesis`` (Chapter 3's fault severity)
    Air package (Q 40 drive, 20 sense). The fixed drive frequency is solved so that the ISA
    temperature at 3084 m (268.10 K) raises the steady scale factor by 0.05 %, as Chapter 3
    reports: it sits 0.26 % above the sense resonance (inside the +-6 % flat drive region).
    Colder silicon is stiffer (E(T), kE = 60 ppm/K): the drive amplitude in the flat region
    falls with 1/k (+61.5 ppm/K of scale factor at T0) while the sense resonance climbs
    towards the drive (-121.9 ppm/K at T0); the net slope at T0 is -60.4 ppm/K, and as the
    resonance passes under the drive frequency on the way to 268.1 K the secant is
    -15.7 ppm/K: the cold device reads high.
    Read-out low-pass 50 Hz (findings.md), damping solved so that the whole chain overshoots
    a step by 5.19 %, the middle of Chapter 3's 4.53-5.85 %. Quadrature 0.05 deg/s (assumed,
    as the behavioural stand-in), demodulator phase exact at T0: zero bias at T0.
    Noise (findings.md, "Noise": the thesis's +-5 % at both rates needs noise proportional to
    the signal): drive-amplitude Gauss-Markov noise of 20 ms correlation, additive Gauss-Markov
    0.05 deg/s (both as the stand-in) and the data sheet's white floor 13.72 deg/h/sqrt(Hz);
    the drive-amplitude sigma is solved (stationary covariance of the whole chain, a
    continuous Lyapunov equation) so that on average over 12.5 and 33 deg/s 95 % of samples
    fall within +-5 % of the rate.

``datasheet`` (Table 2.1)
    Bias 56.18 deg/h: quadrature of 1 deg/s (assumed, as the stand-in) leaking through a
    demodulator phase error solved for it. Bias and scale-factor repeatability, asymmetry,
    non-linearity, range, resolution and noise floor as Table 2.1. The scale factor's
    temperature sensitivity, +1086.01 ppm/K, is made by the resonance: a sense Q of 40 (comb
    sense electrodes in slide-film air damping, like the drive's, instead of the default's
    squeeze-film plates at Q 20) and a drive solved to run 0.7 % below the sense resonance,
    so that warming (softer springs) lowers the sense resonance onto the drive (slope at T0:
    +55.5 ppm/K drive amplitude, +1001 ppm/K sense gain, +29.5 ppm/K demodulator phase). It cannot be
    reached at Q 20 (at most 660 ppm/K there, :func:`sensitivity_limit_ppm_per_K`). No
    Gauss-Markov noise (the data sheet gives none); low-pass damping solved as for "thesis".

``ideal``
    The thesis device with kE = 0 (a temperature-compensated material), no quadrature, no
    noise, no bias: only the dynamics of the sense mode and the read-out.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import numpy as np

from pitchlab.core.isa import isa_temperature_K
from pitchlab.core.units import DEG, DEG_PER_HOUR
from pitchlab.gyro.mems.design import DEFAULT_DESIGN, GyroDesign
from pitchlab.gyro.mems.device import Device, PhysicalParams
from pitchlab.gyro.mems.faults import Faults
from pitchlab.gyro.mems.readout import Readout
from pitchlab.gyro.mems.reduced import ReducedGyro

THESIS_ALTITUDE_M = 3084.0
"""The altitude of Chapter 3's temperature case (thesis)."""
THESIS_TEMPERATURE_K = isa_temperature_K(THESIS_ALTITUDE_M)
"""268.10 K, ISA at 3084 m."""
THESIS_TEMPERATURE_RISE = 0.0005
"""Chapter 3: temperature raised the response by 0.05 %."""
THESIS_OVERSHOOT_PCT = 0.5 * (4.53 + 5.85)
"""Chapter 3: 4.53 % to 5.85 % overshoot; the presets aim at the middle, 5.19 %."""
THESIS_NOISE_BAND = 0.05
"""Chapter 3: noise distorted the response by about +-5 %."""
THESIS_NOISE_FRACTION = 0.95
"""Read as 95 % of samples within the band."""
THESIS_NOISE_RATES_DPS = (12.5, 33.0)
"""The rates of Chapter 3's fault cases."""
DATASHEET_SF_SENSITIVITY_PPM_PER_K = 1086.01
"""Table 2.1: temperature sensitivity of the scale factor, ppm/degC."""
DATASHEET_BIAS_DPH = 56.18
"""Table 2.1: bias error, deg/h."""
DATASHEET_WHITE_DPH_RTHZ = 13.72
"""Table 2.1: noise floor, deg/h/sqrt(Hz)."""



# -- solvers --------------------------------------------------------------------------------

def solve_drive_ratio(params: PhysicalParams, target, bracket: tuple[float, float]) -> float:
    """The drive-frequency ratio in ``bracket`` at which ``target(device) = 0``, the rest of
    ``params`` kept."""
    def f(ratio: float) -> float:
        d = dataclasses.replace(params.design, drive_frequency_ratio=ratio)
        return target(Device(dataclasses.replace(params, design=d)))

    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import brentq

    return brentq(f, *bracket, xtol=1e-13)


def step_overshoot_pct(params: PhysicalParams, duration_s: float = 0.12, dt: float = 5e-5) -> float:
    """Overshoot of the reduced model's step response (noise off, T0), %."""
    ideal = dataclasses.replace(params, faults=Faults(), readout=dataclasses.replace(params.readout, resolution_dps=0.0))
    g = ReducedGyro(ideal)
    rate = 10.0 * DEG
    base = g.output
    peak = max(g.step(dt, rate) for _ in range(int(round(duration_s / dt))))
    return 100.0 * ((peak - base) / rate - 1.0)


def solve_lowpass_damping(params: PhysicalParams, overshoot_pct: float) -> float:
    """Low-pass damping ratio giving the whole chain ``overshoot_pct`` on a step."""
    def f(zeta: float) -> float:
        p = dataclasses.replace(params, readout=dataclasses.replace(params.readout, lowpass_damping=zeta))
        return step_overshoot_pct(p) - overshoot_pct

    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import brentq

    return brentq(f, 0.2, 1.2, xtol=1e-6)


def output_noise_std(params: PhysicalParams, rate_rad_s: float, scale_sigma: float | None = None) -> float:
    """Stationary standard deviation of the output error at a constant rate, rad/s.

    Continuous-time model: the two Gauss-Markov processes (3.36)-(3.38) and the white floor
    drive the sense envelope and the low-pass (the reduced model's linear part at T0); the
    covariance solves A P + P A^T + G Q G^T = 0.
    """
    f = params.faults
    sigma_s = f.gm_scale_sigma if scale_sigma is None else scale_sigma
    g = ReducedGyro(dataclasses.replace(params, faults=Faults(quadrature_dps=f.quadrature_dps)))
    env = g.device.reference.envelope()
    Ac, Bc = g._continuous(env["lam"], env["beta"], env["gamma"], env["d_c"], env["d_q"])
    b = Bc[:, 0]
    n = Ac.shape[0]
    tc = f.gm_correlation_time_s
    A = np.zeros((n + 2, n + 2))
    A[0, 0] = A[1, 1] = -1.0 / tc
    A[2:, 2:] = Ac
    A[2:, 0] = b * rate_rad_s
    A[2:, 1] = b
    Gm = np.zeros((n + 2, 3))
    Gm[0, 0] = Gm[1, 1] = 1.0
    Gm[2:, 2] = b
    Q = np.diag([2.0 * sigma_s ** 2 / tc, 2.0 * (f.gm_sigma_dps * DEG) ** 2 / tc,
                 (f.white_density_dph_rthz * DEG_PER_HOUR) ** 2])
    # imported here: a measured start-up cost, scipy.linalg is 0.13 s of pitchlab.cli's 0.75 s
    from scipy.linalg import solve_continuous_lyapunov

    P = solve_continuous_lyapunov(A, -Gm @ Q @ Gm.T)
    return math.sqrt(P[n, n])


def fraction_within(params: PhysicalParams, rate_dps: float, band: float = THESIS_NOISE_BAND,
                    scale_sigma: float | None = None) -> float:
    """Gaussian fraction of output samples within +-band of the rate (from :func:`output_noise_std`)."""
    # imported here: a measured start-up cost, scipy.special is part of scipy.optimize's 0.35 s
    from scipy.special import erf

    sd = output_noise_std(params, rate_dps * DEG, scale_sigma)
    return float(erf(band * rate_dps * DEG / (sd * math.sqrt(2.0))))


def solve_scale_noise(params: PhysicalParams) -> float:
    """Drive-amplitude Gauss-Markov sigma for the thesis's +-5 % (module docstring)."""
    def f(sigma: float) -> float:
        return np.mean([fraction_within(params, r, scale_sigma=sigma) for r in THESIS_NOISE_RATES_DPS]) - THESIS_NOISE_FRACTION

    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import brentq

    return brentq(f, 1e-4, 0.2, xtol=1e-9)


def sensitivity_limit_ppm_per_K(design: GyroDesign) -> float:
    """Largest scale-factor temperature sensitivity reachable by the drive frequency (0.9-1.1 w0)."""
    def s(r):
        d = dataclasses.replace(design, drive_frequency_ratio=r)
        return Device(PhysicalParams("limit", d)).temperature_sensitivity_ppm_per_K()["total"]
    return max(s(r) for r in np.linspace(0.95, 1.05, 401))


# -- the presets ----------------------------------------------------------------------------

def _thesis() -> PhysicalParams:
    faults = Faults(quadrature_dps=0.05, gm_sigma_dps=0.05, gm_correlation_time_s=0.02,
                    white_density_dph_rthz=DATASHEET_WHITE_DPH_RTHZ, gm_scale_sigma=0.025)
    # colder -> +0.05 %: the drive a little above the sense resonance
    params = PhysicalParams("thesis", dataclasses.replace(DEFAULT_DESIGN, name="thesis"),
                            Readout(lowpass_Hz=50.0), faults)
    ratio = solve_drive_ratio(
        params,
        lambda dev: dev.at(THESIS_TEMPERATURE_K).scale_factor_ratio - (1.0 + THESIS_TEMPERATURE_RISE),
        (1.0005, 1.01))
    params = dataclasses.replace(params, design=dataclasses.replace(params.design, drive_frequency_ratio=ratio))
    zeta = solve_lowpass_damping(params, THESIS_OVERSHOOT_PCT)
    params = dataclasses.replace(params, readout=dataclasses.replace(params.readout, lowpass_damping=zeta))
    sigma = solve_scale_noise(params)
    return dataclasses.replace(params, faults=dataclasses.replace(faults, gm_scale_sigma=sigma)).validate()


def _datasheet() -> PhysicalParams:
    quadrature_dps = 1.0
    design = dataclasses.replace(DEFAULT_DESIGN, name="datasheet", sense_quality_factor=40.0)
    # bias at T0 = -Wq tan(phase error): the quadrature leaks through the phase error, and
    # the in-phase gain (cos) is calibrated out
    phase_error = -math.atan2(DATASHEET_BIAS_DPH / 3600.0, quadrature_dps)
    faults = Faults(quadrature_dps=quadrature_dps, bias_repeatability_dph=65.59,
                    scale_factor_repeatability_ppm=14.36, asymmetry_pct=0.039, nonlinearity_pct_fs=0.5,
                    white_density_dph_rthz=DATASHEET_WHITE_DPH_RTHZ)
    readout = Readout(lowpass_Hz=50.0, demod_phase_error_rad=phase_error, range_dps=500.0, resolution_dps=0.008)
    params = PhysicalParams("datasheet", design, readout, faults)
    ratio = solve_drive_ratio(
        params,
        lambda dev: dev.temperature_sensitivity_ppm_per_K()["total"] - DATASHEET_SF_SENSITIVITY_PPM_PER_K,
        (0.985, 0.999))
    params = dataclasses.replace(params, design=dataclasses.replace(design, drive_frequency_ratio=ratio))
    zeta = solve_lowpass_damping(params, THESIS_OVERSHOOT_PCT)
    return dataclasses.replace(params, readout=dataclasses.replace(readout, lowpass_damping=zeta)).validate()


def _ideal() -> PhysicalParams:
    thesis = physical_params("thesis")
    design = dataclasses.replace(thesis.design, name="ideal", kE_per_K=0.0)
    return PhysicalParams("ideal", design, dataclasses.replace(thesis.readout, demod_phase_error_rad=0.0),
                          Faults()).validate()


_BUILDERS = {"thesis": _thesis, "datasheet": _datasheet, "ideal": _ideal}
"""How each preset of :data:`pitchlab.gyro.presets.GYRO_PRESETS` is solved (the registry
checks at import that it names each of these, and only these)."""
PRESET_NAMES = tuple(_BUILDERS)
"""The presets this module solves."""


@lru_cache(maxsize=None)
def physical_params(preset_name: str) -> PhysicalParams:
    """The parameter set of a preset (solved once per process, deterministically)."""
    if preset_name not in _BUILDERS:
        raise KeyError(f"unknown gyro preset {preset_name!r}; known: {', '.join(_BUILDERS)}")
    return _BUILDERS[preset_name]()


@lru_cache(maxsize=None)
def _device(preset_name: str) -> Device:
    return Device(physical_params(preset_name))


def make_physical_gyro(preset_name: str, seed: int = 0) -> ReducedGyro:
    """The in-loop physical gyro of a preset: the drop-in for :func:`pitchlab.gyro.presets.make_gyro`."""
    return ReducedGyro(physical_params(preset_name), seed=seed, device=_device(preset_name))
