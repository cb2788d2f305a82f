"""``pitchlab compare --analyse``: margins, bandwidth and Level of every controller on every case.

Each controller is analysed with the parameters the campaign flies on each case
(:func:`.runner.design_specs`), by :func:`pitchlab.analysis.analyse.analyse` with the linear
model only (the identification in the nonlinear loop is ``pitchlab analyse``'s: two more
flights per controller and case). The airframe's linearisation is made once per case.

``analysis.csv`` has one row per plant, case and controller; the report gets a table per case
and, per aircraft case, a criterion chart with every controller's point. A controller with no
linear model (an external peer, ``has_linear_model`` False) has its row with every value empty
("-"): ``pitchlab analyse`` measures it in the nonlinear loop. Without ``--analyse`` nothing here
runs and the campaign's files are what they were.
"""

from __future__ import annotations

import base64
import html
import math

import pandas as pd
from pitchlab.analysis.linearise import linear_airframe
from pitchlab.analysis.analyse import analyse
from pitchlab.controllers import controller_kind
from pitchlab.plants import plant_kind
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.analysis.figures import handling_figure
from pitchlab.campaign.figures import controller_styles, render

ANALYSIS_FILE = "analysis.csv"
COLUMNS = ("plant", "case", "controller", "small_signal_exact", "gain_margin_db", "phase_crossover_rad_s",
           "phase_margin_deg", "gain_crossover_rad_s", "delay_margin_s", "closed_loop_bandwidth_rad_s",
           "omega_bw_rad_s", "tau_p_s", "short_period_wn_rad_s", "short_period_zeta", "cap_per_s2_g",
           "bandwidth_level_a", "bandwidth_level_c", "cap_level_a", "damping_level_a", "level_a")
"""analysis.csv's columns (levels: 1, 2, 3 or beyond; empty on the bench)."""


def analysis_table(cases, controllers, specs: dict, root=None) -> pd.DataFrame:
    """The linear analysis of every (plant, case) and controller reference (``specs``: (plant,
    case, controller name) -> parameters). Runs JSBSim: call it isolated."""
    models = ModelCache(root)
    rows = []
    for plant, sc in cases:
        airframe = None
        for reference in controllers:
            kind = controller_kind(reference)
            name = kind.name
            spec = specs.get((plant, sc.case, name))
            if spec is None:
                continue
            if not kind.has_linear_model:  # nothing linear to report (module docstring)
                rows.append({"plant": plant, "case": sc.case, "controller": name})
                continue
            if airframe is None:
                airframe = plant_kind(plant).linear_airframe(sc, linear_airframe, root, models)
            a = analyse(sc, reference, plant, gains=spec, identify=False, doublet=False, root=root, models=models,
                        airframe=airframe)
            m = a.margins
            hq = a.handling or {}
            row = {"plant": plant, "case": sc.case, "controller": name, "small_signal_exact": a.model.small_signal.exact,
                   "gain_margin_db": m.gain_margin_db, "phase_crossover_rad_s": m.phase_crossover,
                   "phase_margin_deg": m.phase_margin_deg, "gain_crossover_rad_s": m.gain_crossover,
                   "delay_margin_s": m.delay_margin, "closed_loop_bandwidth_rad_s": a.bandwidth_rad_s}
            for key in ("omega_bw_rad_s", "tau_p_s", "short_period_wn_rad_s", "short_period_zeta", "cap_per_s2_g"):
                row[key] = hq.get(key, math.nan)
            row["bandwidth_level_a"] = hq.get("bandwidth_level", {}).get("A", "")
            row["bandwidth_level_c"] = hq.get("bandwidth_level", {}).get("C", "")
            row["cap_level_a"] = hq.get("cap_level", {}).get("A", "")
            row["damping_level_a"] = hq.get("damping_level", {}).get("A", "")
            row["level_a"] = hq.get("level", "") if hq else ""
            rows.append(row)
    return pd.DataFrame(rows, columns=list(COLUMNS)).fillna({c: "" for c in _LEVEL_COLUMNS})


_LEVEL_COLUMNS = ("small_signal_exact", "bandwidth_level_a", "bandwidth_level_c", "cap_level_a", "damping_level_a",
                  "level_a")
