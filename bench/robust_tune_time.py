"""Projected time of a robust tuning (pitchlab tune --design-set) on a dask cluster of N workers.

Measures, on the shipped design set (scenarios/design_envelope.toml) and fuzzy-PID:

1. the cost of one candidate, serially: each design condition's flights in this process, JSBSim
   warm (seconds per flight, per condition), and the mean over the generations of step 2;
2. the parallel efficiency of a dask LocalCluster of 2 single-threaded workers flying whole
   generations of candidates (every (candidate, condition, seed) flight one task), against the
   same generations in this process: efficiency = t_serial / (2 t_dask).

Then projects a tuning of P candidates x (I + 1) generations (default the shipped robust
variants' 20 x 30) on N workers: each generation takes the larger of its work over
N x efficiency and its longest flight (a generation waits for its last flight), plus the
final evaluation (the design and held-out sets, tuned and untuned). Prints the projection
for N = 1, 2, 4, ... 64, checks that dask returned the serial costs exactly, and last
``robust_tune_dask_efficiency: X`` (target >= 0.8). ``robust_tune_2worker_s`` is the
projection on 2 workers (target <= 240 s: issue 24, 4 minutes on two cores). ``--quick``
(CI): one generation of 2 candidates; its figures are not judged.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from pitchlab.api import resolve_settings  # noqa: E402
from pitchlab.tuning.design_set import load_design_set  # noqa: E402
from pitchlab.tuning.flight_executors import make_flight_executor  # noqa: E402
from pitchlab.tuning.robust import _condition_flights  # noqa: E402
from pitchlab.tuning.set_objective import DesignSetObjective, fly_task, warm_worker  # noqa: E402
from pitchlab.tuning.tune import base_spec, tunable_kind  # noqa: E402

POPULATION, ITERATIONS = 20, 30
"""The shipped robust variants' sizes (their artefacts' commands)."""
GENERATIONS, QUICK_GENERATIONS = 2, 1
CANDIDATES, QUICK_CANDIDATES = 8, 2
WORKERS = (1, 2, 4, 8, 16, 32, 64)


def candidates(objective, n: int, seed: int = 1) -> list:
    """``n`` controllers at factors drawn in the kind's bounds about 1 (a generation's spread)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x = np.clip(rng.normal(1.0, 0.3, objective.dim), 0.05, 4.0)
        try:
            out.append(objective.spec(x))
        except ValueError:
            continue
    return out


def project(per_candidate_s: float, longest_s: float, workers: int, efficiency: float, population: int,
            generations: int, final_s: float) -> float:
    """Seconds of a tuning on ``workers`` (module docstring)."""
    eff = 1.0 if workers == 1 else efficiency
    per_generation = max(population * per_candidate_s / (workers * eff), longest_s)
    return generations * per_generation + max(final_s / (workers * eff), longest_s)


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, f"{QUICK_GENERATIONS} generation of {QUICK_CANDIDATES} candidates", argv)
    kind = tunable_kind("fuzzy-pid")
    ds = load_design_set("design_envelope")
    settings = resolve_settings(ds.design_scenario, plant=ds.plant, controller=kind.reference)
    spec0 = base_spec(ds.design_scenario, settings, kind)
    objective = DesignSetObjective(_condition_flights(ds.conditions, kind, None, None), spec0, "mean",
                                   ds.constraints)
    warm_worker()
    fly_task(objective.tasks(spec0, 0)[0])  # JSBSim loaded once, as a worker does
    per_condition = {}
    start = time.perf_counter()
    for task in objective.tasks(spec0, 0):
        t = time.perf_counter()
        fly_task(task)
        name = objective.conditions[task.key[1]].name
        per_condition[name] = per_condition.get(name, 0.0) + time.perf_counter() - t
    per_candidate = time.perf_counter() - start
    longest = max(per_condition[c.name] / len(c.seeds) for c in objective.conditions)
    n_gen, n_cand = (QUICK_GENERATIONS, QUICK_CANDIDATES) if quick else (GENERATIONS, CANDIDATES)
    generations = [candidates(objective, n_cand, seed=g + 1) for g in range(n_gen)]
    tasks = [[t for i, spec in enumerate(gen) for t in objective.tasks(spec, i)] for gen in generations]
    start = time.perf_counter()
    serial = [[fly_task(t) for t in gen] for gen in tasks]
    t_serial = time.perf_counter() - start
    with make_flight_executor("dask", 2) as ex:
        ex.map(fly_task, objective.tasks(spec0, 0))  # the workers warm (and their models loaded) before the clock
        start = time.perf_counter()
        parallel = [ex.map(fly_task, gen) for gen in tasks]
        t_dask = time.perf_counter() - start
    same = [[o["cost"] for o in g] for g in serial] == [[o["cost"] for o in g] for g in parallel]
    efficiency = t_serial / (2 * t_dask)
    per_candidate = t_serial / sum(map(len, generations))  # the generations' candidates: more samples
    flights = objective.flights_per_candidate
    final_s = per_candidate * (2 + 2 * ds.n_heldout_flights / ds.n_design_flights)
    print(f"design set: {len(ds.conditions)} conditions, {flights} flights per candidate "
          f"({ds.n_heldout_flights} held out)")
    for c in objective.conditions:
        print(f"  {c.name:22s} {per_condition[c.name] / len(c.seeds):.3f} s per flight, {len(c.seeds)} seed(s)")
    print(f"one candidate, serially: {per_candidate:.2f} s ({per_candidate / flights:.3f} s per flight on average, "
          f"over the generations' {sum(map(len, generations))} candidates)")
    print(f"{sum(map(len, tasks))} flights serially {t_serial:.2f} s, on dask x 2 {t_dask:.2f} s")
    print(f"dask gave the serial costs exactly: {same}")
    print(f"projected {POPULATION} x {ITERATIONS} robust tuning ({POPULATION * (ITERATIONS + 1)} candidates, "
          f"{POPULATION * (ITERATIONS + 1) * flights} flights), dask efficiency {efficiency:.2f} beyond one worker:")
    for n in WORKERS:
        s = project(per_candidate, longest, n, efficiency, POPULATION, ITERATIONS + 1, final_s)
        print(f"  {n:3d} workers: {s:7.0f} s ({s / 60:.1f} min)")
    two = project(per_candidate, longest, 2, efficiency, POPULATION, ITERATIONS + 1, final_s)
    print(f"robust_tune_2worker_s: {two:.1f}")
    print(f"robust_tune_dask_efficiency: {efficiency if math.isfinite(efficiency) else float('nan'):.3f}")


if __name__ == "__main__":
    main()
