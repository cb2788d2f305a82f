"""The Python API the CLI is a thin layer over: fly a scenario, get a time history and metrics.

>>> import pitchlab                       # or: from pitchlab.api import fly
>>> flight = pitchlab.fly("thesis_12p5deg_bench", controller="pi")
>>> flight.metrics["overshoot_pct"], flight.run.history["theta_deg"].iloc[-1]
>>> fig = pitchlab.plot_flight(flight)    # a matplotlib Figure; plot_flight(flight, "r.png") writes it

``flight.metrics["rmse_fault_free_deg"]`` is the RMSE of the phase before the faults switch on
(the summary's "before the faults"); ``compare``'s "fault-free" is another thing, a condition:
the same flight with its fault switches removed.

Gains: on the bench, Table 4.1's (the thesis's Ziegler-Nichols result on its servo). In the
aircraft, an automated Ziegler-Nichols ultimate-gain search on the scenario's own trimmed
flight condition (:func:`aircraft_ultimate_gain`); its Ku, Pu and trials are kept with the
result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from pitchlab.core import jsbsim_properties as P
from pitchlab.design.artefacts import load_artefact
from pitchlab.controllers import DesignContext, PIDGains, controller_kind
from pitchlab.flight.metrics import run_metrics
from pitchlab.core.paths import portable_path
from pitchlab.plants import plant_kind
from pitchlab.plants.bench import BENCH, BenchParams
from pitchlab.flight.run import RunResult, check_run, simulate
from pitchlab.flight.scenarios import Event, Scenario, SetAction, load_scenario, with_aircraft
from pitchlab.flight.settings import RunSettings
from pitchlab.controllers.ziegler_nichols import UltimateGain, find_ultimate_gain, held_by_limit
from pitchlab.core.units import DEG

__all__ = ["fly", "Flight", "resolve_settings", "design_scenario_of", "designed_controller", "controller_gains",
           "untuned_spec", "pid_gains", "plant_trim", "drive_output_limit_v", "aircraft_ultimate_gain",
           "probe_scenario", "ZN_PROBE_STEP_DEG", "ZN_PROBE_DURATION_S", "ZN_PROBE_SKIP_S"]

ZN_PROBE_STEP_DEG = 1.0
"""Attitude step of each Ziegler-Nichols trial, deg above trim: small, so the probe stays linear."""
ZN_PROBE_DURATION_S = 15.0
ZN_PROBE_SKIP_S = 2.0
"""Transient ignored before the oscillation is measured, s."""


@dataclass
class Flight:
    """A flown scenario: the run, its metrics, and how the gains were found."""

    scenario: Scenario
    settings: RunSettings
    gains: PIDGains
    run: RunResult
    metrics: dict
    ultimate_gain: UltimateGain | None = None

    def summary(self) -> dict:
        """Everything but the time history, JSON-ready."""
        meta = dict(self.run.meta)
        if self.ultimate_gain is not None:
            meta["ziegler_nichols"] = self.ultimate_gain.as_dict()
        return {"status": self.run.status, "status_time_s": self.run.status_time_s,
                "message": self.run.message, "excursions": self.run.excursions,
                "metrics": self.metrics, **meta}


def resolve_settings(scenario: Scenario, **overrides) -> RunSettings:
    """Defaults, then the scenario's ``<pitchlab>`` element, then ``overrides`` (None: unset)."""
    settings = RunSettings().with_text_values(scenario.settings, f"{scenario.path}: <pitchlab>")
    given = {k: str(v) for k, v in overrides.items() if v is not None}
    settings = settings.with_text_values(given, "option")
    check_run(scenario, settings)
    return settings


def probe_scenario(scenario: Scenario, step_deg: float = ZN_PROBE_STEP_DEG,
                   duration_s: float = ZN_PROBE_DURATION_S) -> Scenario:
    """The scenario's flight condition with a small attitude step and no faults."""
    step = Event(name="probe step", time_s=scenario.start_s + 0.5,
                 sets=(SetAction(prop=P.CMD_THETA_DEG, value=step_deg, delta=True),))
    return replace(scenario, name=f"{scenario.name} (Ziegler-Nichols probe)", events=(step,),
                   end_s=scenario.start_s + duration_s)


def aircraft_ultimate_gain(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None,
                           progress: Callable[[int, float], None] | None = None) -> UltimateGain:
    """Ziegler-Nichols steps i-iii in the aircraft: Ku and Pu of the P-only pitch loop."""
    probe = probe_scenario(scenario)
    probe_settings = replace(settings, gyro_preset="ideal", controller="pid")
    limit = drive_output_limit_v(settings.plant, scenario=scenario, root=root)

    def error_response(kc):
        result = simulate(probe, probe_settings, PIDGains(kp=kc, ki=0.0, output_limit_v=limit), root=root,
                          models=models)
        h = result.history
        time_s = h.index.to_numpy()
        error = held_by_limit(time_s, (h["theta_cmd_deg"] - h["theta_deg"]).to_numpy(),
                              h["controller_output_v"].to_numpy(), limit, ZN_PROBE_SKIP_S)
        if not result.ok:
            error = np.append(error, math.inf)
        return time_s, error

    return find_ultimate_gain(error_response, kc_start=1.0, skip_s=ZN_PROBE_SKIP_S, progress=progress)


