"""Parallel efficiency of a campaign: the same 44 runs on 1 and on 2 local workers, and on dask.

The campaign is every controller on the 120 s hold (hold_120s_aircraft), faulted and
fault-free, two seeds: 44 runs of 14,400 frames. The controllers are designed once, before
the clock starts (as ``compare`` does before it flies); each timing then covers what a
campaign's execution costs: starting the workers (each loads JSBSim once), flying, and
saving every run as it ends. Prints the times, runs per second on each executor (dask on a
``LocalCluster`` of 2 single-threaded workers), whether the three gave the same records, and
``campaign_parallel_efficiency: X`` (1-worker time over twice the 2-worker time) last.
Target X >= 0.85.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.campaign.executors import DaskExecutor, LocalExecutor  # noqa: E402
from pitchlab.campaign.plan import ALL_CONTROLLERS, plan_runs  # noqa: E402
from pitchlab.campaign.runner import design_specs, resolve_cases  # noqa: E402
from pitchlab.campaign.store import CampaignStore  # noqa: E402

SCENARIO, SEEDS = "hold_120s_aircraft", 2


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


def main() -> None:
    cases = resolve_cases([SCENARIO], None)
    specs = design_specs(cases, ALL_CONTROLLERS)
    tasks = plan_runs(cases, ALL_CONTROLLERS, SEEDS, 1, specs)
    t1, r1 = timed(LocalExecutor(workers=1), tasks)
    t2, r2 = timed(LocalExecutor(workers=2), tasks)
    td, rd = timed(DaskExecutor(workers=2), tasks)
    efficiency = t1 / (2.0 * t2)
    n = len(tasks)
    print(f"runs:                       {n} ({SCENARIO}, {len(ALL_CONTROLLERS)} controllers, 2 conditions, {SEEDS} seeds)")
    print(f"local, 1 worker:            {t1:.2f} s ({n / t1:.2f} runs/s)")
    print(f"local, 2 workers:           {t2:.2f} s ({n / t2:.2f} runs/s)")
    print(f"dask LocalCluster, 2 workers: {td:.2f} s ({n / td:.2f} runs/s)")
    print(f"same records on all three:  {r1 == r2 == rd}")
    print(f"campaign_parallel_efficiency: {efficiency:.3f}")


if __name__ == "__main__":
    main()
