"""A gyroscope device (design + read-out + faults) and its operating point at a temperature.

The operating point holds what both the full simulation and the reduced model need:

- the drive phasor ``Xd`` of the Coriolis-making coordinate at the fixed drive frequency wd
  (open-loop drive of amplitude F0; the drive block alone, the sense back-action on it being
  of relative order (W m / c)^2);
- the sense subsystem's transfer function from a force on the Coriolis coordinate to the
  pick-off coordinate, ``H(s)``, in modal form ``H(s) = sum_i R_i / (s - p_i)``;
- the complex envelope of the sense forcing: Coriolis ``Fc W`` with ``Fc = -2 j wd m Xd``
  and quadrature ``Fq = -kxy Xd``;
- the read-out calibration made at T0: reference phase ``phi_ref`` and the factor ``kappa``
  that turns the in-phase envelope (m) into the reported rate (rad/s).

Complex envelope (findings.md, "Gyroscope numbers"): with ``y = Re{Y e^(j wd t)}`` the sense
displacement envelope obeys ``Y(s) = H(s + j wd) F(s)``; its poles are ``p_i - j wd``. The
poles near ``+j wd`` give slow envelope modes, kept as states; those near ``-j wd`` rotate at
about ``-2 wd``, the image the demodulator's low-pass removes, and are replaced by their
quasi-static value ``R_i / (j wd - p_i)``. The steady state is then exact, ``H(j wd) F``,
and so is every slow pole (no "drop Y''" approximation).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

import numpy as np

from pitchlab.core.units import DEG
from pitchlab.gyro.mems.design import GyroDesign, drive_frequency_rad_s
from pitchlab.gyro.mems.faults import Faults
from pitchlab.gyro.mems.lumped import LumpedModel, lumped_model
from pitchlab.gyro.mems.readout import OutputStage, Readout


@dataclass(frozen=True)
class PhysicalParams:
    """A physical gyroscope parameter set: the in-loop model's ``params``.

    Attributes
    ----------
    name : str
    design : GyroDesign
    readout : Readout
    faults : Faults
    """

    name: str
    design: GyroDesign
    readout: Readout = field(default_factory=Readout)
    faults: Faults = field(default_factory=Faults)

    @property
    def reference_temperature_K(self) -> float:
        """T0 of the design (the calibration temperature), K."""
        return self.design.reference_temperature_K

    def validate(self) -> "PhysicalParams":
        problems = self.design.problems() + self.readout.problems() + self.faults.problems()
        if problems:
            raise ValueError(f"gyro parameters {self.name!r}: {problems[0]}")
        return self


@dataclass(frozen=True)
class SenseModes:
    """Modal form of the sense subsystem at one temperature (see module docstring).

    Attributes
    ----------
    poles : numpy.ndarray
        All poles p_i of H(s), rad/s (complex).
    residues : numpy.ndarray
        Residue R_i of the pick-off displacement per unit force on the Coriolis coordinate.
    slow : numpy.ndarray of bool
        Poles kept as envelope states (Im p_i > 0).
    """

    poles: np.ndarray
    residues: np.ndarray
    slow: np.ndarray

    def H(self, s: complex) -> complex:
        """H(s) from the modal sum."""
        return complex(np.sum(self.residues / (s - self.poles)))


def sense_modes(model: LumpedModel) -> SenseModes:
    """Poles and residues of the sense subsystem (force on the Coriolis coordinate in,
    pick-off displacement out), from the eigen-decomposition of its state matrix."""
    idx = list(model.sense_block)
    n = len(idx)
    Ms, Cs, Ks = (X[np.ix_(idx, idx)] for X in (model.M, model.C, model.K))
    Minv = np.linalg.inv(Ms)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Ks, -Minv @ Cs]])
    B = np.concatenate([np.zeros(n), Minv[:, idx.index(model.coriolis_index)]])
    C = np.zeros(2 * n)
    C[idx.index(model.detect_index)] = 1.0
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    residues = (C @ V) * (W @ B)
    order = np.argsort(lam.imag)
    lam, residues = lam[order], residues[order]
    return SenseModes(poles=lam, residues=residues, slow=lam.imag > 0.0)


@dataclass(frozen=True)
class Calibration:
    """What the read-out fixes at T0.

    Attributes
    ----------
    phi_ref_rad : float
        Demodulation reference phase: the in-phase channel at T0 plus the phase error.
    kappa_per_m : complex
        ``kappa e^(-j phi_ref)``: reported rate (rad/s) = Re{kappa_c Y} for an envelope Y (m).
    sensitivity_m_per_rad_s : float
        Sense displacement amplitude per unit rate at T0, m/(rad/s).
    output_gain : float
        Gain from the low-passed demodulator output to V_out (V/V) that gives the data-sheet
        scale factor at T0.
    """

    phi_ref_rad: float
    kappa_per_m: complex
    sensitivity_m_per_rad_s: float
    output_gain: float


class OperatingPoint:
    """A device at one temperature (see the module docstring)."""

    def __init__(self, params: PhysicalParams, temperature_K: float, calibration: Calibration | None = None):
        self.params = params
        self.temperature_K = float(temperature_K)
        d = params.design
        wd0 = _drive_frequency(d)
        m_c = d.m2_kg if d.topology == "2dof-drive" else d.m1_kg
        kxy0 = 2.0 * m_c * wd0 * params.faults.quadrature_dps * DEG
        self.quadrature_N_per_m_T0 = kxy0
        self.model = model = lumped_model(d, self.temperature_K, quadrature_N_per_m=kxy0)
        self.wd = wd = model.drive_frequency_rad_s
        di = list(model.drive_block)
        Md, Cd, Kd = (X[np.ix_(di, di)] for X in (model.M, model.C, model.K))
        Xblock = np.linalg.solve(Kd - wd * wd * Md + 1j * wd * Cd, model.drive_force[di].astype(complex))
        self.drive_phasors = Xblock
        self.Xd = complex(Xblock[di.index(model.drive_index)])
        ci, dj = model.coriolis_index, model.drive_index
        self.Fc = complex(-1j * wd * model.G[ci, dj] * self.Xd)     # per rad/s
        self.Fq = complex(-model.K[ci, dj] * self.Xd)
        self.modes = sense_modes(model)
        self.H_wd = self.modes.H(1j * wd)
        self.calibration = calibration if calibration is not None else self._calibrate()

    def _calibrate(self) -> Calibration:
        ro = self.params.readout
        y_rate = self.H_wd * self.Fc
        phi = cmath.phase(y_rate) + ro.demod_phase_error_rad
        sens = abs(y_rate)
        in_phase = sens * math.cos(ro.demod_phase_error_rad)
        kappa = 1.0 / in_phase
        gain = ro.scale_factor_V_per_rad_s / (ro.pickoff_gain_V_per_m * in_phase)
        return Calibration(phi_ref_rad=phi, kappa_per_m=kappa * cmath.exp(-1j * phi),
                           sensitivity_m_per_rad_s=sens, output_gain=gain)

    # -- steady-state figures -------------------------------------------------------------
    @property
    def scale_factor_ratio(self) -> float:
        """Steady-state scale factor over its T0 value (read-out calibrated at T0)."""
        return (self.calibration.kappa_per_m * self.H_wd * self.Fc).real

    @property
    def bias_rad_s(self) -> float:
        """Steady-state bias from quadrature leaking through the demodulator phase, rad/s."""
        return (self.calibration.kappa_per_m * self.H_wd * self.Fq).real

    def log_terms(self) -> dict[str, float]:
        """The factors of ln SF: drive amplitude, sense gain, demodulator phase (cos)."""
        y = self.H_wd * self.Fc
        return {"drive": math.log(abs(self.Xd)), "sense": math.log(abs(self.H_wd)),
                "phase": math.log(math.cos(cmath.phase(y) - self.calibration.phi_ref_rad))}

    # -- the complex-envelope model in rate units ----------------------------------------
    def envelope(self) -> dict:
        """Coefficients of the envelope model in rate units.

        Each slow mode i has a state ``Yh_i = kappa_c Y_i`` (rad/s, complex) with
        ``Yh_i' = lam_i Yh_i + beta_i W + gamma_i``; the demodulated in-phase signal is
        ``u = Re(sum Yh_i) + d_c W + d_q`` (rad/s).
        """
        kc = self.calibration.kappa_per_m
        wd = self.wd
        slow = self.modes.slow
        p, r = self.modes.poles, self.modes.residues
        lam = p[slow] - 1j * wd
        beta = kc * r[slow] * self.Fc
        gamma = kc * r[slow] * self.Fq
        fast = ~slow
        D = complex(np.sum(r[fast] / (1j * wd - p[fast])))
        return {"lam": lam, "beta": beta, "gamma": gamma,
                "d_c": (kc * D * self.Fc).real, "d_q": (kc * D * self.Fq).real}


def _drive_frequency(design: GyroDesign) -> float:
    return drive_frequency_rad_s(design)


class Device:
    """A parameter set with its T0 calibration; operating points cached by temperature."""

    def __init__(self, params: PhysicalParams):
        self.params = params.validate()
        self.reference = OperatingPoint(params, params.reference_temperature_K)
        self.calibration = self.reference.calibration
        self._cache: dict[float, OperatingPoint] = {params.reference_temperature_K: self.reference}

    def at(self, temperature_K: float) -> OperatingPoint:
        T = float(temperature_K)
        op = self._cache.get(T)
        if op is None:
            op = OperatingPoint(self.params, T, self.calibration)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[T] = op
        return op

    def output_stage(self, offset_rad_s: float = 0.0) -> OutputStage:
        """The output stage of this parameter set, with a turn-on offset added."""
        ro, f = self.params.readout, self.params.faults
        full_scale = ro.range_dps * DEG
        # max |x^3 - 3/4 x| on [-1, 1] is 1/4: the cubic's deviation from its best line
        cubic = 4.0 * f.nonlinearity_pct_fs / 100.0 / full_scale ** 2
        return OutputStage(asymmetry=f.asymmetry_pct / 200.0, cubic_per_rad2_s2=cubic,
                           offset_rad_s=offset_rad_s, range_rad_s=full_scale,
                           quantum_rad_s=ro.resolution_dps * DEG)

    def temperature_sensitivity_ppm_per_K(self, temperature_K: float | None = None, dT: float = 0.5) -> dict:
        """d ln SF / dT at ``temperature_K`` (default T0), ppm/K, and its three factors.

        The factors are central differences of :meth:`OperatingPoint.log_terms`: the drive
        amplitude |Xd|, the sense gain |H(j wd)| and the demodulator's cos(phase change).
        """
        T = self.params.reference_temperature_K if temperature_K is None else temperature_K
        hi, lo = self.at(T + dT), self.at(T - dT)
        th, tl = hi.log_terms(), lo.log_terms()
        out = {k: (th[k] - tl[k]) / (2.0 * dT) * 1e6 for k in th}
        out["total"] = (math.log(hi.scale_factor_ratio) - math.log(lo.scale_factor_ratio)) / (2.0 * dT) * 1e6
        out["kE_ppm_per_K"] = self.params.design.kE_per_K * 1e6
        return out
