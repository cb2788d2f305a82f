"""A campaign's report: one self-contained HTML file that leads with the answers.

The HTML embeds its figures (:mod:`.figures`) as base64 PNG and its style inline, so it opens
from disk in any browser, with no server and nothing beside it, and fits a 1400 px window
(wide tables scroll in their own box). It opens with one picture per plant and case, the rank
map (:mod:`.rank_map`: controllers by metrics, colour for rank, text for value, the winners
framed), then the answers: for each plant and case the
best controller per metric of each thesis group, and the best overall (lowest mean rank over
the five metrics), one sentence each (:func:`answer_sentences`). Then the thesis's claims
(:mod:`.claims`) with a verdict per plant and case, the comparison across aircraft, one figure
per sweep (each metric against the swept parameter), and for each case the plants side by side
(the thesis's bench world and full dynamics), each with the Table 4.5 layout (the five base
controllers) and the Tables 5.1/5.2 layout (the six variants): mean over the seeds, its 95 %
interval only when it has width, and the rank (``=`` where it is shared within the noise,
:mod:`.tables`), rank 1 highlighted; what the faults cost in the phase where each acts
(:func:`phase_costs`); and the overlay of every controller, every seed, with and without faults.

The headline tables and the claims use one metric set (``--metric-set``, default MATLAB's,
:data:`.claims.CLAIMS_METRIC_SET`), named in a caption; the same layouts follow in every other
set (python-control's), so both are on the page.
"""

from __future__ import annotations

import base64
import html
import math
import re

import numpy as np
import pandas as pd

from pitchlab.core import jsbsim_properties as props
from pitchlab.flight.metric_catalogue import lower_is_better, metric
from pitchlab.flight.metrics import METRIC_SETS, metric_set_named
from pitchlab.outputs.history import read_history
from pitchlab.campaign import figures, rank_map
from pitchlab.campaign.claims import CLAIMS_METRIC_SET, FAILS, HOLDS, WITHIN_NOISE, check_claims
from pitchlab.campaign.plan import run_id, slug
from pitchlab.campaign.tables import (GROUPS, SET_COLUMN, SUMMARY_METRICS, mean_interval, metrics_table, rank_label,
                                      runs_of, summary_table)

VALUE_FORMAT = ".4g"
"""The report's precision: every mean and interval to four significant figures, scaled to the
metric's display unit (its catalogue ``scale``)."""
GROUP_TITLES = {"base": "Table 4.5 layout: the five base controllers",
                "optimised": "Tables 5.1/5.2 layout: the six optimised variants",
                "other": "Other controllers"}
_VERDICT_CLASS = {HOLDS: "holds", WITHIN_NOISE: "noise", FAILS: "fails"}


def case_key(case: str) -> str:
    """The case without its plant: ``thesis_12p5deg_bench`` and ``..._aircraft`` pair up."""
    return re.sub(r"_(aircraft|bench)(?=$|\[)", "", case)


def fault_onsets(scenario) -> list[tuple[str, float]]:
    """(label, time) of the scenario's fault switch-ons."""
    out = []
    for prop, label in ((props.FAULT_TEMPERATURE_ON, "temperature on"), (props.FAULT_NOISE_ON, "noise on")):
        times = [t for t, v in scenario.event_times(prop) if v >= 0.5]
        if times:
            out.append((label, times[0]))
    return out


def value_text(mean: float, low: float, high: float, scale: float = 1.0, fmt: str = VALUE_FORMAT) -> str:
    """``mean`` and, only when it has width at this precision, its interval ``[low, high]``
    (no unit: the column's heading has it)."""
    if not math.isfinite(mean):
        return "-"

    def fmt_(x):
        text = format(x * scale, fmt)
        return text[1:] if re.fullmatch(r"-0\.?0*", text) else text  # no "-0.0000"

    text = fmt_(mean)
    if math.isfinite(low) and math.isfinite(high):
        lo, hi = fmt_(low), fmt_(high)
        if lo != hi:
            text += f" <small>[{lo}, {hi}]</small>"
    return text


def _cell(row) -> str:
    scale = metric(row["metric"]).scale
    if not math.isfinite(row["mean"]):
        return "<td>-</td>"
    text = value_text(row["mean"], row["ci95_low"], row["ci95_high"], scale)
    failed = int(row["n_runs"]) - int(row["n_ok"])
    note = f" <small class='fails'>{failed} not ok</small>" if failed else ""
    best = " class='best'" if int(row["rank"]) == 1 else ""
    return f"<td{best}>{text} <b>{rank_label(int(row['rank']), bool(row['rank_shared']))}</b>{note}</td>"


