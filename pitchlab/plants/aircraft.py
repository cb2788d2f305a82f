"""JSBSim plant: an aircraft profile's model trimmed in wings-level flight, elevator driven by the channel.

At engagement the aircraft is put at its initial conditions, the profile's trim controls set,
the engine started, trimmed with ``simulation/do_simple_trim`` (the trim writes the trim path,
``fcs/pitch-trim-cmd-norm``), and the wing leveler engaged (the profile's
``roll_engage_property``). The servo's output then adds to the trim deflection through
``pitchlab/servo/elevator-delta-rad``; the flight control system clips the sum to the
elevator's travel (the profile's; c172x: -28/+23 deg, Cessna 172P Information Manual).

The servo feels the elevator's hinge moment, H = qbar S_e c_e Ch_delta delta, as a
restoring stiffness qbar S_e c_e |Ch_delta| that follows dynamic pressure every frame.
"""

from __future__ import annotations

import math
import re
import socket
from dataclasses import replace
from pathlib import Path

from pitchlab.core import jsbsim_properties as P
from pitchlab.plants.envelope import EnvelopeLimits
from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_files import flightgear_directive
from pitchlab.blocks.servo import ServoParams
from pitchlab.core.units import DEG, FT, KT, PSF_TO_PA, RANKINE_TO_KELVIN
from pitchlab.plants.base import PlantSample, TrimError  # noqa: F401 - TrimError re-exported
from pitchlab.plants.bench import BENCH
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.plants.profiles import AircraftProfile, envelope_limits, hinge_params, load_profile
from pitchlab.plants.hinge import HingeParams  # noqa: F401 - re-exported

EXTRA_COLUMNS = ("elevator_deg", "cas_kts", "alpha_deg", "altitude_m", "load_factor_g", "phi_deg", "qbar_pa")
COLUMN_PLACES = {"elevator_deg": 4, "cas_kts": 4, "alpha_deg": 4, "altitude_m": 3, "load_factor_g": 5, "phi_deg": 4,
                 "qbar_pa": 2}
"""Decimal places the campaign store keeps of each of :data:`EXTRA_COLUMNS` (docs/campaigns.md)."""

ELEVATOR_TRAVEL_DEG = (-28.0, 23.0)
"""c172x's elevator travel, JSBSim sign (trailing edge down positive): 28 deg up, 23 deg down
(its profile's ``[elevator] travel_deg``; other aircraft take theirs from their profile)."""


HINGE = HingeParams()

REFERENCE_QBAR_PA = 0.5 * 1.225 * (100.0 * KT) ** 2
"""Dynamic pressure at 100 KCAS, Pa: the cruise the aircraft servo is geared for."""


def aircraft_servo_params(hinge: HingeParams = HINGE, bench=BENCH, gearing_cas_kt: float = 100.0,
                          current_limit_a: float = 2.0, rate_limit_dps: float = 60.0) -> ServoParams:
    """The bench's motor, geared so that at 100 KCAS the hinge stiffness it feels (reflected
    to the motor) equals the bench's load: the aircraft servo then behaves at cruise as the
    calibrated bench does. Output rate limited to 60 deg/s (assumed, typical of
    electromechanical autopilot servos). Without the bench's dry friction: that was identified
    from the thesis's bench alone (docs/bench_calibration.md), and in the aircraft's loop, whose
    Ziegler-Nichols gains come from its own oscillation, it makes a stick-slip limit cycle (PI on
    the 12.5 deg case: 10.4 deg final error with it, measured)."""
    base = bench.servo
    qbar = 0.5 * 1.225 * (gearing_cas_kt * KT) ** 2  # sea-level density: a calibrated airspeed
    ratio = base.gear_ratio * math.sqrt(hinge.stiffness(qbar) / bench.load_stiffness_n_m_per_rad)
    return replace(base, gear_ratio=ratio, travel_min_deg=-90.0, travel_max_deg=90.0, rate_limit_dps=rate_limit_dps,
                   current_limit_a=current_limit_a, coulomb_friction_n_m=0.0)


def profile_servo_params(profile: AircraftProfile, bench=BENCH) -> ServoParams:
    """:func:`aircraft_servo_params` with the profile's hinge geometry, gearing and limits."""
    return aircraft_servo_params(hinge_params(profile), bench, profile.gearing_cas_kt.value,
                                 profile.current_limit_a.value, profile.rate_limit_dps.value)


