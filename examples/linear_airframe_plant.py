"""A plant in one file: the c172x's longitudinal airframe linearised about its trim.

The airframe is JSBSim's FGLinearization at the scenario's trimmed condition, reduced to its
longitudinal states with the servo angle as the input (:func:`pitchlab.analysis.linearise.linear_airframe`,
:class:`pitchlab.analysis.loop.Airframe`: ``x' = A x + b u``, u the servo angle, rad, nose up
positive, about the trimmed elevator). It is stepped as a discrete state-space plant, the servo
angle held over each frame (exact zero-order hold, :func:`pitchlab.blocks.lti.zoh`), and shows the
loop the trim attitude plus the model's theta deviation, and its pitch rate. The servo, its
gearing and the hinge-moment load are the aircraft's at the trim (:class:`pitchlab.plants.AircraftKind`),
frozen there: the load stiffness does not follow the dynamic pressure. The linear model is
computed once per process and condition (a JSBSim trim and linearisation, about a second).

Fly it::

    pitchlab fly thesis_12p5deg_aircraft --plant examples/linear_airframe_plant.py:LinearAirframe --controller pi
    pitchlab compare thesis_12p5deg_aircraft --plant examples/linear_airframe_plant.py:LinearAirframe \\
        --controllers pi,pid --seeds 1 --out /tmp/x

Its untuned PI and PID are Ziegler-Nichols gains from the design layer's ultimate-gain search
flown on this plant itself (the ``search`` the run gives :meth:`untuned_gains`), as the aircraft's
are flown on JSBSim.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from pitchlab.analysis.linearise import linear_airframe
from pitchlab.blocks.lti import zoh
from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_properties import SCENARIO_PROPERTIES
from pitchlab.plants import PLANTS
from pitchlab.plants.aircraft import profile_servo_params
from pitchlab.plants.base import PlantSample
from pitchlab.plants.bench import BENCH

AIRCRAFT = PLANTS["aircraft"]
"""The JSBSim aircraft kind: its servo, trim and linearisation are this plant's."""

_MODELS: dict = {}
"""Linear models computed in this process, by flight condition."""


def _condition(scenario, root) -> tuple:
    return (scenario.aircraft, scenario.initialize, tuple(scenario.ic_overrides),
            tuple(sorted((k, repr(v)) for k, v in scenario.initial.items())), str(root))


class LinearModel:
    """What the plant needs of the aircraft at one trimmed condition, computed once."""

    def __init__(self, scenario, root=None, models=None):
        aircraft = AIRCRAFT.build(scenario, root, models)
        try:
            self.theta0_rad = aircraft.engage(0)
        except Exception as exc:  # TrimError: an untrimmable condition, in one line
            raise PitchlabError(f"{scenario.path}: {exc}") from None
        self.trim = dict(aircraft.trim)
        self.travel_deg = aircraft.servo_travel_deg()
        sample = aircraft.sample()
        self.ambient_K = sample.ambient_K
        self.load_stiffness = sample.load_stiffness
        self.profile = aircraft.profile
        close = getattr(aircraft, "close", None)
        if close is not None:
            close()
        self.airframe, self.linearisation = linear_airframe(scenario, root, models)
        self._discrete: dict = {}

    def discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) of the airframe for a frame of ``dt`` s (zero-order hold of the servo angle)."""
        if dt not in self._discrete:
            phi, gamma = zoh(self.airframe.a, self.airframe.b, dt)
            self._discrete[dt] = (phi, gamma[:, 0])
        return self._discrete[dt]


def linear_model(scenario, root=None, models=None) -> LinearModel:
    """The scenario's :class:`LinearModel`, computed once per process and condition."""
    key = _condition(scenario, root)
    if key not in _MODELS:
        _MODELS[key] = LinearModel(scenario, root, models)
    return _MODELS[key]


class _Value:
    __slots__ = ("value",)

    def __init__(self, value: float):
        self.value = value

    def get(self) -> float:
        return self.value

    def set(self, value: float) -> None:
        self.value = value


