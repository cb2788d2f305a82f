"""The objective over a design set: each (candidate, condition, seed) flight one task, and how
their costs make one number.

Each flight is costed by :func:`.flight_cost.flight_cost` (J), then made relative to the
untuned controller's cost on the same condition (the mean of J over its seeds, flown once
before the search: :attr:`DesignSetObjective.references`), so that an 11 s step and a 120 s
hold, whose J differ a hundredfold, weigh alike::

    j(c, s) = J(c, s) / Jref(c)                       a flight that ends ok
    j(c, s) = P (2 - done)                            one that ends in trouble (P: envelope_penalty)
    R(c)    = mean over the seeds s of j(c, s)        the condition's relative cost

and the candidate's cost is ``mean``, the weighted mean of R over the conditions
(sum w R / sum w), or ``worst``, the largest R (minimax; the weights do not enter it). R = 1
is the untuned controller; a flight in trouble costs P untuned costs and up to P more by
how much of the run it missed (``done`` is the fraction flown).

When the design set names margin or Level constraints, the candidate's margin penalty
(:func:`.margin_constraint.margin_penalty`: ``margin_penalty`` times the shortfall in dB, deg
and Levels of its linear margins and Level at the design trim) is added to either::

    cost = combine(R) + margin penalty

The margins are computed in the process that folds the costs (pure numerics on the linear
channel made once per tuning), so they do not depend on the executor either.

A candidate whose factors make an invalid controller costs +inf and flies nothing. Tasks
are plain picklable objects flown by :func:`fly_task` in whichever process gets them, with
that process's JSBSim models (loaded once and reset between flights, bit-identical to a fresh
model): the costs do not depend on the worker or the executor, so neither does the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pitchlab.optimisers.objectives import apply_factors
from pitchlab.flight.scenarios import Scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.tuning.design_set import Constraints
from pitchlab.controllers.boundary import UserCodeError
from pitchlab.tuning.flight_cost import flight_cost, from_vector
from pitchlab.tuning.margin_constraint import CandidateMargins, DesignPoint, margin_penalty
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.controllers.fuzzy_pid import gain_surface
from pitchlab.flight.metrics import run_metrics
from pitchlab.plants import plant_kind
from pitchlab.flight.run import simulate

SET_OBJECTIVES = ("mean", "worst")
"""How a design set's conditions make one cost (``--objective``)."""

_models = None
_models_root = None


def task_models(root: Path | None = None):
    """This process's JSBSim model cache (made on first use, kept for later tasks)."""
    global _models, _models_root

    if _models is None or root != _models_root:
        _models, _models_root = ModelCache(root), root
    return _models


def warm_worker(root: Path | None = None) -> None:
    """A pool initializer: the model cache and the fuzzy gain surfaces, once per process."""
    gain_surface("pi")
    gain_surface("pid")
    task_models(root)


@dataclass(frozen=True)
class FlightTask:
    """One flight: a controller on one condition with one seed.

    ``key`` says whose it is: (candidate index or label, condition index, seed).
    """

    key: tuple
    scenario: Scenario
    settings: RunSettings
    spec: object = field(repr=False)
    output_limit_v: float
    root: Path | None = None


def fly_task(task: FlightTask) -> dict:
    """Fly ``task`` and return ``cost`` (J), ``ok``, ``status``, ``done`` (fraction of the run
    flown), ``final_10pct_max_error_deg`` and ``rmse_deg`` (NaN when the run did not end ok)."""
    models = task_models(task.root) if plant_kind(task.settings.plant).needs_models else None
    result = simulate(task.scenario, task.settings, task.spec, root=task.root, models=models)
    result.meta["planned_end_s"] = task.scenario.end_s
    h = result.history
    metrics = run_metrics(h) if len(h) > 1 else {}
    start, end = (h.index[0], h.index[-1]) if len(h) else (0.0, 0.0)
    done = (end - start) / max(task.scenario.end_s - start, 1e-9)
    ok = bool(result.ok and math.isfinite(metrics.get("step_time_s", math.nan)))
    nan = math.nan
    return {"cost": flight_cost(result, metrics, task.output_limit_v) if metrics else math.inf, "ok": ok,
            "status": result.status, "done": float(min(max(done, 0.0), 1.0)),
            "final_10pct_max_error_deg": float(metrics.get("final_10pct_max_error_deg", nan)) if ok else nan,
            "rmse_deg": float(metrics.get("rmse_deg", nan)) if ok else nan,
            **({"failure": result.failure} if result.failure else {})}


@dataclass(frozen=True)
class ConditionFlight:
    """What :class:`DesignSetObjective` needs to fly one condition (picklable)."""

    name: str
    scenario: Scenario
    settings: RunSettings
    seeds: tuple
    weight: float
    output_limit_v: float


