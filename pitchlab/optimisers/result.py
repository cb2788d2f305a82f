"""What every optimiser returns, and the pieces they share: bounds, a generation's evaluation.

Each optimiser draws every random number from one ``numpy.random.Generator`` built from its
``seed``, in a fixed order, and evaluates a whole population (a generation) with one
``executor.map`` call. So a run depends only on the seed and on the objective's values: serial
and process-pool executors give the same bytes as long as the objective is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np


class Executor(Protocol):
    """Anything with an order-preserving ``map(fn, items)``: :mod:`.executor`'s executors,
    or a ``concurrent.futures`` executor."""

    def map(self, fn, items): ...


class _Serial:
    def map(self, fn, items):
        return [fn(item) for item in items]


@dataclass(frozen=True, eq=False)
class OptimResult:
    """The outcome of one optimiser run.

    Attributes
    ----------
    algorithm : str
        ``"pso"``, ``"fpa"`` or ``"ga"``.
    best_x : numpy.ndarray
        Best position found, shape (dim,).
    best_cost : float
        Its cost.
    history : tuple of (iteration, evaluations, best_cost)
        One entry after the initial population (iteration 0) and one after each iteration:
        the cumulative number of objective evaluations and the best cost so far.
    n_evaluations : int
        Objective evaluations in all.
    seed : int
    settings : dict
        Every setting the run used, JSON-ready.
    """

    algorithm: str
    best_x: np.ndarray
    best_cost: float
    history: tuple
    n_evaluations: int
    seed: int
    settings: dict = field(default_factory=dict)

    @property
    def best_costs(self) -> np.ndarray:
        """Best cost so far after each iteration (entry 0: the initial population)."""
        return np.array([h[2] for h in self.history])

    @property
    def evaluations(self) -> np.ndarray:
        """Cumulative evaluations after each iteration."""
        return np.array([h[1] for h in self.history], dtype=int)

    def as_dict(self) -> dict:
        """JSON-ready (infinite costs become None)."""
        def num(v):
            return float(v) if math.isfinite(v) else None
        return {"algorithm": self.algorithm, "best_x": [float(v) for v in self.best_x],
                "best_cost": num(self.best_cost), "n_evaluations": self.n_evaluations, "seed": self.seed,
                "settings": self.settings,
                "history": [{"iteration": i, "evaluations": n, "best_cost": num(c)} for i, n, c in self.history]}


def check_bounds(bounds, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds as arrays of shape (dim,).

    ``bounds`` is ``(lower, upper)``, each a number or a sequence of ``dim`` numbers.
    Raises ValueError unless they are finite and lower < upper everywhere.
    """
    if dim < 1:
        raise ValueError(f"dim = {dim} must be at least 1")
    try:
        lower, upper = bounds
    except (TypeError, ValueError):
        raise ValueError("bounds must be a pair (lower, upper)") from None
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (dim,)).copy()
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (dim,)).copy()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("bounds must be finite")
    if np.any(lo >= hi):
        raise ValueError("every lower bound must be below its upper bound")
    return lo, hi


def initial_population(rng: np.random.Generator, n: int, lo: np.ndarray, hi: np.ndarray,
                       x0=None) -> np.ndarray:
    """``n`` positions uniform in the bounds; the first is ``x0`` (clipped) if given."""
    pop = rng.uniform(lo, hi, size=(n, lo.size))
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != lo.shape:
            raise ValueError(f"x0 has shape {x0.shape}, expected {lo.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError("x0 must be finite")
        pop[0] = np.clip(x0, lo, hi)
    return pop


def evaluate(objective: Callable[[np.ndarray], float], population: np.ndarray, executor) -> np.ndarray:
    """Costs of a whole generation through one ``executor.map`` call; NaN counts as +inf."""
    rows = [np.array(row) for row in population]
    mapper = executor if executor is not None else _Serial()
    costs = np.array([float(c) for c in mapper.map(objective, rows)], dtype=float)
    if costs.shape != (len(rows),):
        raise ValueError("the objective must return one number per position")
    costs[np.isnan(costs)] = math.inf
    return costs


def check_positive_int(name: str, value) -> int:
    if int(value) != value or value < 1:
        raise ValueError(f"{name} = {value} must be a positive integer")
    return int(value)
