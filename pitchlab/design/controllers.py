"""The controller a flight flies, designed on its plant: settings resolved once, the plant's
drive limit and untuned PI/PID gains, a kind's untuned design, or its artefact.

Gains: on the bench, Table 4.1's (the thesis's Ziegler-Nichols result on its servo). In the
aircraft, an automated Ziegler-Nichols ultimate-gain search on the scenario's own trimmed
flight condition (:func:`pitchlab.design.ultimate_gain.aircraft_ultimate_gain`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.controllers.registry import controller_kind
from pitchlab.design.artefacts import default_artefact_path, load_artefact
from pitchlab.design.context import DesignContext
from pitchlab.flight.run import check_run
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants.conditions import with_aircraft


def resolve_settings(scenario: Scenario, **overrides) -> RunSettings:
    """Defaults, then the scenario's ``<pitchlab>`` element, then ``overrides`` (None: unset)."""
    settings = RunSettings().with_text_values(scenario.settings, f"{scenario.path}: <pitchlab>")
    named = controller_kind(settings.controller) if "controller" in scenario.settings else None
    if named is not None and (named.runs_command or named.talks_to_peer):
        why = "would run a command" if named.runs_command else "would hand the elevator to another process"
        raise PitchlabError(f"{scenario.path}: <pitchlab> controller = {settings.controller!r} {why}; "
                            "a scenario may not name one: give it on the command line (--controller)")
    given = {k: str(v) for k, v in overrides.items() if v is not None}
    settings = settings.with_text_values(given, "option")
    check_run(scenario, settings)
    return settings


def untuned_spec(scenario: Scenario, settings: RunSettings, base, root: Path | None = None, models=None,
                 progress=None):
    """The untuned parameters of the kind ``base`` (a name or :class:`ControllerKind`) designed on
    the scenario's plant (:meth:`ControllerKind.design`; a kind that needs an artefact, such as
    ANFIS, has none: PitchlabError). Returns (spec, the Ziegler-Nichols search behind it or None)."""
    kind = controller_kind(base)
    ctx = DesignContext(scenario, settings, root, models, progress)
    return kind.design(ctx), ctx.ultimate_gain


def controller_gains(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None,
                     progress=None, params_file: Path | None = None):
    """What ``settings.controller`` flies with: (spec, ultimate gain or None, artefact or None).

    A kind that needs an artefact (the tuned variants, ANFIS) flies one: ``params_file``, or the
    shipped one for the plant; every other kind its untuned design on the plant, unless
    ``params_file`` is given.
    """
    kind = controller_kind(settings.controller)
    if params_file is not None or kind.needs_artefact:
        path = params_file or default_artefact_path(kind.name, settings.plant, root, scenario)
        artefact = load_artefact(path, controller=kind.name, plant=None if params_file is not None else settings.plant,
                                 kind=kind)
        return artefact.spec, None, artefact
    spec, ultimate = untuned_spec(scenario, settings, kind, root, models, progress)
    return spec, ultimate, None


def design_scenario_of(scenario: Scenario, root: Path | None = None) -> Scenario:
    """The scenario ``scenario``'s controllers are designed on: itself, a sweep point's base, or
    the one its ``<pitchlab design=...>`` names."""
    if scenario.design_scenario == scenario.name:
        return scenario
    design = load_scenario(scenario.design_scenario, root)
    return design if design.aircraft == scenario.aircraft else with_aircraft(design, scenario.aircraft, root)


def designed_controller(scenario: Scenario, plant: str, controller: str, root: Path | None = None, models=None,
                        progress=None, params_file: Path | None = None, fuzzy_reading: str | None = None):
    """:func:`controller_gains` of ``controller`` on ``plant``, designed on the scenario's design
    scenario: (spec, ultimate gain or None, artefact or None). ``fuzzy_reading`` (a name of
    :data:`pitchlab.controllers.fuzzy_pid.READINGS`) overrides the design scenario's."""
    design = design_scenario_of(scenario, root)
    settings = replace(resolve_settings(design, fuzzy_reading=fuzzy_reading), plant=plant, controller=controller)
    return controller_gains(design, settings, root, models, progress, params_file)
