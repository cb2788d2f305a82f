"""Sweeps: one scenario flown at a range of conditions, declared in a TOML file.

A sweep file in ``scenarios/`` (``NAME.toml``) names a base scenario, one swept parameter and
its values, and optionally parameters held fixed at other values than the base's::

    description = "Altitude (and so air temperature) from near sea level to 5000 m"
    base = "thesis_12p5deg_aircraft"
    parameter = "altitude_m"
    values = [50, 1000, 2000, 3084, 4000, 5000]

    [fixed]
    airspeed_kcas = 90

Each value gives one :class:`~pitchlab.flight.scenarios.Scenario` whose ``case`` is
``NAME[parameter=value]`` and whose ``design_scenario`` is the base: the controllers keep the
gains and artefacts of the nominal condition, so a sweep measures robustness, not retuning.

Parameters (:data:`PARAMETERS`):

- ``altitude_m``: entry altitude (JSBSim ``ic/h-sl-ft``); the air, and with the temperature
  fault on the gyro, follow the standard atmosphere. On the bench, the ambient temperature.
- ``airspeed_kcas``: entry calibrated airspeed (``ic/vc-kts``); aircraft only.
- ``noise_scale``: multiplies every gyro noise amplitude once the noise fault is on
  (``pitchlab/fault/noise-scale``; 1 is the preset's, the thesis's, severity).
- ``turbulence_severity``: JSBSim's MIL-F-8785C turbulence (``atmosphere/turb-type`` 3) at this
  probability-of-exceedance index (0-7); aircraft only. Seeded by the run's seed. The index sets
  the intensity above 2000 ft above ground; below 1000 ft the model uses the wind speed at
  20 ft instead (``atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps``, which a
  scenario may set), so the index alone does little near the ground.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from pitchlab.core import jsbsim_properties as props
from pitchlab.core.errors import PitchlabError
from pitchlab.core.paths import data_entries, find_data
from pitchlab.core.toml_values import TomlValues, read_toml
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.core.units import FT
from pitchlab.plants import plant_kind

@dataclass(frozen=True)
class SweepParameter:
    """A sweepable parameter: its allowed range, and how a value of it changes a scenario.

    Attributes
    ----------
    name : str
        The sweep file's ``parameter``.
    low, high : float
        The allowed values, in the unit the name gives.
    jsbsim_only : bool
        Whether it sets a JSBSim property or initial condition (a bench cannot fly it: its
        plant kind's ``check_scenario`` refuses the scenario).
    apply : callable
        ``apply(scenario, value) -> scenario``.
    """

    name: str
    low: float
    high: float
    jsbsim_only: bool
    apply: Callable


def _altitude(sc: Scenario, value: float) -> Scenario:
    overrides = dict(sc.ic_overrides, **{props.IC_ALTITUDE_FT: value / FT})
    return replace(sc, initial_altitude_m=value, ic_overrides=tuple(overrides.items()))


def _airspeed(sc: Scenario, value: float) -> Scenario:
    overrides = dict(sc.ic_overrides, **{props.IC_CAS_KTS: value})
    return replace(sc, ic_overrides=tuple(overrides.items()))


def _noise(sc: Scenario, value: float) -> Scenario:
    return replace(sc, initial={**sc.initial, props.FAULT_NOISE_SCALE: value})


def _turbulence(sc: Scenario, value: float) -> Scenario:
    return replace(sc, initial={**sc.initial, props.TURBULENCE_TYPE: 3.0 if value > 0 else 0.0,
                                props.TURBULENCE_SEVERITY: value})


PARAMETERS = {p.name: p for p in (
    SweepParameter("altitude_m", 0.0, 20000.0, False, _altitude),
    SweepParameter("airspeed_kcas", 40.0, 200.0, True, _airspeed),
    SweepParameter("noise_scale", 0.0, 100.0, False, _noise),
    SweepParameter("turbulence_severity", 0.0, 7.0, True, _turbulence),
)}
"""Sweepable parameter name -> :class:`SweepParameter`."""

_KEYS = {"description", "base", "parameter", "values", "fixed"}


def available_sweeps(root: Path | None = None) -> list[str]:
    """Names of the sweep files of the data folders (not the design sets beside them: :func:`is_sweep_file`)."""
    return sorted(sweep_origins(root))


def sweep_origins(root: Path | None = None) -> dict[str, tuple[Path, str]]:
    """Sweep name -> (file, origin) (:func:`pitchlab.core.paths.data_entries`)."""
    return {name: entry for name, entry in data_entries("scenarios", "*.toml", root).items() if is_sweep_file(entry[0])}


def is_sweep_file(path: Path) -> bool:
    """Whether a TOML file in ``scenarios/`` is a sweep: not a design or held-out set
    (:mod:`pitchlab.tuning.design_set`, whose files have ``[[condition]]`` tables). A file
    that does not parse counts as a sweep, so that loading it reports the error."""
    try:
        return not is_design_set(read_toml(Path(path), "sweep file"))
    except PitchlabError:
        return True


def _sweep_path(name_or_path: str, root: Path | None) -> Path | None:
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.is_file():
            raise PitchlabError(f"sweep file not found: {path}")
        return path
    candidate = find_data("scenarios", f"{name_or_path}.toml", root)
    return candidate if candidate is not None and candidate.is_file() else None


def _format_value(value: float) -> str:
    return f"{value:g}"


def apply_parameter(sc: Scenario, name: str, value: float, where: str, field: str | None = None) -> Scenario:
    """``sc`` with the sweep parameter ``name`` set to ``value`` (a TOML value, checked:
    :class:`~pitchlab.core.toml_values.TomlValues`; ``field``, default ``name``, names it)."""
    if name not in PARAMETERS:
        raise PitchlabError(f"{where}: unknown parameter {name!r}; allowed: {', '.join(PARAMETERS)}")
    parameter = PARAMETERS[name]
    value = TomlValues(where).number(value, field or name, low=parameter.low, high=parameter.high)
    sc = parameter.apply(sc, value)
    return replace(sc, initial=dict(sc.initial), ic_overrides=tuple(sorted(dict(sc.ic_overrides).items())))


def load_sweep(path: Path, root: Path | None = None) -> list[Scenario]:
    """The scenarios of a sweep file, one per value, in the file's order."""
    where = str(path)
    c = TomlValues(where)
    doc = read_toml(path, "sweep file")
    unknown = set(doc) - _KEYS
    if is_design_set(doc):
        raise PitchlabError(f"{where}: a design set (pitchlab tune --design-set), not a sweep")
    if unknown:
        raise PitchlabError(f"{where}: unknown key {sorted(unknown)[0]!r}; allowed: {', '.join(sorted(_KEYS))}")
    for key in ("base", "parameter", "values"):
        if key not in doc:
            raise PitchlabError(f"{where}: {key} is missing")
    c.string(doc["base"], "base", allowed="a scenario's name or .xml file")
    parameter = c.choice(doc["parameter"], "parameter", PARAMETERS)
    p = PARAMETERS[parameter]
    values = c.numbers(doc["values"], "values", allowed="a non-empty list of numbers", low=p.low, high=p.high)
    if len(set(values)) != len(values):
        raise PitchlabError(f"{where}: values must be distinct numbers")
    fixed = c.table(doc.get("fixed", {}), "fixed", allowed="a table of parameter = value")
    if parameter in fixed:
        raise PitchlabError(f"{where}: {parameter} is both swept and fixed")
    base_path = Path(doc["base"])
    if not base_path.is_absolute() and base_path.suffix == ".xml":
        base_path = path.parent / base_path
    try:
        base = load_scenario(str(base_path) if base_path.suffix == ".xml" else doc["base"], root)
    except PitchlabError as exc:
        raise PitchlabError(f"{where}: base: {exc}") from None
    for name, value in fixed.items():
        base = apply_parameter(base, name, value, where, f"fixed.{name}")
    description = c.string(doc.get("description", ""), "description", blank=True).strip()
    out = []
    for value in values:
        sc = apply_parameter(base, parameter, value, where)
        label = _format_value(float(value))
        design = base.design_scenario if base.design_scenario != base.name else str(base.path)
        out.append(replace(sc, case=f"{path.stem}[{parameter}={label}]", design_scenario=design,
                           description=description or sc.description))
    return out


def load_scenarios(name_or_path: str, root: Path | None = None) -> list[Scenario]:
    """A scenario name or file (one scenario), or a sweep name or ``.toml`` file (several)."""
    sweep = _sweep_path(name_or_path, root)
    if sweep is not None:
        return load_sweep(sweep, root)
    return [load_scenario(name_or_path, root)]


def check_plant(sc: Scenario, plant: str, root: Path | None = None) -> None:
    """Refuse a scenario the plant cannot fly (its kind's ``check_scenario``: on the aircraft a
    property the model does not have, looked up in a loaded model; on the bench a JSBSim-only
    one). Checked before anything is designed, flown or written."""
    plant_kind(plant).check_scenario(sc, root)


DESIGN_SET_MARK = "condition"
"""A TOML file with ``[[condition]]`` tables is a design or held-out set, not a sweep."""


def is_design_set(doc: dict) -> bool:
    """Whether a parsed TOML document is a design or held-out set (not a sweep)."""
    return DESIGN_SET_MARK in doc
