"""Parallel speed-up of tuning: a reduced PSO of the 12.5 deg aircraft scenario, 1 and 2 workers.

Both runs tune fuzzy-PID with the same seed (10 particles x 5 iterations, the flight objective
on two noise seeds); the workers are started and warmed (JSBSim model, fuzzy surfaces) before
the clock starts, as they are once per tuning. Prints seconds per closed-loop evaluation, the
projected time of a full 30 x 50 tuning, checks that both runs found the same result, and
``tune_parallel_speedup: X`` (1-worker time over 2-worker time) last. Target X >= 1.6.
BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): 4 particles x 1 iteration, a
few seconds beyond the workers' start; its speed-up is not a figure (too few evaluations).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from pitchlab.api import drive_output_limit_v, resolve_settings, untuned_spec  # noqa: E402
from pitchlab.optimisers import pso  # noqa: E402
from pitchlab.execution.pool import make_executor  # noqa: E402
from pitchlab.flight.scenarios import load_scenario  # noqa: E402
from pitchlab.tuning.flight_cost import FlightObjective  # noqa: E402
from pitchlab.tuning.tune import BOUNDS, TRAINING_SEEDS, _worker_init  # noqa: E402

PARTICLES, ITERATIONS = 10, 5
QUICK_PARTICLES, QUICK_ITERATIONS = 4, 1


def timed_pso(objective, workers: int, scenario, particles: int = PARTICLES,
              iterations: int = ITERATIONS) -> tuple[float, object]:
    with make_executor(workers, _worker_init, ("aircraft", scenario.dt_s, None)) as executor:
        executor.map(objective, [np.ones(objective.dim)] * workers)  # warm every worker
        start = time.perf_counter()
        result = pso(objective, objective.dim, BOUNDS["fuzzy-pid"], seed=1, executor=executor,
                     n_particles=particles, iterations=iterations, x0=np.ones(objective.dim))
        return time.perf_counter() - start, result


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, f"{QUICK_PARTICLES} particles x {QUICK_ITERATIONS} iteration", argv)
    size = (QUICK_PARTICLES, QUICK_ITERATIONS) if quick else (PARTICLES, ITERATIONS)
    scenario = load_scenario("thesis_12p5deg_aircraft")
    settings = resolve_settings(scenario, plant="aircraft", controller="fuzzy-pid")
    spec0 = untuned_spec(scenario, settings, "fuzzy-pid")[0]
    objective = FlightObjective(scenario, settings, spec0, TRAINING_SEEDS, drive_output_limit_v("aircraft"))
    t1, r1 = timed_pso(objective, 1, scenario, *size)
    t2, r2 = timed_pso(objective, 2, scenario, *size)
    evaluations = r1.n_evaluations
    per_evaluation = t1 / evaluations
    flights = len(TRAINING_SEEDS)
    speedup = t1 / t2
    full = 30 * 51
    print(f"evaluations per run:              {evaluations} ({flights} flights each)")
    print(f"1 worker:                         {t1:.2f} s")
    print(f"2 workers:                        {t2:.2f} s")
    print(f"seconds per closed-loop evaluation: {per_evaluation:.4f} ({per_evaluation / flights:.4f} per flight)")
    print(f"projected 30 x 50 PSO ({full} evaluations): {full * per_evaluation:.0f} s on 1 worker, "
          f"{full * per_evaluation / speedup:.0f} s on 2")
    print(f"same result with 1 and 2 workers: {np.array_equal(r1.best_x, r2.best_x) and r1.best_cost == r2.best_cost}")
    print(f"tune_parallel_speedup: {speedup:.3f}")


if __name__ == "__main__":
    main()
