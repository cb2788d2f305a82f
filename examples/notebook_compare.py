"""Notebook-style: a small comparison campaign from Python, and its tables as DataFrames.

``pitchlab.compare`` is what ``pitchlab compare`` runs; its result holds the tables the command
writes (metrics.csv, summary.csv, claims.csv) as pandas DataFrames. Kept quick: the bench case,
two controllers, one seed (4 runs: each with its faults and fault-free). Run it as a script::

    python examples/notebook_compare.py [OUT_DIR]    # or PITCHLAB_EXAMPLES_OUT=OUT_DIR

It writes the campaign into ``OUT_DIR/compare/`` (rerunning resumes it: nothing is flown twice)
and ``OUT_DIR/compare_rmse.csv``, the RMSE of each controller with and without the faults.
"""

import os
import sys
import tempfile
from pathlib import Path

import pitchlab


def out_dir() -> Path:
    """The folder to write into: argv[1], else $PITCHLAB_EXAMPLES_OUT, else a new temporary one."""
    given = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("PITCHLAB_EXAMPLES_OUT")
    folder = Path(given) if given else Path(tempfile.mkdtemp(prefix="pitchlab-examples-"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def main() -> Path:
    out = out_dir()

    # %% the campaign: progress lines come as text; here they are printed as they come
    result = pitchlab.compare(["thesis_12p5deg_bench"], controllers=["pi", "pid"], seeds=1, workers=1,
                              out=out / "compare", progress=print)
    print(f"{result.flown} flown, {result.skipped} already finished; report: {result.report}")

    # %% one row per run ("condition" is faulted or fault-free: the same flight without its faults)
    runs = result.runs
    print(runs[["case", "controller", "condition", "status", "rmse_deg"]])

    # %% the RMSE of each controller, faulted against fault-free
    rmse = runs.pivot_table(index="controller", columns="condition", values="rmse_deg")
    rmse.to_csv(out / "compare_rmse.csv")
    print(rmse)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
