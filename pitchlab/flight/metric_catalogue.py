"""The metric catalogue: one entry per metric, read by every table, report, figure and summary.

A metric's key (``rise_time_s``), its words (``rise time``, ``rise``), its unit, the scale and
format it is shown in, the smallest difference the ranking counts, which direction is better,
the metric sets that give it and where it is shown are written here once, as a :class:`Metric`
in :data:`CATALOGUE`. The values themselves are computed in :mod:`pitchlab.flight.metrics`
(:func:`~pitchlab.flight.metrics.run_metrics` and each set's functions), which takes its key
lists from here (:func:`keys`); the campaign's tables (``metrics.csv``, ``summary.csv``),
``claims.csv``, ``results.md``, ``report.html``, its figures and ``pitchlab fly``'s summary
read their labels, units, scales, formats, resolutions and directions from here.

A new metric is one entry of :data:`CATALOGUE` plus its computation: in ``run_metrics`` for a
metric every set measures alike (:data:`COMMON`), in a set's ``whole_run`` for one of that
set's own (:data:`WHOLE_RUN`, ``sets=(NAME,)``). Its column in ``metrics.csv`` follows from the
entry's place in the catalogue; ``summary=`` ranks it in ``summary.csv``, ``views=`` shows it
in the tables and figures of :data:`VIEWS`.

The catalogue's order is ``metrics.csv``'s column order; within each kind it is the order
:func:`~pitchlab.flight.metrics.run_metrics` gives the keys in.

Resolutions are the campaign's (:mod:`pitchlab.campaign.tables`): differences smaller than a
metric's resolution are ties whatever the statistics say, about a frame for times (the
aircraft's is 8.3 ms), 0.1 % of overshoot, 0.1 deg/s, 0.001 deg, 0.01 % of the step. Without
them a metric the noise never reaches (zero spread) would separate controllers by 1e-6 s. The
campaign store keeps metrics at full float64 precision (``runs/RUN_ID.json``); only history
columns are stored at a resolution (:mod:`pitchlab.outputs.history_encoding`), and those are
not metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pitchlab.core.errors import PitchlabError

# --- what measures a metric (Metric.kind) ---------------------------------------------------

WINDOW = "window"
"""The run's windows and levels (when the step is, from what attitude to what command), measured
alike by every set: :data:`pitchlab.flight.metrics.RUN_KEYS`."""
STEP = "step"
"""Measured on the step window by each set's own definitions: every set's ``step`` gives each
(:data:`pitchlab.flight.metrics.STEP_KEYS`)."""
COMMON = "common"
"""The RMSE and final errors, measured alike by every set: :data:`pitchlab.flight.metrics.COMMON_KEYS`."""
WHOLE_RUN = "whole-run"
"""A set's own metrics over the whole run (its ``whole_run``, ``MetricSet.run_keys``): only the
sets named in ``Metric.sets`` give it."""
KINDS = (WINDOW, STEP, COMMON, WHOLE_RUN)

# --- which direction is better (Metric.better) ----------------------------------------------

LOWER = "lower"
"""Lower is better (a time, an overshoot, an error; for slew rate, as the thesis reads it, gentler)."""
HIGHER = "higher"
"""Higher is better."""
TARGET = "target"
"""Closer to ``Metric.target`` is better."""
DIRECTIONS = (LOWER, HIGHER, TARGET)

# --- where a metric is shown (Metric.views) -------------------------------------------------

THESIS = "thesis"
"""The thesis's five metrics (Tables 4.5, 5.1, 5.2): the report's headline tables and answers,
the claims' rankings, the ranks across aircraft, the first columns of results.md."""
RESULTS = "results"
"""A column of results.md's tables (:mod:`pitchlab.campaign.markdown`)."""
SWEEP = "sweep"
"""A panel of each sweep figure (:func:`pitchlab.campaign.figures.sweep_figure`)."""
FLY = "fly"
"""The step-metrics line of ``pitchlab fly``'s summary, one value per metric set
(:func:`pitchlab.outputs.flight_report.summary_text`)."""
VIEWS = (THESIS, RESULTS, SWEEP, FLY)


