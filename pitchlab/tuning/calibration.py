"""Fitting the bench to Table 4.5's PI and PID rows, in MATLAB's terms (docs/bench_calibration.md).

The thesis gives no servo, transmitter or amplifier values. pitchlab fixes the motor (the
Michigan lab motor, 100:1 gear), Ktr = 0.1 V/deg and k1 = 10, and fits three unknowns inside
the thesis's block diagram: the magnetic amplifier gain k2, the restoring stiffness at the
servo output (the elevator's hinge moment), and the dry friction of the servo's gear train.
The targets are the 16 figures of Table 4.5's PI and PID rows at 12.5 and 33 deg (rise time,
overshoot, settling time, slew rate), measured with MATLAB's definitions
(:func:`pitchlab.flight.metrics.matlab_step_metrics`) on the fault-free step window of the bench
scenarios with Table 4.1's gains. Everything fuzzy and ANFIS does is then a prediction.

MATLAB's overshoot is quantised by its 100-bin histogram (on this bench 3.65, 4.74, 5.85 %:
the upper state level is the centre of the bin the final value falls in), so it is a step
function of the parameters. The fit aims python-control's overshoot, a smooth stand-in, at the
middle of the histogram cell that holds the thesis's figure (:func:`overshoot_cell_target`);
the residuals reported are MATLAB's.

Run ``python -m pitchlab.tuning.calibration`` to repeat the fit: it prints the values that go into
:class:`pitchlab.plants.bench.BenchParams` and the table of the 16 figures with their residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pitchlab.controllers import controller_kind
from pitchlab.controllers.fuzzy_pid import RISE_TIME_TABLE_4_5_S, DEFAULT_READING, ERROR_RATES, INPUT_SCALINGS, ORIENTATIONS, OUTPUT_READINGS, FuzzyReading, reading_named
from pitchlab.flight.metrics import HISTOGRAM_BINS, run_metric_sets, run_metrics
from pitchlab.plants.bench import BENCH, BenchParams
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import BenchKind
from pitchlab.flight.run import simulate
from pitchlab.design.plant import drive_output_limit_v
from pitchlab.controllers.pid import TABLE_4_1

CASES = {"12p5deg": "thesis_12p5deg_bench", "33deg": "thesis_33deg_bench"}
"""The two amplitude cases and their bench scenarios."""
METRICS = ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps")

TABLE_4_5 = {
    ("pi", "12p5deg"): {"rise_time_s": 0.17756, "overshoot_pct": 4.479, "settling_time_s": 1.181,
                        "slew_rate_dps": 57.591, "rmse": 1.0459},
    ("pi", "33deg"): {"rise_time_s": 0.17255, "overshoot_pct": 5.45, "settling_time_s": 1.085,
                      "slew_rate_dps": 154.57, "rmse": 1.0459},
    ("pid", "12p5deg"): {"rise_time_s": 0.189487, "overshoot_pct": 4.53, "settling_time_s": 1.027,
                         "slew_rate_dps": 53.914, "rmse": 1.0598},
    ("pid", "33deg"): {"rise_time_s": 0.184342, "overshoot_pct": 5.85, "settling_time_s": 1.0,
                       "slew_rate_dps": 144.56, "rmse": 1.0598},
    ("fuzzy-pi", "12p5deg"): {"rise_time_s": 0.329158, "overshoot_pct": -0.177, "settling_time_s": 1.073,
                              "slew_rate_dps": 31.598, "rmse": 0.7271},
    ("fuzzy-pi", "33deg"): {"rise_time_s": 0.320575, "overshoot_pct": -0.08, "settling_time_s": 1.015,
                            "slew_rate_dps": 84.769, "rmse": 0.7371},
    ("fuzzy-pid", "12p5deg"): {"rise_time_s": 0.349264, "overshoot_pct": 2.759, "settling_time_s": 1.073,
                               "slew_rate_dps": 29.1, "rmse": 0.5637},
    ("fuzzy-pid", "33deg"): {"rise_time_s": 0.352452, "overshoot_pct": 4.737, "settling_time_s": 1.293,
                             "slew_rate_dps": 74.773, "rmse": 0.5636},
}
"""The four rows of Table 4.5 the bench may be calibrated to (thesis-measurements.md), by
(controller, case). RMSE's definition is not given (unit-less in the thesis)."""
FITTED = ("pi", "pid")
"""The rows the bench is fitted to; the fuzzy rows choose the fuzzy reading (docs/fuzzy_readings.md)."""
SETTLING_WEIGHT = 0.3
"""Weight of the settling-time residuals against rise, overshoot and slew (MATLAB's settling
time jumps when a peak crosses the band edge, so it steers the fit only gently)."""


