"""How controllers generalise: each one flown on every condition of a design set's held-out
(or design) set, as designed or shipped, with its final-10 % error and RMSE per condition.

    python -m pitchlab.tuning.generalisation design_envelope \\
        --controllers pid,fuzzy-pid-pso-flight,fuzzy-pid-pso-robust --workers 2 [--set design] [--csv FILE]

prints a Markdown table (a row per controller, a column per condition: final-10 % maximum
error / RMSE, deg, each the mean over the condition's seeds) and the set's worst final-10 %
error and mean RMSE per controller. Each controller is designed once, on the set's design
scenario, as ``pitchlab fly`` designs it (Ziegler-Nichols gains, the shipped artefacts), and
flown on each condition unchanged: generalisation, not retuning.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab.core.errors import PitchlabError
from pitchlab.tuning.set_objective import FlightTask, fly_task
from pitchlab.design.controllers import designed_controller, resolve_settings
from pitchlab.design.plant import drive_output_limit_v
from pitchlab.controllers import controller_kind
from pitchlab.plants import plant_kind
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.tuning.design_set import load_design_set
from pitchlab.tuning.flight_executors import make_flight_executor

SETS = ("heldout", "design")


def _tasks(design_set, controllers, which: str, root, models) -> list[FlightTask]:
    conditions = design_set.heldout if which == "heldout" else design_set.conditions
    tasks = []
    for name in controllers:
        kind = controller_kind(name)
        spec = designed_controller(design_set.design_scenario, design_set.plant, kind.reference, root, models)[0]
        for i, c in enumerate(conditions):
            settings = resolve_settings(c.scenario, plant=c.plant, controller=kind.reference)
            limit = drive_output_limit_v(c.plant, scenario=c.scenario, root=root)
            for seed in c.seeds:
                tasks.append(FlightTask((kind.name, c.name, int(seed)), c.scenario, replace(settings, seed=int(seed)),
                                        spec, limit, root))
    return tasks


def generalisation_table(design_set, controllers, which: str = "heldout", executor: str = "local", workers: int = 2,
                         root: Path | None = None) -> pd.DataFrame:
    """One row per controller and condition: ``ok_count``, ``seeds_count``, the mean over the
    seeds of ``final_10pct_max_error_deg`` and ``rmse_deg`` (NaN if a flight did not end ok),
    and ``status`` (the statuses other than ok, or ok)."""
    if which not in SETS:
        raise PitchlabError(f"--set {which}: allowed {', '.join(SETS)}")
    ds = design_set if not isinstance(design_set, (str, Path)) else load_design_set(design_set, root)
    models = ModelCache(root) if plant_kind(ds.plant).needs_models else None
    tasks = _tasks(ds, controllers, which, root, models)
    with make_flight_executor(executor, workers, root=root) as ex:
        outcomes = ex.map(fly_task, tasks)
    rows: dict = {}
    for task, o in zip(tasks, outcomes):
        controller, condition, _ = task.key
        rows.setdefault((controller, condition), []).append(o)
    out = []
    for (controller, condition), flights in rows.items():
        bad = sorted({o["status"] for o in flights if not o["ok"]})
        out.append({"controller": controller, "condition": condition, "seeds_count": len(flights),
                    "ok_count": sum(o["ok"] for o in flights),
                    "final_10pct_max_error_deg": float(np.mean([o["final_10pct_max_error_deg"] for o in flights])),
                    "rmse_deg": float(np.mean([o["rmse_deg"] for o in flights])),
                    "status": ", ".join(bad) if bad else "ok"})
    return pd.DataFrame(out)


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per controller: the worst final-10 % error and the mean RMSE over the conditions (NaN
    when a flight did not end ok: it did not generalise there)."""
    rows = {}
    for controller, f in table.groupby("controller", sort=False):
        final, rmse = f["final_10pct_max_error_deg"], f["rmse_deg"]
        rows[controller] = {"worst_final_10pct_max_error_deg": math.nan if final.isna().any() else float(final.max()),
                            "mean_rmse_deg": math.nan if rmse.isna().any() else float(rmse.mean()),
                            "not_ok_conditions_count": int((f["ok_count"] < f["seeds_count"]).sum())}
    return pd.DataFrame.from_dict(rows, orient="index")


def _cell(row) -> str:
    if row["status"] != "ok":
        return row["status"]
    return f"{row['final_10pct_max_error_deg']:.2f} / {row['rmse_deg']:.2f}"


def markdown(table: pd.DataFrame) -> str:
    """The table as Markdown: a row per controller, a column per condition (``final / RMSE``,
    deg), then the worst final error and the mean RMSE over the conditions."""
    controllers = list(dict.fromkeys(table["controller"]))
    conditions = list(dict.fromkeys(table["condition"]))
    cells = {(r["controller"], r["condition"]): _cell(r) for _, r in table.iterrows()}
    s = summary(table)

    def fmt(v):
        return "n/a" if not math.isfinite(v) else f"{v:.2f}"
    lines = ["| controller | " + " | ".join(conditions) + " | worst final-10 %, deg | mean RMSE, deg |",
             "|---|" + "---|" * (len(conditions) + 2)]
    for k in controllers:
        lines.append(f"| {k} | " + " | ".join(cells.get((k, c), "-") for c in conditions)
                     + f" | **{fmt(s.loc[k, 'worst_final_10pct_max_error_deg'])}** | **{fmt(s.loc[k, 'mean_rmse_deg'])}** |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("design_set", help="a design-set file or bundled name (its held-out set is flown)")
    parser.add_argument("--controllers", required=True, help="comma-separated controller names")
    parser.add_argument("--set", choices=SETS, default="heldout", help="which set to fly (default heldout)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=("local", "dask"), default="local")
    parser.add_argument("--csv", type=Path, help="also write the long table here")
    args = parser.parse_args(argv)
    try:
        table = generalisation_table(args.design_set, [c.strip() for c in args.controllers.split(",") if c.strip()],
                                     args.set, args.executor, args.workers)
    except PitchlabError as exc:
        print(f"generalisation: error: {exc}", file=sys.stderr)
        return 2
    if args.csv is not None:
        table.to_csv(args.csv, index=False, float_format="%.9g")
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
