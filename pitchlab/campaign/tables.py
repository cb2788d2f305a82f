"""A campaign's tables: the tidy metrics of every run, and the statistics over seeds.

``metrics_table`` has one row per run (plant, case, controller, condition, seed index) and
metric set (``metric_set``: :data:`pitchlab.flight.metrics.METRIC_SETS`, in its order, each run's rows
together). Its order is the plan's, never the completion order, and it holds nothing that
depends on the worker or the wall clock, so the same campaign gives the same bytes on any
executor. A set's own whole-run metrics (MATLAB's ``scope_*``, ``state_*``) are empty in the
other sets' rows.

``summary_table`` has one row per plant, case, condition, metric set, controller and metric:
the number of finished runs, the mean, and its 95 % interval, mean +- t(0.975, n-1) s / sqrt(n) (Student
t over the seeds). The ranking is made within each of the thesis's groups, the five base
controllers (Table 4.5) and the six optimised variants (Tables 5.1/5.2), in each metric's
direction (its catalogue entry's ``better``): lower is better for every metric summarised (for
slew rate, as the thesis reads it, gentler is better). Two controllers are told apart only when
their paired difference over the seeds they share (every controller of a seed meets the same
noise: :mod:`.plan`) is significant by a two-sided paired t-test at 5 % and larger than the
metric's resolution (its catalogue entry's ``resolution``); a controller not told apart from
the one leading its group shares that group's rank, written ``2=``. Runs where a metric
has no value (a step that never settles within its window, or a run that did not end ``ok``)
rank after those where it has one: a controller that diverges on some seeds ranks below one that
never does. Only runs that ended ``ok`` enter the means and intervals; ``n_ok`` counts them.

Which metrics are columns (:data:`METRIC_COLUMNS`) and which are summarised, in what order, is
the metric catalogue's (:mod:`pitchlab.flight.metric_catalogue`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab.controllers import thesis_groups
from pitchlab.flight.metric_catalogue import THESIS, keys, summary_keys, metric as metric_entry
from pitchlab.flight.metrics import METRIC_SETS, table_keys

SUMMARY_METRICS = keys(view=THESIS)
"""The thesis's five metrics (Tables 4.5, 5.1, 5.2), in its order (the catalogue's ``thesis`` view)."""
EXTRA_METRICS = tuple(k for k in summary_keys() if k not in SUMMARY_METRICS)
"""Also summarised (the catalogue's other ``summary`` entries): the hold at the end, and the
error once the noise is on (deg, and % of the step)."""
METRIC_COLUMNS = table_keys()
"""metrics.csv's metric columns: every key of a registered set, in the catalogue's order."""
KEY_COLUMNS = ("plant", "case", "scenario", "design_scenario", "controller", "condition", "seed_index", "run_seed")
SET_COLUMN = "metric_set"
"""metrics.csv's column after :data:`KEY_COLUMNS`, summary.csv's after ``condition``."""
GROUPS = thesis_groups()
"""Ranking groups: the thesis's Table 4.5 and Tables 5.1/5.2 (the kinds' own groups)."""
ALPHA = 0.05


def group_of(controller: str) -> str:
    for name, members in GROUPS.items():
        if controller in members:
            return name
    return "other"


def metrics_table(tasks, records: dict[str, dict]) -> pd.DataFrame:
    """One row per planned run and metric set, in plan order then set order; unfinished runs
    are left out. A run without metrics (an error) has a row of NaN in every set."""
    rows = []
    for t in tasks:
        rec = records.get(t.run_id)
        if rec is None:
            continue
        sets = rec.get("metric_sets") or {}
        for name in METRIC_SETS:
            m = sets.get(name) or {}
            row = {"plant": t.plant, "case": t.case, "scenario": t.scenario.name,
                   "design_scenario": _stem(t.scenario), "controller": t.controller, "condition": t.condition,
                   "seed_index": t.seed_index, "run_seed": t.settings.seed, SET_COLUMN: name,
                   "status": rec.get("status", "error"), "message": " ".join(str(rec.get("message") or "").split())}
            for col in METRIC_COLUMNS:
                value = m.get(col)
                row[col] = math.nan if value is None else float(value)
            rows.append(row)
    columns = list(KEY_COLUMNS) + [SET_COLUMN, "status", "message"] + list(METRIC_COLUMNS)
    return pd.DataFrame(rows, columns=columns)


def runs_of(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per run of :func:`metrics_table`'s (its first set's): for counting runs and
    reading their status and histories."""
    if SET_COLUMN not in metrics.columns or metrics.empty:
        return metrics
    return metrics.drop_duplicates(subset=list(KEY_COLUMNS), keep="first")


def _stem(sc) -> str:
    return Path(sc.design_scenario).stem


def mean_interval(values: np.ndarray) -> tuple[int, float, float, float]:
    """(n, mean, low, high) of the finite values: the mean's 95 % Student-t interval."""
    v = values[np.isfinite(values)]
    n = int(v.size)
    if n == 0:
        return 0, math.nan, math.nan, math.nan
    mean = float(np.mean(v))
    if n == 1:
        return 1, mean, math.nan, math.nan
    # imported here: a measured start-up cost, scipy.stats is 0.39 s of pitchlab.cli's import
    from scipy import stats

    half = float(stats.t.ppf(0.975, n - 1) * np.std(v, ddof=1) / math.sqrt(n))
    return n, mean, mean - half, mean + half


def _rank_key(values: np.ndarray) -> tuple[float, float]:
    """Sort key of a controller's per-seed values: the share of runs without a value (a step
    that never settled, say) first, then the mean of the others."""
    if values.size == 0:
        return (1.0, math.inf)
    finite = values[np.isfinite(values)]
    missing = 1.0 - finite.size / values.size
    return (missing, float(np.mean(finite)) if finite.size else math.inf)