def drive_output_limit_v(plant: str, bench: BenchParams = BENCH, scenario: Scenario | None = None,
                         root: Path | None = None) -> float:
    """The controller output (V) at which the servo drive saturates: the supply, or the
    voltage that drives the current limit into a stalled motor, over Ksa. Limiting the
    controller there lets its anti-windup act where the drive saturates. An aircraft's servo is
    its profile's (``scenario``'s aircraft; default c172x)."""
    return plant_kind(plant).drive_output_limit_v(scenario, root, bench)


def pid_gains(scenario: Scenario, settings: RunSettings, kind: str, root: Path | None = None, models=None,
              progress=None) -> tuple[PIDGains, UltimateGain | None]:
    """PI or PID gains (``kind``) for the scenario's plant, and the search behind them if any
    (the plant kind's :meth:`~pitchlab.plants.base.PlantKind.untuned_gains`: Table 4.1 on the
    bench, a Ziegler-Nichols search in the aircraft, refused in one line if it cannot trim)."""
    return plant_kind(settings.plant).untuned_gains(scenario, settings, kind, root, models, progress)


def untuned_spec(scenario: Scenario, settings: RunSettings, base, root: Path | None = None, models=None,
                 progress=None):
    """The untuned parameters of the kind ``base`` (a name or :class:`ControllerKind`) designed on
    the scenario's plant (:meth:`ControllerKind.design`; a kind that needs an artefact, such as
    ANFIS, has none: PitchlabError). Returns (spec, the Ziegler-Nichols search behind it or None)."""
    kind = controller_kind(base)
    ctx = DesignContext(scenario, settings, root, models, progress)
    return kind.design(ctx), ctx.ultimate_gain


def plant_trim(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None) -> dict:
    """The plant's trim at the scenario's initial conditions (what :class:`DesignContext.trim` gives)."""
    from pitchlab.flight.run import make_plant

    plant = make_plant(scenario, settings, root, models)
    theta0 = plant.engage(settings.seed)
    return dict(getattr(plant, "trim", None) or {"theta_deg": theta0 / DEG})


def controller_gains(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None,
                     progress=None, params_file: Path | None = None):
    """What ``settings.controller`` flies with: (spec, ultimate gain or None, artefact or None).

    A kind that needs an artefact (the tuned variants, ANFIS) flies one: ``params_file``, or the
    shipped one for the plant; every other kind its untuned design on the plant, unless
    ``params_file`` is given.
    """
    kind = controller_kind(settings.controller)
    if params_file is not None or kind.needs_artefact:
        path = params_file or kind.artefact_path(settings.plant, root, scenario)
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


def fly(scenario: str | Scenario, *, plant: str | None = None, aircraft: str | None = None,
        controller: str | None = None,
        gyro_preset: str | None = None, gyro_placement: str | None = None, seed: int | None = None,
        controller_rate_hz: float | None = None, fuzzy_reading: str | None = None, gains=None,
        params_file: Path | None = None, root: Path | None = None, models=None,
        progress: Callable[[str, float], None] | None = None) -> Flight:
    """Fly a scenario (a name, a path or a :class:`Scenario`).

    Keyword arguments override the scenario's ``<pitchlab>`` settings. The controller is
    designed on the scenario's ``design_scenario``; ``aircraft`` (a profile name) flies it on
    that aircraft, at that aircraft's own equivalent of the scenario's condition (itself unless it names another, as a sweep
    point or a ``<pitchlab design=...>`` scenario does). ``gains`` (any
    controller specification) skips finding the controller; ``params_file`` flies an
    artefact. ``progress`` is called with a stage name and a fraction done: ``"flying"`` with
    the fraction of the run flown, and, while an aircraft's Ziegler-Nichols search runs (its
    length is not known in advance), ``"Ziegler-Nichols trial N, Kc X"`` with 0.0 (the CLI shows
    the trial count and the time spent, :mod:`pitchlab.core.progress`).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, root)
    if aircraft is not None:
        sc = with_aircraft(sc, aircraft, root)
    settings = resolve_settings(sc, plant=plant, controller=controller, gyro_preset=gyro_preset,
                                gyro_placement=gyro_placement, seed=seed, controller_rate_hz=controller_rate_hz,
                                fuzzy_reading=fuzzy_reading)
    ultimate = artefact = None
    if gains is None:
        zn_progress = None if progress is None else (lambda n, kc: progress(f"Ziegler-Nichols trial {n}, Kc {kc:.3g}", 0.0))
        gains, ultimate, artefact = designed_controller(sc, settings.plant, settings.controller, root, models,
                                                        zn_progress, params_file, settings.fuzzy_reading)
    run_progress = None if progress is None else (lambda f: progress("flying", f))
    result = simulate(sc, settings, gains, root=root, models=models, progress=run_progress)
    if artefact is not None:
        result.meta["artefact"] = portable_path(artefact.path, root)
    return Flight(sc, settings, gains, result, run_metrics(result.history), ultimate)
