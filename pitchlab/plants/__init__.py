"""Plants the pitch channel flies: the thesis's bench and a JSBSim aircraft, behind one interface.

:data:`PLANTS` maps a plant name to its kind (:class:`pitchlab.plants.base.PlantKind`): what
callers used to decide by comparing the name (how to build the plant, its servo and load, the
drive's output limit, the untuned gains, the default gyro placement, its history columns, whether
it needs a JSBSim model cache, which scenarios it can fly, the digest of what it flies).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace

from pitchlab.plants.base import Plant, PlantKind, PlantSample, TrimError
from pitchlab.plants.bench import BENCH, BenchParams, BenchPlant
from pitchlab.controllers.pid import TABLE_4_1
from pitchlab.core import jsbsim_properties as props
from pitchlab.core.errors import PitchlabError
from pitchlab.plants.aircraft import EXTRA_COLUMNS, COLUMN_PLACES, AircraftPlant, profile_servo_params
from pitchlab.core.paths import AIRCRAFT_NAME
from pitchlab.plants.profiles import load_profile, canonical_name
from pitchlab.controllers import TABLE_4_1_PI
from pitchlab.controllers.ziegler_nichols import ziegler_nichols_gains
from pitchlab.plants.jsbsim_model import ModelCache, missing_properties
from pitchlab.plants.conditions import with_aircraft
from pitchlab.plants.attach import profile_digest
from pitchlab.plants.loading import (ALLOWED, ENTRY_POINT_GROUP, canonical_reference, entry_point_kind, is_reference,
    load_reference)


class BenchKind:
    """The thesis's servo-only loop (Fig. 5.5)."""

    name = "bench"
    has_aircraft = False
    """Whether its scenarios can be flown on other aircraft profiles (``--aircraft``)."""
    needs_models = False
    engages_by_trim = False
    """Whether a trimmed plant is worth keeping to fork flights from (:mod:`.snapshot`): the bench's engagement costs nothing."""
    default_placement = "reference"
    extra_columns: tuple = ()
    column_places: dict = {}
    """Decimal places the campaign store keeps of each of its own columns (:mod:`pitchlab.outputs.history_encoding`)."""
    plot_panels = (("servo_angle_deg", "servo angle", "servo, deg"), ("servo_voltage_v", "armature voltage", "servo, V"),
                   ("servo_current_a", "armature current", "servo, A"))
    """(column, label, axis label) of the response plot's three plant panels."""

    def build(self, scenario, root=None, models=None, bench: BenchParams = BENCH):
        return BenchPlant(bench, scenario.initial_altitude_m, scenario.dt_s)

    def servo_and_load(self, plant, bench: BenchParams = BENCH):
        return bench.servo, bench.load_stiffness_n_m_per_rad

    def servo_params(self, scenario=None, root=None, bench: BenchParams = BENCH):
        return bench.servo

    def drive_output_limit_v(self, scenario=None, root=None, bench: BenchParams = BENCH) -> float:
        return _drive_limit(self.servo_params(scenario, root, bench), bench)

    def untuned_gains(self, scenario, settings, kind: str, search, root=None, models=None):
        """Table 4.1's PI or PID (the thesis's Ziegler-Nichols result on its servo; ``search`` is not flown)."""
        return replace(TABLE_4_1[kind], output_limit_v=self.drive_output_limit_v(scenario, root)), None

    def check_scenario(self, sc, root=None) -> None:
        """Refuse a scenario that sets a JSBSim-only property or moves the entry airspeed."""
        jsbsim_only = sorted(name for name in sc.initial if name not in props.SCENARIO_PROPERTIES)
        jsbsim_only += sorted({s.prop for e in sc.events for s in e.sets if s.prop not in props.SCENARIO_PROPERTIES})
        if sc.ic_overrides and any(name != props.IC_ALTITUDE_FT for name, _ in sc.ic_overrides):
            jsbsim_only.append("entry airspeed")
        if jsbsim_only:
            raise PitchlabError(f"{sc.path}: {sc.case} sets {jsbsim_only[0]!r}, which the bench does not have; "
                                "fly it on the aircraft")

    def model_digest(self, scenario, root=None) -> str | None:
        return None

    def linear_airframe(self, scenario, linearise, root=None, models=None) -> tuple:
        """(airframe, linearisation) for :mod:`pitchlab.analysis.loop`: none on the bench, whose
        attitude is the servo's angle (``linearise`` is not called)."""
        return None, None

    def artefact_folder(self, scenario=None, root=None) -> str:
        """Where the shipped artefacts for this plant live, below ``artefacts/``."""
        return "bench"

    def artefact_tags(self, scenario) -> dict:
        """What an artefact made on this plant records of it beyond the plant's name."""
        return {}


