"""``pitchlab analyse``: a controller's stability margins, bandwidth and handling qualities at a scenario's trim.

:func:`analyse` designs (or loads) the controller as ``fly`` does, builds the linear channel
(:mod:`.model`), and gives:

- the broken loop at the servo input, its gain, phase and delay margins and crossovers, and
  the closed loop's attitude response ``theta / theta_cmd`` and its -3 dB bandwidth (linear);
- the same two responses measured in the nonlinear loop, a multisine injected at the servo
  input and on the command (:mod:`.injection`), with their coherence, and how far they depart
  from the linear prediction;
- in the aircraft, the airframe's short period and phugoid (linearisation and doublet), the
  closed loop's short period, and the handling qualities (:mod:`.handling`): MIL-STD-1797A's
  bandwidth and phase delay, CAP and damping, Gibson's dropback, and the Level.

The bench, with no airframe, gives the servo loop's margins and bandwidth and no modes or Level.

A controller kind without a linear model (an external peer: ``has_linear_model`` False) is
flown in the identification flights only: the band and the injection's amplitude are planned
from its :meth:`~pitchlab.controllers.kinds.ControllerKind.linear_stand_in` (the in-process PID
with the hello's gains), and the result holds what the flights measure (the identified
responses and the margins read off them) and the airframe's modes; every linear-only quantity
is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from pitchlab.core.errors import PitchlabError
from pitchlab.analysis import handling
from pitchlab.analysis.excitation import design, NYQUIST_FRACTION
from pitchlab.analysis.frequency import Margins, closed_loop_bandwidth, margins
from pitchlab.analysis.identify import Identified
from pitchlab.analysis.injection import COMMAND, SERVO, check_small_signal, fly_injection, identified
from pitchlab.analysis.model import ChannelModel, linear_channel
from pitchlab.analysis.modes import SHORT_PERIOD, Mode, doublet_modes, longitudinal_modes
from pitchlab.design.controllers import designed_controller, resolve_settings
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.plants import plant_kind
from pitchlab.controllers.registry import kind_of_spec

AGREEMENT_BAND_RAD_S = (0.3, 10.0)
"""Where the identified broken loop is compared with the linear one (issue 13's band)."""
COHERENCE_MIN = 0.9
"""Lines with at least this coherence count in the comparison."""
INJECTION_DEG = 0.2
"""Default RMS servo deflection the injection aims at, deg (chosen: small against the 1 deg
Ziegler-Nichols probe, large against the gyro's resolution)."""
MIN_INJECTION_DEG = 0.01
"""Smallest RMS servo deflection an injection may aim at, deg: its ~23 lines then carry about
0.003 deg each, 30 times the servo angle's stored resolution (1e-4 deg, docs/campaigns.md) and
thousands of times the integration and rounding noise of the flown values (about 2**-22 of a
few degrees of trim); below, nothing is identified (docs/analysis.md)."""
GRID_POINTS = 1500
"""Frequencies of the linear responses, log-spaced from 0.01 rad/s to 0.99 of the frame's Nyquist."""
DEFAULT_CATEGORY = "A"
"""Flight-phase category the Level is given for (A: precise tracking, the attitude hold's task)."""
STEP_RESPONSE_S = 20.0
"""Length of the step response the dropback is taken from, s."""
G0 = 9.80665
NO_LINEAR_MODEL = "no linear model"
"""What the outputs show where a linear-only value would be, for a controller without a linear model."""


@dataclass
class Analysis:
    """Everything :func:`analyse` found (module docstring).

    Attributes
    ----------
    scenario, settings, spec :
        What was analysed: the scenario, its run settings, the controller's parameters.
    controller : str
        The controller kind's name.
    model : ChannelModel
        The linear channel and the trim (for a controller without a linear model, the stand-in's:
        it plans the excitation only).
    omega : numpy.ndarray
        The linear responses' frequencies, rad/s.
    loop, attitude : numpy.ndarray or None
        Linear broken loop at the servo input and ``theta / theta_cmd``, complex; None without
        a linear model.
    margins : Margins or None
        Of the linear broken loop.
    bandwidth_rad_s : float or None
        The linear closed loop's -3 dB bandwidth (attitude), rad/s.
    loop_identified, attitude_identified : Identified or None
        Measured in the nonlinear loop, at the excitation's lines.
    injection : dict
        How the excitations were made (where, line amplitude, RMS, period, lines).
    agreement : dict
        The identified broken loop against the linear one over :data:`AGREEMENT_BAND_RAD_S`
        where the coherence is at least :data:`COHERENCE_MIN`.
    modes : list of Mode
        Airframe (linearisation, doublet) and closed-loop short period; empty on the bench.
    handling : dict or None
        Handling-qualities parameters and Levels; None on the bench.
    identified_margins : Margins or None
        Read off the identified broken loop's coherent lines.
    stand_in : dict or None
        For a controller without a linear model, what planned the excitation (``controller``,
        ``parameters``, ``note``); None when the controller's own linear model did.
    """

    scenario: object
    settings: object
    spec: object
    controller: str
    model: ChannelModel
    omega: np.ndarray
    loop: np.ndarray
    attitude: np.ndarray
    margins: Margins
    bandwidth_rad_s: float
    loop_identified: Identified | None = None
    attitude_identified: Identified | None = None
    injection: dict = field(default_factory=dict)
    agreement: dict = field(default_factory=dict)
    modes: list = field(default_factory=list)
    handling: dict | None = None
    identified_margins: Margins | None = None
    stand_in: dict | None = None

    @property
    def linear(self) -> bool:
        """Whether the controller's own linear model is in the result."""
        return self.stand_in is None


def frequency_grid(dt: float, points: int = GRID_POINTS) -> np.ndarray:
    """Log-spaced rad/s from 0.01 to 0.99 of the frame's Nyquist frequency, pi / dt."""
    return np.logspace(-2.0, math.log10(0.99 * math.pi / dt), points)


def default_band(m: Margins, dt: float, controller_every: int = 1) -> tuple[float, float]:
    """The identification band: a decade below the gain crossover (at most 0.3 rad/s) to five
    times it (at least 20 rad/s), capped below what the frame rate allows."""
    wc = m.gain_crossover if math.isfinite(m.gain_crossover) else 1.0
    top = 0.99 * NYQUIST_FRACTION * math.pi / (dt * controller_every)
    return min(0.25, wc / 10.0), min(max(20.0, 5.0 * wc), top)


def compare_responses(est: Identified, linear: np.ndarray, band=AGREEMENT_BAND_RAD_S,
                      coherence_min: float = COHERENCE_MIN) -> dict:
    """How an identified response departs from the linear one at its lines.

    Returns
    -------
    dict
        ``band_rad_s``, ``coherence_min``, ``lines_in_band``, ``lines_used`` (in band, coherence
        at least ``coherence_min``), ``max_gain_error_db`` and ``max_phase_error_deg`` over those
        (nan when none), and ``within_1db_5deg`` (bool).
    """
    err = est.response / linear
    gain_err = 20.0 * np.log10(np.abs(err))
    phase_err = np.degrees(np.angle(err))
    in_band = (est.omega >= band[0]) & (est.omega <= band[1])
    used = in_band & (est.coherence >= coherence_min)
    out = {"band_rad_s": list(band), "coherence_min": coherence_min, "lines_in_band": int(in_band.sum()),
           "lines_used": int(used.sum())}
    if used.any():
        out["max_gain_error_db"] = float(np.max(np.abs(gain_err[used])))
        out["max_phase_error_deg"] = float(np.max(np.abs(phase_err[used])))
    else:
        out["max_gain_error_db"] = out["max_phase_error_deg"] = math.nan
    out["within_1db_5deg"] = bool(used.any() and out["max_gain_error_db"] <= 1.0 and out["max_phase_error_deg"] <= 5.0)
    return out


def _injection_amplitude(model: ChannelModel, x, where: str, target_rad: float) -> float:
    """The line amplitude that makes the linear loop's RMS servo deflection ``target_rad``."""
    ch = model.channel
    col = 1 if where == SERVO else 0
    s = ch.response(x.omega, 5, col)  # servo angle
    per = math.sqrt(float(np.sum(np.abs(s) ** 2)) / 2.0)
    if not per > 0.0:
        raise PitchlabError(f"the injection at the {where} does not move the servo in the linear model")
    return target_rad / per


def closed_loop_short_period(model: ChannelModel, airframe_sp):
    """The closed loop's oscillatory pole pair nearest (in log frequency) the airframe's short
    period, as a Mode (source ``closed loop``); None when there is none."""
    poles = model.channel.closed_loop_poles()
    pairs = [p for p in poles if p.imag > 1e-6 and abs(p) < 0.5 * math.pi / model.channel.dt]
    if not pairs:
        return None
    best = min(pairs, key=lambda p: abs(math.log(abs(p) / airframe_sp.natural_frequency_rad_s)))
    return Mode.from_eigenvalue(SHORT_PERIOD, complex(best), "closed loop")


def n_per_alpha(lin) -> float:
    """n/alpha, g/rad, from the linearisation: ``V / (g T_theta2)`` with ``1/T_theta2`` taken as
    ``-d(alpha')/d(alpha)`` (the lift slope's term; thrust and pitch-rate terms neglected)."""
    v = lin.x0[lin.state_index("Vt")]
    i = lin.state_index("Alpha")
    return float(v * -lin.A[i, i] / G0)


def handling_qualities(model: ChannelModel, omega, attitude, modes, attitude_identified=None,
                       category: str = DEFAULT_CATEGORY) -> dict:
    """The handling-qualities parameters and Levels of a linear closed loop (module docstring)."""
    import control

    out: dict = {"category": category}
    try:
        bw = handling.pitch_bandwidth(omega, attitude)
        out.update(omega_bw_rad_s=bw.omega_bw, omega_bw_gain_rad_s=bw.omega_bw_gain,
                   omega_bw_phase_rad_s=bw.omega_bw_phase, omega_180_rad_s=bw.omega_180, tau_p_s=bw.tau_p)
        out["bandwidth_level"] = {c: handling.bandwidth_level(bw.omega_bw, bw.tau_p, c) for c in handling.BANDWIDTH_LIMITS}
    except ValueError as exc:
        out["bandwidth_error"] = str(exc)
        out["bandwidth_level"] = {}
    if attitude_identified is not None:
        good = attitude_identified.coherence >= COHERENCE_MIN
        try:
            bw_id = handling.pitch_bandwidth(attitude_identified.omega[good], attitude_identified.response[good])
            out["identified"] = {"omega_bw_rad_s": bw_id.omega_bw, "tau_p_s": bw_id.tau_p,
                                 "omega_180_rad_s": bw_id.omega_180}
        except ValueError as exc:
            out["identified"] = {"error": str(exc)}
    sp = next((m for m in modes if m.source == "closed loop"), None)
    lin = model.linearisation
    if sp is not None and lin is not None:
        na = n_per_alpha(lin)
        cap = handling.cap(sp.natural_frequency_rad_s, na)
        out.update(short_period_wn_rad_s=sp.natural_frequency_rad_s, short_period_zeta=sp.damping_ratio,
                   n_alpha_g_per_rad=na, cap_per_s2_g=cap)
        out["cap_level"] = {c: handling.cap_level(cap, c) for c in handling.CATEGORIES}
        out["damping_level"] = {c: handling.damping_level(sp.damping_ratio, c) for c in handling.CATEGORIES}
    sys = model.channel.closed_loop()
    t = np.arange(0.0, STEP_RESPONSE_S, model.channel.dt)
    step = control.forced_response(sys[0, 0], T=t, U=np.ones_like(t))
    try:
        db = handling.dropback(t, np.asarray(step.outputs).ravel())
        out.update(dropback_ratio_s=db.dropback_ratio, q_peak_ratio=db.q_peak_ratio,
                   dropback_region=handling.dropback_level(db.dropback_ratio, db.q_peak_ratio))
    except ValueError as exc:
        out["dropback_error"] = str(exc)
    levels = [out["bandwidth_level"].get(category)] + [out.get(k, {}).get(category) for k in ("cap_level", "damping_level")]
    levels = [lv for lv in levels if lv is not None]
    out["level"] = ("beyond" if "beyond" in levels else max(levels)) if levels else None
    return out


def analyse(scenario, controller: str | None = None, plant: str | None = None, *, band_rad_s=None,
            injection_deg: float = INJECTION_DEG, identify: bool = True, doublet: bool = True,
            category: str = DEFAULT_CATEGORY, gyro_preset: str | None = None, gyro_placement: str | None = None,
            seed: int | None = None, controller_rate_hz: float | None = None, fuzzy_reading: str | None = None,
            gains=None, params_file=None, root=None, models=None, progress=None, airframe=None,
            settings=None) -> Analysis:
    """Analyse a controller at a scenario's trim.

    Parameters
    ----------
    scenario : str or Scenario
        A name, a path or a :class:`~pitchlab.flight.scenarios.Scenario`; its trim is the operating point.
    controller, plant, gyro_preset, gyro_placement, seed, controller_rate_hz, fuzzy_reading :
        As for :func:`pitchlab.api.fly` (None: the scenario's, else the defaults).
    band_rad_s : (float, float), optional
        The identification band, rad/s (default :func:`default_band`).
    injection_deg : float
        RMS servo deflection the injections aim at in the linear loop, deg.
    identify : bool
        Measure the responses in the nonlinear loop (two flights); False: linear only.
    doublet : bool
        Check the airframe's modes against a doublet flown in the nonlinear model (aircraft).
    category : {"A", "B", "C"}
        Flight-phase category the Level is given for.
    gains, params_file :
        The controller's parameters, or an artefact to load (default: designed as ``fly`` does).
    progress : callable, optional
        ``progress(stage, fraction)``, as :func:`pitchlab.api.fly`'s.
    airframe : tuple, optional
        ``(airframe, linearisation)`` already made for this scenario (a campaign reuses it).
    settings : RunSettings, optional
        The run settings, already resolved for ``scenario`` (then the keyword overrides above are
        not read): a command resolves them once.

    Returns
    -------
    Analysis

    Raises
    ------
    PitchlabError
        One line: an untrimmable condition, a band the frame rate does not allow, an injection
        that takes the run out of the trim's neighbourhood, a controller without a small-signal
        description.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, root)
    if settings is None:
        settings = resolve_settings(sc, plant=plant, controller=controller, gyro_preset=gyro_preset,
                                    gyro_placement=gyro_placement, seed=seed, controller_rate_hz=controller_rate_hz,
                                    fuzzy_reading=fuzzy_reading)
    if category not in handling.CATEGORIES:
        raise PitchlabError(f"flight-phase category {category!r}: allowed {', '.join(handling.CATEGORIES)}")
    if not (math.isfinite(injection_deg) and injection_deg > 0):
        raise PitchlabError(f"injection {injection_deg!r} deg: must be a positive number")
    if injection_deg < MIN_INJECTION_DEG:
        raise PitchlabError(f"--injection-deg {injection_deg:g}: at least {MIN_INJECTION_DEG:g} deg; a smaller "
                            "injection's lines sink into the flown values' rounding and integration noise and "
                            "identify nothing (docs/analysis.md)")

    if models is None and plant_kind(settings.plant).needs_models:
        models = ModelCache(root)
    report = progress or (lambda stage, fraction: None)
    if gains is None:
        zn = lambda n, kc: report(f"Ziegler-Nichols trial {n}, Kc {kc:.3g}", 0.0)  # noqa: E731
        gains, _, _ = designed_controller(sc, settings.plant, settings.controller, root, models, zn, params_file,
                                          settings.fuzzy_reading)

    kind = kind_of_spec(gains, settings.controller)
    stand_in = None if kind.has_linear_model else kind.linear_stand_in(gains)
    if not kind.has_linear_model and not identify:
        raise PitchlabError(f"controller {kind.reference}: it has no linear model, so a linear-only analysis "
                            "(analyse --linear-only, compare --analyse's margins table) has nothing to report; "
                            "pitchlab analyse without --linear-only measures it in the nonlinear loop")
    report("linearising", 0.0)
    if stand_in is None:
        model = linear_channel(sc, settings, gains, root, models, airframe=airframe)
    else:  # the stand-in's linear model plans the excitation, nothing more
        model = linear_channel(sc, replace(settings, controller=stand_in[0]), stand_in[1], root, models,
                               airframe=airframe)
    ch = model.channel
    omega = frequency_grid(ch.dt)
    loop = ch.broken_loop(omega)
    attitude = ch.attitude_response(omega)
    m = margins(omega, loop)
    if stand_in is None:
        result = Analysis(sc, settings, gains, kind.name, model, omega, loop, attitude, m,
                          closed_loop_bandwidth(omega, attitude))
    else:
        result = Analysis(sc, settings, gains, kind.name, model, omega, None, None, None, None,
                          stand_in={"controller": stand_in[0], "parameters": stand_in[1].as_dict(),
                                    "note": f"{kind.reference} has no linear model: the identification band and "
                                            f"the injection amplitudes were planned from the in-process "
                                            f"{stand_in[0]} with these parameters (the hello's); every figure "
                                            "here is measured in the nonlinear loop with the external controller"})
    band = tuple(band_rad_s) if band_rad_s is not None else default_band(m, ch.dt, ch.controller_every)
    x = design(ch.dt, band, ch.dt * ch.controller_every)  # refused before any flight
    report("linearising", 1.0)
    lin = model.linearisation
    if lin is not None:
        result.modes = list(longitudinal_modes(lin))
        if doublet:
            report("doublet", 0.0)
            result.modes += doublet_modes(sc, root=root, models=models)
            report("doublet", 1.0)
        sp = closed_loop_short_period(model, result.modes[0]) if result.linear else None
        if sp is not None:
            result.modes.append(sp)
    if identify:
        limits = _limits(model, gains)
        runs = {}
        for where, stage in ((SERVO, "identifying the broken loop"), (COMMAND, "identifying the closed loop")):
            amplitude = _injection_amplitude(model, x, where, math.radians(injection_deg))
            xs = x.scaled(amplitude)
            run = fly_injection(sc, settings, gains, xs, where, root, models,
                                progress=lambda f, stage=stage: report(stage, f))
            check_small_signal(run, limits)
            runs[where] = identified(run, ch.ksa)
            result.injection[where] = {"line_amplitude": amplitude, "rms": xs.rms,
                                       "unit": "V" if where == SERVO else "rad", "period_s": xs.period_frames * ch.dt,
                                       "periods": xs.periods, "settle_periods": xs.settle_periods,
                                       "lines": len(xs.harmonics), "band_rad_s": [float(xs.omega[0]), float(xs.omega[-1])],
                                       "rms_servo_deflection_deg": injection_deg}
        result.loop_identified = runs[SERVO]
        result.attitude_identified = runs[COMMAND]
        if result.linear:
            result.agreement = compare_responses(runs[SERVO], ch.broken_loop(runs[SERVO].omega))
            result.agreement["attitude"] = compare_responses(runs[COMMAND], ch.attitude_response(runs[COMMAND].omega))
        good = runs[SERVO].coherence >= COHERENCE_MIN
        if good.sum() >= 2:
            result.identified_margins = margins(runs[SERVO].omega[good], runs[SERVO].response[good])
    if lin is not None:
        if result.linear:
            result.handling = handling_qualities(model, omega, attitude, result.modes, result.attitude_identified,
                                                 category)
        else:
            result.handling = identified_handling(result.attitude_identified, category)
    return result


def identified_handling(attitude_identified: Identified, category: str = DEFAULT_CATEGORY) -> dict:
    """The handling qualities measured in the nonlinear loop alone: the pitch-attitude bandwidth
    and phase delay of the identified ``theta / theta_cmd`` (its coherent lines). No Level: CAP,
    damping and dropback need the linear closed loop."""
    out: dict = {"category": category, "linear": NO_LINEAR_MODEL, "level": None}
    good = attitude_identified.coherence >= COHERENCE_MIN
    try:
        bw = handling.pitch_bandwidth(attitude_identified.omega[good], attitude_identified.response[good])
        out["identified"] = {"omega_bw_rad_s": bw.omega_bw, "tau_p_s": bw.tau_p, "omega_180_rad_s": bw.omega_180}
    except ValueError as exc:
        out["identified"] = {"error": str(exc)}
    return out


def _limits(model: ChannelModel, spec) -> dict:
    """The limits :func:`.injection.check_small_signal` checks a run against."""
    limit = getattr(getattr(spec, "base", spec), "output_limit_v", math.inf)
    return {"controller_output_v": float(limit), "ksa": model.channel.ksa,
            "rate_limit_dps": model.servo_rate_limit_dps, "travel_deg": model.servo_travel_deg}
