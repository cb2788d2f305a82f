"""The flown channel's linear model: the real blocks, built as a run builds them, described by
:class:`.loop.LinearChannel`.

:func:`linear_channel` builds and engages the plant (:func:`pitchlab.flight.run.make_plant`) and the
channel (:func:`pitchlab.flight.run.make_channel`) exactly as :func:`pitchlab.flight.run.simulate` does, and
reads the linear model off those blocks: the servo's parameters and its load stiffness at the
trim (the hinge stiffness at the trim's dynamic pressure in the aircraft), the gyro's
small-signal model, the transmitters' and the amplifier's gains, the controller's
small-signal description (its kind's :meth:`~pitchlab.controllers.kinds.ControllerKind.small_signal`),
and the airframe from the plant kind (:meth:`linear_airframe`: JSBSim's linearisation in the
aircraft, none on the bench).
"""

from __future__ import annotations

from dataclasses import dataclass

from pitchlab.controllers import boundary
from pitchlab.controllers.registry import kind_of_spec
from pitchlab.core.errors import PitchlabError
from pitchlab.plants import plant_kind
from pitchlab.blocks.servo import state_space
from pitchlab.analysis.loop import LinearChannel
from pitchlab.analysis.linearise import linear_airframe
from pitchlab.plants.bench import BENCH
from pitchlab.plants.base import TrimError
from pitchlab.flight.run import make_channel, make_plant, controller_every
from pitchlab.core.units import DEG


@dataclass(frozen=True)
class ChannelModel:
    """A linear channel and where it came from.

    Attributes
    ----------
    channel : LinearChannel
    linearisation : Linearisation or None
        JSBSim's, in the aircraft.
    trim : dict
        The plant's trim report (``theta_deg``, in the aircraft ``qbar_pa``, ``cas_kts``, ...).
    load_stiffness_n_m_per_rad : float
        The servo's load at the trim, N m/rad.
    small_signal : SmallSignal
        The controller's.
    servo_rate_limit_dps : float
        The servo's output rate limit, deg/s.
    servo_travel_deg : (float, float)
        The servo's travel about the engaged position, deg.
    """

    channel: LinearChannel
    linearisation: object
    trim: dict
    load_stiffness_n_m_per_rad: float
    small_signal: object
    servo_rate_limit_dps: float = float("inf")
    servo_travel_deg: tuple = (-float("inf"), float("inf"))


def linear_channel(scenario, settings, spec, root=None, models=None, airframe=None, bench=None) -> ChannelModel:
    """The linear model of ``spec`` (a controller's parameters) flown on ``scenario`` with
    ``settings``; PitchlabError (one line) for an untrimmable condition, a controller or gyro
    without a small-signal description. ``airframe``: ``(airframe, linearisation)`` already made
    for this scenario (default: the plant kind's :meth:`linear_airframe`); ``bench``: the bench's
    :class:`~pitchlab.plants.bench.BenchParams` (default the fitted ones)."""
    bench = BENCH if bench is None else bench

    kind = plant_kind(settings.plant)
    plant = make_plant(scenario, settings, root, models, bench)
    failures = tuple(plant.FAILURES)
    try:
        theta0 = plant.engage(settings.seed)
    except (TrimError, *failures) as exc:
        raise PitchlabError(f"{scenario.path}: {' '.join(str(exc).split())}") from None

    trim = dict(plant.trim or {"theta_deg": theta0 / DEG})
    travel = tuple(plant.servo_travel_deg())
    channel = make_channel(plant, settings, spec, scenario.dt_s, bench)
    small = boundary.small_signal(kind_of_spec(spec, settings.controller), spec)
    gyro_model = getattr(channel.gyro, "small_signal", None)
    if not callable(gyro_model):
        raise PitchlabError(f"gyro {type(channel.gyro).__name__} gives no small-signal model")
    servo = channel.servo
    a, b, _ = state_space(servo.params, servo.load_stiffness)
    airframe, lin = kind.linear_airframe(scenario, linear_airframe, root, models) if airframe is None else airframe
    linear = LinearChannel(
        dt=scenario.dt_s, servo_a=a, servo_b=b, gear_ratio=servo.params.gear_ratio, gyro=gyro_model(),
        placement=channel.placement, ktr_pitch_v_per_rad=channel.pitch_transmitter.gain_v_per_rad,
        ktr_followup_v_per_rad=channel.followup_transmitter.gain_v_per_rad, ksa=channel.amplifier.gain,
        controller=small, controller_every=controller_every(scenario.dt_s, settings.controller_rate_hz),
        airframe=airframe)
    return ChannelModel(linear, lin, trim, float(servo.load_stiffness), small,
                        float(servo.params.rate_limit_dps), travel)