def set_caption(metric_set: str) -> str:
    """A caption naming the metric set of the tables under it."""
    ms = metric_set_named(metric_set)
    return f"<p class='caption'><small>Metric set <b>{html.escape(ms.name)}</b>: {html.escape(ms.description)}.</small></p>"


def summary_html(summary: pd.DataFrame, group: str, note: str = "") -> str:
    """One group's table in its thesis layout (``summary``: one plant, case, condition and metric
    set); ``note`` follows the title."""
    part = summary[(summary["group"] == group) & (summary["metric"].isin(SUMMARY_METRICS))]
    if part.empty:
        return ""
    controllers = list(dict.fromkeys(part["controller"]))
    rows = ["<tr><th>controller</th>" + "".join(f"<th>{metric(m).heading}</th>" for m in SUMMARY_METRICS) + "</tr>"]
    for c in controllers:
        cells = []
        for m in SUMMARY_METRICS:
            r = part[(part["controller"] == c) & (part["metric"] == m)]
            cells.append(_cell(r.iloc[0]) if len(r) else "<td>-</td>")
        rows.append(f"<tr><th>{html.escape(c)}</th>{''.join(cells)}</tr>")
    return f"<h4>{GROUP_TITLES[group]}{html.escape(note)}</h4><table>{''.join(rows)}</table>"


PHASES = (("temperature", "temperature-fault phase"), ("noise", "noise phase (with the temperature fault)"))
"""The fault phases of :func:`pitchlab.flight.metrics.run_metrics` (``rmse_PHASE_deg``) and what acts in each."""
HISTORY_COLUMNS = ("theta_deg", "theta_cmd_deg", "fault_temperature", "fault_noise")
"""The history columns the figures and the fault costs read (all a campaign reads back of a run)."""
COST_COLUMNS = ["plant", "case", "controller", "seed_index", "phase", "start_s", "end_s", "faulted_deg",
                "fault_free_deg"]


def phase_costs(runs: dict[tuple[str, str], dict[int, pd.DataFrame]], rows: pd.DataFrame) -> pd.DataFrame:
    """The error of each faulted run in each fault phase against its fault-free twin's (same
    controller and seed) over the same times: one row per controller, seed and phase.

    ``runs``: (controller, condition) -> histories by seed index, of one plant and case; ``rows``:
    that case's runs (:func:`.tables.runs_of`). ``faulted_deg`` is the run's own
    ``rmse_PHASE_deg``; ``fault_free_deg`` the RMSE of the fault-free run on the times where the
    faulted run was in that phase (after the step); ``start_s``/``end_s`` the phase's span."""
    out = []
    ok = rows[(rows["condition"] == "faulted") & (rows["status"] == "ok")]
    free_ok = rows[(rows["condition"] == "fault-free") & (rows["status"] == "ok")]
    free_seeds = set(zip(free_ok["controller"], free_ok["seed_index"]))
    for r in ok.itertuples():
        faulted = runs.get((r.controller, "faulted"), {}).get(r.seed_index)
        free = runs.get((r.controller, "fault-free"), {}).get(r.seed_index)
        if faulted is None or free is None or (r.controller, r.seed_index) not in free_seeds:
            continue
        after = faulted.index >= r.step_time_s if math.isfinite(r.step_time_s) else faulted.index >= faulted.index[0]
        masks = {"temperature": (faulted["fault_temperature"] == 1) & (faulted["fault_noise"] == 0),
                 "noise": faulted["fault_noise"] == 1}
        for phase, _ in PHASES:
            times = faulted.index[after & masks[phase].to_numpy()]
            if len(times) == 0:
                continue
            twin = free[free.index.isin(times)]
            err = (twin["theta_deg"] - twin["theta_cmd_deg"]).to_numpy(dtype=float)
            out.append({"plant": r.plant, "case": r.case, "controller": r.controller, "seed_index": r.seed_index,
                        "phase": phase, "start_s": float(times[0]), "end_s": float(times[-1]),
                        "faulted_deg": float(getattr(r, f"rmse_{phase}_deg")),
                        "fault_free_deg": float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan})
    return pd.DataFrame(out, columns=COST_COLUMNS)


