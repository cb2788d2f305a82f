"""Files and screens from a flight: the time-history CSV, the metrics JSON, the response PNG,
and the one-screen summary.

Each file is written atomically (a temporary file in the same folder, then ``os.replace``),
and a flight's three files as one set (:func:`write_flight`, :mod:`pitchlab.outputs.outdir`): the
output folder is checked before anything is made, a folder that already holds results is
refused unless ``force``, and the set appears at once or not at all, so a failed or refused
run never loses what is there.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pitchlab.controllers import kind_of_spec
from pitchlab.core.errors import PitchlabError
from pitchlab.core.files import atomic_write, write_json
from pitchlab.flight.metric_catalogue import FLY, keys, metric
from pitchlab.flight.metrics import metric_set_named, run_metric_sets
from pitchlab.outputs.history import HISTORY_FILES, HISTORY_FORMATS, history_mat, history_parquet
from pitchlab.outputs.outdir import OutputFolder
from pitchlab.plants import plant_kind

HISTORY_FILE = "history.csv"
METRICS_FILE = "metrics.json"
PLOT_FILE = "response.png"
RESULT_FILES = (HISTORY_FILE, METRICS_FILE, PLOT_FILE)
CSV_FLOAT_FORMAT = "%.9g"


SITL_SUMMARY_FILE = "sitl.json"
SITL_FILES = (HISTORY_FILE, SITL_SUMMARY_FILE)
"""What ``pitchlab sitl --out DIR`` writes: the session's history and its summary."""


def every_flight_file() -> tuple[str, ...]:
    """Every file a flight's or a sitl session's folder may hold: :data:`RESULT_FILES`, the history
    in each other format and :data:`SITL_SUMMARY_FILE` (all refused as stale or overwritten
    together, so none is left stale beside another set)."""
    return RESULT_FILES + tuple(HISTORY_FILES[f] for f in HISTORY_FORMATS if f != "csv") + (SITL_SUMMARY_FILE,)




def write_history(path: Path, history) -> None:
    atomic_write(path, lambda tmp: history.to_csv(tmp, float_format=CSV_FLOAT_FORMAT))


def fault_onsets(history) -> list[tuple[str, float]]:
    """(label, time) of each fault's first switch-on."""
    onsets = []
    for column, label in (("fault_temperature", "temperature on"), ("fault_noise", "noise on")):
        on = history.index[history[column].to_numpy() > 0]
        if len(on):
            onsets.append((label, float(on[0])))
    return onsets


PLOT_DPI = 110
"""Resolution of response.png, dots per inch."""


def plot_flight(flight, path: Path | str | None = None):
    """The flight's figure: command and response, true and measured rate, elevator (or servo),
    airspeed and angle of attack (or servo voltage and current on the bench), fault onsets
    marked. Returns the :class:`matplotlib.figure.Figure`; writes it as a PNG only when given
    ``path`` (atomically, as response.png is written).

    The figure is made without pyplot, so the notebook's backend is left as it is and nothing
    needs closing: a notebook shows the returned figure, ``fig.savefig(...)`` writes it elsewhere.
    ``plot_flight(path, flight)``, the order of earlier versions, is still read.
    """
    if isinstance(flight, (str, os.PathLike)) and not isinstance(path, (str, os.PathLike, type(None))):
        flight, path = path, flight  # the earlier (path, flight) order
    fig = flight_figure(flight)
    if path is not None:
        save_figure(fig, path)
    return fig