@dataclass(frozen=True)
class Metric:
    """One metric: what it is called, in what unit, how it is shown, ranked and measured.

    Attributes
    ----------
    key : str
        Its key in the metrics of a run (``metrics.json``, a column of ``metrics.csv``, the
        ``metric`` of ``summary.csv``); the suffix names the unit (``_s``, ``_deg``, ``_pct``,
        ``_dps``).
    label : str
        Its words, for headings, legends and sentences (``rise time``).
    short : str
        Fewer words, for narrow headings (``rise``).
    unit : str
        The unit of the value as computed and stored: ``s``, ``deg``, ``deg/s``, ``%``.
    kind : str
        What measures it: :data:`WINDOW`, :data:`STEP`, :data:`COMMON` or :data:`WHOLE_RUN`.
    description : str
        One line: what it measures, and in what unit.
    better : str or None
        :data:`LOWER`, :data:`HIGHER` or :data:`TARGET`; None for a quantity that is no figure of
        merit (a window's end, a state level), which is never ranked.
    target : float, optional
        With :data:`TARGET`: the value (in :attr:`unit`) it is best at.
    scale : float
        Display multiplier: a table shows ``value * scale`` in :attr:`display_unit`
        (1000 for a time shown in ms).
    display_unit : str, optional
        The unit of ``value * scale``; default :attr:`unit`.
    fmt : str
        Format spec of the value in :attr:`unit` (``pitchlab fly``'s summary).
    display_fmt : str, optional
        Format spec of ``value * scale`` in tables with a fixed precision (results.md);
        default :attr:`fmt`.
    resolution : float
        Differences smaller than this (in :attr:`unit`) are ties when controllers are ranked
        and claims judged (:mod:`pitchlab.campaign.tables`, :mod:`pitchlab.campaign.claims`);
        0 where none is set.
    sets : tuple of str, optional
        The metric sets that give it (names of :data:`pitchlab.flight.metrics.METRIC_SETS`);
        None, every set. Only :data:`WHOLE_RUN` metrics belong to some sets and not others.
    summary : int, optional
        Its place among the metrics of ``summary.csv`` (ranked over the seeds, the rows of each
        controller in this order); None, not summarised.
    views : tuple of str
        Where else it is shown: names of :data:`VIEWS`.
    """

    key: str
    label: str
    short: str
    unit: str
    kind: str
    description: str = ""
    better: str | None = None
    target: float | None = None
    scale: float = 1.0
    display_unit: str | None = None
    fmt: str = ".4g"
    display_fmt: str | None = None
    resolution: float = 0.0
    sets: tuple[str, ...] | None = None
    summary: int | None = None
    views: tuple[str, ...] = ()

    def __post_init__(self):
        problems = []
        if self.kind not in KINDS:
            problems.append(f"kind {self.kind!r} (allowed: {', '.join(KINDS)})")
        if self.better is not None and self.better not in DIRECTIONS:
            problems.append(f"better {self.better!r} (allowed: {', '.join(DIRECTIONS)} or None)")
        if (self.better == TARGET) != (self.target is not None):
            problems.append("a target goes with better=TARGET, and only with it")
        if (self.kind == WHOLE_RUN) != (self.sets is not None):
            problems.append("sets name the sets of a whole-run metric, and only of one")
        if self.sets is not None and not self.sets:
            problems.append("sets is empty")
        unknown = [v for v in self.views if v not in VIEWS]
        if unknown:
            problems.append(f"views {unknown} (allowed: {', '.join(VIEWS)})")
        if (self.summary is not None or self.views) and self.better is None:
            problems.append("a summarised or shown metric needs a direction (better)")
        if THESIS in self.views and self.summary is None:
            problems.append("a thesis metric is summarised")
        if problems:
            raise PitchlabError(f"metric {self.key!r}: " + "; ".join(problems))

    @property
    def shown_unit(self) -> str:
        """The unit of ``value * scale`` (:attr:`display_unit`, else :attr:`unit`)."""
        return self.unit if self.display_unit is None else self.display_unit

    @property
    def heading(self) -> str:
        """``label, unit`` of a table column or an axis (``rise time, ms``)."""
        return f"{self.label}, {self.shown_unit}" if self.shown_unit else self.label

    @property
    def short_heading(self) -> str:
        """``short, unit`` of a narrow column (``rise, ms``)."""
        return f"{self.short}, {self.shown_unit}" if self.shown_unit else self.short

    def text(self, value, unit: bool = True) -> str:
        """``value`` (in :attr:`unit`) in :attr:`fmt`, with the unit unless ``unit`` is False;
        ``n/a`` for None or a value that is not finite."""
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return "n/a"
        text = format(value, self.fmt)
        return f"{text} {self.unit}" if unit and self.unit else text

    def display(self, value: float) -> str:
        """``value`` (in :attr:`unit`) scaled and formatted for a fixed-precision table
        (:attr:`display_fmt`), without the unit (the heading has it)."""
        return format(value * self.scale, self.fmt if self.display_fmt is None else self.display_fmt)

    def merit(self, values):
        """``values`` (in :attr:`unit`; a float, an array or a Series) made lower-is-better:
        themselves for :data:`LOWER` (the same object), negated for :data:`HIGHER`, the distance
        to :attr:`target` for :data:`TARGET`; NaN stays NaN. PitchlabError for a metric without
        a direction."""
        if self.better == LOWER:
            return values
        if self.better == HIGHER:
            return -values
        if self.better == TARGET:
            return abs(values - self.target)
        raise PitchlabError(f"metric {self.key!r} has no direction: it is not ranked")


