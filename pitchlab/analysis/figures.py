"""The analysis's figures: Bode (linear against identified, with coherence), Nichols (margins
marked) and the handling-qualities criterion charts (one controller's point, or every
controller's at one case). Each returns a matplotlib Figure; nothing here writes files.
"""

from __future__ import annotations

import math

import numpy as np

from pitchlab.analysis import handling
from pitchlab.analysis.frequency import gain_db, lines_phase_deg, phase_deg


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _near(phase_id: np.ndarray, omega_id: np.ndarray, omega: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Identified phases moved by whole turns to lie nearest the linear curve, deg."""
    ref = np.interp(np.log10(omega_id), np.log10(omega), phase)
    return phase_id + 360.0 * np.round((ref - phase_id) / 360.0)


def bode_figure(a):
    """Broken loop at the servo input and closed-loop ``theta/theta_cmd``: gain, phase and the
    identification's coherence, linear curves against identified lines (the identified lines
    alone for a controller without a linear model)."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex="col", gridspec_kw={"height_ratios": [3, 3, 1.4]})
    panels = ((a.loop, a.loop_identified, "broken loop at the servo input, L"),
              (a.attitude, a.attitude_identified, "closed loop, theta / theta_cmd"))
    for col, (lin, est, title) in enumerate(panels):
        axes[0, col].set_title(title, fontsize=10)
        if lin is not None:
            g, p = gain_db(lin), phase_deg(lin)
            axes[0, col].semilogx(a.omega, g, color="tab:blue", label="linear")
            axes[1, col].semilogx(a.omega, p, color="tab:blue", label="linear")
        if est is not None:
            good = est.coherence >= 0.9
            pid = _near(phase_deg(est.response), est.omega, a.omega, p) if lin is not None else lines_phase_deg(est.response)
            for mask, style, label in ((good, dict(marker="o", color="tab:red"), "identified, coherence >= 0.9"),
                                       (~good, dict(marker="x", color="tab:gray"), "identified, coherence < 0.9")):
                if mask.any():
                    axes[0, col].semilogx(est.omega[mask], gain_db(est.response[mask]), ls="none", ms=4, label=label, **style)
                    axes[1, col].semilogx(est.omega[mask], pid[mask], ls="none", ms=4, **style)
            axes[2, col].semilogx(est.omega, est.coherence, marker=".", color="tab:red")
            axes[2, col].axhline(0.9, color="0.5", lw=0.8, ls="--")
            lo, hi = est.omega[0] / 3.0, est.omega[-1] * 3.0
            for ax in axes[:, col]:
                ax.set_xlim(lo, min(hi, a.omega[-1]))
        axes[2, col].set_ylim(0.0, 1.05)
        axes[0, col].set_ylabel("gain, dB")
        axes[1, col].set_ylabel("phase, deg")
        axes[2, col].set_ylabel("coherence")
        axes[2, col].set_xlabel("frequency, rad/s")
        for ax in axes[:, col]:
            ax.grid(True, which="both", lw=0.3)
    axes[0, 0].axhline(0.0, color="0.4", lw=0.8)
    axes[1, 0].axhline(-180.0, color="0.4", lw=0.8)
    axes[0, 0].legend(fontsize=8, loc="lower left")
    what = "linear against the nonlinear loop" if a.linear else "the nonlinear loop (no linear model)"
    fig.suptitle(f"{a.controller} on the {a.settings.plant}, {a.scenario.name}: {what}", fontsize=11)
    fig.tight_layout()
    return fig


