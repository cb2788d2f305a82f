"""The executor an optimiser sees in a robust tuning: a generation becomes flights, flights
become costs, and every generation is checkpointed (or, on a resume, read back).

The optimisers evaluate a whole generation with one ``executor.map(objective, positions)``
(:func:`pitchlab.optimisers.result.evaluate`). :class:`GenerationEvaluator` answers that call
by expanding each position into its (condition, seed) flights
(:meth:`~.set_objective.DesignSetObjective.tasks`), mapping all of them at once over a flight
executor (:mod:`.flight_executors`), and folding the outcomes back per candidate, in order.
"""

from __future__ import annotations

import math

import numpy as np

from pitchlab.controllers.boundary import UserCodeError
from pitchlab.tuning.checkpoint import Checkpoint
from pitchlab.tuning.set_objective import DesignSetObjective, fly_task


class GenerationEvaluator:
    """``map(objective, positions)`` for the optimisers, through ``flights`` and ``checkpoint``.

    Parameters
    ----------
    objective : DesignSetObjective
        With its references set.
    flights : executor
        Has ``map(fn, items)``, order-preserving (:mod:`.flight_executors`).
    checkpoint : Checkpoint
        Generations already held are served from it; new ones are added to it.
    on_generation : callable, optional
        ``on_generation(generation, flown)`` after each generation (``flown``: False when it
        came from the checkpoint).
    """

    def __init__(self, objective: DesignSetObjective, flights, checkpoint: Checkpoint, on_generation=None):
        self.objective = objective
        self.flights = flights
        self.checkpoint = checkpoint
        self.on_generation = on_generation
        self.generation = 0
        self.flown = 0
        """Flights flown by this evaluator (not those read back from the checkpoint)."""
        self.failures: dict = {}
        """{reason: candidates} a user's controller failed in, among those this evaluator flew
        (:attr:`pitchlab.controllers.boundary.UserCodeError.reason`)."""

    def map(self, fn, rows) -> list[float]:
        if fn is not self.objective:
            raise ValueError("GenerationEvaluator evaluates its own objective only")
        positions = np.array([np.asarray(r, dtype=float) for r in rows])
        k = self.generation
        costs = self.checkpoint.stored(k, positions)
        flown = costs is None
        if flown:
            costs, per_condition, margins = self._evaluate(positions)
            self.checkpoint.add(k, positions, costs, per_condition, margins)
        self.generation += 1
        if self.on_generation is not None:
            self.on_generation(k, flown)
        return costs

    def _evaluate(self, positions) -> tuple[list[float], list, list]:
        obj = self.objective
        tasks, owners, margins = [], [], []
        for i, x in enumerate(positions):
            try:
                spec = obj.spec(x)
            except (ValueError, ZeroDivisionError):
                continue
            except UserCodeError as exc:  # costs +inf like an invalid candidate, and is counted
                self._count(exc.reason)
                continue
            tasks.extend(obj.tasks(spec, i))
            owners.append(i)
            margins.append(obj.candidate_margins(spec))
        outcomes = self.flights.map(fly_task, tasks)
        self.flown += len(tasks)
        costs, per_condition = [math.inf] * len(positions), [None] * len(positions)
        recorded = [None] * len(positions)
        n = obj.flights_per_candidate
        for j, i in enumerate(owners):
            mine = outcomes[j * n:(j + 1) * n]
            failure = next((o["failure"] for o in mine if o.get("failure")), None)
            if failure is not None:  # costed as the failed flights it had (relative_cost), and counted
                self._count(failure)
            r = obj.condition_costs(mine)
            cost = obj.cost(r, margins[j])
            costs[i] = cost if math.isfinite(cost) else math.inf
            per_condition[i] = r
            if margins[j] is not None:
                recorded[i] = {**margins[j].as_dict(), "margin_penalty": obj.penalty(margins[j])}
        return costs, per_condition, recorded

    def _count(self, reason: str) -> None:
        self.failures[reason] = self.failures.get(reason, 0) + 1
