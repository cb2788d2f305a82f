"""Parallel efficiency of a campaign: the same 44 runs on 1 and on 2 local workers, and on dask.

The campaign is every controller on the 120 s hold (hold_120s_aircraft), faulted and
fault-free, two seeds: 44 runs of 14,400 frames. The controllers are designed once, before
the clock starts (as ``compare`` does before it flies); each timing then covers what a
campaign's execution costs: starting the workers (each loads JSBSim once), flying, and
saving every run as it ends. Prints the times, runs per second on each executor (dask on a
``LocalCluster`` of 2 single-threaded workers), whether the three gave the same records, and
``campaign_parallel_efficiency: X`` (1-worker time over twice the 2-worker time) last.
Target X >= 0.85. BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): PI and PID
on the 12.5 deg bench case, one seed (4 short runs), so the time is mostly the workers' start;
its efficiency is not a figure, but the "same records" line still checks the three executors
against each other.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.campaign.executors import DaskExecutor, LocalExecutor  # noqa: E402
from pitchlab.campaign.plan import DEFAULT_CONTROLLERS, plan_runs  # noqa: E402
from pitchlab.campaign.runner import design_specs, resolve_cases  # noqa: E402
from pitchlab.campaign.store import CampaignStore  # noqa: E402

SCENARIO, SEEDS = "hold_120s_aircraft", 2
QUICK_SCENARIO, QUICK_SEEDS, QUICK_CONTROLLERS = "thesis_12p5deg_bench", 1, ("pi", "pid")


def timed(executor, tasks) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as folder:
        store = CampaignStore(Path(folder) / "c", {"bench": True})
        store.open({})
        saved: dict = {}

        def on_record(record):
            saved[record["run_id"]] = store.save(record)

        start = time.perf_counter()
        executor.run(tasks, on_record)
        return time.perf_counter() - start, saved


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, f"{', '.join(QUICK_CONTROLLERS)} on {QUICK_SCENARIO}, one seed", argv)
    scenario, seeds, controllers = ((QUICK_SCENARIO, QUICK_SEEDS, QUICK_CONTROLLERS) if quick
                                    else (SCENARIO, SEEDS, DEFAULT_CONTROLLERS))
    cases = resolve_cases([scenario], None)
    specs = design_specs(cases, controllers)
    tasks = plan_runs(cases, controllers, seeds, 1, specs)
    t1, r1 = timed(LocalExecutor(workers=1), tasks)
    t2, r2 = timed(LocalExecutor(workers=2), tasks)
    td, rd = timed(DaskExecutor(workers=2), tasks)
    efficiency = t1 / (2.0 * t2)
    n = len(tasks)
    print(f"runs:                       {n} ({scenario}, {len(controllers)} controllers, 2 conditions, {seeds} seeds)")
    print(f"local, 1 worker:            {t1:.2f} s ({n / t1:.2f} runs/s)")
    print(f"local, 2 workers:           {t2:.2f} s ({n / t2:.2f} runs/s)")
    print(f"dask LocalCluster, 2 workers: {td:.2f} s ({n / td:.2f} runs/s)")
    print(f"same records on all three:  {r1 == r2 == rd}")
    print(f"campaign_parallel_efficiency: {efficiency:.3f}")


if __name__ == "__main__":
    main()