def save_figure(fig, path: Path | str, dpi: int = PLOT_DPI) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically, with no timestamp or software tag (the same
    figure gives the same bytes); return the path."""
    path = Path(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}))
    return path


def flight_figure(flight):
    """:func:`plot_flight`'s figure, not written anywhere."""
    from matplotlib.figure import Figure

    h = flight.run.history
    t = h.index.to_numpy()
    fig = Figure(figsize=(9, 11))
    axes = fig.subplots(5, 1, sharex=True)
    ax = axes[0]
    ax.plot(t, h["theta_cmd_deg"], "k--", lw=1, label="command")
    ax.plot(t, h["theta_deg"], lw=1.5, label="true")
    ax.plot(t, h["theta_meas_deg"], lw=1, alpha=0.8, label="measured")
    if flight.settings.placement == "reference":
        ax.plot(t, h["theta_ref_deg"], lw=1, alpha=0.8, label="reference (after gyro)")
    ax.set_ylabel("pitch, deg")
    ax = axes[1]
    ax.plot(t, h["gyro_input_dps"], lw=1.2, label="gyro input (true)")
    ax.plot(t, h["gyro_output_dps"], lw=0.8, alpha=0.8, label="gyro output (measured)")
    ax.set_ylabel("rate, deg/s")
    error_axis = ax.twinx()
    error = (h["gyro_output_dps"] - h["gyro_input_dps"]).to_numpy()
    error_axis.plot(t, error, color="tab:gray", lw=0.6, alpha=0.7)
    error_axis.set_ylabel("gyro error, deg/s (grey)", fontsize=8)
    steady = error[len(error) // 20:]  # scale to the faults, not to the step's filter lag
    steady = steady[np.isfinite(steady)]
    if steady.size:
        low, high = np.percentile(steady, [0.5, 99.5])
        pad = max(high - low, 1e-3) * 0.2
        error_axis.set_ylim(low - pad, high + pad)
    for ax, (column, label, ylabel) in zip(axes[2:], plant_kind(flight.settings.plant).plot_panels):
        ax.plot(t, h[column], lw=1.2, label=label)
        ax.set_ylabel(ylabel)
    ax.set_xlabel("time, s")
    for label, time in fault_onsets(h):
        for a in axes:
            a.axvline(time, color="tab:red" if "noise" in label else "tab:orange", ls=":", lw=1)
        axes[0].annotate(label, (time, 0.02), xycoords=("data", "axes fraction"), fontsize=8,
                         rotation=90, va="bottom", ha="right")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=8)
    s = flight.settings
    status = flight.run.status if flight.run.ok else f"{flight.run.status} at {flight.run.status_time_s:.2f} s"
    fig.suptitle(f"{flight.scenario.name}: {flight.run.meta.get('controller', s.controller)} on the {s.plant}, gyro {s.gyro_preset} "
                 f"({s.placement}), seed {s.seed} - {status}", fontsize=10)
    fig.tight_layout()
    return fig


def flight_metric_sets(flight) -> dict[str, dict]:
    """The flight's metrics in every set of :data:`pitchlab.flight.metrics.METRIC_SETS`, by name."""
    return run_metric_sets(flight.run.history)


def flight_summary(flight, metric_sets: dict[str, dict] | None = None) -> dict:
    """metrics.json: :meth:`Flight.summary` (``metrics``: python-control's set, as before) with
    ``metric_sets`` ({set name: metrics}, every set) right after ``metrics``."""
    sets = flight_metric_sets(flight) if metric_sets is None else metric_sets
    out = {}
    for key, value in flight.summary().items():
        out[key] = value
        if key == "metrics":
            out["metric_sets"] = sets
    out.setdefault("metric_sets", sets)
    return out


def write_flight_files(flight, folder: Path, metric_sets: dict[str, dict] | None = None,
                       history_formats=("csv",)) -> None:
    """Write the three result files of ``flight`` into ``folder`` (a staging folder), and its
    history in each other format ``history_formats`` names (:data:`pitchlab.outputs.history.HISTORY_FORMATS`:
    history.parquet, float64 exact; history.mat, a struct ``history``); history.csv always."""
    unknown = [f for f in history_formats if f not in HISTORY_FORMATS]
    if unknown:
        raise PitchlabError(f"history format {unknown[0]!r}; allowed: {', '.join(HISTORY_FORMATS)}")
    folder = Path(folder)
    write_history(folder / HISTORY_FILE, flight.run.history)
    for fmt in dict.fromkeys(history_formats):
        if fmt != "csv":
            data = (history_parquet if fmt == "parquet" else history_mat)(flight.run.history)
            atomic_write(folder / HISTORY_FILES[fmt], lambda tmp: tmp.write_bytes(data))
    write_json(folder / METRICS_FILE, flight_summary(flight, metric_sets))
    plot_flight(flight, folder / PLOT_FILE)


