"""Particle swarm optimisation with the thesis appendix's settings (thesis.md section 4).

Velocity (5.1) and position (5.2)::

    v = w v + c1 r1 (pbest - x) + c2 r2 (gbest - x),   r1, r2 ~ U[0, 1] per component
    x = x + v

with inertia w = 1 damped by 0.99 per iteration, c1 = 1, c2 = 2, each velocity component
limited to +-0.1 (upper - lower); a component that leaves the bounds has its velocity reversed
and its position clamped; the velocities start at zero; the first particle may start at a
given ``x0`` (the untuned FIS, all ones, for factor tuning), the rest uniform in the bounds.

One departure, needed to evaluate a generation at once: the swarm is synchronous. Every
particle moves with the global best of the previous iteration, then the whole swarm is
evaluated and the personal and global bests are updated. (The appendix code updates the
global best after each particle, which makes the generation sequential.)
"""

from __future__ import annotations

import numpy as np

from pitchlab.optimisers.result import OptimResult, check_bounds, check_positive_int, evaluate, initial_population


def pso(objective, dim: int, bounds, seed: int, executor=None, n_particles: int = 30, iterations: int = 50,
        x0=None, progress=None, inertia: float = 1.0, inertia_damping: float = 0.99, c1: float = 1.0,
        c2: float = 2.0, velocity_fraction: float = 0.1) -> OptimResult:
    """Minimise ``objective`` over a box.

    Parameters
    ----------
    objective : callable
        Position (ndarray, shape (dim,)) to cost (float; NaN counts as +inf). Picklable if
        ``executor`` is a process pool.
    dim : int
    bounds : (lower, upper)
        Numbers or sequences of ``dim`` numbers (the appendix: -40, 40).
    seed : int
        Seed of the ``numpy.random.Generator`` behind every draw.
    executor : object with ``map``, optional
        Evaluates each generation (default: serial in this process).
    n_particles, iterations : int
        Swarm size and iterations; ``n_particles * (iterations + 1)`` evaluations in all.
    x0 : array_like, optional
        Start of the first particle.
    progress : callable, optional
        Called as ``progress(iteration, best_cost)`` after each iteration.
    inertia, inertia_damping, c1, c2, velocity_fraction : float
        The appendix's w, its damping, the personal and global coefficients, the velocity limit
        as a fraction of the bounds' span.

    Returns
    -------
    OptimResult
    """
    n = check_positive_int("n_particles", n_particles)
    iterations = check_positive_int("iterations", iterations) if iterations else 0
    lo, hi = check_bounds(bounds, dim)
    rng = np.random.default_rng(seed)
    vmax = velocity_fraction * (hi - lo)

    x = initial_population(rng, n, lo, hi, x0)
    v = np.zeros_like(x)
    cost = evaluate(objective, x, executor)
    evaluations = n
    pbest, pcost = x.copy(), cost.copy()
    g = int(np.argmin(pcost))
    gbest, gcost = pbest[g].copy(), float(pcost[g])
    history = [(0, evaluations, gcost)]
    w = inertia
    for it in range(1, iterations + 1):
        r1 = rng.random((n, dim))
        r2 = rng.random((n, dim))
        v = w * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x)
        np.clip(v, -vmax, vmax, out=v)
        x = x + v
        outside = (x < lo) | (x > hi)
        v[outside] = -v[outside]
        np.clip(x, lo, hi, out=x)
        cost = evaluate(objective, x, executor)
        evaluations += n
        better = cost < pcost
        pbest[better] = x[better]
        pcost[better] = cost[better]
        g = int(np.argmin(pcost))
        if pcost[g] < gcost:
            gbest, gcost = pbest[g].copy(), float(pcost[g])
        history.append((it, evaluations, gcost))
        w *= inertia_damping
        if progress is not None:
            progress(it, gcost)
    settings = {"n_particles": n, "iterations": iterations, "bounds": [lo.tolist(), hi.tolist()],
                "inertia": inertia, "inertia_damping": inertia_damping, "c1": c1, "c2": c2,
                "velocity_fraction": velocity_fraction, "x0": None if x0 is None else np.asarray(x0, float).tolist()}
    return OptimResult("pso", gbest, gcost, tuple(history), evaluations, int(seed), settings)
