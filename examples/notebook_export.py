"""Notebook-style: a flight's history and metrics out to plain files for other tools.

With pandas alone: the time history as CSV (seconds and SI/degree units in the column names)
and as JSON records, and the metrics as a one-row CSV. (``pitchlab export`` does this from the
command line where it is available.) Run it as a script::

    python examples/notebook_export.py [OUT_DIR]     # or PITCHLAB_EXAMPLES_OUT=OUT_DIR

It writes ``OUT_DIR/export_history.csv``, ``OUT_DIR/export_history.json`` (every 10th sample
of the pitch columns) and ``OUT_DIR/export_metrics.csv``.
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

    # %% one flight
    flight = pitchlab.fly("thesis_12p5deg_bench", controller="pid", seed=1)
    history = flight.run.history

    # %% the whole history as CSV, as history.csv is written (9 significant digits)
    history.to_csv(out / "export_history.csv", float_format="%.9g")

    # %% a thinned slice as JSON records, e.g. for a web page
    columns = ["theta_cmd_deg", "theta_deg", "theta_meas_deg"]
    history[columns].iloc[::10].reset_index().to_json(out / "export_history.json", orient="records", double_precision=9)

    # %% the metrics as one row, with the run's settings beside them
    import pandas as pd

    s = flight.settings
    row = {"scenario": flight.scenario.name, "controller": s.controller, "plant": s.plant, "seed": s.seed,
           "status": flight.run.status, **flight.metrics}
    pd.DataFrame([row]).to_csv(out / "export_metrics.csv", index=False)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
