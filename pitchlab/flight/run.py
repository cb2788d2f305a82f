"""A run: one scenario flown by one channel on one plant, a frame at a time.

:func:`simulate` builds the plant and the channel, engages the plant (trim), and steps
everything at the scenario's frame rate: scenario events write their properties, the plant
is sampled and checked against its envelope, the channel steps, the plant steps. It returns
a :class:`RunResult`: the time history as a DataFrame indexed by ``time_s``, and a status.
A run that ends in trouble stops there, keeps its history up to that frame, and carries the
status and its time; it is never ``ok``. An error JSBSim reports during a run (a failed trim, a
``jsbsim.BaseError``: the plant's ``FAILURES``) is such trouble: status ``error``, with
JSBSim's message.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from pitchlab import __version__
from pitchlab.core import jsbsim_properties as P
from pitchlab.flight.channel import PitchChannel
from pitchlab.flight.live import LiveRun
from pitchlab.controllers.bus import AIR_DATA_SIGNALS, SIGNALS, MeasurementBus, unavailable_signals
from pitchlab.controllers.boundary import UserCodeError
from pitchlab.controllers.registry import kind_of_spec
from pitchlab.plants.envelope import DIVERGED, ERROR, OK, EnvelopeLimits, EnvelopeMonitor
from pitchlab.core.errors import PitchlabError
from pitchlab.gyro.presets import make_gyro
from pitchlab.plants import plant_kind
from pitchlab.plants.base import TrimError
from pitchlab.plants.bench import BENCH, BenchParams
from pitchlab.core.paths import portable_path
from pitchlab.flight.scenarios import Scenario, max_frames
from pitchlab.blocks.servo import DCServo
from pitchlab.flight.settings import RunSettings
from pitchlab.flight.sweeps import check_plant
from pitchlab.blocks.transmitters import ServoAmplifier, Transmitter
from pitchlab.core.units import DEG, RAD_TO_DEG
from pitchlab.execution.fork import ForkFailed, call_forked, fork_available
from pitchlab.execution.isolation import ProcessDied
from pitchlab.plants.snapshot import forking_enabled, trimmed_plants

CHANNEL_COLUMNS = (
    "time_s", "theta_cmd_deg", "theta_deg", "theta_meas_deg", "theta_ref_deg", "q_dps", "q_meas_dps",
    "gyro_input_dps", "gyro_output_dps", "gyro_temperature_K", "fault_temperature", "fault_noise",
    "error_v", "controller_output_v", "servo_voltage_v", "servo_current_a", "servo_angle_deg",
    "servo_rate_dps",
)
"""Time-history columns every plant has (docs/reference.md: the CSV schema)."""
_DEGREE_COLUMNS = {"theta_cmd_deg", "theta_deg", "theta_meas_deg", "theta_ref_deg", "q_dps", "q_meas_dps",
                   "gyro_input_dps", "gyro_output_dps", "servo_angle_deg", "servo_rate_dps"}


@dataclass
class RunResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    history : pandas.DataFrame
        One row a frame, indexed by ``time_s``; columns in ``CHANNEL_COLUMNS`` and the plant's.
    status : str
        ``ok``, ``diverged``, ``stalled``, ``ground contact`` or ``error``.
    status_time_s : float or None
        When the status turned from ok.
    message : str
        What happened, for a status other than ok.
    excursions : list of dict
        Limits reached without ending the run.
    meta : dict
        Scenario, settings, gains, trim and versions: what reproduces the run.
    failure : str or None
        For a run a user's controller ended (status ``error``): the short reason
        (:attr:`pitchlab.controllers.boundary.UserCodeError.reason`), counted by tunings.
    """

    history: pd.DataFrame
    status: str
    status_time_s: float | None
    message: str
    excursions: list
    meta: dict = field(default_factory=dict)
    failure: str | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK


def controller_every(frame_dt_s: float, controller_rate_hz: float | None) -> int:
    """Frames per controller update; PitchlabError unless the rate divides the frame rate."""
    if controller_rate_hz is None:
        return 1
    ratio = 1.0 / (frame_dt_s * controller_rate_hz)
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-6 * ratio:
        raise PitchlabError(f"controller_rate_hz = {controller_rate_hz:g} must divide the frame rate "
                            f"{1.0 / frame_dt_s:g} Hz")
    return every


