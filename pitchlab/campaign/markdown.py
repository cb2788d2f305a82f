"""A campaign's tables as Markdown (``results.md`` beside ``report.html``), for docs and reviews.

The same statistics as the HTML report (:mod:`.tables`, :mod:`.claims`), in plain text a
``docs/`` page can include unchanged: for each plant and case of the faulted condition, the
thesis's five metrics and the noise-phase RMSE in percent of the step, mean over seeds with the
half-width of the 95 % interval, in one metric set; then the verdicts on the thesis's claims.
"""

from __future__ import annotations

import math

import pandas as pd

from pitchlab.campaign.tables import GROUPS, SET_COLUMN, group_of, rank_label
from pitchlab.flight.metric_catalogue import RESULTS, Metric, keys, metric

COLUMNS = keys(view=RESULTS)
"""The metric of each table column (the catalogue's ``results`` view); its heading (short label,
display unit), scale and fixed precision (``display_fmt``) are its catalogue entry's."""


def _cell(row, entry: Metric) -> str:
    if row is None or row.n_values == 0 or not math.isfinite(row.mean):
        return "n/a" if row is None or row.n_ok else "no ok run"
    text = entry.display(row.mean)
    if math.isfinite(row.ci95_high):
        text += f" +- {entry.display(row.ci95_high - row.mean)}"
    if row.n_values < row.n_ok:
        text += f" ({row.n_values}/{row.n_ok})"
    return f"{text} [{rank_label(row.rank, row.rank_shared)}]"


def case_table(summary: pd.DataFrame, plant: str, case: str, metric_set: str, condition: str = "faulted") -> str:
    """One plant and case: a row per controller (base controllers, then the variants)."""
    part = summary[(summary["plant"] == plant) & (summary["case"] == case) & (summary["condition"] == condition)
                   & (summary[SET_COLUMN] == metric_set)]
    lines = ["| controller | ok runs | " + " | ".join(metric(m).short_heading for m in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    order = [c for g in list(GROUPS) + ["other"] for c in dict.fromkeys(part["controller"]) if group_of(c) == g]
    for controller in order:
        rows = {r.metric: r for r in part[part["controller"] == controller].itertuples()}
        any_row = next(iter(rows.values()))
        cells = [_cell(rows.get(m), metric(m)) for m in COLUMNS]
        lines.append(f"| {controller} | {any_row.n_ok}/{any_row.n_runs} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def claims_table(claims: pd.DataFrame, plant: str, case: str) -> str:
    part = claims[(claims["plant"] == plant) & (claims["case"] == case)]
    lines = ["| claim | verdict | figures |", "|---|---|---|"]
    for r in part.itertuples():
        figures = "" if not isinstance(r.figures, str) else r.figures
        lines.append(f"| {r.claim} | {r.verdict} | {figures} |")
    return "\n".join(lines)


def results_markdown(summary: pd.DataFrame, claims: pd.DataFrame, metric_set: str, command: str = "",
                     across: str = "") -> str:
    """The whole page: per plant and case, the controllers' table and the claims' verdicts, then
    the comparison across aircraft (``across``, :func:`.across.across_markdown`), if any."""
    out = [f"Metric set: `{metric_set}`. Mean +- half-width of the 95 % interval over seeds (faulted runs that "
           "ended ok), and the rank within the thesis's group in brackets (`=`: shared within the noise)."]
    if command:
        out.append(f"Made by `{command}`.")
    if summary.empty:
        return "\n\n".join(out + ["No finished runs."]) + "\n"
    for (plant, case), _ in summary.groupby(["plant", "case"], sort=False):
        out.append(f"### {case} ({plant})")
        out.append(case_table(summary, plant, case, metric_set))
        if not claims.empty and ((claims["plant"] == plant) & (claims["case"] == case)).any():
            out.append(claims_table(claims, plant, case))
    if across:
        out.append(across.strip())
    return "\n\n".join(out) + "\n"
