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

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pitchlab.controllers.pid import PIDGains
from pitchlab.controllers.ziegler_nichols import UltimateGain
from pitchlab.core.paths import portable_path
from pitchlab.design.controllers import (controller_gains, design_scenario_of, designed_controller,
                                         resolve_settings, untuned_spec)
from pitchlab.design.plant import drive_output_limit_v, pid_gains, plant_trim
from pitchlab.design.ultimate_gain import (ZN_PROBE_DURATION_S, ZN_PROBE_SKIP_S, ZN_PROBE_STEP_DEG,
                                           aircraft_ultimate_gain, probe_scenario)
from pitchlab.flight.metrics import run_metrics
from pitchlab.flight.run import RunResult, simulate
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants.conditions import with_aircraft

__all__ = ["fly", "Flight", "resolve_settings", "design_scenario_of", "designed_controller", "controller_gains",
           "untuned_spec", "pid_gains", "plant_trim", "drive_output_limit_v", "aircraft_ultimate_gain",
           "probe_scenario", "ZN_PROBE_STEP_DEG", "ZN_PROBE_DURATION_S", "ZN_PROBE_SKIP_S"]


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
