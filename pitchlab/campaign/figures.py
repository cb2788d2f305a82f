"""A campaign's figures: the overlays of every controller's attitude and the sweeps' metric curves.

Every figure is a PNG at print resolution (:data:`DPI`) and, where asked (``compare --svg``),
an SVG of the same matplotlib figure, both byte-reproducible (no software, creator or date in
their metadata, a fixed ``svg.hashsalt``), so the same campaign gives the same files.

- :func:`overlay_figure`: one case on one plant; per thesis group the attitude and, below it,
  the tracking error; the faulted runs on the left and the fault-free runs beside them; each
  controller's mean over the seeds with its band (min to max over the seeds), a colour, line
  style and marker of its own (:func:`controller_styles`), the command dashed, the fault
  onsets marked.
- :func:`sweep_figure`: one sweep (cases ``SWEEP[param=value]``, :func:`pitchlab.flight.sweeps.load_sweep`)
  on one plant; a panel per metric against the swept parameter, one line per controller with
  its 95 % interval over the seeds as a band (faulted runs, one metric set).
"""

from __future__ import annotations

import io
import math
import multiprocessing
import os
import re
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pitchlab.campaign.tables import GROUPS, SET_COLUMN, group_of
from pitchlab.core.blas import restore_environment, single_threaded_blas
from pitchlab.execution.context import quiet_signals
from pitchlab.flight.metric_catalogue import SWEEP, keys, metric as metric_entry

DPI = 300
"""Resolution of the PNG figures (print)."""
SWEEP_METRICS = keys(view=SWEEP)
"""A sweep figure's panels (the catalogue's ``sweep`` view): the thesis's five metrics, then the
error once the noise is on. Each panel's title, axis label and scale are its catalogue entry's."""
GROUP_WORDS = {"base": "the five base controllers (Table 4.5)", "optimised": "the six optimised variants "
               "(Tables 5.1/5.2)", "other": "other controllers"}
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
            "tab:olive", "tab:cyan", "tab:gray", "navy", "darkgoldenrod")
_LINESTYLES = ("-", (0, (6, 2)), "-.", (0, (1, 1.5)), (0, (4, 1.5, 1, 1.5, 1, 1.5)), (0, (8, 2, 2, 2)))
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "h", "p")
_SWEEP_CASE = re.compile(r"^(?P<stem>.+)\[(?P<parameter>[^=\]]+)=(?P<label>[^\]]+)\](?P<suffix>@.+)?$")


@dataclass(frozen=True)
class Style:
    colour: str
    linestyle: object
    marker: str


