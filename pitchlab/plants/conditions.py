"""A scenario's flight condition on an aircraft profile: the altitude its initial-conditions
file sets, and the same scenario flown on another profile (``--aircraft``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from pitchlab.core import jsbsim_properties as props
from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_files import check_aircraft_file, check_initial_conditions
from pitchlab.core.paths import check_file_name
from pitchlab.plants.profiles import canonical_name, load_profile


def initial_altitude_m(aircraft: str, initialize: str, root: Path | None = None) -> float:
    """The altitude an initial-conditions file sets, m, once the aircraft's profile and the
    file its condition ``initialize`` maps to are checked
    (:func:`pitchlab.core.jsbsim_files.check_initial_conditions`)."""
    check_file_name(initialize, "<use initialize=...>")
    profile = load_profile(aircraft, root)
    if profile.model_file is not None:
        check_aircraft_file(profile.folder / profile.model_file)
    return check_initial_conditions(profile.condition_file(initialize))


def with_aircraft(sc, aircraft: str, root: Path | None = None):
    """``sc`` flown on the aircraft profile ``aircraft`` (a name or alias, validated): the same
    condition name, resolved to that aircraft's own condition."""
    name = canonical_name(aircraft, root)
    try:
        altitude = initial_altitude_m(name, sc.initialize, root)
    except PitchlabError as exc:
        raise PitchlabError(f"--aircraft {aircraft}: {exc}") from None
    if any(k == props.IC_ALTITUDE_FT for k, _ in sc.ic_overrides):
        altitude = sc.initial_altitude_m
    return replace(sc, aircraft=name, initial_altitude_m=altitude)