def fault_cost_html(costs: pd.DataFrame | None, summary: pd.DataFrame, plant: str, case: str) -> str:
    """What the faults cost, in the phase where each acts (:func:`phase_costs`): the faulted
    runs' RMSE over the phase, the fault-free runs' over the same times, and their paired
    difference, mean [95 % interval] over the seeds; and the noise phase's RMSE in % of the step
    (``summary``: one metric set's rows; these are the same in every set)."""
    if costs is None or costs.empty:
        return ""
    mine = costs[(costs["plant"] == plant) & (costs["case"] == case)]
    if mine.empty:
        return ""
    phases = [(p, words) for p, words in PHASES if (mine["phase"] == p).any()]
    spans = []
    for p, words in phases:
        part = mine[mine["phase"] == p]
        spans.append(f"{words}: {part['start_s'].min():.3g} to {part['end_s'].max():.3g} s")
    head1 = "<tr><th rowspan='2'>controller</th>" + "".join(
        f"<th colspan='3'>{html.escape(words)}: RMSE, deg</th>" for _, words in phases) + \
        "<th rowspan='2'>noise phase RMSE faulted, % of the step</th></tr>"
    head2 = "<tr>" + "<th>faulted</th><th>fault-free</th><th>cost</th>" * len(phases) + "</tr>"
    rows = [head1, head2]
    for c in dict.fromkeys(mine["controller"]):
        cells = []
        for p, _ in phases:
            part = mine[(mine["controller"] == c) & (mine["phase"] == p)]
            for values in (part["faulted_deg"], part["fault_free_deg"], part["faulted_deg"] - part["fault_free_deg"]):
                n, mean, low, high = mean_interval(values.to_numpy(dtype=float))
                cells.append(f"<td>{value_text(mean, low, high, fmt='.4f')}</td>")
        r = summary[(summary["plant"] == plant) & (summary["case"] == case) & (summary["controller"] == c)
                    & (summary["condition"] == "faulted") & (summary["metric"] == "rmse_noise_pct")]
        pct = value_text(r["mean"].iloc[0], r["ci95_low"].iloc[0], r["ci95_high"].iloc[0],
                         metric("rmse_noise_pct").scale) if len(r) else "-"
        rows.append(f"<tr><th>{html.escape(c)}</th>{''.join(cells)}<td>{pct}</td></tr>")
    return (f"<h4>What the faults cost</h4><p class='caption'><small>Each fault phase of the faulted runs "
            f"({html.escape('; '.join(spans))}) against the fault-free runs of the same seeds over the same "
            "times; cost = faulted - fault-free, paired by seed.</small></p><table>" + "".join(rows) + "</table>")


def claims_frame(summary: pd.DataFrame, metric_set: str = CLAIMS_METRIC_SET) -> pd.DataFrame:
    """Every thesis claim's verdict on every plant and case (faulted runs), judged on
    ``metric_set``'s rows (named in the ``metric_set`` column)."""
    name = metric_set_named(metric_set).name
    rows = []
    faulted = summary[(summary["condition"] == "faulted") & (summary[SET_COLUMN] == name)]
    for (plant, case), part in faulted.groupby(["plant", "case"], sort=False):
        for v in check_claims(part):
            rows.append({"plant": plant, "case": case, SET_COLUMN: name, "claim": v.claim, "verdict": v.verdict,
                         "figures": v.figures})
    return pd.DataFrame(rows, columns=["plant", "case", SET_COLUMN, "claim", "verdict", "figures"])


def claims_html(claims: pd.DataFrame) -> str:
    if claims.empty:
        return ""
    columns = list(dict.fromkeys(zip(claims["plant"], claims["case"])))
    head = "<tr><th>thesis claim (section 6)</th>" + "".join(
        f"<th>{html.escape(case)}<br><small>{plant}</small></th>" for plant, case in columns) + "</tr>"
    rows = [head]
    for claim in dict.fromkeys(claims["claim"]):
        cells = []
        for plant, case in columns:
            r = claims[(claims["claim"] == claim) & (claims["plant"] == plant) & (claims["case"] == case)]
            if r.empty:
                cells.append("<td>-</td>")
                continue
            v = r.iloc[0]
            cls = _VERDICT_CLASS.get(v["verdict"], "")
            cells.append(f"<td class='{cls}' title='{html.escape(v['figures'], quote=True)}'>{html.escape(v['verdict'])}"
                         f"<br><small>{html.escape(v['figures'])}</small></td>")
        rows.append(f"<tr><th>{html.escape(claim)}</th>{''.join(cells)}</tr>")
    return "<table class='claims'>" + "".join(rows) + "</table>"