"""The columns that are not numbers: an unanalysed row leaves them empty, not NaN."""


def _fmt(value, spec=".3g") -> str:
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else format(value, spec)
    return html.escape(str(value)) if value != "" else "-"


HEAD = (("controller", "controller"), ("GM dB", "gain_margin_db"), ("w_pc rad/s", "phase_crossover_rad_s"),
        ("PM deg", "phase_margin_deg"), ("w_gc rad/s", "gain_crossover_rad_s"), ("delay margin s", "delay_margin_s"),
        ("bandwidth rad/s", "closed_loop_bandwidth_rad_s"), ("omega_BW rad/s", "omega_bw_rad_s"),
        ("tau_p s", "tau_p_s"), ("CAP (rad/s^2)/g", "cap_per_s2_g"), ("zeta_sp", "short_period_zeta"),
        ("Level (cat A)", "level_a"))


def criterion_charts(table: pd.DataFrame) -> dict:
    """(plant, case) -> PNG of the criterion charts with every controller's point (aircraft cases)."""
    out = {}
    styles = controller_styles(table["controller"].unique()) if len(table) else {}
    for (plant, case), part in table.groupby(["plant", "case"], sort=False):
        if not part["omega_bw_rad_s"].notna().any():
            continue
        points = {r.controller: {"omega_bw_rad_s": r.omega_bw_rad_s, "tau_p_s": r.tau_p_s,
                                 "short_period_zeta": r.short_period_zeta, "cap_per_s2_g": r.cap_per_s2_g}
                  for r in part.itertuples()}
        png, _ = render(handling_figure(points, f"{case} ({plant}): every controller, linear", "A", styles))
        out[(plant, case)] = png
    return out


def analysis_html(table: pd.DataFrame, charts: dict) -> str:
    """The report's section: a table per case, and its criterion chart."""
    if table is None or table.empty:
        return ""
    parts = ["<h2>Stability margins and handling qualities</h2>",
             "<p><small>Linear, about each case's trim, with the parameters the campaign flies (pitchlab "
             "analyse measures them in the nonlinear loop too). The broken loop at the servo input: gain and phase "
             "margins, their crossovers, the delay margin; the closed loop's -3 dB attitude bandwidth; MIL-STD-1797A's "
             "pitch-attitude bandwidth omega_BW and phase delay tau_p, CAP and the closed-loop short period's "
             "damping, and the worst of their Levels for category A (docs/handling_qualities.md). The fuzzy "
             "controllers and ANFIS are their small-signal description at the trim (docs/analysis.md); a controller "
             "with no linear model (an external peer) shows \"-\": pitchlab analyse identifies it in the nonlinear "
             "loop.</small></p>"]
    for (plant, case), part in table.groupby(["plant", "case"], sort=False):
        head = "".join(f"<th>{html.escape(h)}</th>" for h, _ in HEAD)
        rows = "".join("<tr>" + "".join(f"<td>{_fmt(getattr(r, k))}</td>" for _, k in HEAD) + "</tr>"
                       for r in part.itertuples())
        parts.append(f"<h3>{html.escape(case)} ({html.escape(plant)})</h3><table><tr>{head}</tr>{rows}</table>")
        png = charts.get((plant, case))
        if png is not None:
            data = base64.b64encode(png).decode()
            parts.append(f"<img alt='criterion chart {html.escape(plant)} {html.escape(case)}' "
                         f"src='data:image/png;base64,{data}'>")
    return "\n".join(parts)


def analysis_markdown(table: pd.DataFrame) -> str:
    """results.md's section: a table per case."""
    if table is None or table.empty:
        return ""
    out = ["## Stability margins and handling qualities (linear, category A Level)"]
    for (plant, case), part in table.groupby(["plant", "case"], sort=False):
        out.append(f"### {case} ({plant})")
        head = "| " + " | ".join(h for h, _ in HEAD) + " |"
        rule = "|" + "---|" * len(HEAD)
        rows = ["| " + " | ".join(html.unescape(_fmt(getattr(r, k))) for _, k in HEAD) + " |" for r in part.itertuples()]
        out.append("\n".join([head, rule, *rows]))
    return "\n\n".join(out)
