"""Real-coded genetic algorithm with the thesis appendix's settings (thesis.md section 4).

Each iteration makes ``nc = 2 round(pc n / 2)`` children by blend crossover of roulette-chosen
parents and ``nm = round(pm n)`` mutants of uniformly chosen individuals, evaluates them as
one generation, merges them with the population, sorts by cost and keeps the best ``n``.

- Selection: roulette wheel with probabilities proportional to ``exp(-beta c / c_worst)``,
  beta = 8 (the selection pressure), c_worst the worst cost seen so far.
- Blend crossover: per gene, alpha ~ U[-gamma, 1 + gamma], gamma = 0.7;
  ``y1 = alpha x1 + (1 - alpha) x2``, ``y2 = alpha x2 + (1 - alpha) x1``.
- Mutation: ``ceil(mu dim)`` distinct genes (mu = 0.15) get Gaussian noise of standard
  deviation 0.1 of the bounds' span.
- Children and mutants are clamped to the bounds.

Defaults: 30 individuals, 50 iterations, bounds [-20, 20] (pass them), crossover share
pc = 0.4, mutation share pm = 0.7. The roulette needs a positive worst cost; when it is not
(costs that are zero, negative or all infinite), the ranks stand in for the costs (our guard).
"""

from __future__ import annotations

import math

import numpy as np

from pitchlab.optimisers.result import OptimResult, check_bounds, check_positive_int, evaluate, initial_population


def _selection_probabilities(cost: np.ndarray, worst: float, beta: float) -> np.ndarray:
    finite = np.isfinite(cost)
    if math.isfinite(worst) and worst > 0 and np.all(cost[finite] >= 0):
        weight = np.where(finite, np.exp(-beta * np.where(finite, cost, 0.0) / worst), 0.0)
    else:
        rank = np.argsort(np.argsort(cost, kind="stable"), kind="stable")
        weight = np.where(finite, np.exp(-beta * rank / max(len(cost) - 1, 1)), 0.0)
    total = weight.sum()
    if not total > 0:
        return np.full(len(cost), 1.0 / len(cost))
    return weight / total


def _roulette(rng: np.random.Generator, cumulative: np.ndarray) -> int:
    return int(min(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="left"), len(cumulative) - 1))


def ga(objective, dim: int, bounds, seed: int, executor=None, n_individuals: int = 30, iterations: int = 50,
       x0=None, progress=None, crossover_share: float = 0.4, gamma: float = 0.7, mutation_share: float = 0.7,
       mutation_rate: float = 0.15, mutation_sigma_fraction: float = 0.1, selection_pressure: float = 8.0
       ) -> OptimResult:
    """Minimise ``objective`` over a box.

    Parameters
    ----------
    objective, dim, bounds, seed, executor, x0, progress
        As :func:`pitchlab.optimisers.pso`.
    n_individuals, iterations : int
        ``n + iterations (nc + nm)`` evaluations in all (30 + 50 x 33 = 1680 with the defaults).
    crossover_share, gamma, mutation_share, mutation_rate, mutation_sigma_fraction, selection_pressure
        pc, the blend's gamma, pm, mu, sigma as a fraction of the span, beta.

    Returns
    -------
    OptimResult
    """
    n = check_positive_int("n_individuals", n_individuals)
    iterations = check_positive_int("iterations", iterations) if iterations else 0
    lo, hi = check_bounds(bounds, dim)
    rng = np.random.default_rng(seed)
    nc = 2 * int(round(crossover_share * n / 2))
    nm = int(round(mutation_share * n))
    n_genes = int(math.ceil(mutation_rate * dim))
    sigma = mutation_sigma_fraction * (hi - lo)

    pop = initial_population(rng, n, lo, hi, x0)
    cost = evaluate(objective, pop, executor)
    evaluations = n
    order = np.argsort(cost, kind="stable")
    pop, cost = pop[order], cost[order]
    finite = cost[np.isfinite(cost)]
    worst = float(finite.max()) if finite.size else math.inf
    history = [(0, evaluations, float(cost[0]))]
    for it in range(1, iterations + 1):
        cumulative = np.cumsum(_selection_probabilities(cost, worst, selection_pressure))
        offspring = np.empty((nc + nm, dim))
        for c in range(nc // 2):
            x1 = pop[_roulette(rng, cumulative)]
            x2 = pop[_roulette(rng, cumulative)]
            alpha = rng.uniform(-gamma, 1 + gamma, dim)
            offspring[2 * c] = alpha * x1 + (1 - alpha) * x2
            offspring[2 * c + 1] = alpha * x2 + (1 - alpha) * x1
        for m in range(nm):
            y = pop[int(rng.integers(n))].copy()
            genes = rng.choice(dim, size=n_genes, replace=False)
            y[genes] += sigma[genes] * rng.standard_normal(n_genes)
            offspring[nc + m] = y
        np.clip(offspring, lo, hi, out=offspring)
        offspring_cost = evaluate(objective, offspring, executor)
        evaluations += nc + nm
        merged = np.concatenate([pop, offspring])
        merged_cost = np.concatenate([cost, offspring_cost])
        order = np.argsort(merged_cost, kind="stable")
        finite = merged_cost[np.isfinite(merged_cost)]
        if finite.size:
            worst = max(worst, float(finite.max())) if math.isfinite(worst) else float(finite.max())
        pop, cost = merged[order[:n]], merged_cost[order[:n]]
        history.append((it, evaluations, float(cost[0])))
        if progress is not None:
            progress(it, float(cost[0]))
    settings = {"n_individuals": n, "iterations": iterations, "bounds": [lo.tolist(), hi.tolist()],
                "crossover_share": crossover_share, "gamma": gamma, "mutation_share": mutation_share,
                "mutation_rate": mutation_rate, "mutation_sigma_fraction": mutation_sigma_fraction,
                "selection_pressure": selection_pressure,
                "x0": None if x0 is None else np.asarray(x0, float).tolist()}
    return OptimResult("ga", pop[0].copy(), float(cost[0]), tuple(history), evaluations, int(seed), settings)
