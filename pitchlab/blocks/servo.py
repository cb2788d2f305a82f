"""The DC elevator servo, thesis Eq. (4.4)-(4.19), stepped by an exact zero-order hold.

State x = [ia (A), theta_m (rad), omega_m (rad/s)] on the motor side, input Va (V):

    La dia/dt = Va - Ra ia - Kb omega_m
    J domega_m/dt = KT ia - B omega_m - (k_load / N^2) theta_m

The gear of ratio N turns the motor angle into the output angle theta = theta_m / N. The
last term is the restoring torque the output feels, ``k_load theta`` (N m at the output,
reflected through the gear): in the aircraft, the elevator's aerodynamic hinge moment, so
``k_load`` follows dynamic pressure. Without it the thesis's PI loop is type 2 and cannot
give Table 4.5's 4.5 % overshoot (findings.md).

The electrical time constant La/Ra (0.7 us for the default motor) is far shorter than a
frame, so the model is discretised exactly (matrix exponential, input held over the frame)
and rediscretised only when the load stiffness changes by more than ``rediscretise_tol``.
Travel limits are hard stops at the output; the rate limit clamps the output rate.

Dry (Coulomb) friction of the gear train, ``coulomb_friction_n_m`` at the motor, is applied
as Karnopp's stick-slip model: while the motor turns, a torque ``Tc`` opposes it (held over
the frame, an extra input of the exact discretisation); a motor that comes to rest within a
frame stops there, and stays stuck while the torque driving it, ``KT ia - (k_load / N^2)
theta_m``, is below ``Tc`` (Karnopp 1985, *J. Dyn. Syst. Meas. Control* 107(1)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.blocks.lti import GeneralExpm, expm, has_kernels, is_general, van_loan
from pitchlab.core.units import DEG


@dataclass(frozen=True)
class ServoParams:
    """DC servomotor, gear and limits. Motor-side SI units.

    The motor defaults are the classic laboratory DC motor of the University of Michigan
    *Control Tutorials for MATLAB and Simulink* (DC Motor Position: J 3.2284e-6 kg m^2,
    b 3.5077e-6 N m s, K 0.0274, R 4 ohm, L 2.75e-6 H); the thesis gives none.

    Attributes
    ----------
    resistance_ohm, inductance_h : float
        Ra, La.
    back_emf_v_s_per_rad, torque_n_m_per_a : float
        Kb, KT.
    inertia_kg_m2, viscous_n_m_s_per_rad : float
        J, B (motor side, including the gear).
    gear_ratio : float
        N, motor angle per output angle.
    travel_min_deg, travel_max_deg : float
        Output travel stops, deg.
    rate_limit_dps : float
        Output rate limit, deg/s (``inf`` for none).
    current_limit_a : float
        Armature current limit of the drive, A (``inf`` for none): it limits the motor's
        torque, as the thesis's clutch limits what the servo can force on the elevator.
        Applied by clamping the armature voltage to Kb omega +- Ra I_max, exact while the
        electrical time constant is far below a frame.
    coulomb_friction_n_m : float
        Dry friction torque of the gear train, referred to the motor shaft, N m (0: none).
    """

    resistance_ohm: float = 4.0
    inductance_h: float = 2.75e-6
    back_emf_v_s_per_rad: float = 0.0274
    torque_n_m_per_a: float = 0.0274
    inertia_kg_m2: float = 3.2284e-6
    viscous_n_m_s_per_rad: float = 3.5077e-6
    gear_ratio: float = 100.0
    travel_min_deg: float = -60.0
    travel_max_deg: float = 60.0
    rate_limit_dps: float = math.inf
    current_limit_a: float = math.inf
    coulomb_friction_n_m: float = 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first field that is not a valid number."""
        for field, value in self.__dict__.items():
            if math.isnan(value) or (math.isinf(value) and field not in ("rate_limit_dps", "current_limit_a")):
                raise ValueError(f"servo: {field} = {value} is not finite")
        for field in ("resistance_ohm", "inductance_h", "back_emf_v_s_per_rad", "torque_n_m_per_a",
                      "inertia_kg_m2", "gear_ratio", "rate_limit_dps", "current_limit_a"):
            if getattr(self, field) <= 0.0:
                raise ValueError(f"servo: {field} must be positive")
        for field in ("viscous_n_m_s_per_rad", "coulomb_friction_n_m"):
            if getattr(self, field) < 0.0:
                raise ValueError(f"servo: {field} must not be negative")
        if not self.travel_min_deg < self.travel_max_deg:
            raise ValueError("servo: travel_min_deg must be below travel_max_deg")