def check_run(scenario: Scenario, settings: RunSettings) -> None:
    """PitchlabError for a combination of scenario and settings that cannot run: a controller
    rate that does not divide the frame rate, or a property the plant does not have
    (:func:`pitchlab.flight.sweeps.check_plant`)."""
    controller_every(scenario.dt_s, settings.controller_rate_hz)
    check_plant(scenario, settings.plant)


def make_plant(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None,
               bench: BenchParams = BENCH):
    """The plant ``settings.plant`` for ``scenario`` (:data:`pitchlab.plants.PLANTS`)."""
    return plant_kind(settings.plant).build(scenario, root, models, bench)


def make_channel(plant, settings: RunSettings, gains, frame_dt_s: float,
                 bench: BenchParams = BENCH, bus=None) -> PitchChannel:
    """The thesis's channel for ``plant`` (engaged), with the controller ``gains.build()`` makes.

    Transmitters and amplifier are the bench's calibrated ones on either plant; the
    aircraft's servo is the bench motor geared for the elevator's hinge moment.
    """
    servo_params, load = plant_kind(plant.name).servo_and_load(plant, bench)
    kind = kind_of_spec(gains, settings.controller)
    return PitchChannel(
        gyro=make_gyro(settings.gyro_preset, seed=settings.seed),
        pitch_transmitter=Transmitter(bench.transmitter),
        followup_transmitter=Transmitter(bench.transmitter),
        controller=kind.block(gains, settings),
        amplifier=ServoAmplifier(bench.amplifier),
        servo=DCServo(servo_params, load),
        placement=settings.placement,
        controller_every=controller_every(frame_dt_s, settings.controller_rate_hz),
        bus=bus,
    )


_RECORDED = ("theta_deg", "theta_meas_deg", "q_dps", "gyro_output_dps", "gyro_temperature_K",
             "controller_output_v", "servo_voltage_v", "servo_current_a", "servo_angle_deg", "servo_rate_dps")
"""Recorded every frame; the command and fault switches are recorded when they change, and
the reference and error voltage are rebuilt from them (the same arithmetic as the channel's)."""