GROUP_SHORT = {"base": "the base controllers", "optimised": "the optimised variants", "other": "the other controllers"}


def _names(controllers) -> str:
    return " = ".join(f"<b>{html.escape(c)}</b>" for c in controllers)


def best_by_metric(part: pd.DataFrame, group: str) -> dict[str, list[str]]:
    """Metric -> the controllers of ``group`` ranked 1 on it (more than one: shared within the
    noise), leader first; ``part``: one plant, case, condition and metric set."""
    rows = part[(part["group"] == group) & (part["rank"] == 1) & np.isfinite(part["mean"].astype(float))]
    return {m: list(rows[rows["metric"] == m].sort_values("position")["controller"]) for m in SUMMARY_METRICS}


def overall_order(part: pd.DataFrame, group: str) -> list[tuple[str, float]]:
    """(controller, mean rank over the five metrics) of ``group``, best first (name breaks ties)."""
    rows = part[(part["group"] == group) & part["metric"].isin(SUMMARY_METRICS)]
    mean_rank = rows.groupby("controller")["rank"].mean()
    return sorted(((c, float(v)) for c, v in mean_rank.items()), key=lambda cv: (cv[1], cv[0]))


def answer_sentences(part: pd.DataFrame) -> list[str]:
    """Per thesis group of one plant and case (``part``: its faulted rows in one metric set):
    the best controller per metric in one sentence, and overall in one more (HTML)."""
    out = []
    for g in [g for g in list(GROUPS) + ["other"] if (part["group"] == g).any()]:
        best = best_by_metric(part, g)
        words = []
        for m in SUMMARY_METRICS:
            entry = metric(m)
            name, unit = entry.label, entry.shown_unit
            leaders = best[m]
            if not leaders:
                words.append(f"{name}: no value")
                continue
            r = part[(part["group"] == g) & (part["metric"] == m) & (part["controller"] == leaders[0])].iloc[0]
            value = format(r["mean"] * entry.scale, VALUE_FORMAT)
            shared = " (within the noise)" if len(leaders) > 1 else ""
            words.append(f"{name} {_names(leaders)}{shared}, {value} {html.escape(unit)}")
        out.append(f"Best of {GROUP_SHORT[g]} per metric: " + "; ".join(words) + ".")
        order = overall_order(part, g)
        if order:
            top = [c for c, v in order if v == order[0][1]]
            rest = [f"{html.escape(c)} {v:.2g}" for c, v in order if v != order[0][1]]
            names = " and ".join(f"<b>{html.escape(c)}</b>" for c in top)
            verb = "leads" if len(top) == 1 else "lead"
            then = f", then {', '.join(rest)}" if rest else ""
            out.append(f"Overall, {names} {verb} {GROUP_SHORT[g]} (mean rank {order[0][1]:.2g} over the five "
                       f"metrics){then}.")
    return out


def _better_words() -> str:
    """Which direction is better for the five metrics, from the catalogue (HTML)."""
    if lower_is_better(SUMMARY_METRICS):
        return "lower is better for every metric"
    return "; ".join(f"{html.escape(metric(m).label)}: {metric(m).better} is better" for m in SUMMARY_METRICS)


def rank_maps_html(rank_maps: dict[tuple[str, str], bytes], metric_set: str) -> str:
    """The rank maps, one image per plant and case, each shown at its own width
    (:func:`.rank_map.display_width_px`, within the page's column)."""
    out = [f"<h2>Rank map</h2><p class='caption'><small>Faulted runs, metric set <b>{html.escape(metric_set)}</b>: "
           "the darker a cell, the better the controller's rank within its group; each cell the mean over the "
           "seeds and the rank (#2= : shared within the noise), as in the tables below; the winners of each "
           "metric framed.</small></p>"
           "<div class='rankmaps'>"]
    for (plant, case), png in rank_maps.items():
        data = base64.b64encode(png).decode()
        out.append(f"<figure><img class='rankmap' alt='rank map {html.escape(plant, quote=True)} "
                   f"{html.escape(case, quote=True)}' width='{rank_map.display_width_px(png)}' "
                   f"src='data:image/png;base64,{data}'></figure>")
    return "".join(out) + "</div>"


def answers_html(part: pd.DataFrame) -> str:
    return "".join(f"<p>{s}</p>" for s in answer_sentences(part))


