"""Read-out electronics: capacitive pick-off, synchronous demodulation, low-pass, output stage.

Chain (both the full simulation and the reduced model)::

    y (m) -> [pick-off, V/m] -> v -> x 2 cos(wd t + phi_ref) -> [2nd-order low-pass]
          -> [output gain] -> V_out (15.7 mV per deg/s at T0) -> / nominal scale factor -> rad/s
          -> [output stage: asymmetry, cubic, offset, saturation, quantisation]

Choices (documented in docs/gyro.md):

- Pick-off: a differential parallel-plate capacitor read by a charge amplifier,
  ``v = Vb dC/dy y / Cf``: 50 electrode pairs of 100 um overlap in the 10 um structure, 2 um
  gaps, 5 V proof-mass bias, 1 pF feedback: dC/dy = 2 * 50 * e0 * (100 um * 10 um) / (2 um)^2
  = 2.21e-7 F/m, gain 1.11e6 V/m (1.1 mV per nm). The number only scales the raw signal
  (the output gain restores the data-sheet scale factor); it is reported in the summary.
- Demodulation against the drive reference ``2 cos(wd t + phi_ref)``: the reference phase is
  set once, at T0, to the phase of the sense response to a rate (the in-phase channel), plus
  an optional phase error. It is *not* re-tuned with temperature: a temperature change that
  moves the sense phase then lowers the in-phase gain (cos) and lets quadrature through
  (sin), as a real fixed-phase demodulator does.
- Low-pass: second order, unity DC gain, natural frequency ``lowpass_Hz`` (50 Hz, findings.md)
  and damping ``lowpass_damping``; it removes the 2 wd product of the demodulator (-80 dB at
  5 kHz) and sets, with the sense mode, the step response.
- Output gain: chosen at T0 so that the output is exactly the data-sheet scale factor
  15.7 mV/(deg/s) (Table 2.1); the reported rate is V_out divided by that nominal figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.core.units import DEG

EPSILON_0 = 8.8541878128e-12
"""Vacuum permittivity, F/m (CODATA 2018)."""


def parallel_plate_pickoff_gain(pairs: int = 50, overlap_m: float = 100e-6, thickness_m: float = 10e-6,
                                gap_m: float = 2e-6, bias_V: float = 5.0, feedback_F: float = 1e-12) -> float:
    """Gain of a differential parallel-plate pick-off with a charge amplifier, V/m.

    ``dC/dy = 2 N e0 A / g^2`` (both halves of the differential pair), ``v = Vb (dC/dy) y / Cf``.
    """
    dC_dy = 2.0 * pairs * EPSILON_0 * overlap_m * thickness_m / gap_m ** 2
    return bias_V * dC_dy / feedback_F


@dataclass(frozen=True)
class Readout:
    """The read-out electronics.

    Attributes
    ----------
    pickoff_gain_V_per_m : float
        Capacitive pick-off, V/m (:func:`parallel_plate_pickoff_gain`).
    demod_phase_error_rad : float
        Error of the demodulator's reference phase against the in-phase channel at T0, rad.
    lowpass_Hz : float
        Natural frequency of the 2nd-order output low-pass, Hz.
    lowpass_damping : float
        Its damping ratio.
    scale_factor_V_per_dps : float
        Output scale factor at T0, V/(deg/s). Table 2.1: 15.7 mV/(deg/s).
    range_dps : float
        Output saturation, deg/s. Table 2.1: +-500.
    resolution_dps : float
        Output quantum, deg/s (0: none). Table 2.1: 0.008.
    """

    pickoff_gain_V_per_m: float = parallel_plate_pickoff_gain()
    demod_phase_error_rad: float = 0.0
    lowpass_Hz: float = 50.0
    lowpass_damping: float = 0.7
    scale_factor_V_per_dps: float = 15.7e-3
    range_dps: float = 500.0
    resolution_dps: float = 0.0

    def problems(self) -> list[str]:
        out = []
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                out.append(f"{name}: {value} is not finite")
            elif name == "demod_phase_error_rad":
                if abs(value) >= math.pi / 2:
                    out.append(f"{name}: {value} must lie within +-pi/2")
            elif name == "resolution_dps":
                if value < 0.0:
                    out.append(f"{name}: {value} must not be negative")
            elif value <= 0.0:
                out.append(f"{name}: {value} must be positive")
        return out

    @property
    def scale_factor_V_per_rad_s(self) -> float:
        return self.scale_factor_V_per_dps / DEG

    def lowpass_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the low-pass, states [z, z'], unity DC gain."""
        wn = 2.0 * math.pi * self.lowpass_Hz
        A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * self.lowpass_damping * wn]])
        B = np.array([[0.0], [wn * wn]])
        C = np.array([[1.0, 0.0]])
        return A, B, C


@dataclass(frozen=True)
class OutputStage:
    """Static errors of the output, applied to the filtered rate (rad/s) in this order:
    asymmetry (gain 1 + a for positive, 1 - a for negative), cubic term, offset, saturation
    at +-range, quantisation to the resolution."""

    asymmetry: float = 0.0
    cubic_per_rad2_s2: float = 0.0
    offset_rad_s: float = 0.0
    range_rad_s: float = math.inf
    quantum_rad_s: float = 0.0

    def apply(self, y: float) -> float:
        """Scalar version (the in-loop model inlines the same arithmetic)."""
        y = y * (1.0 + self.asymmetry) if y >= 0.0 else y * (1.0 - self.asymmetry)
        y = y + self.cubic_per_rad2_s2 * y * y * y + self.offset_rad_s
        if y > self.range_rad_s:
            y = self.range_rad_s
        elif y < -self.range_rad_s:
            y = -self.range_rad_s
        if self.quantum_rad_s > 0.0:
            y = self.quantum_rad_s * round(y / self.quantum_rad_s)
        return y

    def apply_array(self, y: np.ndarray) -> np.ndarray:
        """Vectorised version for the full simulation (same arithmetic)."""
        y = np.where(y >= 0.0, y * (1.0 + self.asymmetry), y * (1.0 - self.asymmetry))
        y = y + self.cubic_per_rad2_s2 * y ** 3 + self.offset_rad_s
        y = np.clip(y, -self.range_rad_s, self.range_rad_s)
        if self.quantum_rad_s > 0.0:
            y = self.quantum_rad_s * np.round(y / self.quantum_rad_s)
        return y