def relative_cost(outcome: dict, reference: float, constraints: Constraints) -> float:
    """j of one flight (module docstring)."""
    if not outcome["ok"]:
        return constraints.envelope_penalty * (2.0 - outcome["done"])
    cost = outcome["cost"]
    return cost / max(reference, 1e-12) if math.isfinite(cost) else math.inf


def combine(condition_costs, weights, objective: str) -> float:
    """The weighted mean or the largest of the conditions' relative costs."""
    r = np.asarray(condition_costs, dtype=float)
    if objective == "worst":
        return float(np.max(r))
    if objective == "mean":
        w = np.asarray(weights, dtype=float)
        return float(np.sum(w * r) / np.sum(w))
    raise ValueError(f"objective {objective!r}: allowed {', '.join(SET_OBJECTIVES)}")


@dataclass(frozen=True, eq=False)
class DesignSetObjective:
    """The cost of factor vectors over a design set (module docstring).

    Parameters
    ----------
    conditions : tuple of ConditionFlight
    spec0 : controller specification
        The untuned controller (``p0 = spec0.to_vector()``).
    objective : {"mean", "worst"}
    constraints : Constraints
    references : tuple of float, optional
        Jref per condition; :meth:`with_references` sets them from the untuned flights.
    root : Path, optional
    design_point : DesignPoint, optional
        The linear channel at the design trim; needed when ``constraints`` names a margin or
        a Level (:mod:`.margin_constraint`).
    """

    conditions: tuple
    spec0: object
    objective: str
    constraints: Constraints
    references: tuple = ()
    root: Path | None = None
    design_point: DesignPoint | None = None
    p0: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.objective not in SET_OBJECTIVES:
            raise ValueError(f"objective {self.objective!r}: allowed {', '.join(SET_OBJECTIVES)}")
        if self.constraints.needs_analysis and self.design_point is None:
            raise ValueError("margin or Level constraints need the design point's linear channel (design_point)")
        object.__setattr__(self, "p0", np.asarray(self.spec0.to_vector(), dtype=float))

    @property
    def dim(self) -> int:
        return int(self.p0.size)

    @property
    def flights_per_candidate(self) -> int:
        return sum(len(c.seeds) for c in self.conditions)

    def spec(self, x):
        """The controller a factor vector stands for (ValueError if invalid; UserCodeError when
        a user's ``from_vector`` fails otherwise)."""
        return from_vector(self.spec0, apply_factors(x, self.p0))

    def tasks(self, spec, label, conditions=None) -> list[FlightTask]:
        """The flights of ``spec`` on every condition and seed, condition-major."""
        out = []
        for i, c in enumerate(self.conditions if conditions is None else conditions):
            for seed in c.seeds:
                out.append(FlightTask((label, i, int(seed)), c.scenario, replace(c.settings, seed=int(seed)), spec,
                                      c.output_limit_v, self.root))
        return out

    def with_references(self, outcomes: list[dict]) -> "DesignSetObjective":
        """A copy whose Jref are the mean costs of ``outcomes`` (the untuned flights, in
        :meth:`tasks` order)."""
        refs, k = [], 0
        for c in self.conditions:
            n = len(c.seeds)
            refs.append(float(np.mean([o["cost"] for o in outcomes[k:k + n]])))
            k += n
        return replace(self, references=tuple(refs))

    def condition_costs(self, outcomes: list[dict]) -> list[float]:
        """R per condition from one candidate's flights (in :meth:`tasks` order)."""
        out, k = [], 0
        for c, ref in zip(self.conditions, self.references):
            n = len(c.seeds)
            out.append(float(np.mean([relative_cost(o, ref, self.constraints) for o in outcomes[k:k + n]])))
            k += n
        return out

    def candidate_margins(self, spec) -> CandidateMargins | None:
        """``spec``'s linear margins and Level at the design trim; None when no margin or Level
        constraint is named (nothing is analysed then)."""
        return self.design_point.margins(spec) if self.constraints.needs_analysis else None

    def penalty(self, margins: CandidateMargins | None) -> float:
        """The margin penalty of a candidate's :meth:`candidate_margins` (0 for None)."""
        return 0.0 if margins is None else margin_penalty(margins, self.constraints)

    def cost(self, condition_costs, margins: CandidateMargins | None = None) -> float:
        """The combined relative cost plus the margin penalty of ``margins`` (module docstring)."""
        return combine(condition_costs, [c.weight for c in self.conditions], self.objective) + self.penalty(margins)

    def __call__(self, x) -> float:
        """Serial evaluation in this process (:class:`.generations.GenerationEvaluator` is the
        distributed one, and gives the same number)."""
        try:
            spec = self.spec(x)
        except (ValueError, ZeroDivisionError, UserCodeError):
            return math.inf
        cost = self.cost(self.condition_costs([fly_task(t) for t in self.tasks(spec, 0)]), self.candidate_margins(spec))
        return cost if math.isfinite(cost) else math.inf
