"""The closed-loop cost a tuned controller is judged by, and the objective the optimisers search.

Cost of one flight (lower is better):

    J = ITAE / A  +  overshoot_pct / 100  +  0.1 mean(U^2) / U_max^2  +  10 IAE_before / A

ITAE = integral of t |theta - command| dt from the step (deg s^2, t from the step), A the step
size (deg), so J does not depend on the command's size; the overshoot term penalises what
ITAE forgives, and the effort term (U over the drive's saturation voltage, after the step)
discourages bang-bang solutions. IAE_before, the integral of |theta - command| from
engagement to the step, makes a controller hold the trim it engages at: without it a tuned
controller may bump the aircraft off trim before the step, where nothing else looks. A flight that ends in trouble costs ``TROUBLE_COST`` plus the
fraction of the run it did not complete, so that longer survival is still better. A
candidate is judged by the mean over several noise seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pitchlab.execution.pool import worker_context
from pitchlab.optimisers.objectives import apply_factors
from pitchlab.flight.run import RunResult, simulate
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.flight.metrics import run_metrics

TROUBLE_COST = 1000.0
EFFORT_WEIGHT = 0.1
OVERSHOOT_WEIGHT = 1.0
BEFORE_STEP_WEIGHT = 10.0


def flight_cost(result: RunResult, metrics: dict, output_limit_v: float) -> float:
    """J of one flight (module docstring)."""
    h = result.history
    if not result.ok or not math.isfinite(metrics.get("step_time_s", math.nan)):
        end = h.index[-1] if len(h) else 0.0
        planned = result.meta.get("planned_end_s", end)
        start = h.index[0] if len(h) else 0.0
        done = (end - start) / max(planned - start, 1e-9)
        return TROUBLE_COST + (1.0 - min(max(done, 0.0), 1.0)) * TROUBLE_COST
    after = h[h.index >= metrics["step_time_s"]]
    t = after.index.to_numpy() - metrics["step_time_s"]
    error = np.abs(after["theta_deg"].to_numpy() - after["theta_cmd_deg"].to_numpy())
    amplitude = max(abs(metrics["target_theta_deg"] - metrics["initial_theta_deg"]), 1e-9)
    itae = float(np.trapezoid(t * error, t)) / amplitude
    overshoot = metrics["overshoot_pct"] if math.isfinite(metrics["overshoot_pct"]) else 100.0
    u = after["controller_output_v"].to_numpy() / output_limit_v
    before = h[h.index <= metrics["step_time_s"]]
    iae_before = 0.0
    if len(before) > 1:
        drift = np.abs(before["theta_deg"].to_numpy() - before["theta_cmd_deg"].to_numpy())
        iae_before = float(np.trapezoid(drift, before.index.to_numpy())) / amplitude
    return (itae + OVERSHOOT_WEIGHT * overshoot / 100.0 + EFFORT_WEIGHT * float(np.mean(u * u))
            + BEFORE_STEP_WEIGHT * iae_before)


@dataclass(frozen=True, eq=False)
class FlightObjective:
    """Mean flight cost over ``seeds`` of the controller ``spec0.from_vector(x * p0)``.

    Picklable: a process pool evaluates it in its workers, each with the JSBSim models its
    initializer keeps (:func:`pitchlab.execution.pool.worker_context`, a ModelCache).
    """

    scenario: Scenario
    settings: RunSettings
    spec0: object
    seeds: tuple
    output_limit_v: float
    p0: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "p0", np.asarray(self.spec0.to_vector(), dtype=float))

    @property
    def dim(self) -> int:
        return int(self.p0.size)

    def spec(self, x):
        """The controller a factor vector stands for (ValueError if invalid)."""
        return self.spec0.from_vector(apply_factors(x, self.p0))

    def cost_of(self, spec, seeds=None) -> float:
        """Mean cost of ``spec`` over ``seeds`` (default: the objective's)."""
        from dataclasses import replace

        models = worker_context()
        costs = []
        for seed in self.seeds if seeds is None else seeds:
            result = simulate(self.scenario, replace(self.settings, seed=int(seed)), spec, models=models)
            result.meta["planned_end_s"] = self.scenario.end_s
            costs.append(flight_cost(result, run_metrics(result.history), self.output_limit_v))
        return float(np.mean(costs))

    def __call__(self, x) -> float:
        try:
            spec = self.spec(x)
        except (ValueError, ZeroDivisionError):
            return math.inf
        cost = self.cost_of(spec)
        return cost if math.isfinite(cost) else math.inf