def _entries(*metrics: Metric) -> dict[str, Metric]:
    out: dict[str, Metric] = {}
    for m in metrics:
        if m.key in out:
            raise PitchlabError(f"metric {m.key!r} is in the catalogue twice")
        out[m.key] = m
    places = [m.summary for m in metrics if m.summary is not None]
    if len(set(places)) != len(places):
        raise PitchlabError("two metrics share a summary place")
    return out


_ALL = (THESIS, RESULTS, SWEEP, FLY)

CATALOGUE: dict[str, Metric] = _entries(
    # the step and the windows (every set alike)
    Metric("step_time_s", "step time", "step", "s", WINDOW, fmt=".2f",
           description="time of the step: the first sample where the command leaves the initial attitude, s"),
    Metric("initial_theta_deg", "initial attitude", "from", "deg", WINDOW, fmt=".2f",
           description="the attitude just before the step (y0), deg"),
    Metric("target_theta_deg", "target attitude", "to", "deg", WINDOW, fmt=".2f",
           description="the command just after the step (r), deg"),
    # the step window, by each set's definitions
    Metric("rise_time_s", "rise time", "rise", "s", STEP, better=LOWER, scale=1000.0, display_unit="ms",
           fmt=".3f", display_fmt=".1f", resolution=0.01, summary=1, views=_ALL,
           description="from 10 % to 90 % of the step (the set's levels), s"),
    Metric("overshoot_pct", "overshoot", "overshoot", "%", STEP, better=LOWER, fmt=".2f", resolution=0.1,
           summary=2, views=_ALL, description="the largest excursion past the final level, % of the step"),
    Metric("peak_time_s", "peak time", "peak", "s", STEP, better=LOWER, fmt=".3f", resolution=0.01,
           description="time of the largest value (the overshoot's instant) from the step, s"),
    Metric("settling_time_s", "settling time", "settling", "s", STEP, better=LOWER, fmt=".3f", resolution=0.01,
           summary=3, views=_ALL, description="until the response stays within 2 % of the step, s"),
    Metric("slew_rate_dps", "slew rate", "slew", "deg/s", STEP, better=LOWER, fmt=".1f", resolution=0.1,
           summary=4, views=_ALL,
           description="the attitude's rate of change (the set says which), deg/s; gentler is better"),
    # the errors (every set alike)
    Metric("rmse_deg", "RMSE", "RMSE", "deg", COMMON, better=LOWER, fmt=".3f", resolution=0.001, summary=5,
           views=(THESIS, RESULTS, SWEEP), description="RMS of attitude - command from the step to the end, deg"),
    Metric("rmse_fault_free_deg", "RMSE before the faults", "RMSE fault-free", "deg", COMMON, better=LOWER,
           fmt=".3f", description="RMS of attitude - command after the step, before any fault, deg"),
    Metric("rmse_temperature_deg", "RMSE with the temperature fault", "RMSE temperature", "deg", COMMON,
           better=LOWER, fmt=".3f",
           description="RMS of attitude - command with the temperature fault on, the noise off, deg"),
    Metric("rmse_noise_deg", "RMSE with the noise on", "RMSE noise", "deg", COMMON, better=LOWER, fmt=".3f",
           resolution=0.001, summary=7, views=(SWEEP,),
           description="RMS of attitude - command with the noise on (and the temperature fault), deg"),
    Metric("rmse_noise_pct", "RMSE with the noise on", "RMSE noise", "%", COMMON, better=LOWER,
           display_unit="% of step", fmt=".2f", resolution=0.01, summary=8, views=(RESULTS,),
           description="rmse_noise_deg in % of the step |r - y0|, comparable across amplitudes"),
    Metric("final_10pct_max_error_deg", "final 10 % max error", "final 10 % max error", "deg", COMMON,
           better=LOWER, fmt=".3f", resolution=0.001, summary=6, views=(RESULTS,),
           description="the largest |attitude - command| over the last 10 % of the run's samples, deg"),
    Metric("final_10pct_mean_error_deg", "final 10 % mean error", "final 10 % mean error", "deg", COMMON,
           better=LOWER, fmt=".3f",
           description="the mean |attitude - command| over the last 10 % of the run's samples, deg"),
    # the windows' ends
    Metric("step_window_end_s", "end of the step window", "window end", "s", WINDOW, fmt=".2f",
           description="the first fault onset or command change after the step (else the run's end), s"),
    Metric("end_time_s", "end of the run", "end", "s", WINDOW, fmt=".2f", description="the run's last sample, s"),
    # MATLAB's scope over the whole run
    Metric("scope_rise_time_s", "scope rise time", "rise", "s", WHOLE_RUN, better=LOWER, scale=1000.0,
           display_unit="ms", fmt=".3f", display_fmt=".1f", sets=("matlab",),
           description="MATLAB's risetime of the whole run, faults included, s"),
    Metric("scope_overshoot_pct", "scope overshoot", "overshoot", "%", WHOLE_RUN, better=LOWER, fmt=".2f",
           sets=("matlab",), description="MATLAB's overshoot of the whole run, % of the state levels' difference"),
    Metric("scope_settling_time_s", "scope settling time", "settling", "s", WHOLE_RUN, better=LOWER, fmt=".3f",
           sets=("matlab",), description="MATLAB's settlingtime of the whole run, from its 50 % crossing, s"),
    Metric("scope_slew_rate_dps", "scope slew rate", "slew", "deg/s", WHOLE_RUN, better=LOWER, fmt=".1f",
           sets=("matlab",), description="MATLAB's slewrate of the whole run (mean slope 10-90 %), deg/s"),
    Metric("state_low_deg", "low state level", "low level", "deg", WHOLE_RUN, fmt=".3f", sets=("matlab",),
           description="the whole run's low state level (statelevels' histogram), deg"),
    Metric("state_high_deg", "high state level", "high level", "deg", WHOLE_RUN, fmt=".3f", sets=("matlab",),
           description="the whole run's high state level (statelevels' histogram), deg"),
)
"""Every metric, by key, in ``metrics.csv``'s column order."""


