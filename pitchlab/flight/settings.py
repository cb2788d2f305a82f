"""Run settings a JSBSim script cannot hold: plant, controller, gyro preset and placement, seed, rates.

Three layers, each overriding the one before: the defaults below, the scenario's
``<pitchlab .../>`` element (attributes of the same names), and the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from pitchlab.controllers.fuzzy_pid import DEFAULT_READING, READINGS
from pitchlab.core.errors import PitchlabError

from pitchlab.plants import DEFAULT_PLANT, PLANTS as _PLANT_KINDS, PlantNames, plant_kind
from pitchlab.controllers import controller_kind
from pitchlab.gyro.presets import GYRO_PRESETS as PRESETS

PLANTS = PlantNames(_PLANT_KINDS)
"""The built-in plant names (keys of :data:`pitchlab.plants.PLANTS`, which knows what each is);
``in`` holds for a user's plant reference too (:func:`pitchlab.plants.plant_kind`)."""
PLACEMENTS = ("feedback", "reference")


MAX_CONTROLLER_TIMEOUT_S = 86400.0
"""The longest an external controller may be given to answer a frame, s (a day; the socket's
timeout must fit the operating system's time value)."""

@dataclass(frozen=True)
class RunSettings:
    """What to fly a scenario with.

    Attributes
    ----------
    plant : str
        ``aircraft`` (full JSBSim dynamics, the default :data:`pitchlab.plants.DEFAULT_PLANT`),
        ``bench`` (the thesis's servo-only loop), an entry point's name, or a user's plant kind
        ``module:Class`` or ``file.py:Class`` (:func:`pitchlab.plants.plant_kind`).
    controller : str
        A controller kind's name (:data:`pitchlab.controllers.CONTROLLERS`, an entry point's) or
        a user's controller reference, ``module:Class`` or ``file.py:Class``
        (:func:`pitchlab.controllers.controller_kind`).
    gyro_preset : str
        A name from :data:`pitchlab.gyro.presets.GYRO_PRESETS`.
    gyro_placement : {"feedback", "reference"} or None
        None: ``feedback`` in the aircraft, ``reference`` (the thesis's) on the bench.
    seed : int
        Seeds every random draw of the run (gyro turn-on errors and noise).
    controller_rate_hz : float or None
        Controller update rate; None: every frame. Must divide the frame rate.
    fuzzy_reading : str
        How the untuned fuzzy controllers read their rule tables: a name from
        :data:`pitchlab.controllers.fuzzy_pid.READINGS` (artefacts carry their own).
    controller_timeout_s : float or None
        How long an external controller (:mod:`pitchlab.controllers.external`) may take to
        answer one frame, s; None: :data:`pitchlab.controllers.external.DEFAULT_TIMEOUT_S`.
    """

    plant: str = DEFAULT_PLANT
    controller: str = "pid"
    gyro_preset: str = "thesis"
    gyro_placement: str | None = None
    seed: int = 1
    controller_rate_hz: float | None = None
    fuzzy_reading: str = DEFAULT_READING
    controller_timeout_s: float | None = None

    @property
    def placement(self) -> str:
        """The gyro placement in force."""
        if self.gyro_placement is not None:
            return self.gyro_placement

        return plant_kind(self.plant).default_placement

    def with_text_values(self, values: dict[str, str], source: str) -> "RunSettings":
        """A copy with fields given as text (XML attributes, CLI options); errors name ``source``."""
        known = {f.name for f in fields(self)}
        changes: dict = {}
        for key, text in values.items():
            if key not in known:
                raise PitchlabError(f"{source}: unknown setting {key!r}; allowed: {', '.join(sorted(known))}")
            text = str(text).strip()
            if key == "seed":
                try:
                    value = int(text)
                except ValueError:
                    raise PitchlabError(f"{source}: seed = {text!r} is not a whole number") from None
                if value < 0:
                    raise PitchlabError(f"{source}: seed = {value} must not be negative")
            elif key in ("controller_rate_hz", "controller_timeout_s"):
                try:
                    value = float(text)
                except ValueError:
                    raise PitchlabError(f"{source}: {key} = {text!r} is not a number") from None
                if not (math.isfinite(value) and value > 0):
                    raise PitchlabError(f"{source}: {key} = {text} must be a positive finite number")
                if key == "controller_timeout_s" and value > MAX_CONTROLLER_TIMEOUT_S:
                    raise PitchlabError(f"{source}: {key} = {text} s is more than a day; allowed up to "
                                        f"{MAX_CONTROLLER_TIMEOUT_S:g} s")
            elif key == "plant":
                try:
                    plant_kind(text)
                except PitchlabError as exc:
                    raise PitchlabError(f"{source}: {exc}") from None
                value = text
            elif key == "controller":
                try:
                    controller_kind(text)
                except PitchlabError as exc:
                    raise PitchlabError(f"{source}: {exc}") from None
                value = text
            else:
                allowed = {"gyro_preset": tuple(PRESETS),
                           "gyro_placement": PLACEMENTS, "fuzzy_reading": tuple(READINGS)}[key]
                if text not in allowed:
                    raise PitchlabError(f"{source}: unknown {key.replace('_', ' ')} {text!r}; "
                                        f"allowed: {', '.join(allowed)}")
                value = text
            changes[key] = value
        return replace(self, **changes)