def write_flight(flight, out: Path, force: bool = False, metric_sets: dict[str, dict] | None = None) -> dict[str, Path]:
    """Write the three result files of ``flight`` into ``out`` as one set (:mod:`pitchlab.outputs.outdir`:
    locked, staged, swapped in at once); return their paths."""
    with OutputFolder(out, force, RESULT_FILES) as folder:
        folder.commit(lambda stage: write_flight_files(flight, stage, metric_sets))
    return {name: Path(out) / name for name in RESULT_FILES}


def _value(m: dict, key: str, unit: bool = True) -> str:
    """``m[key]`` in its catalogue format (and unit), ``n/a`` without one."""
    return metric(key).text(m.get(key), unit)


SUMMARY_METRIC_SET = "matlab"
"""The metric set ``pitchlab fly``'s summary leads with (``--metric-set``)."""


def summary_text(flight, metric_set: str = SUMMARY_METRIC_SET, metric_sets: dict[str, dict] | None = None) -> str:
    """A one-screen summary of a flight: its step metrics in every metric set, ``metric_set``'s first.

    Every value is printed in its catalogue format and unit (:mod:`pitchlab.flight.metric_catalogue`);
    the step-metrics line shows the catalogue's ``fly`` view by label, the whole-run line each
    set's whole-run metrics by short label."""
    metric_set_named(metric_set)
    every = flight_metric_sets(flight) if metric_sets is None else metric_sets
    sets = {metric_set: every[metric_set], **{k: v for k, v in every.items() if k != metric_set}}
    s, run, m, g = flight.settings, flight.run, flight.metrics, flight.gains
    name = run.meta.get("controller", s.controller)
    lines = [f"{flight.scenario.name}: {name} on the {s.plant}, gyro '{s.gyro_preset}' ({s.placement}), seed {s.seed}"]
    status = run.status if run.ok else f"{run.status.upper()} at {run.status_time_s:.2f} s: {run.message}"
    lines.append(f"  status        {status}")
    gain_text = kind_of_spec(g, s.controller).describe(g)
    if "artefact" in run.meta:
        gain_text += f" (from {run.meta['artefact']})"
    if flight.ultimate_gain is not None:
        gain_text += f" (Ziegler-Nichols: Ku {flight.ultimate_gain.ku:.4g}, Pu {flight.ultimate_gain.pu_s:.3g} s)"
    lines.append(f"  gains         {gain_text}")
    trim = run.meta.get("trim", {})
    if "cas_kts" in trim:
        lines.append(f"  trim          theta {trim['theta_deg']:.2f} deg, {trim['cas_kts']:.0f} KCAS, "
                     f"{trim['altitude_m']:.0f} m, {trim['ambient_K']:.1f} K, throttle {trim['throttle_cmd_norm']:.3f}")
    lines.append(f"  step          {_value(m, 'initial_theta_deg', False)} -> {_value(m, 'target_theta_deg')} "
                 f"at {_value(m, 'step_time_s')}")
    lines.append(f"  step metrics  on the step window, {_value(m, 'step_time_s', False)} to "
                 f"{_value(m, 'step_window_end_s')} (before the faults), by metric set:")
    width = max(len(name) for name in sets)
    for name, ms in sets.items():
        lines.append(f"    {name:<{width}s}  " + "   ".join(f"{metric(k).label} {_value(ms, k)}" for k in keys(view=FLY)))
    for name, ms in sets.items():
        whole = [f"{metric(k).short} {_value(ms, k)}" for k in metric_set_named(name).run_keys]
        if whole:
            lines.append(f"  whole run     {name}, a scope's view: {' '.join(whole)}")
    lines.append(f"  RMSE          {_value(m, 'rmse_deg')}"
                 f" (before the faults {_value(m, 'rmse_fault_free_deg', False)}, temperature "
                 f"{_value(m, 'rmse_temperature_deg', False)}, +noise {_value(m, 'rmse_noise_deg', False)} = "
                 f"{_value(m, 'rmse_noise_pct')} of the step)")
    lines.append(f"  final 10 %    max |error| {_value(m, 'final_10pct_max_error_deg')}")
    for ex in run.excursions:
        lines.append(f"  excursion     {ex['name']}: from {ex['first_time_s']:.2f} s for {ex['duration_s']:.2f} s, "
                     f"worst {ex['worst_value']:.2f} {ex['unit']}")
    return "\n".join(lines)