class AircraftKind:
    """A JSBSim aircraft profile (:mod:`.profiles`), trimmed wings level."""

    name = "aircraft"
    has_aircraft = True
    needs_models = True
    engages_by_trim = True
    """Whether a trimmed plant is worth keeping to fork flights from (:mod:`.snapshot`): JSBSim's reset and trim
    cost more than a fork."""
    default_placement = "feedback"
    plot_panels = (("elevator_deg", "elevator (+ TE down)", "elevator, deg"),
                   ("cas_kts", "calibrated airspeed", "CAS, kt"), ("alpha_deg", "angle of attack", "alpha, deg"))

    @property
    def extra_columns(self) -> tuple:
        return EXTRA_COLUMNS

    @property
    def column_places(self) -> dict:
        return COLUMN_PLACES

    def build(self, scenario, root=None, models=None, bench: BenchParams = BENCH):
        return AircraftPlant(scenario.aircraft, scenario.initialize, scenario.dt_s, root=root, models=models,
                             ic_overrides=scenario.ic_overrides)

    def servo_and_load(self, plant, bench: BenchParams = BENCH):
        low, high = plant.servo_travel_deg()
        params = replace(profile_servo_params(plant.profile, bench), travel_min_deg=low, travel_max_deg=high)
        return params, plant.sample().load_stiffness

    def servo_params(self, scenario=None, root=None, bench: BenchParams = BENCH):
        name = AIRCRAFT_NAME if scenario is None else scenario.aircraft
        return profile_servo_params(load_profile(name, root), bench)

    def drive_output_limit_v(self, scenario=None, root=None, bench: BenchParams = BENCH) -> float:
        return _drive_limit(self.servo_params(scenario, root, bench), bench)

    def untuned_gains(self, scenario, settings, kind: str, search, root=None, models=None):
        """Ziegler-Nichols gains from ``search()``, the design layer's ultimate-gain search flown on the
        scenario's own trimmed condition; an aircraft that cannot trim there is refused first, in one line."""
        models = models if models is not None else ModelCache(root)
        try:
            self.build(scenario, root, models).engage(0)
        except TrimError as exc:
            raise PitchlabError(f"{scenario.path}: {exc}") from None
        limit = self.drive_output_limit_v(scenario, root)
        try:
            ultimate = search()
        except ValueError as exc:
            raise PitchlabError(f"{scenario.path}: Ziegler-Nichols search failed: {exc}") from None
        return ziegler_nichols_gains(ultimate, kind, replace(TABLE_4_1_PI, output_limit_v=limit)), ultimate

    def check_scenario(self, sc, root=None) -> None:
        """Refuse a scenario that sets a property the aircraft does not have (looked up in a
        loaded model)."""
        names = list(dict.fromkeys([*sc.initial, *(s.prop for e in sc.events for s in e.sets)]))
        missing = missing_properties(sc.aircraft, names, root)
        if missing:
            raise PitchlabError(f"{sc.path}: {sc.case} sets {missing[0]!r}, which aircraft {sc.aircraft!r} "
                                "does not have")

    def artefact_folder(self, scenario=None, root=None) -> str:
        """``aircraft/PROFILE``, below ``artefacts/``: an artefact is tuned on one aircraft
        (the scenario's; default c172x)."""
        return f"aircraft/{AIRCRAFT_NAME if scenario is None else canonical_name(scenario.aircraft, root)}"

    def on_aircraft(self, scenario, aircraft: str, root=None):
        """``scenario`` flown on the profile ``aircraft`` as a case of its own, ``CASE@PROFILE``
        (a campaign's ``--aircraft``)."""
        sc = with_aircraft(scenario, aircraft, root)
        return replace(sc, case=f"{scenario.case}@{sc.aircraft}")

    def linear_airframe(self, scenario, linearise, root=None, models=None) -> tuple:
        """(airframe, linearisation): ``linearise(scenario, root, models)``, the analysis layer's
        JSBSim FGLinearization at the scenario's trim and its longitudinal part from the servo
        angle (:func:`pitchlab.analysis.linearise.linear_airframe`)."""
        return linearise(scenario, root, models)

    def artefact_tags(self, scenario) -> dict:
        """An artefact records the aircraft profile it was made on."""
        return {"aircraft": scenario.aircraft}

    def model_digest(self, scenario, root=None) -> str:
        """SHA-256 of what the aircraft flies: its profile folder and, for a stock model, the
        stock files (:func:`pitchlab.plants.attach.profile_digest`)."""
        return profile_digest(load_profile(scenario.aircraft, root))


