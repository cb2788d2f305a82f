"""The default campaign's wall time against the floor its frames set: bare stepping of the same frames.

One run, in this order:

1. ``pitchlab compare`` on the bundled defaults (the thesis's four cases, the eleven
   controllers, 5 seeds: 440 runs) on the local executor with 2 workers, into a temporary
   folder, designs and files included, with an empty design cache: the wall time a user waits
   (``campaign_time_s``); then the same campaign into a new folder, the design cache warm
   (``campaign_warm_time_s``: a rerun or a second campaign over the same conditions);
2. the floor: every frame those runs fly, stepped bare in this process, the fastest of three
   repeats:
   - aircraft frames: ``FGFDMExec.run()`` of the trimmed c172x, nothing else;
   - bench frames: the bench plant's DC servo stepped with a constant voltage (the one
     dynamic block the bench plant has), nothing else;
   divided by the 2 workers (the campaign's runs are spread over both).

Prints ``campaign_time_s``, ``campaign_warm_time_s`` and ``campaign_floor_ratio: X`` (the first
campaign's wall time over the floor) last. Targets (issue 24): the default campaign in at most
15 s on two cores, ``campaign_floor_ratio`` at most 8, the warm rerun within 10 s. BLAS runs
single-threaded (bench/_common.py). ``--quick`` (CI): one bench case, PI and PID, one seed; its
figures are not the README's.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads
import loop_overhead

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.campaign import THESIS_SCENARIOS, compare  # noqa: E402
from pitchlab.campaign.plan import DEFAULT_CONTROLLERS  # noqa: E402
from pitchlab.core.cache import CACHE_DIR_ENV  # noqa: E402
from pitchlab.plants.bench import BENCH  # noqa: E402
from pitchlab.plants.jsbsim_model import ModelCache  # noqa: E402
from pitchlab.flight.scenarios import load_scenario  # noqa: E402
from pitchlab.blocks.servo import DCServo  # noqa: E402

WORKERS, SEEDS, REPEATS = 2, 5, 3
QUICK = (("thesis_12p5deg_bench",), ("pi", "pid"), 1)


def frames_by_plant(result) -> dict[str, int]:
    """Frames flown per plant: each run's frames from its scenario's start to its ``end_time_s``
    (a run that ended early flew fewer)."""
    out: dict[str, int] = {}
    for (plant, scenario), rows in result.runs.groupby(["plant", "scenario"]):
        sc = load_scenario(scenario)
        frames = ((rows["end_time_s"] - sc.start_s) / sc.dt_s).round().astype(int) + 1
        out[plant] = out.get(plant, 0) + int(frames.sum())
    return out


def bare_aircraft(frames: int) -> float:
    """c172x's ``FGFDMExec.run()`` alone, from the trim (:func:`loop_overhead.bare`)."""
    return loop_overhead.bare(ModelCache(), load_scenario("thesis_12p5deg_aircraft"), frames)


def bare_bench(frames: int) -> float:
    servo = DCServo(BENCH.servo, BENCH.load_stiffness_n_m_per_rad)
    servo.reset()
    step, dt = servo.step, 1.0 / 120.0
    start = time.perf_counter()
    for _ in range(frames):
        step(dt, 0.5)
    return time.perf_counter() - start


BARE = {"aircraft": bare_aircraft, "bench": bare_bench}


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, "one bench case, PI and PID, one seed", argv)
    scenarios, controllers, seeds = QUICK if quick else (THESIS_SCENARIOS, DEFAULT_CONTROLLERS, SEEDS)
    with tempfile.TemporaryDirectory() as folder:
        os.environ[CACHE_DIR_ENV] = str(Path(folder) / "cache")  # empty: the first run designs
        start = time.perf_counter()
        result = compare(scenarios, controllers=controllers, seeds=seeds, workers=WORKERS, out=Path(folder) / "c")
        wall = time.perf_counter() - start
        start = time.perf_counter()
        compare(scenarios, controllers=controllers, seeds=seeds, workers=WORKERS, out=Path(folder) / "warm")
        warm = time.perf_counter() - start
    frames = frames_by_plant(result)
    floor = sum(min(BARE[p](n) for _ in range(REPEATS)) for p, n in frames.items()) / WORKERS
    print(f"runs:                 {len(result.runs)} ({', '.join(scenarios)}; {len(controllers)} controllers, "
          f"{seeds} seeds, {WORKERS} workers)")
    print(f"frames:               {', '.join(f'{p} {n}' for p, n in frames.items())}")
    print(f"bare stepping floor:  {floor:.2f} s (over {WORKERS} workers)")
    print(f"campaign_time_s: {wall:.2f}")
    print(f"campaign_warm_time_s: {warm:.2f}")
    print(f"campaign_floor_ratio: {wall / floor:.2f}")


if __name__ == "__main__":
    main()
