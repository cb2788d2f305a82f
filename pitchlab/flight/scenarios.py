"""Scenarios: JSBSim script files (``<runscript>``) read into a :class:`Scenario`.

pitchlab reads the subset of JSBSim's script format (src/input_output/FGScript.cpp) a
scripted pitch-hold needs, and refuses anything else with a message naming the element:

- ``<use aircraft="..." initialize="..."/>``: the aircraft profile (``c172x``; any profile in
  ``aircraft/NAME/pitchlab.toml``, or an alias such as ``pitchlab_c172x``) and its named initial
  condition (the profile maps the name to its own IC file).
- ``<run start="s" end="s" dt="s">`` with ``<property value="...">name</property>``
  initial values and ``<event>``\\ s.
- An event's ``<condition>`` is a single test of ``simulation/sim-time-sec`` (``ge``,
  ``gt``, ``>=``, ``>``); its ``<set name value [type] [action] [tc]>`` elements follow
  FGScript: ``type`` FG_VALUE (default) or FG_DELTA, ``action`` FG_STEP (default), FG_RAMP
  or FG_EXP over ``tc`` seconds. ``<notify>`` and ``<description>`` are allowed and ignored.
- pitchlab's own ``<pitchlab plant=... controller=... gyro_preset=... gyro_placement=...
  seed=... controller_rate_hz=... design=.../>`` element holds the run settings a script
  cannot; JSBSim's own ``load_script`` ignores it. ``design`` names the scenario the
  controllers are designed on (Ziegler-Nichols gains), when it is not the scenario itself.

Each file stays a valid JSBSim script: ``FGFDMExec.load_script`` accepts it. Refused, with
one line naming the file and the element or attribute (JSBSim would ignore most of these, so
pitchlab would fly something other than what the file seems to say):

- any top-level element but one ``<use>``, ``<run>``, ``<pitchlab>`` and ``<description>``
  each, and attributes other than those listed above;
- aircraft and initialize names that are not plain file names in the aircraft folder
  (:func:`pitchlab.core.paths.check_file_name`), and aircraft and initial-conditions files JSBSim
  would abort on (:mod:`pitchlab.core.jsbsim_files`);
- property names JSBSim cannot parse, properties a scenario must not drive
  (:data:`pitchlab.core.jsbsim_properties.UNDRIVABLE_PREFIXES`: trim, reset and the like), and
  values of pitchlab's scenario nodes outside
  :data:`pitchlab.core.jsbsim_properties.SCENARIO_PROPERTY_RANGES`;
- a run of fewer than :data:`MIN_FRAMES` frames (dt too long for the run) or more than
  :func:`max_frames` (default :data:`MAX_FRAMES`; the environment variable
  ``PITCHLAB_MAX_FRAMES`` overrides it), checked before anything is flown.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from pitchlab.core import jsbsim_properties as props
from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_files import parse_xml
from pitchlab.core.paths import AIRCRAFT_NAME, check_file_name, data_entries, find_data
from pitchlab.plants.conditions import initial_altitude_m, with_aircraft  # noqa: F401 - re-exported
from pitchlab.plants.profiles import canonical_name

_CONDITION_OPS = {"ge": True, ">=": True, "gt": False, ">": False}
_ACTIONS = {"FG_STEP": "step", "FG_RAMP": "ramp", "FG_EXP": "exp"}
_TYPES = ("FG_VALUE", "FG_DELTA")
_TOP_LEVEL = ("use", "run", "pitchlab", "description")
_ATTRIBUTES = {
    "runscript": ("name",), "use": ("aircraft", "initialize"), "run": ("start", "end", "dt"),
    "event": ("name", "persistent", "continuous"), "set": ("name", "value", "type", "action", "tc"),
    "property": ("value",),
}
"""The attributes pitchlab reads, by element; any other is refused."""

MIN_FRAMES = 50
"""Fewest frames a run may have: a dt longer than 1/49 of the run is refused (a 5 s run at
dt = 2.5 s would fly 3 frames and say nothing useful)."""
MAX_FRAMES = 500_000
"""Most frames a run may have by default (about 70 min at 120 Hz, 500 s at 1 kHz; a history
holds about 0.5 kB a frame while flown): ``end="1e12"`` or ``dt="1e-300"`` is refused at once
instead of filling memory. ``PITCHLAB_MAX_FRAMES`` (a positive whole number) overrides it."""
MAX_FRAMES_VARIABLE = "PITCHLAB_MAX_FRAMES"


def max_frames() -> int:
    """The frame limit: ``$PITCHLAB_MAX_FRAMES`` if set, else :data:`MAX_FRAMES`."""
    text = os.environ.get(MAX_FRAMES_VARIABLE)
    if text is None:
        return MAX_FRAMES
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise PitchlabError(f"${MAX_FRAMES_VARIABLE} = {text!r} must be a positive whole number of frames")
    return value


def check_frames(start_s: float, end_s: float, dt_s: float, where: str, minimum: int = MIN_FRAMES) -> int:
    """The number of frames of a run; PitchlabError if it is below ``minimum`` or above
    :func:`max_frames`."""
    ratio = (end_s - start_s) / dt_s  # may overflow to inf: compared as a float first
    limit = max_frames()
    if not ratio + 1 <= limit:
        raise PitchlabError(f"{where}: <run> of {end_s - start_s:g} s at dt = {dt_s:g} s is {ratio + 1:.6g} frames; "
                            f"at most {limit} allowed (${MAX_FRAMES_VARIABLE} sets the limit)")
    frames = int(round(ratio)) + 1  # as pitchlab.flight.run.simulate counts them
    if frames < minimum:
        raise PitchlabError(f"{where}: <run> of {end_s - start_s:g} s at dt = {dt_s:g} s is {frames} frames; "
                            f"at least {minimum} needed (dt at most {(end_s - start_s) / (minimum - 1):g} s)")
    return frames


@dataclass(frozen=True)
class SetAction:
    """One ``<set>``: drive ``prop`` to ``value`` (or by it, when ``delta``), as a step,
    a ramp or an exponential over ``tc_s`` seconds."""

    prop: str
    value: float
    delta: bool = False
    action: str = "step"
    tc_s: float = 0.0


@dataclass(frozen=True)
class Event:
    """A named event that fires once, at the first frame whose time reaches ``time_s``."""

    name: str
    time_s: float
    sets: tuple[SetAction, ...]


@dataclass(frozen=True)
class Scenario:
    """A scripted pitch-hold flight.

    Attributes
    ----------
    name : str
        File stem.
    path : Path
    description : str
    aircraft, initialize : str
        JSBSim aircraft name and initial-conditions file stem.
    start_s, end_s, dt_s : float
        Run window and frame step, s.
    events : tuple of Event
        In time order.
    initial : dict
        ``<property value>`` initial values from ``<run>``.
    settings : dict
        The ``<pitchlab>`` element's attributes, as text.
    initial_altitude_m : float
        Altitude in the initial-conditions file (or its override), m.
    ic_overrides : tuple of (str, float)
        JSBSim ``ic/...`` properties set once after the initial-conditions file is loaded,
        before any trim: how a sweep (:mod:`pitchlab.flight.sweeps`) moves the entry condition.
    case : str
        The scenario's identity in a campaign: ``name``, or ``name[parameter=value]`` for a
        sweep point.
    design_scenario : str
        The scenario the controllers are designed on (Ziegler-Nichols gains): its own
        name, the path of the ``<pitchlab design=...>`` scenario, or a sweep's base
        scenario's path, so a sweep or a variant case flies the nominal design off-nominal.
    """

    name: str
    path: Path
    description: str
    aircraft: str
    initialize: str
    start_s: float
    end_s: float
    dt_s: float
    events: tuple[Event, ...]
    initial: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    initial_altitude_m: float = 0.0
    ic_overrides: tuple = ()
    case: str = ""
    design_scenario: str = ""

    def __post_init__(self):
        if not self.case:
            object.__setattr__(self, "case", self.name)
        if not self.design_scenario:
            object.__setattr__(self, "design_scenario", self.name)

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def event_times(self, prop: str) -> list[tuple[float, float]]:
        """(time, value) of every set of ``prop``, in time order: fault onsets for plots."""
        return [(e.time_s, s.value) for e in self.events for s in e.sets if s.prop == prop]


def available_scenarios(root: Path | None = None) -> list[str]:
    """Names of the scenarios of the data folders (the user's, then the bundled ones:
    :func:`pitchlab.core.paths.data_roots`)."""
    return sorted(scenario_origins(root))


def scenario_origins(root: Path | None = None) -> dict[str, tuple[Path, str]]:
    """Scenario name -> (file, origin) (:func:`pitchlab.core.paths.data_entries`)."""
    return data_entries("scenarios", "*.xml", root)


def scenario_index(scenarios) -> dict[str, Scenario]:
    """Scenarios by their ``case``; a repeated case is refused."""
    out: dict[str, Scenario] = {}
    for sc in scenarios:
        if sc.case in out:
            raise PitchlabError(f"scenario {sc.case!r} is given twice")
        out[sc.case] = sc
    return out


def resolve_scenario(name_or_path: str, root: Path | None = None) -> Path:
    """A scenario file from a path or a bundled scenario's name."""
    path = Path(name_or_path)
    if path.suffix == ".xml" or path.exists():
        if not path.is_file():
            raise PitchlabError(f"scenario file not found: {path}")
        return path
    candidate = find_data("scenarios", f"{name_or_path}.xml", root)
    if candidate is not None and candidate.is_file():
        return candidate
    raise PitchlabError(f"unknown scenario {name_or_path!r}; known: {', '.join(available_scenarios(root))}")


