"""Notebook-style: fly one scenario from Python and look at what came back.

Each block below is a notebook cell. Run it as a script::

    python examples/notebook_fly.py [OUT_DIR]        # or PITCHLAB_EXAMPLES_OUT=OUT_DIR

It writes ``OUT_DIR/fly/`` (history.csv, metrics.json, response.png: what ``pitchlab fly``
writes) and ``OUT_DIR/fly_step_metrics.csv``; with neither argument nor variable, a new
temporary folder, printed at the end.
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

    # %% fly the thesis's 12.5 deg step on the servo bench, PI with Table 4.1's gains
    flight = pitchlab.fly("thesis_12p5deg_bench", controller="pi", seed=1)
    print(flight.run.status, flight.gains)

    # %% the time history: a pandas DataFrame indexed by time_s, units in the column names
    history = flight.run.history
    print(history[["theta_cmd_deg", "theta_deg", "theta_meas_deg"]].describe().loc[["min", "max"]])

    # %% the metrics: the step window is before the faults; rmse_fault_free_deg is that phase's RMSE
    m = flight.metrics
    print(f"overshoot {m['overshoot_pct']:.2f} %, rise {m['rise_time_s']:.3f} s, "
          f"RMSE before the faults {m['rmse_fault_free_deg']:.3f} deg, with noise {m['rmse_noise_deg']:.3f} deg")

    # %% the one-screen summary `pitchlab fly` prints, and its three files
    from pitchlab.outputs.flight_report import summary_text, write_flight

    print(summary_text(flight))
    write_flight(flight, out / "fly", force=True)

    # %% the step metrics of every metric set as a small table
    import pandas as pd
    from pitchlab.outputs.flight_report import flight_metric_sets

    sets = flight_metric_sets(flight)
    keys = ["rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps"]
    table = pd.DataFrame({name: {k: ms.get(k) for k in keys} for name, ms in sets.items()}).T
    table.index.name = "metric_set"
    table.to_csv(out / "fly_step_metrics.csv")
    print(table)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
