"""Design sets: the flight conditions a robust tuning is optimised over, and the held-out ones
it is judged on (``pitchlab tune --design-set FILE``).

A design set is a TOML file; its held-out partner another, which it names::

    description = "c172x envelope at 3084 m and around it"
    plant = "aircraft"                     # optional, default each scenario's own
    design = "thesis_12p5deg_aircraft"     # where the untuned controller is designed
    seeds = [1]                            # default seeds per condition
    heldout = "design_envelope_heldout"    # a bundled name, or a .toml path beside this file

    [constraints]
    envelope_penalty = 100.0               # a flight that ends in trouble, in untuned costs
    min_gain_margin_db = 6.0               # optional: linear margins at the design trim ...
    min_phase_margin_deg = 45.0
    handling_level = 2                     # ... and the worst category-A Level allowed (1-3)
    margin_penalty = 1.0                   # untuned costs per dB, deg or Level short

    [[condition]]
    name = "step_80kcas"                   # unique; a file-safe label
    scenario = "thesis_12p5deg_aircraft"   # a scenario name or .xml file ...
    set = { airspeed_kcas = 80 }           # ... at this sweep point (pitchlab.flight.sweeps.PARAMETERS)
    weight = 1.0                           # > 0; enters the weighted mean
    seeds = [1, 2]                         # optional: this condition's own seeds
    aircraft = "c172x"                     # optional: an aircraft profile (aircraft/NAME/)

    [[condition]]
    name = "alt_5000m"
    sweep = "sweep_altitude"               # or a point of a sweep file ...
    point = 5000                           # ... by its value

The held-out file has ``description``, ``seeds`` and ``[[condition]]`` tables in the same
form (its weights enter its weighted-mean summary). A condition is refused, with the whole
design set, before anything is flown or written (one line, naming the file and condition):
an unknown scenario, sweep, point, parameter or aircraft profile; a weight that is not a
positive finite number; seeds that are not distinct whole numbers; an empty held-out set; a
condition the plant cannot fly (a property it lacks, an airspeed on the bench, an aircraft
that cannot trim there: :func:`check_flyable`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import check_name
from pitchlab.core.paths import data_entries, data_roots, find_data
from pitchlab.core.toml_values import TomlValues, read_toml
from pitchlab.flight.scenarios import Scenario, load_scenario, with_aircraft
from pitchlab.flight.sweeps import DESIGN_SET_MARK as MARK, is_design_set, load_sweep, apply_parameter
from pitchlab.plants import DEFAULT_PLANT, plant_kind
from pitchlab.plants.profiles import available_profiles
from pitchlab.design.controllers import design_scenario_of
from pitchlab.plants.base import TrimError

SET_KEYS = {"description", "plant", "design", "seeds", "heldout", "constraints", "condition"}
HELDOUT_KEYS = {"description", "seeds", "condition"}
CONDITION_KEYS = {"name", "scenario", "sweep", "point", "set", "weight", "seeds", "aircraft"}


@dataclass(frozen=True)
class Constraints:
    """Penalties a design-set objective adds (:mod:`.set_objective`, :mod:`.margin_constraint`).

    Attributes
    ----------
    envelope_penalty : float
        What a flight that ends in trouble (stall, envelope limit, divergence, a run that did
        not finish) costs, in units of the untuned controller's cost on that condition, plus
        as much again times the fraction of the run it did not fly.
    min_gain_margin_db : float or None
        The least linear gain margin at the design trim, dB; None: not constrained.
    min_phase_margin_deg : float or None
        The least linear phase margin at the design trim, deg; None: not constrained.
    handling_level : int or None
        The worst MIL-STD-1797A category-A Level allowed, 1, 2 or 3; None: not constrained.
    margin_penalty : float
        Untuned costs added per dB, per deg and per Level of shortfall (>= 0).
    """

    envelope_penalty: float = 100.0
    min_gain_margin_db: float | None = None
    min_phase_margin_deg: float | None = None
    handling_level: int | None = None
    margin_penalty: float = 1.0

    @property
    def needs_analysis(self) -> bool:
        """Whether a margin or Level constraint is named (each candidate is then analysed)."""
        return any(v is not None for v in (self.min_gain_margin_db, self.min_phase_margin_deg, self.handling_level))

    def margin_dict(self) -> dict:
        """The margin constraints, JSON-ready (for the artefact and the tuning's identity)."""
        return {"min_gain_margin_db": self.min_gain_margin_db, "min_phase_margin_deg": self.min_phase_margin_deg,
                "handling_level": self.handling_level, "margin_penalty": self.margin_penalty}


CONSTRAINT_KEYS = ("envelope_penalty", "min_gain_margin_db", "min_phase_margin_deg", "handling_level",
                   "margin_penalty")
"""What a design set's ``[constraints]`` table may hold."""
HANDLING_LEVELS = (1, 2, 3)


@dataclass(frozen=True)
class DesignCondition:
    """One condition: a scenario as flown, its plant, weight and seeds.

    Attributes
    ----------
    name : str
        Unique label within its set (file-safe).
    scenario : Scenario
        As flown: the sweep point's parameters and the aircraft profile applied.
    plant : str
    weight : float
        > 0.
    seeds : tuple of int
        The noise/turbulence seeds it is flown with.
    declared : dict
        The TOML table it came from (for the artefact and the tuning's identity).
    """

    name: str
    scenario: Scenario
    plant: str
    weight: float
    seeds: tuple
    declared: dict = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class DesignSet:
    """A design set and its held-out partner (module docstring)."""

    path: Path
    description: str
    design_scenario: Scenario
    plant: str
    conditions: tuple
    heldout: tuple
    heldout_path: Path
    constraints: Constraints = Constraints()

    @property
    def n_design_flights(self) -> int:
        """Flights per candidate: the design conditions' seeds."""
        return sum(len(c.seeds) for c in self.conditions)

    @property
    def n_heldout_flights(self) -> int:
        return sum(len(c.seeds) for c in self.heldout)


def _read(path: Path, what: str) -> dict:
    return read_toml(path, what)


def _set_path(name_or_path: str, beside: Path | None, root: Path | None, what: str) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.is_absolute() and beside is not None and not path.is_file():
            path = beside / path
        return path
    if beside is not None and (beside / f"{name_or_path}.toml").is_file():  # a set's partner beside it
        return beside / f"{name_or_path}.toml"
    found = find_data("scenarios", f"{name_or_path}.toml", root)
    return found if found is not None else data_roots(root)[-1][0] / "scenarios" / f"{name_or_path}.toml"


def _seeds(value, where: str) -> tuple:
    c = TomlValues(where)
    if not isinstance(value, list) or not value:
        c.refuse("seeds", "must be a non-empty list of whole numbers")
    seeds = tuple(c.integer(s, f"seeds[{i + 1}]", low=0) for i, s in enumerate(value))
    if len(set(seeds)) != len(seeds):
        c.refuse("seeds", "must be distinct")
    return seeds


def _weight(value, where: str) -> float:
    return TomlValues(where).number(value, "weight", low=0.0, open_low=True, allowed="a positive finite number")


def _sweep_point(sweep: str, point, where: str, beside: Path, root: Path | None) -> Scenario:
    path = _set_path(sweep, beside, root, "sweep")
    if not path.is_file():
        raise PitchlabError(f"{where}: unknown sweep {sweep!r} ({path} does not exist)")
    point = TomlValues(where).number(point, "point", allowed="one of the sweep's values")
    points = load_sweep(path, root)
    label = f"{point:g}"
    found = [sc for sc in points if sc.case.endswith(f"={label}]")]
    if not found:
        values = ", ".join(sc.case.rsplit("=", 1)[1].rstrip("]") for sc in points)
        raise PitchlabError(f"{where}: sweep {sweep!r} has no point {label}; its values: {values}")
    return found[0]


def _condition(table, index: int, where: str, default_seeds, default_plant, beside: Path, root) -> DesignCondition:
    if not isinstance(table, dict):
        raise PitchlabError(f"{where}: condition {index + 1} must be a table ([[condition]])")
    name = table.get("name")
    label = f"{where}: condition {name if isinstance(name, str) else index + 1!r}"
    unknown = sorted(set(table) - CONDITION_KEYS)
    if unknown:
        raise PitchlabError(f"{label}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(CONDITION_KEYS))}")
    check_name(name, f"{label}: name")
    if ("scenario" in table) == ("sweep" in table):
        raise PitchlabError(f"{label}: give either scenario = NAME or sweep = NAME with point = VALUE")
    if "sweep" in table:
        if "point" not in table:
            raise PitchlabError(f"{label}: sweep needs point = VALUE (one of its values)")
        sweep = TomlValues(label).string(table["sweep"], "sweep", allowed="a sweep's name or .toml file")
        sc = _sweep_point(sweep, table["point"], label, beside, root)
    else:
        if "point" in table:
            raise PitchlabError(f"{label}: point needs sweep = NAME")
        scenario = table["scenario"]
        if not isinstance(scenario, str):
            raise PitchlabError(f"{label}: scenario = {scenario!r} must name a scenario")
        ref = Path(scenario)
        if ref.suffix == ".xml" and not ref.is_absolute() and not ref.is_file():
            ref = beside / ref
        try:
            sc = load_scenario(str(ref) if ref.suffix == ".xml" else scenario, root)
        except PitchlabError as exc:
            raise PitchlabError(f"{label}: {exc}") from None
    overrides = TomlValues(label).table(table.get("set", {}), "set", allowed="a table of sweep parameter = value")
    for parameter, value in overrides.items():
        sc = apply_parameter(sc, parameter, value, label, f"set.{parameter}")
    plant = default_plant or sc.settings.get("plant", DEFAULT_PLANT)
    try:
        kind = plant_kind(plant)
    except PitchlabError as exc:
        raise PitchlabError(f"{label}: {exc}") from None
    if "aircraft" in table:
        if not kind.has_aircraft:
            raise PitchlabError(f"{label}: aircraft = {table['aircraft']!r}, but the {plant} has no aircraft profiles")

        profile = table["aircraft"]
        if not isinstance(profile, str) or profile not in available_profiles(root):
            raise PitchlabError(f"{label}: unknown aircraft profile {profile!r}; allowed: "
                                f"{', '.join(available_profiles(root))}")
        try:
            sc = with_aircraft(sc, profile, root)
        except PitchlabError as exc:
            raise PitchlabError(f"{label}: {exc}") from None
    weight = _weight(table.get("weight", 1.0), label)
    seeds = _seeds(table["seeds"], label) if "seeds" in table else default_seeds
    sc = replace(sc, case=name)
    try:
        kind.check_scenario(sc, root)
    except PitchlabError as exc:
        raise PitchlabError(f"{label}: the {plant} cannot fly it: {exc}") from None
    return DesignCondition(name, sc, plant, weight, seeds, dict(table))


def _conditions(doc: dict, where: str, default_plant, beside: Path, root) -> tuple:
    default_seeds = _seeds(doc["seeds"], where) if "seeds" in doc else (1,)
    tables = doc.get(MARK, [])
    if not isinstance(tables, list):
        raise PitchlabError(f"{where}: condition must be an array of tables ([[condition]])")
    out = tuple(_condition(t, i, where, default_seeds, default_plant, beside, root) for i, t in enumerate(tables))
    names = [c.name for c in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise PitchlabError(f"{where}: condition {twice[0]!r} is named twice")
    return out


def _number(value, where: str, key: str, allowed: str, low: float | None = None) -> float:
    return TomlValues(where).number(value, f"constraints.{key}", low=low, allowed=allowed)


def _constraints(value, where: str) -> Constraints:
    if not isinstance(value, dict):
        raise PitchlabError(f"{where}: [constraints] must be a table")
    unknown = sorted(set(value) - set(CONSTRAINT_KEYS))
    if unknown:
        raise PitchlabError(f"{where}: [constraints] unknown key {unknown[0]!r}; allowed: {', '.join(CONSTRAINT_KEYS)}")
    out = {"envelope_penalty": _number(value.get("envelope_penalty", Constraints.envelope_penalty), where,
                                       "envelope_penalty", "a finite number >= 0", 0.0),
           "margin_penalty": _number(value.get("margin_penalty", Constraints.margin_penalty), where,
                                     "margin_penalty", "a finite number >= 0", 0.0)}
    for key, allowed in (("min_gain_margin_db", "a finite number of dB"),
                         ("min_phase_margin_deg", "a finite number of deg, below 180")):
        if key in value:
            out[key] = _number(value[key], where, key, allowed)
    if out.get("min_phase_margin_deg", 0.0) >= 180.0:
        TomlValues(where).refuse("constraints.min_phase_margin_deg", f"= {value['min_phase_margin_deg']!r} "
                                 "must be a finite number of deg, below 180")
    if "handling_level" in value:
        out["handling_level"] = TomlValues(where).integer(
            value["handling_level"], "constraints.handling_level", low=min(HANDLING_LEVELS), high=max(HANDLING_LEVELS),
            allowed="1, 2 or 3 (the worst category-A Level allowed)")
    return Constraints(**out)


def available_design_sets(root: Path | None = None) -> list[str]:
    """Names of the design sets of the data folders (``scenarios/*.toml`` that name a held-out set)."""
    return sorted(design_set_origins(root))


def design_set_origins(root: Path | None = None) -> dict[str, tuple[Path, str]]:
    """Design-set name -> (file, origin) (:func:`pitchlab.core.paths.data_entries`)."""
    out = {}
    for name, (path, origin) in data_entries("scenarios", "*.toml", root).items():
        try:
            doc = read_toml(path)
        except PitchlabError:
            continue
        if is_design_set(doc) and "heldout" in doc:
            out[name] = (path, origin)
    return out


def load_design_set(name_or_path: str | Path, root: Path | None = None, plant: str | None = None) -> DesignSet:
    """Read and check a design set and its held-out partner (PitchlabError, one line).

    ``plant`` overrides the file's ``plant`` (and each scenario's own)."""
    path = _set_path(str(name_or_path), None, root, "design set")
    where = str(path)
    doc = _read(path, "design set")
    unknown = sorted(set(doc) - SET_KEYS)
    if unknown:
        raise PitchlabError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(SET_KEYS))}")
    plant = plant or doc.get("plant")
    if plant is not None and not isinstance(plant, str):
        raise PitchlabError(f"{where}: plant = {plant!r} must be a plant's name")
    conditions = _conditions(doc, where, plant, path.parent, root)
    if not conditions:
        raise PitchlabError(f"{where}: no design condition ([[condition]]); a design set needs at least one")
    if "heldout" not in doc or not isinstance(doc["heldout"], str):
        raise PitchlabError(f"{where}: heldout = NAME is missing: a design set names the held-out set it is "
                            "judged on")
    heldout_path = _set_path(doc["heldout"], path.parent, root, "held-out set")
    held_doc = _read(heldout_path, "held-out set")
    unknown = sorted(set(held_doc) - HELDOUT_KEYS)
    if unknown:
        raise PitchlabError(f"{heldout_path}: unknown key {unknown[0]!r} in a held-out set; allowed: "
                            f"{', '.join(sorted(HELDOUT_KEYS))}")
    heldout = _conditions(held_doc, str(heldout_path), plant, heldout_path.parent, root)
    if not heldout:
        raise PitchlabError(f"{heldout_path}: the held-out set is empty; it needs at least one [[condition]]")
    shared = sorted({c.name for c in conditions} & {c.name for c in heldout})
    if shared:
        raise PitchlabError(f"{heldout_path}: condition {shared[0]!r} is also a design condition; a held-out "
                            "condition must be one tuning never sees")
    plants = {c.plant for c in conditions + heldout}
    if len(plants) > 1:
        raise PitchlabError(f"{where}: conditions on several plants ({', '.join(sorted(plants))}); one tuning "
                            "tunes one plant's controller")
    design_name = doc.get("design")
    if design_name is None:
        design = design_scenario_of(conditions[0].scenario, root)
    else:
        design_name = TomlValues(where).string(design_name, "design", allowed="a scenario's name")
        try:
            design = load_scenario(design_name, root)
        except PitchlabError as exc:
            raise PitchlabError(f"{where}: design: {exc}") from None
    aircraft = {c.scenario.aircraft for c in conditions + heldout}
    if len(aircraft) > 1 and _plant_kind(plants).has_aircraft:
        raise PitchlabError(f"{where}: conditions on several aircraft ({', '.join(sorted(aircraft))}); an artefact "
                            "is tuned for one aircraft profile")
    if _plant_kind(plants).has_aircraft and design.aircraft not in aircraft:
        design = with_aircraft(design, next(iter(aircraft)), root)
    constraints = _constraints(doc.get("constraints", {}), where)
    description = TomlValues(where).string(doc.get("description", ""), "description", blank=True)
    return DesignSet(path, description.strip(), design, plants.pop(), conditions, heldout,
                     heldout_path, constraints)


def _plant_kind(plants: set):
    return plant_kind(next(iter(plants)))


def check_flyable(conditions, root: Path | None = None, models=None) -> None:
    """PitchlabError naming the first condition whose plant cannot be engaged there (an
    aircraft that cannot trim at the condition); nothing is written."""
    for c in conditions:
        try:
            plant_kind(c.plant).build(c.scenario, root, models).engage(0)
        except TrimError as exc:
            raise PitchlabError(f"{c.scenario.path}: condition {c.name!r}: the {c.plant} cannot fly it: {exc}") from None