LOAD_ENTRY = (2, 1)
"""Where the load stiffness enters the servo's A (:func:`load_entry`): the motor's acceleration
per motor angle."""


def load_entry(params: ServoParams, load_stiffness_n_m_per_rad: float) -> float:
    """A's one entry that depends on the load, -k / (N^2 J), 1/s^2 (at :data:`LOAD_ENTRY`)."""
    n = params.gear_ratio
    return -load_stiffness_n_m_per_rad / (n * n * params.inertia_kg_m2)


def state_space(params: ServoParams, load_stiffness_n_m_per_rad: float = 0.0):
    """Continuous (A, B, C) of the servo, Eq. (4.16)-(4.19) with the load; C gives the output angle."""
    p = params
    n = p.gear_ratio
    a = np.array([
        [-p.resistance_ohm / p.inductance_h, 0.0, -p.back_emf_v_s_per_rad / p.inductance_h],
        [0.0, 0.0, 1.0],
        [p.torque_n_m_per_a / p.inertia_kg_m2, load_entry(p, load_stiffness_n_m_per_rad),
         -p.viscous_n_m_s_per_rad / p.inertia_kg_m2],
    ])
    b = np.array([[1.0 / p.inductance_h], [0.0], [0.0]])
    c = np.array([[0.0, 1.0 / n, 0.0]])
    return a, b, c