class AircraftPlant:
    """An aircraft profile's model in JSBSim.

    Parameters
    ----------
    aircraft, initialize : str
        Aircraft profile (or alias) and condition names (``aircraft/NAME/pitchlab.toml``).
    dt_s : float
        Frame step, s (JSBSim's dt).
    root : Path, optional
        Project root.
    hinge : HingeParams, optional
        Default: the profile's.
    models : ModelCache, optional
        Where to take a loaded model from for reuse (workers keep one cache); default: a
        fresh model.
    limits : EnvelopeLimits, optional
        What the plant flags for the envelope monitor; default: the profile's.
    """

    name = "aircraft"
    EXTRA_COLUMNS = EXTRA_COLUMNS
    AIR_DATA = ("alpha_rad", "cas_m_s", "qbar_pa", "altitude_m")
    """What :meth:`air_data` gives (:data:`pitchlab.controllers.bus.AIR_DATA_SIGNALS`)."""

    def __init__(self, aircraft: str, initialize: str, dt_s: float, root: Path | None = None,
                 hinge: HingeParams | None = None, models: ModelCache | None = None,
                 limits: EnvelopeLimits | None = None, ic_overrides: tuple = ()):
        import jsbsim

        self.stop_hold_limit_s = math.inf  # an aircraft may hold its elevator at a stop (its envelope watches)
        self.FAILURES = (jsbsim.BaseError,)  # what pitchlab.flight.run.simulate ends a run with status error on
        self.profile = profile = load_profile(aircraft, root)
        aircraft = profile.name
        hinge = hinge_params(profile) if hinge is None else hinge
        limits = envelope_limits(profile) if limits is None else limits
        self.limits = limits
        self.frame_dt_s = dt_s
        self.aircraft = aircraft
        self.initialize = initialize
        self.hinge = hinge
        self.root = root
        models = models if models is not None else ModelCache(root)
        self.fdm = models.get(aircraft, initialize, dt_s, ic_overrides)
        self._pristine = models.pristine_values(self.fdm)
        self.fdm.set_dt(dt_s)
        manager = self.fdm.get_property_manager()
        self._manager = manager

        def node(name):
            if not re.fullmatch(P.PROPERTY_NAME_PATTERN, name):  # JSBSim aborts on such a path
                raise PitchlabError(f"{name!r} is not a JSBSim property name")
            n = manager.get_node(name, False)
            if n is None:
                raise PitchlabError(f"aircraft {aircraft!r} has no property {name!r}")
            return n

        self._node = node
        self._theta = node(P.THETA_RAD).get_double_value
        self._phi = node(P.PHI_RAD).get_double_value
        self._q = node(P.Q_RAD_S).get_double_value
        self._alpha = node(P.ALPHA_RAD).get_double_value
        self._qbar = node(P.QBAR_PSF).get_double_value
        self._vc = node(P.VC_KTS).get_double_value
        self._h = node(P.H_SL_FT).get_double_value
        self._h_agl = node(P.H_AGL_FT).get_double_value
        self._nz = node(P.NZ_G).get_double_value
        self._t_r = node(P.AMBIENT_T_R).get_double_value
        self._elevator = node(P.ELEVATOR_POS_RAD).get_double_value
        self._set_servo = node(P.SERVO_ELEVATOR_DELTA_RAD).set_double_value
        self._run = self.fdm.run
        self._travel_deg = profile.travel_deg
        self._travel_rad = (self._travel_deg[0] * DEG, self._travel_deg[1] * DEG)
        self._roll_on = node(profile.roll_engage_property).set_double_value
        self._trim_controls = [(node(name).set_double_value, value) for name, value in profile.trim_controls]
        self.trim: dict = {}
        self._stream_rate_hz = None
        self._held = None  # hold_trim: True, or the error the trim met
        self._sample = PlantSample(0.0, 0.0, 288.15, 0.0)
        self._stiffness_per_psf = hinge.stiffness(PSF_TO_PA)
        lim = limits
        self._alpha_watch = lim.alpha_stall_rad - lim.alpha_margin_rad
        self._vs = lim.stall_speed_kcas
        self._nz_low, self._nz_high = lim.load_factor_min_g, lim.load_factor_max_g
        self._attitude_max = lim.attitude_max_rad
        margin = 1e-9
        self._elevator_low, self._elevator_high = self._travel_rad[0] + margin, self._travel_rad[1] - margin
        self._frame = self._make_frame()
        if type(self).step is AircraftPlant._stepped:  # one Python call a frame fewer than the method;
            self.step = self._frame  # a subclass's (or a test's) own step is kept

    def engage(self, seed: int = 0) -> float:
        """Reset, trim and engage; JSBSim's random generator (turbulence) is seeded with ``seed``.

        After :meth:`hold_trim` the held trim is taken instead (once: the next engagement trims
        again), and the error the trim met, if any, is raised again.
        """
        held, self._held = self._held, None
        if held is None:
            self._trim_model()
        elif held is not True:
            raise held
        fdm = self.fdm
        self._roll_on(1.0)
        fdm[P.RANDOM_SEED] = int(seed) % 2_147_483_647
        self.trim = {
            "theta_deg": self._theta() / DEG,
            "alpha_deg": self._alpha() / DEG,
            "elevator_deg": self._elevator() / DEG,
            "pitch_trim_cmd_norm": fdm[P.PITCH_TRIM_CMD_NORM],
            "throttle_cmd_norm": fdm[P.THROTTLE_CMD_NORM],
            "cas_kts": self._vc(),
            "altitude_m": self._h() * FT,
            "qbar_pa": self._qbar() * PSF_TO_PA,
            "ambient_K": self._t_r() * RANKINE_TO_KELVIN,
        }
        self._trim_elevator_rad = self._elevator()
        self._update_sample()
        return self._sample.theta_rad

    def hold_trim(self) -> None:
        """Reset and trim now, and keep that state for the next :meth:`engage` (which then skips
        the trim): a process forked after this call engages without trimming
        (:mod:`pitchlab.plants.snapshot`). A trim that fails is kept too, to be raised there."""
        try:
            self._trim_model()
        except Exception as exc:  # noqa: BLE001 - TrimError or the plant's FAILURES, raised by engage
            self._held = exc
        else:
            self._held = True

    def _trim_model(self) -> None:
        """What every engagement starts with: the model reset to its initial conditions, trimmed."""
        fdm = self.fdm
        for name, value in self._pristine.items():  # what earlier scenarios set
            fdm[name] = value
        self._set_servo(0.0)
        for name, default in P.SCENARIO_PROPERTIES.items():
            self._node(name).set_double_value(0.0 if default is None else default)
        self._roll_on(0.0)
        # the model holds this plant's initial conditions (ModelCache); a reused one must
        # forget its previous run: reset every model's state (engine temperatures, FCS
        # integrators, tanks), not only the position
        for control in P.TRIMMED_CONTROLS:  # the trim starts from the controls it finds
            fdm[control] = 0.0
        fdm.reset_to_initial_conditions(0)
        for set_control, value in self._trim_controls:  # the profile's (propeller, gear, ...)
            set_control(value)
        fdm[P.SET_RUNNING] = -1
        fdm.run_ic()
        try:
            fdm[P.DO_SIMPLE_TRIM] = 1
        except Exception as exc:  # jsbsim.TrimFailureError
            note = self.profile.condition_note(self.initialize)
            raise TrimError(f"aircraft {self.aircraft} cannot trim at condition {self.initialize}"
                            f"{' (' + note + ')' if note else ''}: JSBSim: {' '.join(str(exc).split())}") from None

    def stream_flightgear(self, host: str, port: int, rate_hz: float) -> None:
        """Stream the flight to FlightGear from now on: JSBSim's own FLIGHTGEAR output (native-FDM
        packets over UDP to ``host:port``, ``rate_hz`` a second). The model keeps it for its life:
        give such a run a fresh model, not a shared :class:`ModelCache`'s."""
        try:
            address = socket.gethostbyname(host)
        except (OSError, UnicodeError) as exc:
            raise PitchlabError(f"--flightgear {host}:{port}: cannot resolve {host!r}: {exc}") from None
        with flightgear_directive(address, port, rate_hz) as path:
            if not self.fdm.set_output_directive(str(path)):
                raise PitchlabError(f"--flightgear {host}:{port}: JSBSim refused the FLIGHTGEAR output")
        self.fdm.enable_output()
        self._stream_rate_hz = float(rate_hz)

    def set_frame_dt(self, dt_s: float) -> None:
        """Change the frame step (JSBSim's dt), keeping a FlightGear stream's rate in Hz."""
        self.fdm.set_dt(dt_s)
        self.frame_dt_s = dt_s
        if self._stream_rate_hz is not None:
            self.fdm[P.OUTPUT_RATE_HZ] = self._stream_rate_hz

    def node(self, name: str):
        """(getter, setter) of a JSBSim property; its fresh-model value is remembered, so the
        next engagement restores it."""
        n = self._node(name)
        if name not in self._pristine and name not in P.SCENARIO_PROPERTIES:
            self._pristine[name] = n.get_double_value()
        return n.get_double_value, n.set_double_value

    def servo_travel_deg(self) -> tuple[float, float]:
        # servo nose-up positive = elevator trailing edge up = JSBSim negative
        trim = self._trim_elevator_rad / DEG
        return trim - self._travel_deg[1], trim - self._travel_deg[0]

    def air_data(self) -> dict:
        """SI air data of the current frame: angle of attack (rad), calibrated airspeed (m/s),
        dynamic pressure (Pa), altitude above sea level (m)."""
        _, vc, alpha, h, _, _, qbar = self._sample.raw
        return {"alpha_rad": alpha, "cas_m_s": vc * KT, "qbar_pa": qbar * PSF_TO_PA, "altitude_m": h * FT}

    def _update_sample(self) -> None:
        self._frame(0.0, 0.0, 0.0, False)

    def _make_frame(self):
        """The frame (the servo's deflection written, JSBSim run, the state read; with
        ``advance`` False, only the read), as a closure over the property getters (a frame's
        budget is a few microseconds: closure variables are the fastest Python lookups)."""
        s = self._sample
        set_servo, run = self._set_servo, self._run
        theta_of, q_of, phi_of, alpha_of = self._theta, self._q, self._phi, self._alpha
        qbar_of, vc_of, nz_of, h_of, h_agl_of = self._qbar, self._vc, self._nz, self._h, self._h_agl
        t_of, elevator_of = self._t_r, self._elevator
        k_per_psf = self._stiffness_per_psf
        alpha_watch, vs = self._alpha_watch, self._vs
        nz_low, nz_high = self._nz_low, self._nz_high
        att = self._attitude_max
        el_low, el_high = self._elevator_low, self._elevator_high
        r_to_k = RANKINE_TO_KELVIN

        def frame(dt: float, servo_angle_rad: float, servo_rate_rad_s: float, advance: bool = True) -> None:
            if advance:
                set_servo(-servo_angle_rad)
                run()
            theta = theta_of()
            phi = phi_of()
            alpha = alpha_of()
            qbar = qbar_of()
            vc = vc_of()
            nz = nz_of()
            elevator = elevator_of()
            s.theta_rad = theta
            s.q_rad_s = q_of()
            s.ambient_K = t_of() * r_to_k
            s.load_stiffness = qbar * k_per_psf
            s.raw = (elevator, vc, alpha, h_of(), nz, phi, qbar)
            # one chained comparison: False for any limit approached or any NaN
            s.in_envelope = (alpha_watch > alpha and vc > vs and nz_low < nz < nz_high and -att < theta < att
                             and -att < phi < att and el_low < elevator < el_high and h_agl_of() > 0.0)

        return frame

    def sample(self) -> PlantSample:
        return self._sample

    def _stepped(self, dt: float, servo_angle_rad: float, servo_rate_rad_s: float) -> None:
        # (replaced per instance by the closure it calls, unless a subclass has its own step)
        self._frame(dt, servo_angle_rad, servo_rate_rad_s)

    step = _stepped

    @staticmethod
    def convert_raw(columns: dict) -> None:
        """Turn the raw JSBSim columns of the time history into ``EXTRA_COLUMNS`` units, in place."""
        columns["elevator_deg"] = columns["elevator_deg"] / DEG
        columns["alpha_deg"] = columns["alpha_deg"] / DEG
        columns["altitude_m"] = columns["altitude_m"] * FT
        columns["phi_deg"] = columns["phi_deg"] / DEG
        columns["qbar_pa"] = columns["qbar_pa"] * PSF_TO_PA

    def check(self, envelope) -> None:
        elevator, vc, alpha, _, nz, phi, _ = self._sample.raw
        envelope.check_aircraft(self._sample.theta_rad, phi, alpha, vc, nz, self._h_agl() * FT, elevator,
                                self._travel_rad)