_STYLE = """
*{box-sizing:border-box}
body{font-family:system-ui,sans-serif;margin:1.5em auto;padding:0 1em;color:#222;max-width:1360px}
h1,h2,h3,h4,p,li{overflow-wrap:anywhere}
.scroll{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;margin:0.4em 0 1em 0;font-size:0.85em}
td,th{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right;vertical-align:top}
th{background:#f3f3f3;text-align:left}
small{color:#666}
.plants{display:flex;gap:2em;flex-wrap:wrap}
.plant{flex:1 1 36em;min-width:0}
img{max-width:100%;height:auto}
td.best{background:#dceafa;font-weight:600}
.answers p{margin:0.3em 0}
.holds{background:#e3f4e3}.noise{background:#fdf6d8}.fails{background:#f8e0e0;color:#933}
table.claims td{text-align:left;max-width:22em}
table.claims th:first-child{min-width:16em}
p.caption{margin:0.2em 0}
.rankmaps{display:flex;flex-wrap:wrap;gap:1em}
.rankmaps figure{margin:0;min-width:0;max-width:100%}
"""


def campaign_html(request: dict, metrics: pd.DataFrame, summary: pd.DataFrame, claims: pd.DataFrame,
                  overlays: dict[tuple[str, str], bytes], descriptions: dict[str, str],
                  metric_set: str = CLAIMS_METRIC_SET, across: str = "",
                  sweeps: dict[tuple[str, str, str, str], bytes] | None = None,
                  fault_costs: pd.DataFrame | None = None, analysis: str = "",
                  rank_maps: dict[tuple[str, str], bytes] | None = None) -> str:
    """The whole report as one HTML document: the rank map of each case first (``rank_maps``:
    (plant, case) -> PNG, :mod:`.rank_map`), then the answers (the best controller per
    metric and overall, per plant and case), headline tables and claims in ``metric_set``,
    the comparison across aircraft (``across``, :func:`.across.across_html`; empty without
    ``--aircraft``), a figure per sweep (``sweeps``: (plant, stem, parameter, suffix) -> PNG,
    :func:`.figures.sweeps_of`), the margins and handling qualities (``analysis``, ``--analyse``),
    then per case the tables, the faults' cost (``fault_costs``,
    :func:`phase_costs`) and the overlay, and the same layouts in every other set after them."""
    headline = metric_set_named(metric_set).name
    others = [name for name in METRIC_SETS if name != headline]
    faulted = summary[summary["condition"] == "faulted"]
    metrics = runs_of(metrics)
    n = len(metrics)
    n_ok = int((metrics["status"] == "ok").sum()) if n else 0
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>pitchlab campaign</title>",
             f"<style>{_STYLE}</style></head><body>", "<h1>pitchlab controller comparison</h1>",
             "<p>" + html.escape(
                 f"{n} runs ({n_ok} ok): controllers {', '.join(request['controllers'])}; "
                 f"{request['seeds']} seeds (campaign seed {request['seed']}, noise {request.get('noise') or 'per-case'}"
                 f"{', fuzzy reading ' + request['fuzzy_reading'] if request.get('fuzzy_reading') else ''}); "
                 "each case flown with its faults and fault-free. Headline tables and claims in metric set "
                 f"{headline}, then every other set ({', '.join(others) or 'none'}). Cells: mean over the seeds "
                 "[its 95 % interval, when it has width], rank within the group (= : not distinguishable from "
                 "the one above within the noise, paired t-test at 5 %); units in the column headings.") + "</p>"]
    if rank_maps:
        parts.append(rank_maps_html(rank_maps, headline))
    head = faulted[faulted[SET_COLUMN] == headline]
    if len(head):
        parts.append("<h2>Answers</h2><div class='answers'><p><small>Faulted runs, metric set "
                     f"<b>{html.escape(headline)}</b>, {_better_words()}; a rank is shared "
                     "(=) within the noise. Rank 1 is <span class='best'>highlighted</span> in the tables."
                     "</small></p>")
        for (plant, case), part in head.groupby(["plant", "case"], sort=False):
            parts.append(f"<h3>{html.escape(case)} ({html.escape(plant)})</h3>" + answers_html(part))
        parts.append("</div>")
    bad = metrics[metrics["status"] != "ok"] if n else metrics
    if len(bad):
        rows = "".join(f"<tr><td>{html.escape(r.plant)}</td><td>{html.escape(r.case)}</td><td>{html.escape(r.controller)}"
                       f"</td><td>{html.escape(r.condition)}</td><td>{r.seed_index}</td><td>{html.escape(r.status)}</td>"
                       f"<td style='text-align:left'>{html.escape(r.message)}</td></tr>" for r in bad.itertuples())
        parts.append("<h2>Runs that did not end ok</h2><table><tr><th>plant</th><th>case</th><th>controller</th>"
                     f"<th>condition</th><th>seed</th><th>status</th><th>message</th></tr>{rows}</table>")
    parts.append("<h2>The thesis's claims</h2>")
    parts.append("<p>Judged on the faulted runs: <span class='holds'>holds</span> (beyond the noise), "
                 "<span class='noise'>within noise</span> (true of the means, not significant), "
                 "<span class='fails'>does not hold</span>. Figures: the means compared, in metric set "
                 f"<b>{html.escape(headline)}</b> (the thesis's figures are MATLAB's).</p>")
    parts.append(set_caption(headline))
    parts.append(claims_html(claims))
    if across:
        parts.append(across)
    if analysis:  # compare --analyse (.analysis.analysis_html)
        parts.append(analysis)
    if sweeps:
        parts.append("<h2>Sweeps</h2><p>Each metric against the swept parameter: one line per controller, "
                     "the band its 95 % interval over the seeds (faulted runs, metric set "
                     f"<b>{html.escape(headline)}</b>). Each point is also a case of its own below.</p>")
        for (plant, stem, parameter, suffix), png in sweeps.items():
            data = base64.b64encode(png).decode()
            name = f"{stem}{suffix} over {parameter} ({plant})"
            parts.append(f"<h3>{html.escape(name)}</h3><img alt='sweep {html.escape(name, quote=True)}' "
                         f"src='data:image/png;base64,{data}'>")
    keys = list(dict.fromkeys(case_key(c) for c in faulted["case"]))
    for key in keys:
        parts.append(f"<h2>{html.escape(key)}</h2><div class='plants'>")
        for (plant, case), part in faulted.groupby(["plant", "case"], sort=False):
            if case_key(case) != key:
                continue
            parts.append(f"<div class='plant'><h3>{html.escape(plant)}: {html.escape(case)}</h3>")
            if case in descriptions:
                parts.append(f"<p><small>{html.escape(descriptions[case])}</small></p>")
            mine = part[part[SET_COLUMN] == headline]
            parts.append(answers_html(mine))
            parts.append(set_caption(headline))
            for group in list(GROUPS) + ["other"]:
                parts.append(summary_html(mine, group, f" ({headline})"))
            parts.append(fault_cost_html(fault_costs, summary[summary[SET_COLUMN] == headline], plant, case))
            png = overlays.get((plant, case))
            if png is not None:
                data = base64.b64encode(png).decode()
                parts.append(f"<img alt='overlay {html.escape(plant)} {html.escape(case)}' src='data:image/png;base64,{data}'>")
            for other in others:
                theirs = part[part[SET_COLUMN] == other]
                if theirs.empty:
                    continue
                parts.append(f"<h4>The same runs in metric set {html.escape(other)}</h4>")
                parts.append(set_caption(other))
                for group in list(GROUPS) + ["other"]:
                    parts.append(summary_html(theirs, group, f" ({other})"))
            parts.append("</div>")
        parts.append("</div>")
    parts.append(f"<p><small>pitchlab {html.escape(str(request.get('pitchlab_version', '')))}; "
                 f"command: {html.escape(request.get('command', ''))}</small></p></body></html>\n")
    page = "\n".join(p for p in parts if p)
    return re.sub(r"(<table\b.*?</table>)", r"<div class='scroll'>\1</div>", page, flags=re.S)


