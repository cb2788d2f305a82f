"""The plant's side of a design: where its servo drive saturates, its untuned PI and PID
gains (Table 4.1 on the bench, a Ziegler-Nichols search in the aircraft) and its trim."""

from __future__ import annotations

from pathlib import Path
from pitchlab.controllers.pid import PIDGains
from pitchlab.controllers.ziegler_nichols import UltimateGain
from pitchlab.core.units import DEG
from pitchlab.design.ultimate_gain import aircraft_ultimate_gain
from pitchlab.flight.run import make_plant
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import plant_kind
from pitchlab.plants.bench import BENCH, BenchParams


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
    def search():
        return aircraft_ultimate_gain(scenario, settings, root, models, progress)

    return plant_kind(settings.plant).untuned_gains(scenario, settings, kind, search, root, models)


def plant_trim(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None) -> dict:
    """The plant's trim at the scenario's initial conditions (what :class:`DesignContext.trim` gives)."""
    plant = make_plant(scenario, settings, root, models)
    theta0 = plant.engage(settings.seed)
    return dict(plant.trim or {"theta_deg": theta0 / DEG})