def paired_different(a: pd.Series, b: pd.Series, resolution: float = 0.0) -> bool:
    """Whether ``a`` and ``b`` (indexed by seed) differ beyond the noise, paired over shared seeds.

    Different shares of missing values (NaN: not settled, say) always differ; otherwise the
    paired t-test runs on the seeds where both have a value, and a mean difference below
    ``resolution`` is a tie.
    """
    if _rank_key(a.to_numpy(dtype=float))[0] != _rank_key(b.to_numpy(dtype=float))[0]:
        return True
    both = pd.concat([a, b], axis=1, join="inner").dropna()
    if len(both) == 0:
        return False
    d = (both.iloc[:, 0] - both.iloc[:, 1]).to_numpy()
    if abs(float(np.mean(d))) < resolution:
        return False
    if len(d) < 2:  # one seed: no spread to judge by, the resolution alone decides
        return True
    scale = max(1.0, float(np.max(np.abs(both.to_numpy()))))
    spread = float(np.std(d, ddof=1))
    if spread <= 1e-12 * scale:
        return abs(float(np.mean(d))) > 1e-9 * scale
    # imported here: a measured start-up cost, scipy.stats is 0.39 s of pitchlab.cli's import
    from scipy import stats

    t = float(np.mean(d)) / (spread / math.sqrt(len(d)))
    return bool(2.0 * stats.t.sf(abs(t), len(d) - 1) < ALPHA)


def rank_within_noise(by_controller: dict[str, pd.Series], resolution: float = 0.0) -> dict[str, tuple[int, bool, int]]:
    """(rank, shared, position) of each controller from its per-seed values (lower is better).

    ``position`` is the place in the order of :func:`_rank_key`; ``rank`` is the position of
    the first controller of its tie group (a controller joins the group of the one leading it
    when :func:`paired_different` cannot tell them apart), ``shared`` whether the group has
    more than one member.
    """
    keys = {c: _rank_key(s.to_numpy(dtype=float)) for c, s in by_controller.items()}
    order = sorted(by_controller, key=lambda c: (keys[c], c))
    groups: list[list[str]] = []
    for c in order:
        if not groups:
            groups.append([c])
            continue
        leader = groups[-1][0]
        if keys[c][1] == math.inf:  # no value at all: tied with the others that have none
            tied = keys[leader][1] == math.inf
        else:
            tied = keys[leader][1] != math.inf and \
                not paired_different(by_controller[leader], by_controller[c], resolution)
        if tied:
            groups[-1].append(c)
        else:
            groups.append([c])
    ranks: dict[str, tuple[int, bool, int]] = {}
    position = 1
    for g in groups:
        for i, c in enumerate(g):
            ranks[c] = (position, len(g) > 1, position + i)
        position += len(g)
    return ranks


def summary_table(metrics: pd.DataFrame, metric_names=SUMMARY_METRICS + EXTRA_METRICS) -> pd.DataFrame:
    """Statistics over seeds of each controller's metrics, and their ranking (module docstring),
    per plant, case, condition and metric set (a table without ``metric_set``: one unnamed set).
    Each metric is ranked in its catalogue direction (``merit``) to its catalogue resolution."""
    columns = ["plant", "case", "condition", SET_COLUMN, "group", "controller", "metric", "n_runs", "n_ok",
               "n_values", "mean", "ci95_low", "ci95_high", "position", "rank", "rank_shared"]
    rows = []
    if metrics.empty:
        return pd.DataFrame(columns=columns)
    if SET_COLUMN not in metrics.columns:
        metrics = metrics.assign(**{SET_COLUMN: ""})
    ok = metrics["status"] == "ok"
    for (plant, case, condition), by_case in metrics.groupby(["plant", "case", "condition"], sort=False):
        for metric_set, part in by_case.groupby(SET_COLUMN, sort=False):
            part_ok = part[ok.loc[part.index]]
            part_all = part.copy()  # for ranking: a run that did not end ok is a missing value
            part_all.loc[~ok.loc[part.index], list(metric_names)] = math.nan
            for group in list(GROUPS) + ["other"]:
                controllers = [c for c in part["controller"].unique() if group_of(c) == group]
                if not controllers:
                    continue
                runs_ok = {c: part_ok[part_ok["controller"] == c].set_index("seed_index") for c in controllers}
                runs_all = {c: part_all[part_all["controller"] == c].set_index("seed_index") for c in controllers}
                n_runs = {c: int((part["controller"] == c).sum()) for c in controllers}
                for metric in metric_names:
                    series = {c: runs_ok[c][metric] for c in controllers}
                    entry = metric_entry(metric)
                    every = {c: entry.merit(runs_all[c][metric]) for c in controllers}
                    ranks = rank_within_noise(every, entry.resolution)
                    for c in controllers:
                        n, mean, low, high = mean_interval(series[c].to_numpy(dtype=float))
                        rank, shared, position = ranks[c]
                        rows.append({"plant": plant, "case": case, "condition": condition, SET_COLUMN: metric_set,
                                     "group": group, "controller": c, "metric": metric,
                                     "n_runs": n_runs[c], "n_ok": int(series[c].size),
                                     "n_values": n, "mean": mean, "ci95_low": low, "ci95_high": high,
                                     "position": position, "rank": rank, "rank_shared": shared})
    return pd.DataFrame(rows, columns=columns)


def rank_label(rank: int, shared: bool) -> str:
    return f"{rank}{'=' if shared else ''}"


def to_csv_text(frame: pd.DataFrame) -> str:
    """The canonical text of a table (the bytes compared across executors)."""
    return frame.to_csv(index=False, lineterminator="\n")