def case_runs(metrics: pd.DataFrame, read):
    """(plant, case, its runs, histories) of each case in turn: the histories of every seed of
    both conditions (runs that ended ok), as (controller, condition) -> seed index -> history;
    ``read(row)`` loads one (None when it has none)."""
    if metrics.empty:
        return
    rows = runs_of(metrics)
    for (plant, case), part in rows.groupby(["plant", "case"], sort=False):
        runs: dict = {}
        for r in part[part["status"] == "ok"].itertuples():
            h = read(r)
            if h is not None and len(h):
                runs.setdefault((r.controller, r.condition), {})[r.seed_index] = h
        yield plant, case, part, runs


def overlay_title(plant: str, case: str) -> str:
    return f"{case} on the {plant}: every controller, with its faults and without"


def _keep(out: figures.CampaignFigures, name: str, figure: tuple[bytes, bytes | None]) -> bytes:
    """Put ``figure`` (PNG, SVG or None) into ``out.files`` as ``plots/NAME.png`` (and
    ``svg/NAME.svg``); its PNG back."""
    png, vector = figure
    out.files[f"plots/{name}.png"] = png
    if vector is not None:
        out.files[f"svg/{name}.svg"] = vector
    return png


def _overlay_name(plant: str, case: str) -> str:
    return f"overlay_{slug(plant)}--{slug(case)}"