def _history_frame(data: np.ndarray, changes: list, start_s: float, dt: float, channel: PitchChannel,
                   plant) -> tuple[pd.DataFrame, bool]:
    """The recorded rows (a frame each: ``_RECORDED`` then the plant's raw values, SI and the
    plant's raw units) as the time history of ``CHANNEL_COLUMNS``, and whether every value of
    it but ``q_meas_dps`` (NaN on the reference placement) is finite."""
    extra = plant.EXTRA_COLUMNS
    names = _RECORDED + extra
    n = data.shape[0]
    columns = {name: data[:, i] for i, name in enumerate(names)}
    # piecewise-constant command and fault switches, from their change frames
    frames = np.array([c[0] for c in changes], dtype=int)
    held = np.searchsorted(frames, np.arange(n), side="right") - 1
    for i, name in enumerate(("theta_cmd_deg", "fault_temperature", "fault_noise"), start=1):
        columns[name] = np.array([float(c[i]) for c in changes])[held]
    feedback = channel.feedback
    theta_ref = columns["theta_cmd_deg"] if feedback else columns["gyro_output_dps"]
    # the error voltage of each controller update, held until the next one
    error = (channel.pitch_transmitter.gain_v_per_rad * theta_ref
             - channel.followup_transmitter.gain_v_per_rad * columns["theta_meas_deg"])
    every = channel.controller_every
    columns["error_v"] = error[(np.arange(n) // every) * every]
    columns["theta_ref_deg"] = theta_ref
    for name in _DEGREE_COLUMNS & set(columns):
        columns[name] = columns[name] * RAD_TO_DEG
    plant.convert_raw(columns)
    columns["gyro_input_dps"] = columns["q_dps"] if feedback else columns["theta_cmd_deg"]
    columns["q_meas_dps"] = columns["gyro_output_dps"] if feedback else np.full(n, np.nan)
    for name in ("fault_temperature", "fault_noise"):
        columns[name] = columns[name].astype(int)
    index = pd.Index(start_s + dt * np.arange(n), name="time_s")
    history_names = CHANNEL_COLUMNS[1:] + extra
    finite = all(np.isfinite(columns[name]).all() for name in history_names if name != "q_meas_dps")
    return pd.DataFrame({name: columns[name] for name in history_names}, index=index), finite


class _Transition:
    __slots__ = ("setter", "start", "target", "t0", "tc", "kind")

    def __init__(self, setter, start, target, t0, tc, kind):
        self.setter, self.start, self.target, self.t0, self.tc, self.kind = setter, start, target, t0, tc, kind

    def update(self, t: float) -> bool:
        """Set the value at time ``t``; True when finished."""
        x = (t - self.t0) / self.tc
        if self.kind == "ramp":
            if x >= 1.0:
                self.setter(self.target)
                return True
            self.setter(self.start + (self.target - self.start) * x)
            return False
        if x >= 20.0:
            self.setter(self.target)
            return True
        self.setter(self.start + (self.target - self.start) * (1.0 - math.exp(-x)))
        return False


def simulate(scenario: Scenario, settings: RunSettings, gains, root: Path | None = None,
             models=None, progress: Callable[[float], None] | None = None, bench: BenchParams = BENCH,
             channel_wrapper: Callable[[PitchChannel], PitchChannel] | None = None,
             live: LiveRun | None = None) -> RunResult:
    """Fly ``scenario`` with ``settings`` and the controller ``gains`` describes.

    Parameters
    ----------
    scenario : Scenario
    settings : RunSettings
    gains : PIDGains or another controller specification
        Anything with ``build()`` (a fresh controller block) and ``as_dict()`` (JSON-ready): a
        built-in kind's parameters, or a user's controller (:mod:`pitchlab.controllers.kinds`).
    root : Path, optional
        Project root (aircraft folder).
    models : ModelCache, optional
        Loaded JSBSim models to reuse (aircraft plant only; default a fresh model).
    bench : BenchParams
        The bench's fitted values (transmitters, amplifier, servo and its load).
    progress : callable, optional
        Called with the fraction done, now and then.
    channel_wrapper : callable, optional
        Given the built channel before it is reset, returns the channel to fly (the frequency
        analysis injects its excitation so, :mod:`pitchlab.analysis.injection`).
    live : LiveRun, optional
        Real-time pacing and a FlightGear live view (:mod:`pitchlab.flight.live`): attached to
        the plant before its engagement, called at the start of every frame, its report added to ``meta``.

    Returns
    -------
    RunResult
    """
    dt = scenario.dt_s
    ratio = scenario.duration_s / dt  # the frame limit before anything is built (it may be inf)
    if not ratio + 1 <= max_frames():
        raise PitchlabError(f"{scenario.path}: {scenario.duration_s:g} s at dt = {dt:g} s is more than "
                            f"{max_frames()} frames (pitchlab.flight.scenarios.max_frames)")
    n_frames = int(round(ratio)) + 1
    if (models is not None and progress is None and channel_wrapper is None and live is None and forking_enabled()
            and fork_available()):
        trimmed = trimmed_plants(models)
        held = trimmed.plant(plant_kind(settings.plant), scenario, bench)
        signature = (scenario.aircraft, scenario.initialize, scenario.dt_s, scenario.ic_overrides,
                     replace(settings, seed=0), type(gains))
        if held is not None and trimmed.warm(signature):
            try:
                return _forked(lambda: _fly(scenario, settings, gains, held, n_frames, root, None, bench, None, None),
                               scenario, settings, gains)
            except ForkFailed:  # no fork now (EAGAIN, ENOMEM): trimmed afresh here, as without one
                pass
    plant = make_plant(scenario, settings, root, models, bench)
    result = _fly(scenario, settings, gains, plant, n_frames, root, progress, bench, channel_wrapper, live)
    if models is not None and result.status in (ERROR, DIVERGED):
        models.clear()  # a model JSBSim failed in, or that went non-finite, is not flown again
    return result


def _close(controller) -> None:
    """End what a controller holds open (an external controller's peer); a block without
    ``close`` holds nothing."""
    close = getattr(controller, "close", None)
    if close is not None:
        close()


def _forked(fly, scenario: Scenario, settings: RunSettings, gains) -> RunResult:
    """``fly()`` in a forked child of this process (its held plant trimmed); a child that dies is a
    run with status ``error`` that says how."""
    try:
        return call_forked(fly)
    except ProcessDied as exc:
        kind = kind_of_spec(gains, settings.controller)
        columns = list(CHANNEL_COLUMNS[1:]) + list(plant_kind(settings.plant).extra_columns)
        empty = pd.DataFrame(columns=columns, index=pd.Index([], name="time_s"), dtype=float)
        meta = {"pitchlab_version": __version__, "scenario": scenario.name, "plant": settings.plant,
                "controller": kind.name, "seed": settings.seed, "gains": gains.as_dict()}
        return RunResult(empty, ERROR, scenario.start_s, f"the flight's process died: {exc}", [], meta,
                         failure=f"the flight's process died ({exc})")


def _fly(scenario: Scenario, settings: RunSettings, gains, plant, n_frames: int, root, progress, bench,
         channel_wrapper, live) -> RunResult:
    """:func:`simulate` on the built ``plant``, not yet engaged (or holding its trim)."""
    dt = scenario.dt_s
    kind = kind_of_spec(gains, settings.controller)
    air = tuple(plant.AIR_DATA)
    if kind.signals:
        missing = unavailable_signals(kind.signals, air, settings.placement)
        if missing:
            raise PitchlabError(f"controller {kind.name} reads {missing[0]!r}, which the {settings.plant} "
                                f"({settings.placement} placement) does not give; it gives: "
                                f"{', '.join(n for n in SIGNALS if not unavailable_signals((n,), air, settings.placement))}")
    read = set(kind.signals) | {n for n in kind.optional_signals if not unavailable_signals((n,), air, settings.placement)}
    bus = MeasurementBus() if read else None
    air_of = plant.air_data if read & set(AIR_DATA_SIGNALS) else None
    failures = tuple(plant.FAILURES)
    meta = {
        "pitchlab_version": __version__, "scenario": scenario.name, "scenario_file": portable_path(scenario.path, root),
        **({"case": scenario.case, "ic_overrides": dict(scenario.ic_overrides)} if scenario.case != scenario.name else {}),
        "plant": settings.plant, "controller": kind.name, "controller_source": kind.source.as_dict(),
        "gyro_preset": settings.gyro_preset,
        "gyro_placement": settings.placement, "seed": settings.seed, "frame_dt_s": dt,
        "controller_rate_hz": settings.controller_rate_hz or 1.0 / dt, "gains": gains.as_dict(),
    }
    extra_columns = plant_kind(settings.plant).extra_columns
    if live is not None:
        live.attach(plant)  # before the engagement: JSBSim opens an output's socket at its initialisation
    try:
        theta0 = plant.engage(settings.seed)
    except (TrimError, *failures) as exc:
        empty = pd.DataFrame(columns=list(CHANNEL_COLUMNS[1:]) + list(extra_columns),
                             index=pd.Index([], name="time_s"), dtype=float)
        message = str(exc) if isinstance(exc, TrimError) else f"JSBSim failed at engagement: {exc}"
        return RunResult(empty, ERROR, scenario.start_s, message.strip(), [], meta)
    meta["trim"] = plant.trim or {"theta_deg": theta0 / DEG}
    live_frame = None if live is None else live.frame

    nodes = {name: plant.node(name) for name in P.SCENARIO_PROPERTIES}
    get_cmd, set_cmd = nodes[P.CMD_THETA_DEG]
    set_cmd(theta0 * RAD_TO_DEG)
    for name, value in scenario.initial.items():
        plant.node(name)[1](value)
    bound_events = [(ev.time_s, [(plant.node(s.prop), s) for s in ev.sets]) for ev in scenario.events]
    bound_events.append((math.inf, []))
    get_temp_on = nodes[P.FAULT_TEMPERATURE_ON][0]
    get_temp_offset = nodes[P.FAULT_TEMPERATURE_OFFSET_K][0]
    get_noise_on = nodes[P.FAULT_NOISE_ON][0]
    get_noise_scale = nodes[P.FAULT_NOISE_SCALE][0]

    built = None
    try:  # a user's build(), reset() or bind() that fails ends the run before its first frame
        channel = built = make_channel(plant, settings, gains, dt, bench, bus)
        if channel_wrapper is not None:
            channel = channel_wrapper(channel)
        channel.reset(theta0, get_cmd() * DEG)
    except BaseException as exc:
        if built is not None:
            _close(built.controller)
        if not isinstance(exc, UserCodeError):
            raise
        empty = pd.DataFrame(columns=list(CHANNEL_COLUMNS[1:]) + list(extra_columns),
                             index=pd.Index([], name="time_s"), dtype=float)
        return RunResult(empty, ERROR, scenario.start_s, str(exc), [], meta, failure=exc.reason)
    gyro, servo, controller = channel.gyro, channel.servo, channel.controller
    channel_step, plant_step = channel.step, plant.step
    reference_temperature = gyro.params.reference_temperature_K
    envelope = EnvelopeMonitor(limits=plant.limits or EnvelopeLimits(), dt_s=dt)
    stop_hold_limit = plant.stop_hold_limit_s

    # a row a frame, packed into a preallocated buffer: struct packs a row of floats in about half
    # the work of numpy's row assignment from a tuple
    width = len(_RECORDED) + len(plant.EXTRA_COLUMNS)
    row = struct.Struct(f"{width}d")
    pack_row, row_bytes = row.pack_into, row.size
    record = bytearray(n_frames * row_bytes)
    written = 0
    sample = plant.sample()
    transitions: list[_Transition] = []
    next_event = 0
    next_event_time = bound_events[0][0]
    report_every = max(1, n_frames // 100)
    eps = 1e-9 * max(1.0, abs(scenario.end_s))
    changed = True
    changes: list[tuple] = []  # (frame, command, temperature on, noise on) at every change
    last = n_frames - 1
    start_s = t = scenario.start_s
    user_failure = None
    try:
        for k in range(n_frames):
            t = start_s + k * dt
            if live_frame is not None:
                live_frame(t)
            if next_event_time <= t + eps:
                while bound_events[next_event][0] <= t + eps:
                    for (getter, setter), action in bound_events[next_event][1]:
                        target = getter() + action.value if action.delta else action.value
                        if action.action == "step":
                            setter(target)
                        else:
                            transitions.append(_Transition(setter, getter(), target, t, action.tc_s, action.action))
                    next_event += 1
                next_event_time = bound_events[next_event][0]
                changed = True
            if transitions:
                transitions = [tr for tr in transitions if not tr.update(t)]
                changed = True
            if changed:  # only scenario events and transitions write these nodes
                theta_cmd = get_cmd() * DEG
                temp_on = get_temp_on() >= 0.5
                temp_offset = get_temp_offset()
                noise_on = get_noise_on() >= 0.5
                gyro.set_noise(noise_on, get_noise_scale())
                if not temp_on:
                    gyro.set_temperature(reference_temperature)
                changes.append((k, theta_cmd, temp_on, noise_on))
                changed = False
            if not sample.in_envelope:
                envelope.time_s = t
                plant.check(envelope)
                if envelope.status != OK:
                    pack_row(record, k * row_bytes, sample.theta_rad, channel.theta_meas, sample.q_rad_s, gyro.output,
                             gyro.temperature_K, controller.output, servo.voltage, servo.current_a, servo.output,
                             servo.rate, *sample.raw)
                    written = k + 1
                    break
            if temp_on:
                gyro.set_temperature(sample.ambient_K + temp_offset)
            servo.load_stiffness = sample.load_stiffness
            if air_of is not None:
                bus.update_air_data(air_of())
            theta, q = sample.theta_rad, sample.q_rad_s
            angle = channel_step(dt, theta_cmd, theta, q)
            rate = servo.rate
            pack_row(record, k * row_bytes, theta, channel.theta_meas, q, gyro.output, gyro.temperature_K,
                     controller.output, servo.voltage, servo.current_a, angle, rate, *sample.raw)
            written = k + 1
            if servo.at_stop:  # the one check of this frame that can end the run
                envelope.time_s = t
                envelope.check_servo(True, angle * RAD_TO_DEG, stop_hold_limit)
                if envelope.status != OK:
                    break
            if k != last:
                plant_step(dt, angle, rate)
            if progress is not None and k % report_every == 0:
                progress(k / n_frames)
    except failures as exc:  # JSBSim reported an error: the run ends there
        envelope.time_s = t
        envelope.fail(ERROR, f"JSBSim failed at t = {t:g} s: {str(exc).strip()}")
    except UserCodeError as exc:  # a user's controller failed (pitchlab.controllers.boundary): the same
        envelope.time_s = t
        envelope.fail(ERROR, str(exc))
        user_failure = exc.reason
    finally:  # however the loop ended (Ctrl-C too): an external controller's peer is reaped now
        _close(controller)

    data = np.frombuffer(record, dtype=float).reshape(n_frames, width)
    frame, finite = _history_frame(data[:written], changes, scenario.start_s, dt, channel, plant)
    if envelope.status == OK and not finite:
        envelope.fail("diverged", "non-finite values in the channel")
    if progress is not None:
        progress(1.0)
    if live is not None:
        meta.update(live.finish())
    return RunResult(frame, envelope.status, envelope.status_time_s, envelope.message,
                     envelope.excursion_list(), meta, failure=user_failure)