class DCServo:
    """Armature voltage (V) in, output angle (rad) out.

    Parameters
    ----------
    params : ServoParams
    load_stiffness_n_m_per_rad : float
        Initial restoring stiffness at the output, N m/rad.
    rediscretise_tol : float
        Relative change of the load stiffness that triggers a new discretisation.
    """

    def __init__(self, params: ServoParams, load_stiffness_n_m_per_rad: float = 0.0,
                 rediscretise_tol: float = 0.01):
        params.validate()
        self.params = params
        self.rediscretise_tol = rediscretise_tol
        self._n = params.gear_ratio
        self._theta_min = params.travel_min_deg * DEG * self._n
        self._theta_max = params.travel_max_deg * DEG * self._n
        self._omega_max = params.rate_limit_dps * DEG * self._n
        self._v_band = params.resistance_ohm * params.current_limit_a
        self._current_limited = math.isfinite(self._v_band)
        self._kb = params.back_emf_v_s_per_rad
        self._friction = params.coulomb_friction_n_m
        # what step() reads every frame, in one tuple (one attribute read, unpacked to locals)
        self._limits = (self._omega_max, self._theta_min, self._theta_max, self._n, self._current_limited,
                        self._kb, self._v_band, self._friction > 0.0)
        self._dt = None
        self._scaled_dt = None
        self._k_discretised = None
        self._k_low = self._k_high = math.nan
        self.load_stiffness = float(load_stiffness_n_m_per_rad)
        self.reset()

    def set_load_stiffness(self, k_n_m_per_rad: float) -> None:
        """Set the restoring stiffness at the output, N m/rad (hinge moment per deflection)."""
        self.load_stiffness = k_n_m_per_rad

    def reset(self) -> None:
        self.stuck = self._friction > 0.0
        self.current_a = 0.0
        self._theta_m = 0.0
        self._omega_m = 0.0
        self.output = 0.0
        self.rate = 0.0
        self.voltage = 0.0
        self.at_stop = False

    def _discretise(self, dt: float) -> None:
        """The exact zero-order hold at the current load: Phi and Gamma of the armature voltage
        and of the friction torque, from one exponential of Van Loan's matrix ``[[A, B, T], [0]] dt``
        (:func:`pitchlab.blocks.lti.zoh`). Only A's load entry changes from one call to the next:
        the rest of the scaled matrix is kept, and that entry scaled as ``zoh`` scales it."""
        if dt != self._scaled_dt:
            a, b, _ = state_space(self.params, 0.0)
            torque_input = np.array([[0.0], [0.0], [1.0 / self.params.inertia_kg_m2]])
            self._scaled = van_loan(a, np.hstack([b, torque_input])) * dt
            # general whatever the load entry (A's corner entries are nonzero): a kept buffer then
            self._exp = GeneralExpm(5) if has_kernels() and is_general(self._scaled) else None
            p = self.params
            self._stuck_decay = math.exp(-p.resistance_ohm / p.inductance_h * dt)
            self._scaled_dt = dt
        entry = load_entry(self.params, self.load_stiffness) * dt
        if self._exp is not None:
            m = self._exp.matrix
            m[...] = self._scaled
            m[LOAD_ENTRY] = entry
            e = self._exp()
        else:
            m = self._scaled.copy()
            m[LOAD_ENTRY] = entry
            e = expm(m)
        (p00, p01, p02, g0, f0), (p10, p11, p12, g1, f1), (p20, p21, p22, g2, f2) = e[:3].tolist()
        self._coefficients = (p00, p01, p02, p10, p11, p12, p20, p21, p22, g0, g1, g2)
        self._torque_gains = (f0, f1, f2)
        self._dt = dt
        k = self.load_stiffness
        self._k_discretised = k
        band = self.rediscretise_tol * max(abs(k), 1e-12)
        self._k_low, self._k_high = k - band, k + band

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with armature voltage ``u`` (V); return the output angle (rad)."""
        k = self.load_stiffness
        if not (self._k_low <= k <= self._k_high) or dt != self._dt:
            self._discretise(dt)
        p00, p01, p02, p10, p11, p12, p20, p21, p22, g0, g1, g2 = self._coefficients
        omega_max, theta_min, theta_max, n, current_limited, kb, v_band, friction = self._limits
        i, th, om = self.current_a, self._theta_m, self._omega_m
        if current_limited:
            back_emf = kb * om
            if u > back_emf + v_band:
                u = back_emf + v_band
            elif u < back_emf - v_band:
                u = back_emf - v_band
        self.voltage = u
        if friction:
            i_new, th_new, om_new = self._step_with_friction(u, i, th, om)
        else:
            i_new = p00 * i + p01 * th + p02 * om + g0 * u
            th_new = p10 * i + p11 * th + p12 * om + g1 * u
            om_new = p20 * i + p21 * th + p22 * om + g2 * u
        at_stop = False
        if not (-omega_max <= om_new <= omega_max and theta_min < th_new < theta_max):
            if om_new > omega_max or om_new < -omega_max:
                # rate limit: the output moves at most omega_max dt in a frame
                om_new = omega_max if om_new > 0.0 else -omega_max
                step_limit = omega_max * dt
                if th_new - th > step_limit:
                    th_new = th + step_limit
                elif th_new - th < -step_limit:
                    th_new = th - step_limit
            if th_new >= theta_max:
                th_new = theta_max
                at_stop = True
                if om_new > 0.0:
                    om_new = 0.0
            elif th_new <= theta_min:
                th_new = theta_min
                at_stop = True
                if om_new < 0.0:
                    om_new = 0.0
        self.current_a, self._theta_m, self._omega_m = i_new, th_new, om_new
        self.at_stop = at_stop
        if at_stop and friction and om_new == 0.0:
            self.stuck = True
        self.rate = om_new / n
        output = self.output = th_new / n
        return output

    def _step_with_friction(self, u: float, i: float, th: float, om: float) -> tuple[float, float, float]:
        """One frame of the Karnopp stick-slip model (module docstring): (ia, theta_m, omega_m)."""
        p = self.params
        tc = self._friction
        if self.stuck:
            drive = p.torque_n_m_per_a * i - self.load_stiffness / (self._n * self._n) * th
            if abs(drive) <= tc:
                # held: only the armature current moves, La dia/dt = Va - Ra ia
                steady = u / p.resistance_ohm
                return steady + (i - steady) * self._stuck_decay, th, 0.0
            direction = 1.0 if drive > 0.0 else -1.0
        else:
            direction = 1.0 if om > 0.0 else -1.0
        p00, p01, p02, p10, p11, p12, p20, p21, p22, g0, g1, g2 = self._coefficients
        f0, f1, f2 = self._torque_gains
        torque = -direction * tc
        i_new = p00 * i + p01 * th + p02 * om + g0 * u + f0 * torque
        th_new = p10 * i + p11 * th + p12 * om + g1 * u + f1 * torque
        om_new = p20 * i + p21 * th + p22 * om + g2 * u + f2 * torque
        self.stuck = om_new * direction <= 0.0
        if self.stuck:  # came to rest within the frame
            om_new = 0.0
        return i_new, th_new, om_new