@dataclass(frozen=True)
class BenchFigures:
    """One controller and case on the bench: MATLAB's four figures and python-control's overshoot."""

    matlab: dict
    overshoot_python_control_pct: float


def bench_figures(bench: BenchParams, controller: str, case: str, spec=None) -> BenchFigures:
    """Fly ``controller`` (Table 4.1 gains for pi/pid, else ``spec``) on the bench case and measure
    its fault-free step window."""
    scenario = load_scenario(CASES[case])
    if spec is None:
        spec = bench_spec(controller, bench)
    result = simulate(scenario, RunSettings(plant=BenchKind.name, controller=controller), spec, bench=bench)
    sets = run_metric_sets(result.history)  # the step window: from the step to the first fault onset
    return BenchFigures(sets["matlab"], sets["python-control"]["overshoot_pct"])


def overshoot_cell_target(thesis_pct: float, nbins: int = HISTOGRAM_BINS) -> float:
    """The python-control overshoot (%) at the middle of the histogram cell in which MATLAB's
    measure of a step that starts at 0 and peaks at the window's maximum reads ``thesis_pct``'s
    grid value: the final value sits in bin j = floor(nbins / (1 + os)) of the bins from 0 to
    the peak, so the cell of bin j is os in (nbins / (j + 1) - 1, nbins / j - 1]."""
    grid = {j: 100.0 * (nbins - j - 0.5) / j for j in range(nbins // 2, nbins)}
    j = min(grid, key=lambda k: abs(grid[k] - thesis_pct))
    low, high = nbins / (j + 1) - 1.0, nbins / j - 1.0
    return 100.0 * (low + high) / 2.0


def _params(x) -> BenchParams:
    return BenchParams(load_stiffness_n_m_per_rad=float(math.exp(x[0])), magnetic_amplifier_gain=float(math.exp(x[1])),
                       coulomb_friction_n_m=float(math.exp(x[2])))


def residuals(bench: BenchParams, settling_weight: float = SETTLING_WEIGHT, overshoot_targets=None) -> np.ndarray:
    """The fit's residuals: relative for times and slew, overshoot against its target / 2 pp.

    The overshoot targets (python-control's %) are by default the middles of the thesis's
    histogram cells (:func:`overshoot_cell_target`); ``overshoot_targets`` maps a case to
    another one, as :func:`least_friction_bench` does."""
    out = []
    for controller in FITTED:
        for case in CASES:
            target = TABLE_4_5[(controller, case)]
            f = bench_figures(bench, controller, case)
            m = f.matlab
            settling = m["settling_time_s"] if math.isfinite(m["settling_time_s"]) else 3.0
            aim = (overshoot_targets[case] if overshoot_targets is not None
                   else overshoot_cell_target(target["overshoot_pct"]))
            out += [m["rise_time_s"] / target["rise_time_s"] - 1.0,
                    (f.overshoot_python_control_pct - aim) / 2.0,
                    settling_weight * (settling / target["settling_time_s"] - 1.0),
                    m["slew_rate_dps"] / target["slew_rate_dps"] - 1.0]
    return np.array(out)


def fit_bench(start: BenchParams = BENCH, settling_weight: float = SETTLING_WEIGHT,
              overshoot_targets=None) -> BenchParams:
    """Least squares (log parameters) of :func:`residuals` from ``start``."""
    # imported here: a measured start-up cost, scipy.optimize is 0.35 s of pitchlab.cli's import
    from scipy.optimize import least_squares

    x0 = np.log([start.load_stiffness_n_m_per_rad, start.magnetic_amplifier_gain,
                 max(start.coulomb_friction_n_m, 1e-4)])
    fit = least_squares(lambda x: residuals(_params(x), settling_weight, overshoot_targets), x0, diff_step=0.02,
                        xtol=1e-6, ftol=1e-6, max_nfev=150)
    return _params(fit.x)


LEAST_FRICTION_TARGETS_PCT = {"12p5deg": 5.0, "33deg": 5.55}
"""python-control overshoots (%) the least-friction refit aims at: either side of 5.26 %, the edge
between the 4.74 % and 5.85 % cells of MATLAB's reading (bin 95 from 0 to the peak), so the
12.5 deg steps read 4.74 and the 33 deg steps 5.85 with as little amplitude dependence, and so
as little friction, as the PI and PID rows allow."""


def least_friction_bench(start: BenchParams = BENCH) -> BenchParams:
    """The bench refitted to the PI and PID rows with the least dry friction they allow.

    The shipped fit aims the overshoots at the middles of their histogram cells and weighs the
    settling time in: both ask for friction (the cells' middles are 1.1 points apart, and the
    friction's creep is the slow tail). The PI and PID criteria need neither: only that the
    12.5 deg steps read the 4.74 % cell and the 33 deg steps the 5.85 % cell. This fit therefore
    drops the settling time and aims at :data:`LEAST_FRICTION_TARGETS_PCT`, from a third of the
    shipped friction. It is the most room the PI and PID rows leave a fuzzy-PID whose servo
    must come back off its friction after an overshoot (docs/bench_calibration.md)."""
    start = replace(start, coulomb_friction_n_m=start.coulomb_friction_n_m * 0.3)
    return fit_bench(start, settling_weight=0.0, overshoot_targets=LEAST_FRICTION_TARGETS_PCT)


def comparison_rows(bench: BenchParams = BENCH, specs: dict | None = None) -> list[dict]:
    """Every Table 4.5 figure given against the bench's, MATLAB's measure, with its residual.

    ``specs`` maps fuzzy controller names to the specification to fly (default: the untuned
    controller of the default reading); pi and pid fly Table 4.1.
    """
    rows = []
    for (controller, case), target in TABLE_4_5.items():
        spec = None if specs is None else specs.get(controller)
        if controller not in FITTED and spec is None:
            spec = bench_spec(controller, bench)
        m = bench_figures(bench, controller, case, spec).matlab
        for metric in METRICS:
            value, thesis = m[metric], target[metric]
            if metric == "overshoot_pct":
                residual = value - thesis
            else:
                residual = value / thesis - 1.0
            fitted = controller in FITTED or metric in READING_TOLERANCES
            rows.append({"controller": controller, "case": case, "metric": metric, "bench": value, "thesis": thesis,
                         "residual": residual, "kind": "fitted" if fitted else "predicted"})
    return rows


RANK_RESOLUTION = {"rise_time_s": 1e-4, "overshoot_pct": 0.01, "settling_time_s": 1e-3, "slew_rate_dps": 0.01}
"""The thesis's own precision, about: 0.1 ms, 0.01 %, 1 ms, 0.01 /s."""


def spearman_rows(rows: list[dict]) -> list[dict]:
    """Spearman's rank correlation between the bench and Table 4.5 over the four controllers, per
    metric and case (:func:`comparison_rows`' rows; ties take mean ranks, scipy.stats.spearmanr).
    Bench values are first rounded to :data:`RANK_RESOLUTION`, so two figures on the same
    histogram grid point tie instead of being ordered by rounding noise."""
    from scipy.stats import spearmanr

    out = []
    for case in CASES:
        for metric in METRICS:
            part = [r for r in rows if r["case"] == case and r["metric"] == metric]
            step = RANK_RESOLUTION[metric]
            bench = [round(r["bench"] / step) * step if math.isfinite(r["bench"]) else math.inf for r in part]
            rho = float(spearmanr(bench, [r["thesis"] for r in part]).statistic)
            out.append({"case": case, "metric": metric, "rho": rho, "order": [r["controller"] for r in part]})
    return out


class _BenchDesign:
    """A design context on the bench ``bench`` (its own fitted values): Table 4.1's gains at its
    drive limit, the rule tables read as ``reading`` says."""

    plant = BenchKind.name

    def __init__(self, bench: BenchParams, reading: str | None = None):
        self.bench = bench
        self.fuzzy_reading = reading or DEFAULT_READING

    @property
    def drive_output_limit_v(self) -> float:
        return drive_output_limit_v(BenchKind.name, self.bench)

    def pid_gains(self, variant: str = "pid"):
        return replace(TABLE_4_1[variant], output_limit_v=self.drive_output_limit_v)


def bench_spec(controller: str, bench: BenchParams = BENCH, reading: str | None = None):
    """The untuned ``controller`` designed on the bench ``bench`` (Table 4.1 gains), its rule
    tables (if any) read as ``reading`` says."""
    return controller_kind(controller).design(_BenchDesign(bench, reading))




def format_rows(rows: list[dict]) -> str:
    """The rows as a Markdown table (times in ms, residuals in % or percentage points)."""
    lines = ["| controller | case | metric | bench | thesis | residual | |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        scale, unit = (1e3, " ms") if r["metric"] == "rise_time_s" else (1.0, "")
        if r["metric"] == "settling_time_s":
            unit = " s"
        residual = (f"{r['residual']:+.2f} pp" if r["metric"] == "overshoot_pct" else f"{100 * r['residual']:+.1f} %")
        lines.append(f"| {r['controller']} | {r['case']} | {r['metric']} | {r['bench'] * scale:.4g}{unit} | "
                     f"{r['thesis'] * scale:.4g}{unit} | {residual} | {r['kind']} |")
    return "\n".join(lines)


AMPLITUDE_DEG = {"12p5deg": 12.5, "33deg": 33.0}


def level_offset_analysis() -> list[dict]:
    """What Table 4.5's own (rise, slew) pairs say about its state levels, row by row.

    MATLAB's slew rate is 0.8 (high - low) / rise, so ``slew x rise / 0.8`` is the thesis's level
    difference. Against the commanded amplitude A it gives the offset d = (high - low) / A - 1 of
    the upper state level above the final value (taking the lower level at the start, as a
    100-bin histogram of a step from rest puts it within half a bin). An upper level raised by
    d A reads an overshoot os_true lowered to (os_true - d) / (1 + d), so
    ``os_true = os (1 + d) + d``: the overshoot about the final value itself.
    """
    rows = []
    for (controller, case), t in TABLE_4_5.items():
        a = AMPLITUDE_DEG[case]
        d = t["slew_rate_dps"] * t["rise_time_s"] / 0.8 / a - 1.0
        os_true = 100.0 * ((t["overshoot_pct"] / 100.0) * (1.0 + d) + d)
        rows.append({"controller": controller, "case": case, "level_offset_pct": 100.0 * d,
                     "level_offset_deg": d * a, "overshoot_pct": t["overshoot_pct"], "overshoot_about_final_pct": os_true})
    return rows


READING_TOLERANCES = {"rise_time_s": 0.15, "overshoot_pct": 1.5, "slew_rate_dps": 0.15}
"""What a reading must reach against the fuzzy rows: 15 % in rise time and slew rate, 1.5 points
of overshoot (issue 9); its score is the worst figure's residual over its tolerance."""


def tolerance_miss(metric: str, value: float, target: float) -> float:
    """A figure's residual against the thesis's, in units of :data:`READING_TOLERANCES`: points
    of overshoot, relative for rise time and slew rate (signed; NaN where the figure is)."""
    tolerance = READING_TOLERANCES[metric]
    if metric == "overshoot_pct":
        return (value - target) / tolerance
    return (value / target - 1.0) / tolerance


def reading_scores(bench: BenchParams = BENCH) -> list[dict]:
    """Every combination of :class:`~pitchlab.controllers.fuzzy_pid.FuzzyReading` flown as
    untuned fuzzy-PI and fuzzy-PID on both bench cases, against Table 4.5's fuzzy rows.

    Returns one dict a reading, best first: the reading's label, ``score`` (the root mean square
    of residual / tolerance over the 12 figures of rise, overshoot and slew: the order), ``worst``
    (the largest |residual| / tolerance: 1 or less meets every tolerance), and each figure.
    """
    from itertools import product

    rows = []
    for combo in product(OUTPUT_READINGS, ORIENTATIONS, INPUT_SCALINGS, ERROR_RATES):
        reading = FuzzyReading(*combo)
        row = {"reading": reading.label(), "score": 0.0, "worst": 0.0}
        squares = []
        for controller in ("fuzzy-pi", "fuzzy-pid"):
            spec = bench_spec(controller, bench, reading)
            for case in CASES:
                m = bench_figures(bench, controller, case, spec).matlab
                target = TABLE_4_5[(controller, case)]
                for metric in READING_TOLERANCES:
                    value = m[metric]
                    row[f"{controller} {case} {metric}"] = value
                    miss = abs(tolerance_miss(metric, value, target[metric]))
                    miss = miss if math.isfinite(miss) else math.inf
                    row["worst"] = max(row["worst"], miss)
                    squares.append(miss * miss)
        row["score"] = math.sqrt(sum(squares) / len(squares))
        rows.append(row)
    return sorted(rows, key=lambda r: r["score"])


def format_reading_scores(rows: list[dict]) -> str:
    """:func:`reading_scores` as a Markdown table: rise ms / overshoot % / slew deg/s per figure."""
    head = "| reading | score | worst | " + " | ".join(f"{c} {a}" for c in ("fuzzy-pi", "fuzzy-pid") for a in CASES) + " |"
    lines = [head, "|---|---|---|" + "---|" * 4]
    for r in rows:
        cells = []
        for c in ("fuzzy-pi", "fuzzy-pid"):
            for a in CASES:
                cells.append(f"{r[f'{c} {a} rise_time_s'] * 1e3:.0f} / {r[f'{c} {a} overshoot_pct']:.2f} / "
                             f"{r[f'{c} {a} slew_rate_dps']:.1f}")
        lines.append(f"| {r['reading']} | {r['score']:.2f} | {r['worst']:.2f} | " + " | ".join(cells) + " |")
    thesis = []
    for c in ("fuzzy-pi", "fuzzy-pid"):
        for a in CASES:
            t = TABLE_4_5[(c, a)]
            thesis.append(f"{t['rise_time_s'] * 1e3:.0f} / {t['overshoot_pct']:.2f} / {t['slew_rate_dps']:.1f}")
    lines.append("| **Table 4.5** | | | " + " | ".join(thesis) + " |")
    return "\n".join(lines)


def fit_scaling(reading=None, bench: BenchParams = BENCH) -> tuple[float, float, float]:
    """The ``fitted`` scaling: the error range (as a fraction of the drive scaling's) and the
    rate's time scale (s) that bring untuned fuzzy-PI and fuzzy-PID nearest to Table 4.5's fuzzy
    rows (sum of squared residuals over tolerance, :data:`READING_TOLERANCES`), for ``reading``
    (default: normalised, rows_e, filtered). Nelder-Mead in log space from four starts (MATLAB's
    overshoot is quantised, so the cost has plateaus): (fraction, time, cost)."""
    from scipy.optimize import minimize

    reading = reading or FuzzyReading("normalised", "rows_e", "drive", "filtered")
    specs = {c: bench_spec(c, bench, reading) for c in ("fuzzy-pi", "fuzzy-pid")}
    drive = specs["fuzzy-pi"].error_range_v

    def cost(x):
        e_range = drive * math.exp(x[0])
        total = 0.0
        for c, spec in specs.items():
            trial = replace(spec, error_range_v=e_range, error_rate_range_v_per_s=e_range / math.exp(x[1]))
            for case in CASES:
                m = bench_figures(bench, c, case, trial).matlab
                target = TABLE_4_5[(c, case)]
                for metric in READING_TOLERANCES:
                    r = tolerance_miss(metric, m[metric], target[metric])
                    total += r * r if math.isfinite(r) else 100.0
        return total

    best = None
    for fraction, time_s in ((1.0, RISE_TIME_TABLE_4_5_S), (0.5, 0.4), (0.25, 1.0), (2.0, 0.2)):
        fit = minimize(cost, [math.log(fraction), math.log(time_s)], method="Nelder-Mead",
                       options={"maxfev": 80, "xatol": 1e-3, "fatol": 1e-3})
        if best is None or fit.fun < best.fun:
            best = fit
    return float(math.exp(best.x[0])), float(math.exp(best.x[1])), float(best.fun)


KD_SCAN_FACTORS = (1.0, 3.0, 10.0, 30.0)
"""Multiples of Table 4.1's Kd (1.7e-3 s) tried as the fuzzy-PID's derivative base."""
KD_SCAN_FILTERS_S = (0.01, 0.05, 0.2)
"""Derivative filter time constants tried, s (pitchlab's own choice is 0.01 s)."""
KD_SCAN_FRICTION = (1.0, 0.5, 0.0)
"""Multiples of the fitted dry friction tried with them."""


def _row_worst(figures: dict, cases) -> float:
    """The largest fuzzy-PID miss (rise, overshoot, slew) over ``cases`` of ``{case: BenchFigures}``,
    in the issue's tolerances (inf where a figure is NaN)."""
    worst = 0.0
    for case in cases:
        m = figures[case].matlab
        for metric in READING_TOLERANCES:
            miss = abs(tolerance_miss(metric, m[metric], TABLE_4_5[("fuzzy-pid", case)][metric]))
            worst = max(worst, miss if math.isfinite(miss) else math.inf)
    return worst


def fuzzy_pid_row_miss(bench: BenchParams, spec, cases=tuple(CASES)) -> tuple[float, dict]:
    """``spec`` flown as the fuzzy-PID on ``cases``: the largest miss of its figures (rise,
    overshoot, slew) over the issue's tolerances, and ``{case: BenchFigures}``."""
    figures = {case: bench_figures(bench, "fuzzy-pid", case, spec) for case in cases}
    return _row_worst(figures, cases), figures


def _thesis_fuzzy_pid_cells() -> str:
    """Table 4.5's fuzzy-PID row as the scans' cells, rise ms / overshoot % / slew deg/s, one a case."""
    return " | ".join(f"{1000 * x['rise_time_s']:.0f} / {x['overshoot_pct']:.2f} / {x['slew_rate_dps']:.1f}"
                      for x in (TABLE_4_5[("fuzzy-pid", c)] for c in CASES))


def derivative_path_scan(bench: BenchParams = BENCH, factors=KD_SCAN_FACTORS, filters_s=KD_SCAN_FILTERS_S,
                         friction=KD_SCAN_FRICTION) -> list[dict]:
    """Untuned fuzzy-PID (default reading) with its derivative path strengthened and filtered
    otherwise, on the bench with its friction scaled: MATLAB's figures at both amplitudes.

    The question it answers (docs/bench_calibration.md): can any derivative base, filter or
    friction inside the block diagram give Table 4.5's fuzzy-PID overshoot (2.76 / 4.74 %) at
    its rise time? Returns one row per (factor, filter, friction) with ``{case}_{metric}`` keys
    and ``worst``, the largest miss over the issue's tolerances (1 or less meets all six)."""
    base = bench_spec("fuzzy-pid", bench)
    rows = []
    for fr in friction:
        plant = replace(bench, coulomb_friction_n_m=bench.coulomb_friction_n_m * fr)
        for factor in factors:
            for tf in filters_s:
                spec = replace(base, base=replace(base.base, kd=base.base.kd * factor, derivative_filter_s=tf))
                row = {"kd_factor": factor, "derivative_filter_s": tf, "friction_factor": fr}
                worst, figures = fuzzy_pid_row_miss(plant, spec)
                for case, f in figures.items():
                    for metric in READING_TOLERANCES:
                        row[f"{case}_{metric}"] = f.matlab[metric]
                row["worst"] = worst
                rows.append(row)
    return rows


def format_derivative_scan(rows: list[dict]) -> str:
    """:func:`derivative_path_scan` as a Markdown table (rise ms / overshoot % / slew deg/s)."""
    lines = ["| Kd / Table 4.1's | filter, s | friction / fitted | worst | 12.5 deg | 33 deg |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{1000 * r[f'{c}_rise_time_s']:.0f} / {r[f'{c}_overshoot_pct']:.2f} / {r[f'{c}_slew_rate_dps']:.1f}"
                 for c in CASES]
        lines.append(f"| {r['kd_factor']:g} | {r['derivative_filter_s']:g} | {r['friction_factor']:g} | "
                     f"{r['worst']:.2f} | {cells[0]} | {cells[1]} |")
    lines.append("| **Table 4.5** | | | | " + _thesis_fuzzy_pid_cells() + " |")
    return "\n".join(lines)


FUZZY_PID_SEARCH_BOUNDS = {
    "kp_factor": (0.25, 4.0), "ki_factor": (0.25, 4.0), "kd_factor": (0.3, 300.0),
    "derivative_filter_s": (0.001, 0.5), "error_range_factor": (0.2, 5.0), "rate_time_s": (0.03, 5.0)}
"""What :func:`fuzzy_pid_search` may change, each searched on a log scale: factors on the default
reading's scheduled Kp, Ki and Kd (the same as output ranges other than [0, 1] for each gain),
the derivative filter (s), a factor on the error universe's edge, and the time (s) over which
that error makes the rate's edge."""


def _searched_spec(base, x: dict):
    gains = replace(base.base, kp=base.base.kp * x["kp_factor"], ki=base.base.ki * x["ki_factor"],
                    kd=base.base.kd * x["kd_factor"], derivative_filter_s=x["derivative_filter_s"])
    e_range = base.error_range_v * x["error_range_factor"]
    return replace(base, base=gains, error_range_v=e_range, error_rate_range_v_per_s=e_range / x["rate_time_s"])


def fuzzy_pid_search(bench: BenchParams = BENCH, seed: int = 1, popsize: int = 10, maxiter: int = 30,
                     orientation: str = "rows_e", cases=tuple(CASES)) -> dict:
    """Every open parameter of the fuzzy-PID's law at once, searched for Table 4.5's fuzzy-PID row.

    Differential evolution (scipy, ``seed``) over :data:`FUZZY_PID_SEARCH_BOUNDS` in log space,
    on the bench ``bench`` with the default reading turned to ``orientation``. It minimises the
    largest miss over the figures of ``cases`` (:func:`fuzzy_pid_row_miss`; 1 or less meets them),
    plus 0.3 times python-control's overshoot's distance from the middle of the thesis's histogram
    cell (in tolerances; :func:`overshoot_cell_target`) and a hundredth of the sum of the squared
    misses: MATLAB's overshoot is quantised and flat at its 0.505 % floor, and the smooth term
    shows the search the way off it. Returns ``{"x": {name: value}, "worst": float (over
    ``cases``), "figures": {case: MATLAB metrics, both cases}, "evaluations": int}``."""
    from scipy.optimize import differential_evolution

    reading = replace(reading_named("normalised"), orientation=orientation)
    base = bench_spec("fuzzy-pid", bench, reading)
    names = tuple(FUZZY_PID_SEARCH_BOUNDS)
    bounds = [tuple(math.log(v) for v in FUZZY_PID_SEARCH_BOUNDS[n]) for n in names]

    def decode(z) -> dict:
        return {n: float(math.exp(v)) for n, v in zip(names, z)}

    def cost(z) -> float:
        worst, figures = fuzzy_pid_row_miss(bench, _searched_spec(base, decode(z)), cases)
        total = 0.0
        for case in cases:
            f, target = figures[case], TABLE_4_5[("fuzzy-pid", case)]
            for metric in READING_TOLERANCES:
                miss = tolerance_miss(metric, f.matlab[metric], target[metric])
                total += 0.01 * miss * miss if math.isfinite(miss) else 1e4
            smooth = (f.overshoot_python_control_pct - overshoot_cell_target(target["overshoot_pct"])) / \
                READING_TOLERANCES["overshoot_pct"]
            total += 0.3 * abs(smooth) if math.isfinite(smooth) else 1e4
        return worst + total if math.isfinite(worst) else 1e4

    found = differential_evolution(cost, bounds, seed=seed, popsize=popsize, maxiter=maxiter, tol=1e-9,
                                   polish=False)
    x = decode(found.x)
    _, figures = fuzzy_pid_row_miss(bench, _searched_spec(base, x))
    return {"x": x, "worst": _row_worst(figures, cases), "figures": {c: f.matlab for c, f in figures.items()},
            "evaluations": int(found.nfev)}


def format_fuzzy_pid_search(results: list[tuple[str, dict]]) -> str:
    """``(label, fuzzy_pid_search result)`` pairs as a Markdown table (cells rise ms / overshoot % / slew
    deg/s; ``worst`` over the cases the search aimed at)."""
    names = tuple(FUZZY_PID_SEARCH_BOUNDS)
    lines = ["| search | " + " | ".join(names) + " | worst | 12.5 deg | 33 deg |",
             "|---|" + "---|" * (len(names) + 3)]
    for label, r in results:
        cells = [f"{1000 * m['rise_time_s']:.0f} / {m['overshoot_pct']:.2f} / {m['slew_rate_dps']:.1f}"
                 for m in (r["figures"][c] for c in CASES)]
        lines.append(f"| {label} | " + " | ".join(f"{r['x'][n]:.4g}" for n in names)
                     + f" | {r['worst']:.2f} | {cells[0]} | {cells[1]} |")
    lines.append("| **Table 4.5** |" + " |" * len(names) + " | " + _thesis_fuzzy_pid_cells() + " |")
    return "\n".join(lines)


RMSE_SEEDS = (1, 2, 3, 4, 5)


def rmse_rows(readings=("normalised", "normalised-drive", "factor", "zti"), seeds=RMSE_SEEDS,
              bench: BenchParams = BENCH) -> list[dict]:
    """``rmse_noise_pct`` (RMSE of theta - command in the noise phase, % of the step) of the four
    controllers on both bench cases, the mean over ``seeds``, each seed the same noise at both
    amplitudes (``compare --noise shared``), for PI/PID and the fuzzy controllers under each
    reading; against Table 4.5's RMSE read as a percentage of the step."""
    rows = []
    for controller in ("pi", "pid", "fuzzy-pi", "fuzzy-pid"):
        for reading in (readings if controller_kind(controller).reads_rule_tables else (None,)):
            for case in CASES:
                scenario = load_scenario(CASES[case])
                spec = bench_spec(controller, bench, reading)
                values = []
                for seed in seeds:
                    result = simulate(scenario, RunSettings(plant=BenchKind.name, controller=controller, seed=seed), spec,
                                      bench=bench)
                    values.append(run_metrics(result.history)["rmse_noise_pct"])
                thesis = TABLE_4_5[(controller, case)]["rmse"]
                mean = float(np.mean(values))
                rows.append({"controller": controller, "reading": reading or "-", "case": case, "rmse_noise_pct": mean,
                             "thesis": thesis, "ratio": mean / thesis})
    return rows


def main(argv=None) -> None:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m pitchlab.tuning.calibration",
                                     description="fit the bench to Table 4.5 (PI, PID), or score the fuzzy readings")
    parser.add_argument("--readings", action="store_true",
                        help="score every fuzzy reading on the shipped bench instead of fitting")
    parser.add_argument("--table", action="store_true",
                        help="print the shipped bench against Table 4.5 (no fit) and the level-offset analysis")
    parser.add_argument("--rmse", action="store_true",
                        help="noise-phase RMSE (% of the step) of the four rows under each fuzzy reading")
    parser.add_argument("--derivative-scan", action="store_true",
                        help="fuzzy-PID with stronger or slower derivative paths and less friction, against its row")
    parser.add_argument("--fuzzy-pid-search", action="store_true",
                        help="search every open parameter of the fuzzy-PID at once, on the shipped bench and on the "
                             "least-friction bench the PI and PID rows allow (under 13 minutes)")
    parser.add_argument("--fit-scaling", action="store_true",
                        help="fit the fuzzy 'fitted' input scaling to Table 4.5's fuzzy rows")
    args = parser.parse_args(argv)
    if args.table:
        rows = comparison_rows()
        print(format_rows(rows))
        print()
        print("| case | metric | Spearman rho |\n|---|---|---|")
        for r in spearman_rows(rows):
            print(f"| {r['case']} | {r['metric']} | {r['rho']:.3f} |")
        print()
        print("| controller | case | upper level above final, % | deg | overshoot as reported, % | about the final value, % |")
        print("|---|---|---|---|---|---|")
        for r in level_offset_analysis():
            print(f"| {r['controller']} | {r['case']} | {r['level_offset_pct']:+.2f} | {r['level_offset_deg']:+.3f} | "
                  f"{r['overshoot_pct']:.3f} | {r['overshoot_about_final_pct']:.2f} |")
        return
    if args.rmse:
        print("| controller | reading | case | rmse_noise_pct (5 seeds, shared) | Table 4.5 RMSE | ratio |")
        print("|---|---|---|---|---|---|")
        rows = rmse_rows()
        for r in rows:
            print(f"| {r['controller']} | {r['reading']} | {r['case']} | {r['rmse_noise_pct']:.4f} | "
                  f"{r['thesis']:.4f} | {r['ratio']:.3f} |")
        print("\n| reading | typical miss of the four fuzzy figures (geometric mean of the ratio's distance from 1) |")
        print("|---|---|")
        for reading in dict.fromkeys(r["reading"] for r in rows if r["reading"] != "-"):
            logs = [abs(math.log(r["ratio"])) for r in rows if r["reading"] == reading]
            print(f"| {reading} | x {math.exp(sum(logs) / len(logs)):.3f} |")
        return
    if args.derivative_scan:
        print(format_derivative_scan(derivative_path_scan()))
        return
    if args.fuzzy_pid_search:
        least = least_friction_bench()
        print(f"least-friction bench: load_stiffness_n_m_per_rad = {least.load_stiffness_n_m_per_rad:.6g}, "
              f"magnetic_amplifier_gain = {least.magnetic_amplifier_gain:.6g}, "
              f"coulomb_friction_n_m = {least.coulomb_friction_n_m:.6g}")
        print(format_rows(comparison_rows(least)))
        print()
        results = [(f"{label}, {orientation}", fuzzy_pid_search(bench, orientation=orientation))
                   for label, bench in (("shipped bench", BENCH), ("least friction", least))
                   for orientation in ("rows_e", "rows_de")]
        results += [(f"least friction, rows_e, {case} only", fuzzy_pid_search(least, cases=(case,)))
                    for case in CASES]
        print(format_fuzzy_pid_search(results))
        return
    if args.fit_scaling:
        fraction, time_s, cost = fit_scaling()
        print(f"FITTED_ERROR_FRACTION = {fraction:.4g}\nFITTED_RATE_TIME_S = {time_s:.4g}   (cost {cost:.4g})")
        return
    if args.readings:
        print(format_reading_scores(reading_scores()))
        return
    best = fit_bench()
    print(f"load_stiffness_n_m_per_rad = {best.load_stiffness_n_m_per_rad:.6g}")
    print(f"magnetic_amplifier_gain    = {best.magnetic_amplifier_gain:.6g}")
    print(f"coulomb_friction_n_m       = {best.coulomb_friction_n_m:.6g}")
    print(format_rows(comparison_rows(best)))


if __name__ == "__main__":
    main()