class LinearAirframePlant:
    """The linear airframe stepped frame by frame (:class:`pitchlab.plants.base.Plant`)."""

    name = "linear_airframe"
    EXTRA_COLUMNS: tuple = ()
    AIR_DATA = ()
    """No air data: the model has no airspeed or dynamic pressure of its own beyond the trim."""
    FAILURES: tuple = ()
    limits = None
    stop_hold_limit_s = math.inf

    def __init__(self, model: LinearModel, dt_s: float):
        self.model = model
        self.frame_dt_s = dt_s
        self.trim = model.trim
        self._phi, self._gamma = model.discrete(dt_s)
        self._theta, self._q = model.airframe.theta_index, model.airframe.q_index
        self._x = np.zeros(len(model.airframe.b))
        self._properties = {name: _Value(0.0 if default is None else default)
                            for name, default in SCENARIO_PROPERTIES.items()}
        self._sample = PlantSample(model.theta0_rad, 0.0, model.ambient_K, model.load_stiffness)

    def engage(self, seed: int = 0) -> float:
        """At the trim (no random numbers: ``seed`` is unused)."""
        self._x[:] = 0.0
        for name, default in SCENARIO_PROPERTIES.items():
            self._properties[name].value = 0.0 if default is None else default
        self._read()
        return self._sample.theta_rad

    def node(self, name: str):
        try:
            value = self._properties[name]
        except KeyError:
            raise PitchlabError(f"the linear airframe has no property {name!r}; it has: "
                                f"{', '.join(self._properties)}") from None
        return value.get, value.set

    def servo_travel_deg(self) -> tuple[float, float]:
        return self.model.travel_deg

    def sample(self) -> PlantSample:
        return self._sample

    def step(self, dt: float, servo_angle_rad: float, servo_rate_rad_s: float) -> None:
        if dt != self.frame_dt_s:
            self._phi, self._gamma = self.model.discrete(dt)
            self.frame_dt_s = dt
        self._x = self._phi @ self._x + self._gamma * servo_angle_rad
        self._read()

    def _read(self) -> None:
        s = self._sample
        s.theta_rad = self.model.theta0_rad + float(self._x[self._theta])
        s.q_rad_s = float(self._x[self._q])
        s.in_envelope = bool(np.all(np.isfinite(self._x))) and abs(s.theta_rad) < math.pi / 2

    def check(self, envelope) -> None:
        envelope.check_bench(self._sample.theta_rad, self._sample.q_rad_s)

    def air_data(self) -> dict:
        return {}

    @staticmethod
    def convert_raw(columns: dict) -> None:
        pass

    def close(self) -> None:
        pass


class LinearAirframe:
    """The plant kind (:class:`pitchlab.plants.base.PlantKind`) of :class:`LinearAirframePlant`."""

    name = "linear_airframe"
    needs_models = True
    """The linearisation trims JSBSim: runs share a model cache."""
    has_aircraft = False
    default_placement = "feedback"
    extra_columns: tuple = ()
    column_places: dict = {}
    plot_panels = (("servo_angle_deg", "servo angle", "servo, deg"), ("servo_voltage_v", "armature voltage", "servo, V"),
                   ("servo_current_a", "armature current", "servo, A"))

    def build(self, scenario, root=None, models=None, bench=BENCH):
        return LinearAirframePlant(linear_model(scenario, root, models), scenario.dt_s)

    def servo_and_load(self, plant, bench=BENCH):
        """The aircraft's servo (its profile's gearing and limits) with its travel about the
        trimmed elevator, and the hinge-moment stiffness at the trim."""
        model = plant.model
        low, high = model.travel_deg
        params = replace(profile_servo_params(model.profile, bench), travel_min_deg=low, travel_max_deg=high)
        return params, model.load_stiffness

    def servo_params(self, scenario=None, root=None, bench=BENCH):
        return AIRCRAFT.servo_params(scenario, root, bench)

    def drive_output_limit_v(self, scenario=None, root=None, bench=BENCH) -> float:
        return AIRCRAFT.drive_output_limit_v(scenario, root, bench)

    def untuned_gains(self, scenario, settings, kind: str, search, root=None, models=None):
        """Ziegler-Nichols gains from ``search()``, flown on this plant (the aircraft kind's recipe)."""
        return AIRCRAFT.untuned_gains(scenario, settings, kind, search, root, models)

    def check_scenario(self, scenario, root=None) -> None:
        """Refuse a scenario that sets a property the linear model does not have (turbulence, ...)."""
        names = [*scenario.initial, *(s.prop for e in scenario.events for s in e.sets)]
        unknown = [n for n in dict.fromkeys(names) if n not in SCENARIO_PROPERTIES]
        if unknown:
            raise PitchlabError(f"{scenario.path}: {scenario.case} sets {unknown[0]!r}, which the linear "
                                "airframe does not have; fly it on the aircraft")

    def model_digest(self, scenario, root=None) -> str:
        """The aircraft profile's digest and this file's: what the plant flies."""
        own = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
        return hashlib.sha256(f"{AIRCRAFT.model_digest(scenario, root)} {own}".encode()).hexdigest()

    def on_aircraft(self, scenario, aircraft: str, root=None):
        raise PitchlabError("the linear airframe flies the scenario's own aircraft; --aircraft is not offered")

    def linear_airframe(self, scenario, linearise, root=None, models=None) -> tuple:
        """(airframe, linearisation): exactly the model this plant steps."""
        model = linear_model(scenario, root, models)
        return model.airframe, model.linearisation

    def artefact_folder(self, scenario=None, root=None) -> str:
        return f"linear_airframe/{'c172x' if scenario is None else scenario.aircraft}"

    def artefact_tags(self, scenario) -> dict:
        return {"aircraft": scenario.aircraft}
