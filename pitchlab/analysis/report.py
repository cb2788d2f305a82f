"""The analysis's files and printed summary.

``modes.csv`` (aircraft only), ``margins.json``, ``frequency_response.csv``, ``bode.png``,
``nichols.png`` and ``handling_qualities.png`` (aircraft only), written as one set into a
staging folder by the CLI (:mod:`pitchlab.outputs.outdir`). Columns carry their units.

For a controller without a linear model (:attr:`~.analyse.Analysis.linear` False) the files
hold the identified responses only: no linear rows or columns, every linear-only value in
``margins.json`` is :data:`~.analyse.NO_LINEAR_MODEL`, and the excitation's stand-in is named.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab.analysis.analyse import NO_LINEAR_MODEL
from pitchlab.analysis.frequency import gain_db, lines_phase_deg, phase_deg
from pitchlab.core.files import write_json
from pitchlab.analysis.figures import bode_figure, handling_figure, nichols_figure

MODES_FILE, MARGINS_FILE, FREQUENCY_FILE = "modes.csv", "margins.json", "frequency_response.csv"
BODE_FILE, NICHOLS_FILE, HANDLING_FILE = "bode.png", "nichols.png", "handling_qualities.png"
ALL_FILES = (MODES_FILE, MARGINS_FILE, FREQUENCY_FILE, BODE_FILE, NICHOLS_FILE, HANDLING_FILE)
"""Every file ``analyse`` may write (all are refused as stale or overwritten together)."""
AIRFRAME_FILES = (MODES_FILE, HANDLING_FILE)
"""Written only where there is an airframe (not on the bench)."""
CSV_FLOAT_FORMAT = "%.9g"


def result_files(has_airframe: bool) -> tuple[str, ...]:
    """The files an analysis writes (with an airframe: all; on the bench: no modes or chart)."""
    return tuple(f for f in ALL_FILES if has_airframe or f not in AIRFRAME_FILES)


def modes_frame(a) -> pd.DataFrame:
    """modes.csv: one row per mode and source (linearisation, doublet, closed loop)."""
    rows = [{"source": m.source, "mode": m.name, "natural_frequency_rad_s": m.natural_frequency_rad_s,
             "damping_ratio": m.damping_ratio, "damped_frequency_rad_s": m.damped_frequency_rad_s,
             "period_s": m.period_s} for m in a.modes]
    return pd.DataFrame(rows, columns=["source", "mode", "natural_frequency_rad_s", "damping_ratio",
                                       "damped_frequency_rad_s", "period_s"])


def frequency_frame(a) -> pd.DataFrame:
    """frequency_response.csv, long: ``response`` (broken_loop_servo_input, attitude_closed_loop),
    ``source`` (linear, identified), ``freq_rad_s``, ``gain_db``, ``phase_deg``, ``coherence``
    (identified rows), and on identified rows the linear prediction at the same frequency and
    the departure from it (``linear_gain_db``, ``linear_phase_deg``, ``gain_error_db``,
    ``phase_error_deg``). Without a linear model: the identified rows alone
    (:func:`.frequency.lines_phase_deg`)."""
    parts = []
    for name, linear, est, model in (("broken_loop_servo_input", a.loop, a.loop_identified, a.model.channel.broken_loop),
                                     ("attitude_closed_loop", a.attitude, a.attitude_identified,
                                      a.model.channel.attitude_response)):
        if not a.linear:
            if est is not None:
                parts.append(pd.DataFrame({"response": name, "source": "identified", "freq_rad_s": est.omega,
                                           "gain_db": gain_db(est.response),
                                           "phase_deg": lines_phase_deg(est.response),
                                           "coherence": est.coherence}))
            continue
        p = phase_deg(linear)
        parts.append(pd.DataFrame({"response": name, "source": "linear", "freq_rad_s": a.omega,
                                   "gain_db": gain_db(linear), "phase_deg": p}))
        if est is not None:
            at = model(est.omega)
            ref = np.interp(np.log10(est.omega), np.log10(a.omega), p)
            p_lin = ref + np.degrees(np.angle(at * np.exp(-1j * np.radians(ref))))
            err = np.degrees(np.angle(est.response / at))
            parts.append(pd.DataFrame({"response": name, "source": "identified", "freq_rad_s": est.omega,
                                       "gain_db": gain_db(est.response), "phase_deg": p_lin + err,
                                       "coherence": est.coherence, "linear_gain_db": gain_db(at),
                                       "linear_phase_deg": p_lin, "gain_error_db": gain_db(est.response) - gain_db(at),
                                       "phase_error_deg": err}))
    return pd.concat(parts, ignore_index=True)


def _margins_dict(m) -> dict:
    return {"gain_margin_db": m.gain_margin_db, "phase_crossover_rad_s": m.phase_crossover,
            "phase_margin_deg": m.phase_margin_deg, "gain_crossover_rad_s": m.gain_crossover,
            "delay_margin_s": m.delay_margin}


def margins_dict(a, command: str = "") -> dict:
    """margins.json: margins, bandwidth, the identification and its agreement, handling qualities
    (without a linear model: the linear-only values :data:`NO_LINEAR_MODEL`, and ``excitation_planned_from``)."""
    ch = a.model.channel
    out = {
        "scenario": a.scenario.name, "plant": a.settings.plant, "controller": a.controller,
        "gyro_preset": a.settings.gyro_preset, "gyro_placement": a.settings.placement, "seed": a.settings.seed,
        "frame_dt_s": ch.dt, "controller_every_frames": ch.controller_every,
        "trim": a.model.trim, "servo_load_stiffness_n_m_per_rad": a.model.load_stiffness_n_m_per_rad,
        "controller_small_signal": a.model.small_signal.as_dict() if a.linear else NO_LINEAR_MODEL,
        "broken_loop_servo_input": _margins_dict(a.margins) if a.linear else NO_LINEAR_MODEL,
        "closed_loop_bandwidth_rad_s": a.bandwidth_rad_s if a.linear else NO_LINEAR_MODEL,
        "identified": None,
        "handling_qualities": a.handling,
        "command": command,
    }
    if not a.linear:
        out["excitation_planned_from"] = a.stand_in
    if a.loop_identified is not None:
        out["identified"] = {"injection": a.injection,
                             "agreement_broken_loop": {k: v for k, v in a.agreement.items() if k != "attitude"}
                             if a.linear else NO_LINEAR_MODEL,
                             "agreement_attitude": a.agreement.get("attitude") if a.linear else NO_LINEAR_MODEL,
                             "broken_loop_servo_input": _margins_dict(a.identified_margins)
                             if a.identified_margins is not None else None}
    return out


def _level_text(hq: dict) -> str:
    cat = hq.get("category", "A")
    parts = []
    bl = hq.get("bandwidth_level", {})
    if "omega_bw_rad_s" in hq:
        parts.append(f"bandwidth {hq['omega_bw_rad_s']:.3g} rad/s, tau_p {hq['tau_p_s'] * 1e3:.0f} ms"
                     f" (Level {bl.get(cat, '-')} cat {cat})")
    if "cap_per_s2_g" in hq:
        parts.append(f"short period {hq['short_period_wn_rad_s']:.3g} rad/s zeta {hq['short_period_zeta']:.3g}, "
                     f"CAP {hq['cap_per_s2_g']:.3g} (Level {hq['cap_level'][cat]}), damping Level {hq['damping_level'][cat]}")
    if "dropback_ratio_s" in hq:
        parts.append(f"dropback {hq['dropback_ratio_s']:.3g} s, q_peak/q_ss {hq['q_peak_ratio']:.3g} "
                     f"(Gibson: {'satisfactory' if hq['dropback_region'] == 1 else 'outside'})")
    return "; ".join(parts)


def summary_text(a) -> str:
    """The printed summary."""
    head = f"{a.controller} on the {a.settings.plant}, {a.scenario.name} (trim {a.model.trim.get('theta_deg', 0.0):.3g} deg)"
    if a.linear:
        m = a.margins
        lines = [head,
                 (f"  controller    {a.model.small_signal.note}: kp {a.model.small_signal.kp:.4g}, ki "
                  f"{a.model.small_signal.ki:.4g} 1/s, kd {a.model.small_signal.kd:.4g} s"),
                 (f"  margins       GM {m.gain_margin_db:.2f} dB at {m.phase_crossover:.3g} rad/s, PM "
                  f"{m.phase_margin_deg:.1f} deg at {m.gain_crossover:.3g} rad/s, delay margin "
                  f"{m.delay_margin * 1e3:.0f} ms"),
                 f"  bandwidth     closed loop (theta/theta_cmd, -3 dB) {a.bandwidth_rad_s:.3g} rad/s"]
    else:
        s = a.model.small_signal
        lines = [head,
                 (f"  controller    {NO_LINEAR_MODEL}: only the identification flights, flown with it, are reported; "
                  f"their band and amplitudes were planned from the in-process {a.stand_in['controller']} "
                  f"(kp {s.kp:.4g}, ki {s.ki:.4g} 1/s, kd {s.kd:.4g} s, the hello's gains)")]
    if a.loop_identified is not None:
        if a.linear:
            ag = a.agreement
            lines.append(f"  identified    broken loop {ag['band_rad_s'][0]:g}-{ag['band_rad_s'][1]:g} rad/s, "
                         f"{ag['lines_used']} of {ag['lines_in_band']} lines with coherence >= {ag['coherence_min']:g}: "
                         + (f"within {ag['max_gain_error_db']:.2f} dB and {ag['max_phase_error_deg']:.2f} deg of the linear"
                            if ag["lines_used"] else "none to compare"))
        else:
            est = a.loop_identified
            lines.append(f"  identified    broken loop {est.omega[0]:.3g}-{est.omega[-1]:.3g} rad/s, "
                         f"{int((est.coherence >= 0.9).sum())} of {len(est.omega)} lines with coherence >= 0.9")
        if a.identified_margins is not None:
            im = a.identified_margins
            lines.append(f"                identified margins GM {im.gain_margin_db:.2f} dB, PM {im.phase_margin_deg:.1f} deg")
    if a.modes:
        sp = [md for md in a.modes if md.name == "short period"]
        ph = [md for md in a.modes if md.name == "phugoid"]
        lines.append("  modes         " + "; ".join(f"{md.source} {md.name} {md.natural_frequency_rad_s:.3g} rad/s "
                                                    f"zeta {md.damping_ratio:.3g}" for md in sp + ph))
    if a.handling is not None and a.linear:
        lines.append(f"  handling      {_level_text(a.handling)}")
        lines.append(f"  Level         {a.handling.get('level')} (category {a.handling.get('category')})")
    elif a.handling is not None:
        ident = a.handling.get("identified") or {}
        measured = (f"identified bandwidth {ident['omega_bw_rad_s']:.3g} rad/s, tau_p {ident['tau_p_s'] * 1e3:.0f} ms"
                    if "omega_bw_rad_s" in ident else f"identified bandwidth: {ident.get('error', '-')}")
        lines.append(f"  handling      {measured}; no Level ({NO_LINEAR_MODEL}: CAP, damping, dropback need it)")
    return "\n".join(lines)


def write_analysis_files(a, folder: Path, command: str = "") -> list[Path]:
    """Write the analysis's files into ``folder`` (a staging folder); returns their paths."""
    folder = Path(folder)
    has_airframe = a.handling is not None
    paths = []
    if has_airframe:
        modes_frame(a).to_csv(folder / MODES_FILE, index=False, float_format=CSV_FLOAT_FORMAT)
        paths.append(folder / MODES_FILE)
    write_json(folder / MARGINS_FILE, margins_dict(a, command))
    paths.append(folder / MARGINS_FILE)
    frequency_frame(a).to_csv(folder / FREQUENCY_FILE, index=False, float_format=CSV_FLOAT_FORMAT)
    paths.append(folder / FREQUENCY_FILE)
    figures = [(BODE_FILE, bode_figure(a)), (NICHOLS_FILE, nichols_figure(a))]
    if has_airframe:
        figures.append((HANDLING_FILE, handling_figure({a.controller: a.handling},
                                                       f"{a.controller} on the {a.settings.plant}, {a.scenario.name}",
                                                       a.handling.get("category", "A"))))
    import matplotlib.pyplot as plt

    for name, fig in figures:
        fig.savefig(folder / name, dpi=110, metadata={"Software": None})
        plt.close(fig)
        paths.append(folder / name)
    return paths
