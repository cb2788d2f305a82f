"""Fitting the bench to the one result row the thesis gives: Table 4.5, PI, 12.5 deg.

The thesis gives no servo, transmitter or amplifier values. pitchlab fixes the motor (the
Michigan lab motor, 100:1 gear), Ktr = 0.1 V/deg and k1 = 10, and fits the two remaining
unknowns, the magnetic amplifier gain k2 and the restoring stiffness at the servo output,
so that the PI of Table 4.1 on the 12.5 deg bench scenario gives Table 4.5's rise time and
overshoot. Settling time, slew rate and RMSE, and everything PID does, are then predictions.

Run ``python -m pitchlab.calibration`` to repeat the fit; it prints the values that go into
:class:`pitchlab.plants.bench.BenchParams` and the figures they give.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from .controllers import TABLE_4_1_PI, TABLE_4_1_PID
from .metrics import run_metrics
from .plants.bench import BENCH, BenchParams
from .scenarios import load_scenario
from .settings import RunSettings

TABLE_4_5_PI_12P5 = {"rise_time_s": 0.17756, "overshoot_pct": 4.479, "settling_time_s": 1.181,
                     "slew_rate_dps": 57.591, "rmse_deg": 1.0459}
"""Table 4.5, PI at 12.5 deg (thesis.md section 5)."""
TABLE_4_5_PI_33 = {"rise_time_s": 0.17255, "overshoot_pct": 5.45, "settling_time_s": 1.085,
                   "slew_rate_dps": 154.57, "rmse_deg": 1.0459}

SCENARIO = "thesis_12p5deg_bench"


def bench_metrics(bench: BenchParams, gains=TABLE_4_1_PI, scenario: str = SCENARIO) -> dict:
    """Metrics of the bench scenario flown with ``gains`` on ``bench``."""
    from .run import simulate

    sc = load_scenario(scenario)
    result = simulate(sc, RunSettings(plant="bench", controller="pi"), gains, bench=bench)
    return run_metrics(result.history)


def fit_bench(start: BenchParams = BENCH) -> tuple[BenchParams, dict]:
    """Fit k2 and the load stiffness to Table 4.5's PI rise time and overshoot."""

    def params(x):
        return BenchParams(load_stiffness_n_m_per_rad=float(math.exp(x[0])),
                           magnetic_amplifier_gain=float(math.exp(x[1])))

    def residuals(x):
        m = bench_metrics(params(x))
        return np.array([m["rise_time_s"] / TABLE_4_5_PI_12P5["rise_time_s"] - 1.0,
                         (m["overshoot_pct"] - TABLE_4_5_PI_12P5["overshoot_pct"]) / 10.0])

    x0 = np.log([start.load_stiffness_n_m_per_rad, start.magnetic_amplifier_gain])
    fit = least_squares(residuals, x0, diff_step=1e-3, xtol=1e-10, ftol=1e-10)
    best = params(fit.x)
    return best, bench_metrics(best)


def main() -> None:
    best, m = fit_bench()
    print(f"load_stiffness_n_m_per_rad = {best.load_stiffness_n_m_per_rad:.6g}")
    print(f"magnetic_amplifier_gain    = {best.magnetic_amplifier_gain:.6g}")
    for key, target in TABLE_4_5_PI_12P5.items():
        print(f"PI 12.5 deg {key:16s} {m[key]:10.5g}   Table 4.5: {target:g}")
    pid = bench_metrics(best, TABLE_4_1_PID)
    for key in TABLE_4_5_PI_12P5:
        print(f"PID 12.5 deg {key:15s} {pid[key]:10.5g}")


if __name__ == "__main__":
    main()