def _number(text: str | None, where: str, what: str, positive: bool = False) -> float:
    if text is None:
        raise PitchlabError(f"{where}: {what} is missing")
    try:
        value = float(text)
    except ValueError:
        raise PitchlabError(f"{where}: {what} = {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise PitchlabError(f"{where}: {what} = {text.strip()} is not finite")
    if positive and value <= 0:
        raise PitchlabError(f"{where}: {what} = {value:g} must be positive")
    return value


def _parse_condition(text: str, where: str) -> float:
    words = (text or "").split()
    if len(words) != 3 or words[0] != props.SIM_TIME_S or words[1] not in _CONDITION_OPS:
        raise PitchlabError(f"{where}: condition {' '.join(words)!r} not supported; "
                            f"pitchlab runs conditions of the form '{props.SIM_TIME_S} ge T'")
    return _number(words[2], where, "condition time")


def _check_attributes(el: ET.Element, where: str) -> None:
    allowed = _ATTRIBUTES[el.tag]
    extra = [a for a in el.attrib if a not in allowed]
    if extra:
        raise PitchlabError(f"{where}: <{el.tag}> attribute {extra[0]!r} not supported; "
                            f"allowed: {', '.join(allowed)}")


def check_property_name(name: str, where: str) -> None:
    """Refuse a property name JSBSim cannot parse, or one a scenario must not drive."""
    if not re.fullmatch(props.PROPERTY_NAME_PATTERN, name):
        raise PitchlabError(f"{where}: property {name!r} is not a JSBSim property name "
                            "(path components start with a letter or '_', then letters, digits, '_', '-', '.')")
    if props.undrivable(name):
        raise PitchlabError(f"{where}: property {name!r} must not be set by a scenario: "
                            f"{' and '.join(props.UNDRIVABLE_PREFIXES)} properties (such as "
                            f"{', '.join(props.UNDRIVABLE_EXAMPLES)}) drive JSBSim's executive and "
                            "initial conditions; pitchlab trims once, at engagement")


def _parse_set(el: ET.Element, where: str) -> SetAction:
    _check_attributes(el, where)
    name = (el.get("name") or "").strip()
    if not name:
        raise PitchlabError(f"{where}: <set> without a name")
    check_property_name(name, f"{where}: <set>")
    value = _number(el.get("value"), where, f"<set name={name!r}> value")
    kind = el.get("type", "FG_VALUE")
    if kind not in _TYPES:
        raise PitchlabError(f"{where}: <set name={name!r}> type {kind!r}; allowed: {', '.join(_TYPES)}")
    action = el.get("action", "FG_STEP")
    if action not in _ACTIONS:
        raise PitchlabError(f"{where}: <set name={name!r}> action {action!r}; allowed: {', '.join(_ACTIONS)}")
    tc = 0.0
    if action != "FG_STEP":
        tc = _number(el.get("tc"), where, f"<set name={name!r}> tc", positive=True)
    return SetAction(prop=name, value=value, delta=kind == "FG_DELTA", action=_ACTIONS[action], tc_s=tc)


def _check_values(initial: dict, events, where: str) -> None:
    """Refuse values of pitchlab's scenario nodes outside their ranges, following each node
    through the events in time order (a relative command counts from a level trim)."""
    value = {name: (0.0 if default is None else default) for name, default in props.SCENARIO_PROPERTIES.items()}
    checks = [(name, v, f"{where}: <property> {name}") for name, v in initial.items()]
    for ev in events:
        checks += [(s.prop, (s.value, s.delta), f"{where}: event {ev.name!r}: <set name={s.prop!r}>") for s in ev.sets]
    for name, given, what in checks:
        if name not in props.SCENARIO_PROPERTY_RANGES:
            continue
        amount, delta = given if isinstance(given, tuple) else (given, False)
        value[name] = value[name] + amount if delta else amount
        low, high, unit = props.SCENARIO_PROPERTY_RANGES[name]
        if not low <= value[name] <= high:
            unit = f" {unit}" if unit else ""
            reached = f" takes it to {value[name]:g}{unit}" if delta else f" value {amount:g}{unit}"
            raise PitchlabError(f"{what}{reached}, outside the allowed [{low:g}, {high:g}]{unit}")


def _one(doc: ET.Element, tag: str, where: str) -> ET.Element | None:
    found = doc.findall(tag)
    if len(found) > 1:
        raise PitchlabError(f"{where}: {len(found)} <{tag}> elements; a scenario has at most one")
    return found[0] if found else None


def load_scenario(name_or_path: str, root: Path | None = None) -> Scenario:
    """Read and check a scenario; PitchlabError names the file and element at fault."""
    path = resolve_scenario(name_or_path, root)
    doc = parse_xml(path, "scenario")
    where = str(path)
    if doc.tag != "runscript":
        raise PitchlabError(f"{where}: root element <{doc.tag}>; a scenario is a JSBSim <runscript>")
    _check_attributes(doc, where)
    for child in doc:
        if child.tag not in _TOP_LEVEL:
            raise PitchlabError(f"{where}: element <{child.tag}> in <runscript> not supported; "
                                f"allowed: {', '.join(f'<{t}>' for t in _TOP_LEVEL)}")
    use = _one(doc, "use", where)
    if use is None or not use.get("aircraft") or not use.get("initialize"):
        raise PitchlabError(f"{where}: needs <use aircraft=\"{AIRCRAFT_NAME}\" initialize=\"...\"/>")
    _check_attributes(use, where)
    aircraft, initialize = use.get("aircraft"), use.get("initialize")
    for attr, name in (("aircraft", aircraft), ("initialize", initialize)):
        check_file_name(name, f"{where}: <use {attr}=...>")
    try:
        aircraft = canonical_name(aircraft, root)
        altitude = initial_altitude_m(aircraft, initialize, root)
    except PitchlabError as exc:
        raise PitchlabError(f"{where}: <use aircraft={aircraft!r} initialize={initialize!r}>: {exc}") from None
    run = _one(doc, "run", where)
    if run is None:
        raise PitchlabError(f"{where}: needs a <run start end dt> element")
    _check_attributes(run, where)
    start = _number(run.get("start", "0"), where, "<run> start")
    end = _number(run.get("end"), where, "<run> end")
    dt = _number(run.get("dt"), where, "<run> dt", positive=True)
    if end - start <= 0:
        raise PitchlabError(f"{where}: <run> duration end - start = {end - start:g} s must be positive")
    check_frames(start, end, dt, where)
    initial: dict[str, float] = {}
    for el in run.findall("property"):
        _check_attributes(el, where)
        name = (el.text or "").strip()
        check_property_name(name, f"{where}: <property>")
        if name in initial:
            raise PitchlabError(f"{where}: <property> {name} is given twice")
        initial[name] = _number(el.get("value", "0"), where, f"<property> {name} value")
    events = []
    for i, ev in enumerate(run.findall("event")):
        ev_where = f"{where}: event {ev.get('name') or i + 1!r}"
        _check_attributes(ev, ev_where)
        for attr in ("persistent", "continuous"):
            if ev.get(attr, "false").lower() not in ("false", "0"):
                raise PitchlabError(f"{ev_where}: {attr} events are not supported")
        cond = ev.find("condition")
        if cond is None:
            raise PitchlabError(f"{ev_where}: needs a <condition>")
        time_s = _parse_condition(cond.text, ev_where)
        sets = tuple(_parse_set(s, ev_where) for s in ev.findall("set"))
        for child in ev:
            if child.tag not in ("condition", "set", "notify", "description", "delay"):
                raise PitchlabError(f"{ev_where}: element <{child.tag}> not supported")
        if ev.find("delay") is not None:
            time_s += _number(ev.find("delay").text, ev_where, "<delay>")
        events.append(Event(name=ev.get("name") or f"event {i + 1}", time_s=time_s, sets=sets))
    for child in run:
        if child.tag not in ("property", "event", "description"):
            raise PitchlabError(f"{where}: element <{child.tag}> in <run> not supported")
    events.sort(key=lambda e: e.time_s)
    _check_values(initial, events, where)
    settings_el = _one(doc, "pitchlab", where)
    settings = dict(settings_el.attrib) if settings_el is not None else {}
    design = settings.pop("design", None)
    design_path = ""
    if design is not None:
        try:
            design_path = str(resolve_scenario(design.strip(), root))
        except PitchlabError as exc:
            raise PitchlabError(f"{where}: <pitchlab design={design!r}>: {exc}") from None
    description = (doc.findtext("description") or doc.get("name") or "").strip()
    return Scenario(name=path.stem, path=path, description=" ".join(description.split()),
                    aircraft=aircraft, initialize=initialize, start_s=start, end_s=end, dt_s=dt,
                    events=tuple(events), initial=initial, settings=settings,
                    initial_altitude_m=altitude, design_scenario=design_path)