def nichols_figure(a):
    """The broken loop on the Nichols chart (phase deg, gain dB), with the gain and phase margins
    marked; the identified lines over it. Without a linear model: the identified lines, and the
    margins read off them."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 6))
    if a.linear:
        g, p = gain_db(a.loop), phase_deg(a.loop)
        ax.plot(p, g, color="tab:blue", label="linear L")
    if a.loop_identified is not None:
        est = a.loop_identified
        good = est.coherence >= 0.9
        if a.linear:
            pid = _near(phase_deg(est.response), est.omega, a.omega, p)
        else:
            pid = lines_phase_deg(est.response)
        ax.plot(pid[good], gain_db(est.response[good]), "o", ms=4, color="tab:red", label="identified, coherence >= 0.9")
    m = a.margins if a.linear else a.identified_margins
    ax.plot([-180.0], [0.0], "k+", ms=12)
    if m is not None and math.isfinite(m.gain_margin_db):
        ax.annotate("", xy=(-180.0, 0.0), xytext=(-180.0, -m.gain_margin_db),
                    arrowprops=dict(arrowstyle="<->", color="tab:green"))
        ax.text(-200.0, -m.gain_margin_db / 2.0, f"GM {m.gain_margin_db:.2f} dB\nat {m.phase_crossover:.3g} rad/s",
                color="tab:green", fontsize=9, ha="right")
    if m is not None and math.isfinite(m.phase_margin_deg):
        ax.annotate("", xy=(-180.0, 0.0), xytext=(-180.0 + m.phase_margin_deg, 0.0),
                    arrowprops=dict(arrowstyle="<->", color="tab:purple"))
        ax.text(-180.0 + m.phase_margin_deg / 2.0, 3.0,
                f"PM {m.phase_margin_deg:.1f} deg at {m.gain_crossover:.3g} rad/s\ndelay margin {m.delay_margin * 1e3:.0f} ms",
                color="tab:purple", fontsize=9, ha="center")
    ax.set_xlim(-360.0, 0.0)
    ax.set_ylim(-40.0, 40.0)
    ax.set_xlabel("phase, deg")
    ax.set_ylabel("gain, dB")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="upper left")
    note = "" if a.linear else " (no linear model; margins identified)"
    ax.set_title(f"Nichols: {a.controller} on the {a.settings.plant}, {a.scenario.name}{note}", fontsize=10)
    fig.tight_layout()
    return fig


def _bandwidth_axes(ax, category: str) -> None:
    limits = handling.BANDWIDTH_LIMITS.get(category)
    if limits is None:
        ax.text(0.5, 0.5, f"no bandwidth boundaries for category {category}", transform=ax.transAxes, ha="center")
        return
    (w1, t1), (w2, t2) = limits
    top, right = 0.3, 20.0
    ax.fill_between([w1, right], 0.0, t1, color="tab:green", alpha=0.12, lw=0)
    ax.fill_between([w2, right], 0.0, t2, color="tab:orange", alpha=0.10, lw=0)
    ax.plot([w1, w1, right], [0.0, t1, t1], color="tab:green", lw=1.2)
    ax.plot([w2, w2, right], [0.0, t2, t2], color="tab:orange", lw=1.2)
    ax.text(w1 * 1.05, t1 * 0.45, "Level 1", color="tab:green", fontsize=9)
    ax.text(w2 * 1.05, (t1 + t2) / 2.0, "Level 2", color="tab:orange", fontsize=9)
    ax.text(w2 * 0.45, top * 0.85, "Level 3", color="tab:red", fontsize=9)
    ax.set_xscale("log")
    ax.set_xlim(0.3, right)
    ax.set_ylim(0.0, top)
    ax.set_xlabel("pitch-attitude bandwidth omega_BW, rad/s")
    ax.set_ylabel("phase delay tau_p, s")
    ax.set_title(f"MIL-STD-1797A bandwidth criterion, category {category}", fontsize=10)
    ax.grid(True, which="both", lw=0.3)


def _cap_axes(ax, category: str) -> None:
    (c1, c1h), (c2, c2h) = handling.CAP_LIMITS[category]
    (z1, z1h), (z2, z2h), _ = handling.DAMPING_LIMITS[category]
    ax.add_patch(_rect(z2, c2, z2h, c2h, "tab:orange"))
    ax.add_patch(_rect(z1, c1, z1h, c1h, "tab:green"))
    ax.text(z1 * 1.03, c1h * 0.6, "Level 1", color="tab:green", fontsize=9)
    ax.text(z2 * 1.03, c2h * 0.6, "Level 2", color="tab:orange", fontsize=9)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(0.1, 3.0)
    ax.set_ylim(0.01, 20.0)
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    ax.xaxis.set_major_locator(FixedLocator([0.15, 0.25, 0.35, 0.5, 1.0, 1.3, 2.0]))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("closed-loop short-period damping ratio")
    ax.set_ylabel("CAP, (rad/s^2)/g")
    ax.set_title(f"CAP and damping (MIL-F-8785C / MIL-STD-1797A), category {category}", fontsize=10)
    ax.grid(True, which="both", lw=0.3)


def _rect(x0, y0, x1, y1, colour):
    from matplotlib.patches import Rectangle

    return Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=colour, alpha=0.12, edgecolor=colour, lw=1.2)


def handling_figure(points: dict, title: str, category: str = "A", styles: dict | None = None):
    """The criterion charts with one point per controller.

    Parameters
    ----------
    points : dict
        Controller name -> an :attr:`Analysis.handling` dict (``omega_bw_rad_s``, ``tau_p_s``,
        ``short_period_zeta``, ``cap_per_s2_g``, ``identified``).
    title : str
    category : str
        The flight-phase category whose boundaries are drawn.
    styles : dict, optional
        Controller -> an object with ``colour`` and ``marker`` (:func:`pitchlab.campaign.figures.controller_styles`).
    """
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    _bandwidth_axes(ax1, category if category in handling.BANDWIDTH_LIMITS else "A")
    _cap_axes(ax2, category)
    markers = "osD^vP*Xh<>p"
    for i, (name, hq) in enumerate(points.items()):
        if not hq:
            continue
        style = styles.get(name) if styles else None
        colour = style.colour if style is not None else f"C{i % 10}"
        marker = style.marker if style is not None else markers[i % len(markers)]
        w, tau = hq.get("omega_bw_rad_s"), hq.get("tau_p_s")
        linear = w is not None and tau is not None and math.isfinite(w) and math.isfinite(tau)
        if linear:
            ax1.plot([w], [min(tau, 0.29)], marker=marker, color=colour, ls="none", ms=8, label=f"{name} (linear)")
        ident = hq.get("identified") or {}
        if "omega_bw_rad_s" in ident and (linear or hq.get("linear") is not None):  # identified alone: no linear model
            ax1.plot([ident["omega_bw_rad_s"]], [min(ident["tau_p_s"], 0.29)], marker=marker, mfc="none",
                     color=colour, ls="none", ms=11, label=f"{name} (identified)")
        z, c = hq.get("short_period_zeta"), hq.get("cap_per_s2_g")
        if z is not None and c is not None and z > 0 and c > 0:
            ax2.plot([min(max(z, 0.11), 2.9)], [min(max(c, 0.011), 19.0)], marker=marker, color=colour, ls="none",
                     ms=8, label=name)
    for ax, where in ((ax1, "upper right"), (ax2, "upper left")):
        if ax.get_legend_handles_labels()[0]:  # a controller without a linear model has no CAP point
            ax.legend(fontsize=7, loc=where)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