def controller_styles(controllers) -> dict[str, Style]:
    """A colour, line style and marker per controller, in the order given: controllers that
    overlap stay apart in print and in grey."""
    return {c: Style(_COLOURS[i % len(_COLOURS)], _LINESTYLES[i % len(_LINESTYLES)], _MARKERS[i % len(_MARKERS)])
            for i, c in enumerate(dict.fromkeys(controllers))}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render(fig, svg: bool = False) -> tuple[bytes, bytes | None]:
    """(PNG at :data:`DPI`, SVG or None) of ``fig``, both without metadata that changes between
    runs; the SVG only with ``svg``. Closes ``fig``."""
    plt = _pyplot()
    png, vector = io.BytesIO(), io.BytesIO()
    with plt.rc_context({"svg.hashsalt": "pitchlab", "svg.fonttype": "path"}):
        fig.savefig(png, dpi=DPI, format="png", metadata={"Software": None})
        if svg:
            fig.savefig(vector, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    return png.getvalue(), vector.getvalue() if svg else None


def seed_band(histories: dict[int, pd.DataFrame], column: str = "theta_deg") -> pd.DataFrame:
    """``column`` over the seeds of one controller and condition: ``mean``, ``low`` (min), ``high``
    (max) and ``n`` (seeds with a value) at each time, on the union of the seeds' times."""
    frames = [h[column] for _, h in sorted(histories.items())]
    index = frames[0].index
    if not all(f.index.equals(index) for f in frames[1:]):  # seeds on different times: aligned by pandas
        frame = pd.concat(dict(enumerate(frames)), axis=1)
        return pd.DataFrame({"mean": frame.mean(axis=1), "low": frame.min(axis=1), "high": frame.max(axis=1),
                             "n": frame.notna().sum(axis=1)})
    values = np.vstack([f.to_numpy(dtype=float) for f in frames])  # seed by time
    return pd.DataFrame(_band_columns(values), index=index)


def _band_columns(values: np.ndarray) -> dict[str, np.ndarray]:
    """Mean, min, max and count over the rows of ``values`` (NaN skipped), as pandas' DataFrame
    ``mean``/``min``/``max``/``notna().sum()`` across columns compute them."""
    valid = ~np.isnan(values)
    n = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(valid, values, 0.0).sum(axis=0) / n
        low = np.where(valid, values, np.inf).min(axis=0)
        high = np.where(valid, values, -np.inf).max(axis=0)
    empty = n == 0
    mean[empty] = low[empty] = high[empty] = np.nan
    return {"mean": mean, "low": low, "high": high, "n": n}


PLOT_POINTS = 1200
"""Most points drawn per line: about a pixel each across a panel at :data:`DPI`."""


def thin(band: pd.DataFrame, points: int = PLOT_POINTS) -> pd.DataFrame:
    """``band`` (:func:`seed_band`) in at most ``points`` blocks of consecutive times: each
    block's first time, the mean of its means, its lowest low and highest high (the envelope
    is kept, so no noise peak is lost)."""
    n = len(band)
    if n <= points:
        return band
    block = np.arange(n) * points // n
    starts = np.flatnonzero(np.diff(block, prepend=-1))
    # the means' mean is pandas' group mean (its compensated sum); the envelope is order-free
    mean = band["mean"].groupby(block).mean().to_numpy()
    low = np.fmin.reduceat(band["low"].to_numpy(dtype=float), starts)
    high = np.fmax.reduceat(band["high"].to_numpy(dtype=float), starts)
    return pd.DataFrame({"mean": mean, "low": low, "high": high, "n": np.minimum.reduceat(band["n"].to_numpy(), starts)},
                        index=pd.Index(band.index.to_numpy()[starts], name="t"))


def overlay_figure(runs: dict[tuple[str, str], dict[int, pd.DataFrame]], onsets: list[tuple[str, float]],
                   title: str, styles: dict[str, Style] | None = None, svg: bool = False) -> tuple[bytes, bytes | None]:
    """(PNG, SVG or None: :func:`render`) of one case: ``runs`` maps (controller, condition) to its
    histories by seed index; ``onsets`` the faults' (label, time) (:func:`.report.fault_onsets`).

    Per thesis group two rows: the attitude, and the tracking error (attitude - command) on a
    scale set by the error once the step is over (after the first fault onset, or the run's
    second half), where the faults and the seeds' noise show."""
    plt = _pyplot()
    controllers = list(dict.fromkeys(c for c, _ in runs))
    styles = styles or controller_styles(controllers)
    conditions = [k for k in ("faulted", "fault-free") if any(cond == k for _, cond in runs)]
    groups = [g for g in list(GROUPS) + ["other"] if any(group_of(c) == g for c in controllers)]
    n_seeds = max((len(v) for v in runs.values()), default=0)
    fig, axes = plt.subplots(2 * len(groups), len(conditions), figsize=(6.2 * len(conditions), 5.6 * len(groups)),
                             sharex=True, sharey="row", squeeze=False,
                             gridspec_kw={"height_ratios": [1.6, 1.0] * len(groups)})
    for gi, g in enumerate(groups):
        mine = [c for c in controllers if group_of(c) == g]
        late_error = 0.0
        for col, condition in enumerate(conditions):
            ax, ax_err = axes[2 * gi, col], axes[2 * gi + 1, col]
            command_drawn = False
            for i, c in enumerate(mine):
                seeds = runs.get((c, condition))
                if not seeds:
                    continue
                h0 = next(iter(seeds.values()))
                band = thin(seed_band(seeds))
                error = thin(seed_band({k: h.assign(error_deg=h["theta_deg"] - h["theta_cmd_deg"])
                                        for k, h in seeds.items()}, "error_deg"))
                t = band.index.to_numpy(dtype=float)
                late = t >= (min(t_ for _, t_ in onsets) if onsets else t[0] + 0.5 * (t[-1] - t[0]))
                if late.any():
                    late_error = max(late_error, float(np.nanmax(np.abs(error[["low", "high"]].to_numpy()[late]))))
                if not command_drawn:
                    cmd = h0["theta_cmd_deg"].iloc[::max(1, len(h0) // PLOT_POINTS)]
                    ax.plot(cmd.index, cmd.to_numpy(), color="k", ls="--", lw=0.9, label="command")
                    ax_err.axhline(0.0, color="k", ls="--", lw=0.9)
                    command_drawn = True
                st = styles[c]
                every = max(1, len(t) // 10)
                marks = (min(i * every // max(len(mine), 1), len(t) - 1), every)
                for axis, b in ((ax, band), (ax_err, error)):
                    if (b["high"] - b["low"]).max() > 0:
                        axis.fill_between(t, b["low"].to_numpy(), b["high"].to_numpy(), color=st.colour, alpha=0.18,
                                          lw=0)
                    axis.plot(t, b["mean"].to_numpy(), color=st.colour, ls=st.linestyle, lw=1.2, marker=st.marker,
                              ms=4, markevery=marks, label=f"{c} (n={len(seeds)})")
            for axis in (ax, ax_err):
                if condition == "faulted":
                    for label, time in onsets:
                        axis.axvline(time, color="tab:red" if "noise" in label else "tab:orange", ls=":", lw=1.2)
                axis.grid(True, alpha=0.3)
            if condition == "faulted":
                for label, time in onsets:
                    ax.annotate(label, (time, 0.02), xycoords=("data", "axes fraction"), fontsize=7, rotation=90,
                                va="bottom", ha="right")
            ax.set_title(f"{GROUP_WORDS[g]}, {condition}", fontsize=9)
            if col == 0:
                ax.set_ylabel("pitch attitude, deg")
                ax_err.set_ylabel("attitude - command, deg")
            ax.legend(loc="best", fontsize=7, ncol=2)
        if late_error > 0:
            axes[2 * gi + 1, 0].set_ylim(-1.3 * late_error, 1.3 * late_error)
    for ax in axes[-1]:
        ax.set_xlabel("time, s")
    band_words = "mean over the seeds, band: min to max" if n_seeds > 1 else "one seed"
    fig.suptitle(f"{title}\n({band_words}; lower panels: the error, scaled to it after the step)", fontsize=10)
    fig.tight_layout()
    return render(fig, svg)


OVERLAY_COLUMNS = ("theta_deg", "theta_cmd_deg")
"""The history columns an overlay draws (all a render process is sent)."""
RENDER_PROCESSES = 2
"""Processes that draw a campaign's figures side by side (the campaign's two cores, shared
with its runs while they fly); each figure is drawn by the same code on the same data, so the
bytes do not depend on how many there are."""


class RenderPool:
    """``processes`` spawned processes that draw figures (single-threaded BLAS), started at
    construction: each imports matplotlib and the figures' modules at once (about 1.0 s), so
    that this start-up overlaps the caller's own work (a campaign's design step and runs).

    :meth:`submit` a module-level function and its arguments (they must pickle); a future
    back. A context manager: leaving it without an error, the processes end in the background
    (the caller has what it waited for); with one, those not started are dropped.
    """

    def __init__(self, processes: int = RENDER_PROCESSES):
        saved = single_threaded_blas()  # read by each spawned interpreter as it starts
        try:
            self._pool = ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_end_with_parent, initargs=(os.getpid(),))
            for _ in range(processes):  # one task each while none is idle: every process is spawned now
                self._pool.submit(_import_pyplot)
        finally:
            restore_environment(saved)

    def submit(self, fn, *args):
        return self._pool.submit(fn, *args)

    def close(self, cancel: bool = False, wait: bool = True) -> None:
        """Stop the processes once the submitted figures are drawn (``cancel``: drop those not
        started); ``wait``: until they have ended."""
        self._pool.shutdown(wait=wait, cancel_futures=cancel)

    def __enter__(self) -> "RenderPool":
        return self

    def __exit__(self, kind, value, tb) -> None:
        self.close(cancel=kind is not None, wait=kind is not None)


def _end_with_parent(parent_pid: int, every_s: float = 0.25) -> None:
    """In a render process: Ctrl-C is the campaign's to handle (it stops the pool), not this
    process's; and end it when ``parent_pid`` is no longer its parent (the campaign was killed).
    A process waiting for work would otherwise wait for ever: each one holds the write end of the
    pool's queue, so none ever reads its end of file."""
    quiet_signals()
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(every_s)
        os._exit(0)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()


def _import_pyplot() -> None:
    _pyplot()


def overlay_figures(jobs: list[tuple], processes: int = RENDER_PROCESSES) -> list[tuple[bytes, bytes | None]]:
    """:func:`overlay_figure` of each of ``jobs`` (its arguments), in order: in a
    :class:`RenderPool` of ``processes`` when there are two jobs or more, else here."""
    jobs = [(overlay_data(runs), *rest) for runs, *rest in jobs]
    if processes < 2 or len(jobs) < 2:
        return [overlay_figure(*job) for job in jobs]
    with RenderPool(min(processes, len(jobs))) as pool:
        return [f.result() for f in [pool.submit(_overlay_job, job) for job in jobs]]


def overlay_data(runs: dict) -> dict:
    """``runs`` (:func:`overlay_figure`'s) with only the :data:`OVERLAY_COLUMNS` of each history."""
    return {key: {seed: h[list(OVERLAY_COLUMNS)] for seed, h in seeds.items()} for key, seeds in runs.items()}


def _overlay_job(job: tuple) -> tuple[bytes, bytes | None]:
    return overlay_figure(*job)


@dataclass(frozen=True)
class SweepPoint:
    stem: str
    parameter: str
    label: str
    suffix: str = ""

    @property
    def value(self) -> float:
        try:
            return float(self.label)
        except ValueError:
            return math.nan


def sweep_point(case: str) -> SweepPoint | None:
    """The sweep, parameter and value of a sweep case ``STEM[PARAM=VALUE]`` (``@AIRCRAFT`` kept
    as ``suffix``), or None for any other case."""
    m = _SWEEP_CASE.match(case)
    if m is None:
        return None
    return SweepPoint(m["stem"], m["parameter"], m["label"], m["suffix"] or "")


def sweeps_of(summary: pd.DataFrame) -> dict[tuple[str, str, str, str], list[str]]:
    """(plant, stem, parameter, suffix) -> its cases in order of the swept value, for every
    sweep with at least two points."""
    out: dict = {}
    for plant, case in dict.fromkeys(zip(summary["plant"], summary["case"])):
        p = sweep_point(case)
        if p is not None:
            out.setdefault((plant, p.stem, p.parameter, p.suffix), []).append(case)
    return {k: sorted(v, key=lambda c: sweep_point(c).value) for k, v in out.items() if len(v) >= 2}


def sweep_frame(summary: pd.DataFrame, plant: str, cases: list[str], metric_set: str,
                metrics=SWEEP_METRICS) -> pd.DataFrame:
    """The faulted rows of one sweep in ``metric_set``, with the swept ``value`` (SI, as the sweep file gives it)."""
    part = summary[(summary["plant"] == plant) & summary["case"].isin(cases) & (summary["condition"] == "faulted")
                   & (summary[SET_COLUMN] == metric_set) & summary["metric"].isin(metrics)]
    return part.assign(value=[sweep_point(c).value for c in part["case"]])


def sweep_figure(frame: pd.DataFrame, parameter: str, title: str, styles: dict[str, Style] | None = None,
                 metrics=SWEEP_METRICS, svg: bool = False) -> tuple[bytes, bytes | None]:
    """(PNG, SVG or None: :func:`render`): each metric of ``frame`` (:func:`sweep_frame`) against the swept value, a line
    per controller with its 95 % interval as a band."""
    plt = _pyplot()
    controllers = list(dict.fromkeys(frame["controller"]))
    styles = styles or controller_styles(controllers)
    ncols = 3
    nrows = math.ceil(len(metrics) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.3 * ncols, 3.2 * nrows), sharex=True, squeeze=False)
    for ax, metric in zip(axes.flat, metrics):
        entry = metric_entry(metric)
        words, scale = entry.label, entry.scale
        for c in controllers:
            r = frame[(frame["controller"] == c) & (frame["metric"] == metric)].sort_values("value")
            if r.empty:
                continue
            st = styles[c]
            x = r["value"].to_numpy(dtype=float)
            low, high = (r["ci95_low"].to_numpy(dtype=float) * scale, r["ci95_high"].to_numpy(dtype=float) * scale)
            if np.any(np.isfinite(low) & (high > low)):
                ax.fill_between(x, low, high, color=st.colour, alpha=0.18, lw=0)
            ax.plot(x, r["mean"].to_numpy(dtype=float) * scale, color=st.colour, ls=st.linestyle, marker=st.marker,
                    ms=4, lw=1.2, label=c)
        _flat_axis(ax)
        ax.set_title(words, fontsize=9)
        ax.set_ylabel(entry.heading, fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(metrics):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(parameter)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=8, frameon=False)
    fig.suptitle(f"{title}\n(faulted runs, mean over the seeds, band: 95 % interval)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return render(fig, svg)


def _flat_axis(ax) -> None:
    """Plain tick labels (no offset), and a readable span when every value is (nearly) the same."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    low, high = ax.get_ylim()
    middle = 0.5 * (low + high)
    if high - low < 1e-6 * max(1.0, abs(middle)):
        half = max(0.05 * abs(middle), 1e-3)
        ax.set_ylim(middle - half, middle + half)


@dataclass
class CampaignFigures:
    """What :func:`campaign_figures` made: ``files`` (name in the campaign folder -> bytes),
    the PNGs the report embeds, and the fault-cost rows (:func:`.report.phase_costs`)."""

    files: dict[str, bytes] = field(default_factory=dict)
    overlays: dict[tuple[str, str], bytes] = field(default_factory=dict)
    sweeps: dict[tuple[str, str, str, str], bytes] = field(default_factory=dict)
    rank_maps: dict[tuple[str, str], bytes] = field(default_factory=dict)
    fault_costs: pd.DataFrame | None = None
