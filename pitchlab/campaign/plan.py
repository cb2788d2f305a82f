"""A campaign's plan: which runs, with which scenario, controller and seed.

A campaign flies every controller on every scenario (case) and seed, each twice: with the
scenario's faults (``faulted``) and without them (``fault-free``, the baseline). Each run is
identified by plant, case, controller, condition and seed index, and its random seed is
derived from the campaign seed and the run's plant, case and seed index by SHA-256
(:func:`run_seed`), not from a counter: a run's result does not depend on which worker flies
it, in which order, or whether the campaign was interrupted. The controller and condition are
left out of the derivation on purpose, so every controller of a seed meets the same noise and
turbulence (common random numbers): differences between controllers are then paired.

``--noise`` (:data:`NOISE_MODES`) says whether the case enters the derivation too: ``per-case``
(the default) gives each case of a plant and seed index its own seed; ``shared`` leaves the case
out, so every case of a plant and seed index (the thesis's 12.5 and 33 deg steps) flies the same
seed, hence one noise realisation, scaled with the amplitude where the noise is relative.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

from pitchlab.core import jsbsim_properties as props
from pitchlab.design.controllers import resolve_settings
from pitchlab.controllers import BASE_CONTROLLERS, CONTROLLERS, FLIGHT_TUNED, OPTIMISED, controller_kind
from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import slug
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import PLANTS, RunSettings
from pitchlab.core.identity import file_digest, tree_digest  # noqa: F401 - re-exported

CONDITIONS = ("faulted", "fault-free")
"""Every case is flown with its faults and, as the baseline, without them."""
FAULT_PROPERTIES = (props.FAULT_TEMPERATURE_ON, props.FAULT_NOISE_ON)
DEFAULT_CONTROLLERS = BASE_CONTROLLERS + OPTIMISED
"""The default campaign's (``--controllers thesis``): the thesis's five and its six fit-made variants."""
ALL_CONTROLLERS = DEFAULT_CONTROLLERS + FLIGHT_TUNED
"""``--controllers all``: those and the six flight-tuned ones (``KIND-OPTIMISER-flight``)."""
CONTROLLER_SETS = {"thesis": DEFAULT_CONTROLLERS, "all": ALL_CONTROLLERS}


@dataclass(frozen=True)
class NoiseMode:
    """How a campaign's run seeds are drawn across its cases (``--noise``)."""

    name: str
    description: str
    per_case: bool
    """Whether the case enters :func:`run_seed`."""


NOISE_MODES = {
    "per-case": NoiseMode("per-case", "each case of a plant and seed index has its own seed", True),
    "shared": NoiseMode("shared", "the cases of a plant and seed index share one seed (one noise realisation)", False),
}
DEFAULT_NOISE = "per-case"


def noise_mode(name: str) -> NoiseMode:
    """The registered noise mode ``name``; PitchlabError naming the allowed ones."""
    try:
        return NOISE_MODES[name]
    except (KeyError, TypeError):
        raise PitchlabError(f"unknown noise mode {name!r}; allowed: {', '.join(NOISE_MODES)}") from None


@dataclass(frozen=True)
class RunTask:
    """One run of a campaign: everything a worker needs, nothing it must look up.

    Attributes
    ----------
    run_id : str
        File-safe identity, ``plant--case--controller--condition--seedK``.
    plant, case, controller, condition : str
    seed_index : int
        0 .. seeds - 1.
    scenario : Scenario
        As flown (the fault events removed for ``fault-free``).
    settings : RunSettings
        Plant, controller and the derived seed.
    spec : controller specification
        The parameters flown (designed on the case's design scenario).
    """

    run_id: str
    plant: str
    case: str
    controller: str
    condition: str
    seed_index: int
    scenario: Scenario
    settings: RunSettings
    spec: object = field(repr=False)


def run_seed(campaign_seed: int, plant: str, case: str | None, seed_index: int) -> int:
    """The seed of a run, in [0, 2**31): SHA-256 of the campaign seed and the run's identity
    (``case`` None: left out, as ``--noise shared`` does)."""
    if case is None:
        text = f"pitchlab-campaign|{campaign_seed}|{plant}|{seed_index}"
    else:
        text = f"pitchlab-campaign|{campaign_seed}|{plant}|{case}|{seed_index}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF


def run_id(plant: str, case: str, controller: str, condition: str, seed_index: int) -> str:
    """The run's file stem: ``controller`` is a checked name (:func:`pitchlab.core.names.check_name`,
    applied where a kind is registered); ``plant`` (a user's plant reference may be a path) and
    ``case`` are slugged (a built-in plant's name is its own slug)."""
    return f"{slug(plant)}--{slug(case)}--{controller}--{condition}--seed{seed_index}"


def without_faults(sc: Scenario) -> Scenario:
    """``sc`` with every fault switch left off: the fault-free baseline of the same flight."""
    events = []
    for ev in sc.events:
        sets = tuple(s for s in ev.sets if s.prop not in FAULT_PROPERTIES)
        if sets:
            events.append(replace(ev, sets=sets))
    initial = {k: v for k, v in sc.initial.items() if k not in FAULT_PROPERTIES}
    return replace(sc, events=tuple(events), initial=initial)


def parse_controllers(text: str) -> tuple[str, ...]:
    """``thesis``, ``all`` (:data:`CONTROLLER_SETS`) or a comma-separated list of names and users'
    references (``module:Class``, ``file.py:Class``); unknown names are refused, all of them at once,
    and a reference that does not load in one line."""
    if text.strip() in CONTROLLER_SETS:
        return CONTROLLER_SETS[text.strip()]
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise PitchlabError("--controllers is empty; give 'thesis', 'all' or a comma-separated list")
    unknown = []
    for n in names:
        if ":" not in n:
            try:
                controller_kind(n)  # a built-in's or an entry point's name
            except PitchlabError:
                unknown.append(n)
    if unknown:
        raise PitchlabError(f"unknown controller{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                            f"in --controllers; allowed: thesis, all, {', '.join(CONTROLLERS)}, or module:Class / file.py:Class")
    kinds = [controller_kind(n) for n in names]
    if len({k.name for k in kinds}) != len(kinds):
        raise PitchlabError("--controllers names a controller twice")
    return tuple(names)


def plan_runs(cases: list[tuple[str, Scenario]], controllers: tuple[str, ...], seeds: int, campaign_seed: int,
              specs: dict, gyro_preset: str | None = None, noise: str = DEFAULT_NOISE,
              fuzzy_reading: str | None = None, controller_timeout_s: float | None = None) -> list[RunTask]:
    """Every run of the campaign, in a fixed order (plant, case, controller, condition, seed).

    ``cases`` are (plant, scenario) pairs; ``controllers`` names or references of kinds;
    ``specs`` maps (plant, case, kind name) to the parameters flown; ``noise`` is a name of :data:`NOISE_MODES`; ``fuzzy_reading`` (None: each
    scenario's) and ``controller_timeout_s`` go into every run's settings.
    """
    if seeds < 1:
        raise PitchlabError(f"--seeds {seeds}: must be at least 1")
    mode = noise_mode(noise)
    tasks = []
    for plant, sc in cases:
        if plant not in PLANTS:
            raise PitchlabError(f"unknown plant {plant!r}; allowed: {', '.join(PLANTS)}")
        flown = {"faulted": sc, "fault-free": without_faults(sc)}
        for reference in controllers:
            controller = controller_kind(reference).name
            spec = specs[(plant, sc.case, controller)]
            for condition in CONDITIONS:
                for k in range(seeds):
                    seed = run_seed(campaign_seed, plant, sc.case if mode.per_case else None, k)
                    settings = resolve_settings(sc, plant=plant, controller=reference, gyro_preset=gyro_preset,
                                                seed=seed, fuzzy_reading=fuzzy_reading,
                                                controller_timeout_s=controller_timeout_s)
                    tasks.append(RunTask(run_id(plant, sc.case, controller, condition, k), plant, sc.case,
                                         controller, condition, k, flown[condition], settings, spec))
    return tasks
