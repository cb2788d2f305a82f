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

from pitchlab.controllers.boundary import UserCodeError, failure as user_failure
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


def from_vector(spec0, p):
    """``spec0.from_vector(p)``: ValueError and ZeroDivisionError (an invalid candidate) as they
    are; any other failure (a user's class: SystemExit included) a UserCodeError naming it."""
    try:
        return spec0.from_vector(p)
    except (ValueError, ZeroDivisionError, KeyboardInterrupt, UserCodeError):
        raise
    except BaseException as exc:  # noqa: BLE001 - the user's code failed
        if type(spec0).__module__.startswith("pitchlab."):
            raise  # pitchlab's own: a bug, with its traceback
        raise user_failure(type(spec0).__qualname__, "from_vector()", exc) from None


def flight_cost(result: RunResult, metrics: dict, output_limit_v: float) -> float:
    """J of one flight (module docstring)."""
    h = result.history
    if not result.ok or not math.isfinite(metrics.get("step_time_s", math.nan)):
        end = h.index[-1] if len(h) else 0.0
        planned = result.meta.get("planned_end_s", end)
        start = h.index[0] if len(h) else 0.0
        done = (end - start) / max(planned - start, 1e-9)
        return TROUBLE_COST + (1.0 - min(max(done, 0.0), 1.0)) * TROUBLE_COST
    times = h.index.to_numpy()
    theta, command = h["theta_deg"].to_numpy(), h["theta_cmd_deg"].to_numpy()
    after = times >= metrics["step_time_s"]
    t = times[after] - metrics["step_time_s"]
    error = np.abs(theta[after] - command[after])
    amplitude = max(abs(metrics["target_theta_deg"] - metrics["initial_theta_deg"]), 1e-9)
    itae = float(np.trapezoid(t * error, t)) / amplitude
    overshoot = metrics["overshoot_pct"] if math.isfinite(metrics["overshoot_pct"]) else 100.0
    u = h["controller_output_v"].to_numpy()[after] / output_limit_v
    before = times <= metrics["step_time_s"]
    iae_before = 0.0
    if np.count_nonzero(before) > 1:
        drift = np.abs(theta[before] - command[before])
        iae_before = float(np.trapezoid(drift, times[before])) / amplitude
    return (itae + OVERSHOOT_WEIGHT * overshoot / 100.0 + EFFORT_WEIGHT * float(np.mean(u * u))
            + BEFORE_STEP_WEIGHT * iae_before)


class FailedCost(float):
    """A candidate's cost (a float) when a user's controller failed in one of its flights (or
    could not be made from its factors): ``reason`` says how
    (:attr:`pitchlab.controllers.boundary.UserCodeError.reason`). It pickles with its reason, so
    :class:`FailureCount` counts it whichever process flew it."""

    def __new__(cls, value: float, reason: str):
        obj = super().__new__(cls, value)
        obj.reason = reason
        return obj

    def __reduce__(self):
        return FailedCost, (float(self), self.reason)


class FailureCount:
    """An executor that counts the :class:`FailedCost` reasons of what ``executor.map`` gives
    (``counts``: {reason: candidates}); everything else is the executor's."""

    def __init__(self, executor):
        self.executor = executor
        self.counts: dict = {}

    def map(self, fn, items) -> list:
        out = self.executor.map(fn, items)
        for cost in out:
            reason = getattr(cost, "reason", None)
            if reason:
                self.counts[reason] = self.counts.get(reason, 0) + 1
        return out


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
        """The controller a factor vector stands for (ValueError if invalid; UserCodeError when
        a user's ``from_vector`` fails otherwise)."""
        return from_vector(self.spec0, apply_factors(x, self.p0))

    def cost_of(self, spec, seeds=None) -> float:
        """Mean cost of ``spec`` over ``seeds`` (default: the objective's)."""
        from dataclasses import replace

        models = worker_context()
        costs, failure = [], None
        for seed in self.seeds if seeds is None else seeds:
            result = simulate(self.scenario, replace(self.settings, seed=int(seed)), spec, models=models)
            result.meta["planned_end_s"] = self.scenario.end_s
            costs.append(flight_cost(result, run_metrics(result.history), self.output_limit_v))
            failure = failure or result.failure
        cost = float(np.mean(costs))
        return cost if failure is None else FailedCost(cost, failure)

    def __call__(self, x) -> float:
        try:
            spec = self.spec(x)
        except (ValueError, ZeroDivisionError):
            return math.inf
        except UserCodeError as exc:
            return FailedCost(math.inf, exc.reason)
        cost = self.cost_of(spec)
        return cost if math.isfinite(cost) else math.inf