def _all_costs(costs: list[pd.DataFrame]) -> pd.DataFrame:
    return pd.concat(costs, ignore_index=True) if costs else pd.DataFrame(columns=COST_COLUMNS)


def _sweeps_and_rank_maps(out: figures.CampaignFigures, summary: pd.DataFrame, headline: str, styles: dict,
                          svg: bool, rank_maps=None) -> figures.CampaignFigures:
    """Add the sweeps' figures of ``summary`` and the rank maps to ``out`` (``rank_maps``:
    (plant, case) -> figure, already drawn; None: drawn here from ``summary``)."""
    for key, cases in figures.sweeps_of(summary).items():
        plant, stem, parameter, suffix = key
        frame = figures.sweep_frame(summary, plant, cases, headline)
        if frame.empty:
            continue
        out.sweeps[key] = _keep(out, f"sweep_{slug(plant)}--{slug(stem + suffix)}", figures.sweep_figure(
            frame, parameter, f"{stem}{suffix} on the {plant}: each metric over {parameter}", styles, svg=svg))
    if rank_maps is None:
        rank_maps = rank_map.rank_map_figures(summary, headline, svg)
    for (plant, case), figure in rank_maps.items():
        out.rank_maps[(plant, case)] = _keep(out, rank_map.file_stem(plant, case), figure)
    return out


def campaign_figures(metrics: pd.DataFrame, summary: pd.DataFrame, read, scenarios: dict,
                     metric_set: str = CLAIMS_METRIC_SET, svg: bool = False) -> figures.CampaignFigures:
    """Every figure of a campaign, PNG in ``plots/`` and, with ``svg``, SVG in ``svg/``
    (:mod:`.figures`): an overlay per plant and case, a figure per sweep, a rank map per plant and
    case (:mod:`.rank_map`); and the faults' cost per phase (:func:`phase_costs`). ``scenarios``: (plant, case) -> scenario; ``read`` as :func:`case_runs`.
    :class:`FigureStream` makes the same while the runs fly."""
    out = figures.CampaignFigures()
    styles = figures.controller_styles(runs_of(metrics)["controller"]) if len(metrics) else {}
    costs, jobs, keys = [], [], []
    for plant, case, rows, runs in case_runs(metrics, read):
        costs.append(phase_costs(runs, rows))
        if not runs:
            continue
        jobs.append((figures.overlay_data(runs), fault_onsets(scenarios[(plant, case)]), overlay_title(plant, case),
                     styles, svg))
        keys.append((plant, case))
    for key, figure in zip(keys, figures.overlay_figures(jobs)):
        out.overlays[key] = _keep(out, _overlay_name(*key), figure)
    out.fault_costs = _all_costs(costs)
    return _sweeps_and_rank_maps(out, summary, metric_set_named(metric_set).name, styles, svg)


class StoreReader:
    """``read(row)`` of :func:`case_runs` for a campaign's store (:class:`.store.CampaignStore`):
    a run's history, its :data:`HISTORY_COLUMNS` only, or None without one. It pickles, so a
    render process reads a case's histories for itself."""

    def __init__(self, store):
        self.store = store

    def __call__(self, row):
        path = self.store.history_path(run_id(row.plant, row.case, row.controller, row.condition, row.seed_index))
        if not path.is_file():
            return None
        return read_history(path, row.plant, HISTORY_COLUMNS)


def case_overlay(metrics: pd.DataFrame, read, onsets, title: str, styles: dict, svg: bool):
    """(the faults' cost, the overlay or None) of the one case of ``metrics`` (its
    :func:`~.tables.metrics_table`), its histories read by ``read``: a render process's job."""
    for _, _, rows, runs in case_runs(metrics, read):
        overlay = figures.overlay_figure(figures.overlay_data(runs), onsets, title, styles, svg) if runs else None
        return phase_costs(runs, rows), overlay
    return pd.DataFrame(columns=COST_COLUMNS), None


