"""Flower pollination algorithm (Yang 2012) as the thesis appendix codes it (thesis.md section 4).

Each iteration, every flower i draws r ~ U[0, 1]:

- global pollination, ``S_i = Sol_i + L (Sol_i - best)``, with L a Levy step per component
  (Mantegna's algorithm, beta = 3/2, scaled by 0.01);
- local pollination, ``S_i = S_i + eps (Sol_j - Sol_k)``, eps ~ U[0, 1] one per flower, j and k
  two distinct flowers drawn at random. Note ``S_i`` on the right: the appendix (and Yang's
  published code) adds the step to the flower's previous trial, not to ``Sol_i``.

Trials are clamped to the bounds; a trial replaces its flower if it is no worse, and becomes
the best if it is no worse than the best.

The switch: the appendix code takes global pollination when ``r > p`` (p = 0.8, so 20 % of
the moves are global); the thesis text says ``r < p``. The default ``switch="code"`` follows
the code, since it produced the thesis's results; ``switch="text"`` gives the text's reading.

Departure, needed to evaluate a generation at once: all trials of an iteration are made from
the flowers and the best as they were at its start (the appendix updates them after each
flower).
"""

from __future__ import annotations

import math

import numpy as np

from pitchlab.optimisers.result import OptimResult, check_bounds, check_positive_int, evaluate, initial_population

SWITCHES = ("code", "text")
MIN_FLOWERS = 3
"""Local pollination mixes two other flowers than the one it moves."""


def levy_steps(rng: np.random.Generator, shape, beta: float = 1.5, scale: float = 0.01) -> np.ndarray:
    """Levy-stable steps by Mantegna's algorithm: ``scale * u / |v|**(1/beta)``, u ~ N(0, sigma_u^2),
    v ~ N(0, 1), sigma_u = (Gamma(1+b) sin(pi b/2) / (Gamma((1+b)/2) b 2^((b-1)/2)))^(1/b)."""
    sigma = (math.gamma(1 + beta) * math.sin(math.pi * beta / 2)
             / (math.gamma((1 + beta) / 2) * beta * 2 ** ((beta - 1) / 2))) ** (1 / beta)
    u = rng.standard_normal(shape) * sigma
    v = rng.standard_normal(shape)
    return scale * u / np.abs(v) ** (1 / beta)


def fpa(objective, dim: int, bounds, seed: int, executor=None, n_flowers: int = 20, iterations: int = 100,
        p: float = 0.8, x0=None, progress=None, switch: str = "code", levy_beta: float = 1.5,
        levy_scale: float = 0.01) -> OptimResult:
    """Minimise ``objective`` over a box.

    Parameters
    ----------
    objective, dim, bounds, seed, executor, x0, progress
        As :func:`pitchlab.optimisers.pso`.
    n_flowers, iterations : int
        ``n_flowers * (iterations + 1)`` evaluations in all.
    p : float
        Switch probability.
    switch : {"code", "text"}
        Global pollination when ``r > p`` (the appendix code) or when ``r < p`` (the text).
    levy_beta, levy_scale : float
        Levy exponent and step scale.

    Returns
    -------
    OptimResult
    """
    if switch not in SWITCHES:
        raise ValueError(f"switch {switch!r}: allowed {', '.join(SWITCHES)}")
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p = {p} must be in [0, 1]")
    n = check_positive_int("n_flowers", n_flowers)
    if n < MIN_FLOWERS:
        raise ValueError(f"n_flowers must be at least {MIN_FLOWERS}")
    iterations = check_positive_int("iterations", iterations) if iterations else 0
    lo, hi = check_bounds(bounds, dim)
    rng = np.random.default_rng(seed)

    sol = initial_population(rng, n, lo, hi, x0)
    fit = evaluate(objective, sol, executor)
    evaluations = n
    b = int(np.argmin(fit))
    best, fmin = sol[b].copy(), float(fit[b])
    trial = sol.copy()
    history = [(0, evaluations, fmin)]
    for it in range(1, iterations + 1):
        r = rng.random(n)
        is_global = r > p if switch == "code" else r < p
        levy = levy_steps(rng, (n, dim), levy_beta, levy_scale)
        eps = rng.random(n)
        j = rng.integers(n, size=n)
        k = rng.integers(n - 1, size=n)
        k += k >= j  # k uniform over the flowers other than j
        global_move = sol + levy * (sol - best)
        local_move = trial + eps[:, None] * (sol[j] - sol[k])
        trial = np.where(is_global[:, None], global_move, local_move)
        np.clip(trial, lo, hi, out=trial)
        f = evaluate(objective, trial, executor)
        evaluations += n
        keep = f <= fit
        sol[keep] = trial[keep]
        fit[keep] = f[keep]
        i = int(np.argmin(f))
        if f[i] <= fmin:
            best, fmin = trial[i].copy(), float(f[i])
        history.append((it, evaluations, fmin))
        if progress is not None:
            progress(it, fmin)
    settings = {"n_flowers": n, "iterations": iterations, "bounds": [lo.tolist(), hi.tolist()], "p": p,
                "switch": switch, "levy_beta": levy_beta, "levy_scale": levy_scale,
                "x0": None if x0 is None else np.asarray(x0, float).tolist()}
    return OptimResult("fpa", best, fmin, tuple(history), evaluations, int(seed), settings)
