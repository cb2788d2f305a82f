"""A campaign's report: overlay plots of every controller, and one self-contained HTML file.

The HTML embeds its plots as base64 PNG and its style inline, so it opens from disk in any
browser, with no server and nothing beside it. For each case it sets the plants side by side
(the thesis's bench world and full dynamics), each with the Table 4.5 layout (the five base
controllers) and the Tables 5.1/5.2 layout (the six variants): mean [95 % interval] over seeds
and the rank, ``=`` where it is shared within the noise (:mod:`.tables`). The thesis's
claims (:mod:`.claims`) get a verdict per plant and case.

The headline tables and the claims use one metric set (``--metric-set``, default MATLAB's,
:data:`.claims.CLAIMS_METRIC_SET`), named in a caption; the same layouts follow in every other
set (python-control's), so both are on the page.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re

import pandas as pd

from .. import jsbsim_properties as props
from ..metrics import METRIC_SETS, metric_set_named
from .claims import CLAIMS_METRIC_SET, FAILS, HOLDS, WITHIN_NOISE, check_claims
from .tables import GROUPS, SET_COLUMN, SUMMARY_METRICS, group_of, rank_label, runs_of

METRIC_HEADINGS = {"rise_time_s": "rise time, ms", "overshoot_pct": "overshoot, %",
                   "settling_time_s": "settling time, s", "slew_rate_dps": "slew rate, deg/s",
                   "rmse_deg": "RMSE, deg"}
METRIC_SCALE = {"rise_time_s": 1000.0}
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


def overlay_png(histories: dict[str, pd.DataFrame], scenario, title: str) -> bytes:
    """Every controller's attitude on one case (one panel per group), command dashed, fault onsets marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g in list(GROUPS) + ["other"] if any(group_of(c) == g for c in histories)]
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 3.6 * len(groups)), sharex=True, squeeze=False)
    for ax, g in zip(axes[:, 0], groups):
        command_drawn = False
        for c, h in histories.items():
            if group_of(c) != g:
                continue
            if not command_drawn:
                ax.plot(h.index, h["theta_cmd_deg"], "k--", lw=1, label="command")
                command_drawn = True
            ax.plot(h.index, h["theta_deg"], lw=1.2, label=c)
        for label, time in fault_onsets(scenario):
            ax.axvline(time, color="tab:red" if "noise" in label else "tab:orange", ls=":", lw=1.2)
            ax.annotate(label, (time, 0.02), xycoords=("data", "axes fraction"), fontsize=8, rotation=90,
                        va="bottom", ha="right")
        ax.set_ylabel("pitch attitude, deg")
        ax.set_title(GROUP_TITLES[g].split(": ")[-1], fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("time, s")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _cell(row) -> str:
    scale = METRIC_SCALE.get(row["metric"], 1.0)
    if not math.isfinite(row["mean"]):
        return "<td>-</td>"
    mean = row["mean"] * scale
    text = f"{mean:.4g}"
    if math.isfinite(row["ci95_low"]):
        text += f" <small>[{row['ci95_low'] * scale:.4g}, {row['ci95_high'] * scale:.4g}]</small>"
    failed = int(row["n_runs"]) - int(row["n_ok"])
    note = f" <small class='fails'>{failed} not ok</small>" if failed else ""
    return f"<td>{text} <b>{rank_label(int(row['rank']), bool(row['rank_shared']))}</b>{note}</td>"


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
    rows = ["<tr><th>controller</th>" + "".join(f"<th>{METRIC_HEADINGS[m]}</th>" for m in SUMMARY_METRICS) + "</tr>"]
    for c in controllers:
        cells = []
        for m in SUMMARY_METRICS:
            r = part[(part["controller"] == c) & (part["metric"] == m)]
            cells.append(_cell(r.iloc[0]) if len(r) else "<td>-</td>")
        rows.append(f"<tr><th>{html.escape(c)}</th>{''.join(cells)}</tr>")
    return f"<h4>{GROUP_TITLES[group]}{html.escape(note)}</h4><table>{''.join(rows)}</table>"


def fault_cost_html(summary: pd.DataFrame, plant: str, case: str) -> str:
    """RMSE with the faults against the fault-free baseline of the same seeds (``summary``: one
    metric set's rows; the RMSE is the same in every set)."""
    s = summary[(summary["plant"] == plant) & (summary["case"] == case) & (summary["metric"] == "rmse_deg")]
    if s.empty:
        return ""
    rows = ["<tr><th>controller</th><th>RMSE faulted, deg</th><th>RMSE fault-free, deg</th>"
            "<th>final 10 % max error, faulted, deg</th><th>RMSE with noise on, % of the step</th></tr>"]
    for c in dict.fromkeys(s["controller"]):
        def value(condition, metric="rmse_deg"):
            r = summary[(summary["plant"] == plant) & (summary["case"] == case) & (summary["controller"] == c)
                        & (summary["condition"] == condition) & (summary["metric"] == metric)]
            return f"{r['mean'].iloc[0]:.4g}" if len(r) and math.isfinite(r["mean"].iloc[0]) else "-"
        rows.append(f"<tr><th>{html.escape(c)}</th><td>{value('faulted')}</td><td>{value('fault-free')}</td>"
                    f"<td>{value('faulted', 'final_10pct_max_error_deg')}</td>"
                    f"<td>{value('faulted', 'rmse_noise_pct')}</td></tr>")
    return f"<h4>What the faults cost</h4><table>{''.join(rows)}</table>"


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


_STYLE = """
body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:110em}
table{border-collapse:collapse;margin:0.4em 0 1em 0;font-size:0.85em}
td,th{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right;vertical-align:top}
th{background:#f3f3f3;text-align:left}
small{color:#666}
.plants{display:flex;gap:2em;flex-wrap:wrap}
.plant{flex:1 1 40em;min-width:30em}
img{max-width:100%}
.holds{background:#e3f4e3}.noise{background:#fdf6d8}.fails{background:#f8e0e0;color:#933}
table.claims td{text-align:left;max-width:22em}
p.caption{margin:0.2em 0}
"""


def campaign_html(request: dict, metrics: pd.DataFrame, summary: pd.DataFrame, claims: pd.DataFrame,
                  overlays: dict[tuple[str, str], bytes], descriptions: dict[str, str],
                  metric_set: str = CLAIMS_METRIC_SET, across: str = "") -> str:
    """The whole report as one HTML document: headline tables and claims in ``metric_set``,
    the comparison across aircraft (``across``, :func:`.across.across_html`; empty without
    ``--aircraft``), and the same layouts in every other set after them."""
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
                 f"{headline}, then every other set ({', '.join(others) or 'none'}). Cells: mean [95 % "
                 "interval over seeds], rank within the group (= : not distinguishable from the one above "
                 "within the noise, paired t-test at 5 %).") + "</p>"]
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
            parts.append(set_caption(headline))
            for group in list(GROUPS) + ["other"]:
                parts.append(summary_html(mine, group, f" ({headline})"))
            parts.append(fault_cost_html(summary[summary[SET_COLUMN] == headline], plant, case))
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
    return "\n".join(p for p in parts if p)


def first_seed_histories(metrics: pd.DataFrame, read) -> dict[tuple[str, str], dict[str, pd.DataFrame]]:
    """Faulted histories of the first seed, by (plant, case) then controller; ``read(row)`` loads one."""
    out: dict = {}
    if metrics.empty:
        return out
    metrics = runs_of(metrics)
    rows = metrics[(metrics["condition"] == "faulted") & (metrics["seed_index"] == metrics["seed_index"].min())]
    for r in rows.itertuples():
        h = read(r)
        if h is not None and len(h):
            out.setdefault((r.plant, r.case), {})[r.controller] = h
    return out