def case_rank_map(metrics: pd.DataFrame, headline: str, svg: bool):
    """(the summary, the rank map or None: :func:`.rank_map.rank_map_figures`) of the one case
    of ``metrics``: a render process's job. A case's rows of :func:`~.tables.summary_table` do
    not depend on the other cases."""
    summary = summary_table(metrics)
    return summary, next(iter(rank_map.rank_map_figures(summary, headline, svg).values()), None)


class FigureStream:
    """A campaign's per-case figures, drawn in a :class:`.figures.RenderPool` while the other
    cases fly: once the last run of a case is recorded (:meth:`recorded`), its histories are
    read, its faults' cost measured and its overlay drawn in one process, its rank map in the
    other. :meth:`collect` then gives what :func:`campaign_figures` gives, the same bytes.

    ``tasks``: every planned run (:func:`.plan.plan_runs`); ``records``: the campaign's records
    by run id, filled as runs end (the cases already finished are submitted at once);
    ``scenarios``: (plant, case) -> scenario.
    """

    def __init__(self, pool: figures.RenderPool, store, tasks, records: dict, scenarios: dict,
                 metric_set: str = CLAIMS_METRIC_SET, svg: bool = False):
        self.pool, self.records, self.scenarios, self.svg = pool, records, scenarios, svg
        self.reader = StoreReader(store)
        self.headline = metric_set_named(metric_set).name
        self.styles = figures.controller_styles(t.controller for t in tasks)
        self.tasks: dict[tuple[str, str], list] = {}
        for t in tasks:
            self.tasks.setdefault((t.plant, t.case), []).append(t)
        self.case_of = {t.run_id: key for key, ts in self.tasks.items() for t in ts}
        self.left = {key: {t.run_id for t in ts if t.run_id not in records} for key, ts in self.tasks.items()}
        self.jobs: dict = {}
        for key, left in self.left.items():
            if not left:
                self._submit(key)

    def recorded(self, run: str) -> None:
        """Run ``run`` (its id) is recorded: its case's figures are submitted if it was the last."""
        key = self.case_of.get(run)
        left = self.left.get(key)
        if left is not None and run in left:
            left.discard(run)
            if not left:
                self._submit(key)

    def _submit(self, key) -> None:
        metrics = metrics_table(self.tasks[key], self.records)
        plant, case = key
        self.jobs[key] = (self.pool.submit(case_overlay, metrics, self.reader, fault_onsets(self.scenarios[key]),
                                           overlay_title(plant, case), self.styles, self.svg),
                          self.pool.submit(case_rank_map, metrics, self.headline, self.svg))

    def _cases(self, metrics: pd.DataFrame) -> list[tuple[str, str]]:
        """(plant, case) of ``metrics`` (every run recorded) in its order, each submitted."""
        keys = list(dict.fromkeys(zip(metrics["plant"], metrics["case"])))
        for key in keys:
            if key not in self.jobs:
                self._submit(key)
        return keys

    def summary(self, metrics: pd.DataFrame) -> pd.DataFrame:
        """:func:`~.tables.summary_table` of ``metrics`` (every run recorded), from the cases'
        summaries the render processes made."""
        keys = self._cases(metrics)
        if not keys:
            return summary_table(metrics)
        return pd.concat([self.jobs[key][1].result()[0] for key in keys], ignore_index=True)

    def collect(self, metrics: pd.DataFrame, summary: pd.DataFrame) -> figures.CampaignFigures:
        """Every figure and the faults' cost, as :func:`campaign_figures` of ``metrics`` and
        ``summary`` (every run recorded) gives them: the cases' from the render processes (a
        case not yet submitted is submitted now), the sweeps' drawn here."""
        out = figures.CampaignFigures()
        costs, maps = [], {}
        for key in self._cases(metrics):
            overlay, ranks = self.jobs[key]
            cost, figure = overlay.result()
            costs.append(cost)
            if figure is not None:
                out.overlays[key] = _keep(out, _overlay_name(*key), figure)
            figure = ranks.result()[1]
            if figure is not None:
                maps[key] = figure
        out.fault_costs = _all_costs(costs)
        return _sweeps_and_rank_maps(out, summary, self.headline, self.styles, self.svg, maps)