def metric(key: str) -> Metric:
    """The catalogue's entry for ``key``; PitchlabError for a key it does not hold."""
    try:
        return CATALOGUE[key]
    except (KeyError, TypeError):
        raise PitchlabError(f"metric {key!r} is not in the catalogue (pitchlab/flight/metric_catalogue.py)") from None


def keys(kind: str | None = None, view: str | None = None, metric_set: str | None = None) -> tuple[str, ...]:
    """The catalogue's keys, in its order, of ``kind`` (any if None), shown in ``view`` (any if
    None) and given by ``metric_set`` (a set's name; any if None)."""
    return tuple(m.key for m in CATALOGUE.values()
                 if (kind is None or m.kind == kind) and (view is None or view in m.views)
                 and (metric_set is None or m.sets is None or metric_set in m.sets))


def whole_run_keys(metric_set: str) -> tuple[str, ...]:
    """The :data:`WHOLE_RUN` keys of the set named ``metric_set``, in the catalogue's order
    (``MetricSet.run_keys``)."""
    return keys(WHOLE_RUN, metric_set=metric_set)


def summary_keys() -> tuple[str, ...]:
    """The summarised metrics (``summary.csv``), in the order of their :attr:`Metric.summary`."""
    return tuple(m.key for m in sorted((m for m in CATALOGUE.values() if m.summary is not None),
                                       key=lambda m: m.summary))


def merit(key: str, values):
    """:meth:`Metric.merit` of the metric ``key``: ``values`` made lower-is-better."""
    return metric(key).merit(values)


def lower_is_better(keys_: tuple[str, ...]) -> bool:
    """Whether lower is better for every one of ``keys_``."""
    return all(metric(k).better == LOWER for k in keys_)
