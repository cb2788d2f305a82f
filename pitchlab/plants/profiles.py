"""Aircraft profiles: what pitchlab knows of each aircraft it flies, one TOML file each.

``aircraft/NAME/pitchlab.toml`` (NAME: the profile's name, the folder's name) gives the JSBSim
model (``[model] stock = "c172p"``, an aircraft of the jsbsim wheel, or ``file = "NAME.xml"``,
pitchlab's own model in the folder), how pitchlab's channel attaches to it (``[attach]``), the
elevator's travel and hinge-moment geometry (``[elevator]``), the servo's gearing and limits
(``[servo]``), the envelope (``[envelope]``), and the named initial conditions
(``[conditions]``: a shipped scenario's condition name -> this aircraft's own IC file in the
folder). Every number is an inline table ``{ value = ..., source = "..." }``: where it comes
from travels with it. docs/aircraft.md describes the format field by field.

:func:`load_profile` reads and validates one (cached), :func:`available_profiles` lists them;
a bad profile is a PitchlabError naming the file and field, and what is allowed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_properties import SITL_DIRECT_CONTROLS, SITL_SERVO_CONTROL
from pitchlab.core.names import check_name
from pitchlab.core.paths import check_file_name, data_roots, jsbsim_data_dir
from pitchlab.core.toml_values import TomlValues, read_toml, shown
from pitchlab.core.units import DEG
from pitchlab.plants.hinge import HingeParams
from pitchlab.plants.envelope import EnvelopeLimits

PROFILE_FILE = "pitchlab.toml"

LOAD_FACTOR_CATEGORIES = {"normal": (3.8, -1.52), "utility": (4.4, -1.76), "aerobatic": (6.0, -3.0)}
"""Limit load factors (positive, negative), g, by 14 CFR 23.337 category (normal: the upper bound
of 2.1 + 24000/(W + 10000), 3.8; negative 0.4 of positive; aerobatic 6.0 and 0.5 of positive)."""

_PROPERTY = r"[A-Za-z_][A-Za-z0-9_.-]*(\[[0-9]+\])?(/[A-Za-z_][A-Za-z0-9_.-]*(\[[0-9]+\])?)*"


@dataclass(frozen=True)
class Sourced:
    """A number (or pair) and where it comes from."""

    value: object
    source: str


@dataclass(frozen=True)
class Condition:
    """A named initial condition: ``file`` (stem of an IC file in the profile folder) and why
    it is this aircraft's equivalent of the scenario's condition (``note``)."""

    name: str
    file: str
    note: str = ""


@dataclass(frozen=True)
class ChannelMap:
    """One servo output of ArduPilot's JSON SITL driving one control (``[sitl.channels]``).

    ``pwm_channel`` counts from 1 (SERVO1 is ``pwm[0]``); ``pwm_range_us`` is the output's
    (min, max) in microseconds; ``reversed`` flips the direction. ``control`` is
    :data:`pitchlab.core.jsbsim_properties.SITL_SERVO_CONTROL` (through the thesis's servo) or
    a key of :data:`pitchlab.core.jsbsim_properties.SITL_DIRECT_CONTROLS`.
    """

    control: str
    pwm_channel: int
    pwm_range_us: tuple = (1000.0, 2000.0)
    reversed: bool = False

    def normalised(self, pwm_us: float) -> float:
        """The output as -1..1 (0 at the middle of the range), clipped."""
        low, high = self.pwm_range_us
        x = (2.0 * pwm_us - low - high) / (high - low)
        x = -x if self.reversed else x
        return -1.0 if x < -1.0 else 1.0 if x > 1.0 else x


DEFAULT_SITL_CHANNELS = (ChannelMap("aileron", 1), ChannelMap(SITL_SERVO_CONTROL, 2), ChannelMap("throttle", 3),
                         ChannelMap("rudder", 4))
"""ArduPlane's default outputs (SERVO1-4: aileron, elevator, throttle, rudder; 1000-2000 us), for
a profile without ``[sitl.channels]``."""


@dataclass(frozen=True)
class AircraftProfile:
    """One aircraft, as ``aircraft/NAME/pitchlab.toml`` gives it (see the module docstring).

    Units are in the field names: deg, m^2, m, 1/rad, kt (calibrated), A, deg/s, rad, g.
    """

    name: str
    folder: Path
    description: str
    stock: str | None
    model_file: str | None
    model_source: str
    elevator_property: str
    roll_property: str
    roll_chain: str
    roll_engage_property: str
    mixture_properties: tuple
    trim_controls: tuple
    elevator_travel_deg: Sourced
    elevator_area_m2: Sourced
    elevator_chord_m: Sourced
    ch_delta_per_rad: Sourced
    gearing_cas_kt: Sourced
    current_limit_a: Sourced
    rate_limit_dps: Sourced
    alpha_stall_rad: Sourced
    stall_speed_kcas: Sourced
    category: Sourced
    attitude_max_deg: Sourced
    conditions: tuple
    aliases: tuple = ()
    sitl_channels: tuple = DEFAULT_SITL_CHANNELS
    """The ArduPilot JSON SITL channel map (:class:`ChannelMap` each)."""

    @property
    def path(self) -> Path:
        return self.folder / PROFILE_FILE

    @property
    def travel_deg(self) -> tuple[float, float]:
        low, high = self.elevator_travel_deg.value
        return float(low), float(high)

    @property
    def load_factor_limits_g(self) -> tuple[float, float]:
        """(positive, negative) limit load factor of the category, g."""
        return LOAD_FACTOR_CATEGORIES[self.category.value]

    def stock_dir(self) -> Path | None:
        """The jsbsim wheel's folder of the stock model, or None for pitchlab's own."""
        return None if self.stock is None else jsbsim_data_dir() / "aircraft" / self.stock

    def condition_file(self, name: str) -> Path:
        """The IC file of the named condition: a ``[conditions]`` entry, else ``NAME.xml`` in
        the profile folder; PitchlabError if there is none."""
        check_file_name(name, "initial conditions")
        stem = next((c.file for c in self.conditions if c.name == name), name)
        path = self.folder / f"{stem}.xml"
        if not path.is_file():
            known = ", ".join(c.name for c in self.conditions)
            raise PitchlabError(f"initial conditions {name!r} not found for aircraft {self.name!r}: {path} does "
                                f"not exist (its conditions: {known})")
        return path

    def condition_note(self, name: str) -> str:
        return next((c.note for c in self.conditions if c.name == name), "")


# -- validation ---------------------------------------------------------------------------

_TOP = {"description", "aliases", "model", "attach", "elevator", "servo", "envelope", "conditions", "sitl"}
_SECTIONS = {
    "model": {"stock", "file", "source"},
    "attach": {"elevator_property", "roll_property", "roll_chain", "roll_engage_property", "mixture_properties",
               "trim_controls", "note"},
    "elevator": {"travel_deg", "area_m2", "chord_m", "ch_delta_per_rad"},
    "servo": {"gearing_cas_kt", "current_limit_a", "rate_limit_dps"},
    "envelope": {"alpha_stall_rad", "stall_speed_kcas", "category", "attitude_max_deg"},
}
_OPTIONAL = {("model", "stock"), ("model", "file"), ("attach", "mixture_properties"), ("attach", "trim_controls"),
             ("attach", "note")}
_RANGES = {
    ("elevator", "area_m2"): (0.05, 10.0, "m^2"),
    ("elevator", "chord_m"): (0.02, 2.0, "m"),
    ("elevator", "ch_delta_per_rad"): (-2.0, -0.01, "1/rad (a restoring hinge moment is negative)"),
    ("servo", "gearing_cas_kt"): (30.0, 300.0, "kt"),
    ("servo", "current_limit_a"): (0.1, 50.0, "A"),
    ("servo", "rate_limit_dps"): (5.0, 500.0, "deg/s"),
    ("envelope", "alpha_stall_rad"): (0.1, 0.5, "rad (about 6 to 29 deg)"),
    ("envelope", "stall_speed_kcas"): (20.0, 150.0, "kt"),
    ("envelope", "attitude_max_deg"): (10.0, 90.0, "deg"),
}


class _Checker(TomlValues):
    """:class:`TomlValues` with the profile's ``{ value = ..., source = "..." }`` entries."""

    def __init__(self, path: Path):
        super().__init__(path)
        self.path = path

    def fail(self, field: str, message: str):
        self.refuse(field, message)

    def text(self, table: dict, key: str, where: str, pattern: str | None = None, what: str = "a string") -> str:
        return self.string(table.get(key), f"{where}.{key}", pattern=pattern, allowed=what)

    def sourced(self, table: dict, key: str, where: str) -> dict:
        field = f"{where}.{key}"
        value = self.table(table.get(key), field, allowed="a table { value = ..., source = \"...\" }")
        self.keys(value, {"value", "source"}, field)
        if "value" not in value:
            self.fail(field, "has no value; give { value = ..., source = \"...\" }")
        self.string(value.get("source"), f"{field}.source", allowed="a string naming where the value comes from")
        return value

    def sourced_number(self, table: dict, key: str, where: str) -> Sourced:
        entry = self.sourced(table, key, where)
        low, high, unit = _RANGES[(where, key)]
        return Sourced(self.number(entry["value"], f"{where}.{key}", low=low, high=high, unit=unit), entry["source"])


def _parse(path: Path, name: str) -> AircraftProfile:
    c = _Checker(path)
    doc = read_toml(path, f"aircraft {name!r} profile")
    c.keys(doc, _TOP, "")
    for section, allowed in _SECTIONS.items():
        table = doc.get(section)
        if not isinstance(table, dict):
            c.fail(section, f"is missing; give a [{section}] table with {', '.join(sorted(allowed))}")
        c.keys(table, allowed, section)
        for key in allowed:
            if (section, key) not in _OPTIONAL and key not in table:
                c.fail(f"{section}.{key}", "is missing")
    description = c.string(doc.get("description", ""), "description", blank=True)
    aliases = c.strings(doc.get("aliases", []), "aliases", allowed="a list of names")
    for a in aliases:
        check_file_name(a, f"{path}: field aliases")
    if name in aliases:
        c.fail("aliases", f"= {shown(list(aliases))} must not hold the profile's own name {name!r}")

    model = doc["model"]
    stock, file = model.get("stock"), model.get("file")
    if (stock is None) == (file is None):
        c.fail("model", "must give exactly one of stock (a jsbsim wheel aircraft) or file (a model in the folder)")
    source = c.text(model, "source", "model")
    if stock is not None:
        stock = c.text(model, "stock", "model", r"[A-Za-z0-9_][A-Za-z0-9_.-]*", "a jsbsim aircraft name")
        stock_xml = jsbsim_data_dir() / "aircraft" / stock / f"{stock}.xml"
        if not stock_xml.is_file():
            known = sorted(p.name for p in (jsbsim_data_dir() / "aircraft").iterdir()
                           if (p / f"{p.name}.xml").is_file())
            c.fail("model.stock", f"= {stock!r} is not an aircraft of the jsbsim wheel; allowed: {', '.join(known)}")
    else:
        file = c.text(model, "file", "model", r"[A-Za-z0-9_][A-Za-z0-9_.-]*\.xml", "a .xml file name in the folder")
        if file != f"{name}.xml":
            c.fail("model.file", f"= {file!r} must be {name}.xml (JSBSim loads aircraft/NAME/NAME.xml)")
        if not (path.parent / file).is_file():
            c.fail("model.file", f"= {file!r}: {path.parent / file} does not exist")

    attach = doc["attach"]
    prop = r"%s" % _PROPERTY
    what = "a JSBSim property name"
    elevator_property = c.text(attach, "elevator_property", "attach", prop, what)
    roll_property = c.text(attach, "roll_property", "attach", prop, what)
    roll_engage = c.text(attach, "roll_engage_property", "attach", prop, what)
    roll_chain = c.text(attach, "roll_chain", "attach")
    if "note" in attach:
        c.string(attach["note"], "attach.note", blank=True)
    mixture = c.strings(attach.get("mixture_properties", []), "attach.mixture_properties", pattern=prop,
                        allowed="a list of JSBSim property names")
    controls = c.table(attach.get("trim_controls", {}), "attach.trim_controls", allowed="a table of property = value")
    trim_controls = []
    for k, v in controls.items():
        if not re.fullmatch(prop, k) or k.startswith(("simulation/", "ic/")):
            c.fail(f"attach.trim_controls.{k}", "must be a JSBSim control property (not simulation/ or ic/)")
        trim_controls.append((k, c.number(v, f"attach.trim_controls.{k}", low=-1.0, high=3.0,
                                          allowed="a number in [-1, 3]")))

    elevator = doc["elevator"]
    travel = c.sourced(elevator, "travel_deg", "elevator")
    travel_what = "[low, high] in deg (JSBSim sign, trailing edge down positive)"
    t = c.numbers(travel["value"], "elevator.travel_deg", length=2, allowed=travel_what)
    if not (-60.0 <= t[0] < 0.0 < t[1] <= 60.0):
        c.fail("elevator.travel_deg", f"= {shown(travel['value'])}: allowed -60 <= low < 0 < high <= 60 deg "
                                      "(low: trailing edge up)")
    env = doc["envelope"]
    category = c.sourced(env, "category", "envelope")
    c.choice(category["value"], "envelope.category", LOAD_FACTOR_CATEGORIES,
             allowed="one of " + ", ".join(LOAD_FACTOR_CATEGORIES))

    conditions_doc = doc.get("conditions")
    if not isinstance(conditions_doc, dict) or not conditions_doc:
        c.fail("conditions", "is missing; give [conditions.NAME] tables with file (an IC file stem in the folder)")
    conditions = []
    for cname, entry in conditions_doc.items():
        field = f"conditions.{cname}"
        c.table(entry, field, allowed="a table with file and note")
        c.keys(entry, {"file", "note"}, field)
        stem = c.text(entry, "file", field, r"[A-Za-z0-9_][A-Za-z0-9_.-]*", "an IC file stem in the folder")
        if not (path.parent / f"{stem}.xml").is_file():
            c.fail(f"{field}.file", f"= {stem!r}: {path.parent / (stem + '.xml')} does not exist")
        note = c.string(entry.get("note", ""), f"{field}.note", blank=True)
        conditions.append(Condition(cname, stem, note))

    sitl_channels = _sitl_channels(c, doc.get("sitl"))

    return AircraftProfile(
        name=name, folder=path.parent, description=description.strip(), stock=stock, model_file=file,
        model_source=source, elevator_property=elevator_property, roll_property=roll_property, roll_chain=roll_chain,
        roll_engage_property=roll_engage, mixture_properties=tuple(mixture),
        trim_controls=tuple(trim_controls),
        elevator_travel_deg=Sourced((t[0], t[1]), travel["source"]),
        elevator_area_m2=c.sourced_number(elevator, "area_m2", "elevator"),
        elevator_chord_m=c.sourced_number(elevator, "chord_m", "elevator"),
        ch_delta_per_rad=c.sourced_number(elevator, "ch_delta_per_rad", "elevator"),
        gearing_cas_kt=c.sourced_number(doc["servo"], "gearing_cas_kt", "servo"),
        current_limit_a=c.sourced_number(doc["servo"], "current_limit_a", "servo"),
        rate_limit_dps=c.sourced_number(doc["servo"], "rate_limit_dps", "servo"),
        alpha_stall_rad=c.sourced_number(env, "alpha_stall_rad", "envelope"),
        stall_speed_kcas=c.sourced_number(env, "stall_speed_kcas", "envelope"),
        category=Sourced(category["value"], category["source"]),
        attitude_max_deg=c.sourced_number(env, "attitude_max_deg", "envelope"),
        conditions=tuple(conditions), aliases=tuple(aliases), sitl_channels=sitl_channels,
    )


def _sitl_channels(c: _Checker, sitl) -> tuple:
    """``[sitl.channels.CONTROL]`` tables as :class:`ChannelMap`s (absent: ArduPlane's defaults)."""
    if sitl is None:
        return DEFAULT_SITL_CHANNELS
    c.table(sitl, "sitl", allowed="a table with channels")
    c.keys(sitl, {"channels", "note"}, "sitl")
    controls = (SITL_SERVO_CONTROL, *SITL_DIRECT_CONTROLS)
    table = c.table(sitl.get("channels"), "sitl.channels", allowed=f"a table of {', '.join(controls)}")
    c.keys(table, set(controls), "sitl.channels")
    if SITL_SERVO_CONTROL not in table:
        c.fail("sitl.channels", f"has no {SITL_SERVO_CONTROL}; the thesis's servo needs its channel")
    out, used = [], {}
    for control, entry in table.items():
        field = f"sitl.channels.{control}"
        c.table(entry, field, allowed="a table with pwm_channel, pwm_range_us, reversed")
        c.keys(entry, {"pwm_channel", "pwm_range_us", "reversed"}, field)
        number = c.number(entry.get("pwm_channel"), f"{field}.pwm_channel", low=1, high=32,
                          allowed="a whole number 1-32")
        if number != int(number):
            c.fail(f"{field}.pwm_channel", f"= {shown(number)}: allowed a whole number 1-32")
        if int(number) in used:
            c.fail(f"{field}.pwm_channel", f"= {int(number)} is {used[int(number)]}'s too")
        used[int(number)] = control
        low, high = c.numbers(entry.get("pwm_range_us", [1000.0, 2000.0]), f"{field}.pwm_range_us", length=2,
                              allowed="[min, max] in microseconds")
        if not 500.0 <= low < high <= 2500.0:
            c.fail(f"{field}.pwm_range_us", f"= {shown([low, high])}: allowed 500 <= min < max <= 2500 us")
        flip = entry.get("reversed", False)
        if not isinstance(flip, bool):
            c.fail(f"{field}.reversed", f"= {shown(flip)}: allowed true or false")
        out.append(ChannelMap(control, int(number), (float(low), float(high)), flip))
    return tuple(sorted(out, key=lambda m: m.pwm_channel))


# -- discovery ----------------------------------------------------------------------------

def profile_origins(root: Path | None = None) -> dict[str, tuple[Path, str]]:
    """Name -> (``aircraft/NAME/pitchlab.toml``, origin) of every profile on the search path
    (:func:`pitchlab.core.paths.data_roots`: the user's folders, then the bundled one; the first
    folder holding a name wins), whether or not it loads."""
    out: dict[str, tuple[Path, str]] = {}
    for folder, origin in data_roots(root):
        where = folder / "aircraft"
        for path in sorted(where.glob(f"*/{PROFILE_FILE}")) if where.is_dir() else ():
            out.setdefault(path.parent.name, (path, origin))
    return out


def available_profiles(root: Path | None = None) -> list[str]:
    """Names of the aircraft with a profile (``aircraft/NAME/pitchlab.toml``), sorted (whether
    or not it loads: :func:`load_profile` says why one does not)."""
    return sorted(profile_origins(root))


def _profile_path(name: str, root: Path | None) -> Path | None:
    """The first ``aircraft/NAME/pitchlab.toml`` of the search path that is there (a file); None
    if there is none; PitchlabError (for this name only) if something else is there (a folder,
    a device)."""
    for folder, _ in data_roots(root):
        path = folder / "aircraft" / name / PROFILE_FILE
        if path.is_file():
            return path
        if path.exists() or path.is_symlink():
            what = "a folder" if path.is_dir() else "not a regular file"
            raise PitchlabError(f"aircraft {name!r}: {path} is {what}; a profile is a TOML file (docs/aircraft.md)")
    return None


def _load_file(name: str, path: Path) -> AircraftProfile:
    stat = path.stat()
    return _load_cached(str(path), name, stat.st_mtime_ns, stat.st_size)


def _aliases(root: Path | None) -> tuple[dict, list, dict]:
    """(alias -> the profiles that claim it, the names of the profiles that do not load, name ->
    profile file): the aliases of every profile that loads, read from its own file (never by
    name lookup)."""
    claims: dict = {}
    broken = []
    files = {}
    for name in available_profiles(root):
        try:
            path = _profile_path(name, root)
            profile = _load_file(name, path)
        except PitchlabError:
            broken.append(name)
            continue
        files[name] = path
        for alias in profile.aliases:
            claims.setdefault(alias, []).append(name)
    return claims, broken, files


def canonical_name(name: str, root: Path | None = None) -> str:
    """The profile name ``name`` stands for: itself if ``aircraft/NAME/pitchlab.toml`` is on the
    search path (its own folder first), else the one profile listing it in ``aliases``.

    PitchlabError, one line: a folder (or anything not a file) where the profile file belongs;
    an alias claimed by two profiles (naming both); an unknown name (saying how many profiles
    did not load). A profile that does not load never breaks another name's lookup."""
    check_file_name(name, "aircraft")
    if _profile_path(name, root) is not None:
        return name
    claims, broken, files = _aliases(root)
    owners = claims.get(name, [])
    if len(owners) > 1:
        raise PitchlabError(f"aircraft {name!r}: an alias claimed by {len(owners)} profiles, "
                            f"{' and '.join(repr(o) for o in owners)} "
                            f"({', '.join(str(files[o]) for o in owners)}); "
                            "an alias must name one aircraft")
    if owners:
        return owners[0]
    allowed = sorted(set(available_profiles(root)) - set(broken)) + sorted(claims)
    note = (f"; {len(broken)} profile{'s' if len(broken) != 1 else ''} did not load ({', '.join(broken)}: "
            "pitchlab list says why)") if broken else ""
    looked = ", ".join(str(folder / "aircraft") for folder, _ in data_roots(root))
    raise PitchlabError(f"aircraft {name!r} not found: no {name}/{PROFILE_FILE} in {looked}; "
                        f"allowed: {', '.join(allowed) or '(none)'}{note}")


def load_profile(name: str, root: Path | None = None) -> AircraftProfile:
    """The profile of aircraft ``name`` (or an alias), validated; cached per file contents."""
    name = canonical_name(name, root)
    check_name(name, "aircraft profile (its folder's name)")
    return _load_file(name, _profile_path(name, root))


@lru_cache(maxsize=64)
def _load_cached(path: str, name: str, _mtime: int, _size: int) -> AircraftProfile:
    return _parse(Path(path), name)


def hinge_params(profile: AircraftProfile):
    """The profile's :class:`pitchlab.plants.aircraft.HingeParams`."""
    return HingeParams(area_m2=profile.elevator_area_m2.value, chord_m=profile.elevator_chord_m.value,
                       ch_delta_per_rad=profile.ch_delta_per_rad.value)


def envelope_limits(profile: AircraftProfile):
    """The profile's :class:`pitchlab.plants.envelope.EnvelopeLimits`."""
    high, low = profile.load_factor_limits_g
    return EnvelopeLimits(alpha_stall_rad=profile.alpha_stall_rad.value, stall_speed_kcas=profile.stall_speed_kcas.value,
                          load_factor_max_g=high, load_factor_min_g=low,
                          attitude_max_rad=profile.attitude_max_deg.value * DEG)