def _drive_limit(servo, bench: BenchParams) -> float:
    """The controller output (V) at which the servo drive saturates: the supply, or the voltage
    that drives the current limit into a stalled motor, over Ksa."""
    amplifier = bench.amplifier
    return min(amplifier.supply_v, servo.resistance_ohm * servo.current_limit_a) / amplifier.ksa


PLANTS: dict = {"aircraft": AircraftKind(), "bench": BenchKind()}
"""Plant name -> plant kind (the built-in ones; a user's is loaded by reference: :func:`plant_kind`)."""

DEFAULT_PLANT = "aircraft"
"""The plant a scenario flies when neither it nor the command line names one."""

_USERS: dict = {}
"""Users' plant kinds loaded in this process, by the reference or entry point name that loaded
them and by their own ``name`` (what their plants' ``Plant.name`` gives the run loop)."""

USER_PLANTS_ENV = "PITCHLAB_USER_PLANTS"
"""Environment variable (JSON: a user's plant kind's name -> the reference that loads it, files
made absolute) through which processes started after a user's plant was loaded (a campaign's
spawned workers) resolve the plant by its name, which a campaign's rows and files carry."""


def plant_kind(name: str):
    """The kind of plant ``name``: a built-in one (:data:`PLANTS`), a user's plant kind named
    ``package.module:Class`` or ``path/to/file.py:Class`` (:mod:`.loading`), an entry point of
    the group ``pitchlab.plants``, or the name of a user's kind loaded before (in this process or
    the one that started it); PitchlabError (one line) naming what is allowed."""
    try:
        return PLANTS[name]
    except (KeyError, TypeError):
        pass
    kind = _USERS.get(name)
    if kind is not None:
        return kind
    reserved = tuple(PLANTS)
    if is_reference(name):
        kind = load_reference(name, reserved=reserved)
        canonical = canonical_reference(name)
    else:
        inherited = _inherited().get(name) if isinstance(name, str) else None
        if inherited is not None:
            kind = load_reference(inherited, reserved=reserved)
            canonical = inherited
        else:
            kind = entry_point_kind(name, reserved=reserved) if isinstance(name, str) else None
            canonical = name
        if kind is None:
            raise PitchlabError(f"unknown plant {name!r}; allowed: {', '.join(PLANTS)}, an entry point of "
                                f"{ENTRY_POINT_GROUP}, or {ALLOWED}")
    other = _USERS.get(kind.name)
    if other is not None and other is not kind:
        raise PitchlabError(f"plant {name!r}: its name {kind.name!r} is taken by another plant loaded before; "
                            "give it a name of its own")
    _USERS[name] = _USERS[kind.name] = kind
    if canonical != kind.name:
        inherited = _inherited()
        inherited[kind.name] = canonical
        os.environ[USER_PLANTS_ENV] = json.dumps(inherited, sort_keys=True)
    return kind


def _inherited() -> dict:
    try:
        value = json.loads(os.environ.get(USER_PLANTS_ENV, "{}"))
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def is_plant(name) -> bool:
    """Whether ``name`` resolves to a plant kind (:func:`plant_kind`)."""
    try:
        plant_kind(name)
    except PitchlabError:
        return False
    return True


class PlantNames(tuple):
    """The built-in plant names (what iterating gives: listings, schemas); ``in`` also holds for
    any name :func:`plant_kind` resolves, a user's plant reference included."""

    def __contains__(self, name) -> bool:
        return tuple.__contains__(self, name) or is_plant(name)


__all__ = ["DEFAULT_PLANT", "PLANTS", "Plant", "PlantKind", "PlantNames", "PlantSample", "is_plant", "plant_kind"]
