"""The rank map that opens a campaign's report: one picture per case.

Rows are the controllers, in the order of the report's tables and grouped as they are ranked
(the thesis's base controllers, its optimised variants, any others); columns are the thesis's
five metrics. A cell's colour is the controller's rank within its group, darkest for rank 1;
its text is the mean over the seeds in the metric's display unit and format, and the rank
(``#2=``: shared within the noise). The winners of each metric in each group (rank 1, several
when it is shared) are framed and bold. Headings give each metric's label, unit, which
direction is better and the resolution below which two controllers tie, all from the metric
catalogue (:mod:`pitchlab.flight.metric_catalogue`).

Nothing is ranked here: ranks, shared ranks and means are ``summary.csv``'s
(:func:`.tables.summary_table`), read as they are. :func:`rank_map_data` and :func:`layout`
are plain data (tested without matplotlib); :func:`rank_map_figure` draws them. The figure is
sized from the counts, so that at :data:`PX_PER_INCH` it is at most :data:`MAX_WIDTH_PX` wide
with any number of controllers, and a row stays readable with twenty of them.
"""

from __future__ import annotations

import math
import re
import struct
import textwrap
from dataclasses import dataclass

import pandas as pd

from pitchlab.campaign import figures
from pitchlab.campaign.tables import GROUPS, SET_COLUMN, SUMMARY_METRICS, rank_label
from pitchlab.core.names import slug
from pitchlab.flight.metric_catalogue import HIGHER, LOWER, TARGET
from pitchlab.flight.metric_catalogue import metric as metric_entry

PX_PER_INCH = 100
"""CSS pixels per figure inch in the report (the PNG has :data:`.figures.DPI` dots per inch)."""
MAX_WIDTH_PX = 1320
"""Widest a rank map is shown: the report's column (1360 px less its padding)."""
GROUP_TITLES = {"base": "base controllers (Table 4.5 layout)",
                "optimised": "optimised variants (Tables 5.1/5.2 layout)", "other": "other controllers"}
BEST_RGB, WORST_RGB = (0.031, 0.318, 0.612), (0.937, 0.953, 1.0)
"""Cell colours of rank 1 and of the last rank of a group (a blue ramp, readable in grey)."""
NO_VALUE_RGB = (0.85, 0.85, 0.85)
WINNER_RGB = (0.851, 0.373, 0.008)
"""The frame of a winner's cell."""

# sizes, inches (a figure inch is PX_PER_INCH CSS pixels) and points
VALUE_PT, HEADER_PT, TITLE_PT, GROUP_PT = 9.0, 8.0, 9.5, 8.0
CHAR_IN = 0.64 * VALUE_PT / 72
"""A character's width at :data:`VALUE_PT` (DejaVu Sans's digits are 0.64 em)."""
ROW_IN, GROUP_ROW_IN, HEADER_IN, TITLE_LINE_IN, MARGIN_IN = 0.30, 0.26, 0.56, 0.19, 0.08
COLUMN_IN, MIN_COLUMN_IN = 1.32, 0.95
LABEL_MIN_IN, LABEL_MAX_IN = 1.1, 2.8


@dataclass(frozen=True)
class Cell:
    """One controller's cell for one metric: rank and shared rank as the table has them,
    ``text`` the mean in the catalogue's display unit and format (``-``: no value)."""

    controller: str
    metric: str
    rank: int
    shared: bool
    has_value: bool
    text: str
    shade: float
    """0 for rank 1, 1 for the group's last place."""
    winner: bool

    @property
    def label(self) -> str:
        return f"#{rank_label(self.rank, self.shared)}" if self.has_value else ""


@dataclass(frozen=True)
class Column:
    metric: str
    heading: str
    better: str
    ties: str


@dataclass(frozen=True)
class RankMap:
    """The data of one case's rank map: ``groups`` (group, its controllers in table order),
    ``columns`` and ``cells`` (controller, metric) -> :class:`Cell`."""

    plant: str
    case: str
    metric_set: str
    groups: tuple[tuple[str, tuple[str, ...]], ...]
    columns: tuple[Column, ...]
    cells: dict
    n_seeds: int

    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(c for _, members in self.groups for c in members)

    def winners(self, metric: str, group: str) -> list[str]:
        """The controllers of ``group`` framed on ``metric``, in table order."""
        members = dict(self.groups)[group]
        return [c for c in members if self.cells[(c, metric)].winner]


def _display(entry, value: float) -> str:
    text = entry.display(value)
    return text.lstrip("-") if re.fullmatch(r"-0\.?0*", text) else text  # no "-0.0"


def better_words(entry) -> str:
    """Which direction is better, from the catalogue entry."""
    if entry.better == LOWER:
        return "lower is better"
    if entry.better == HIGHER:
        return "higher is better"
    if entry.better == TARGET:
        return f"closest to {format(entry.target * entry.scale, 'g')} is best"
    return "not ranked"


def tie_words(entry) -> str:
    """What ties: the catalogue's resolution in the display unit, or the noise alone."""
    if entry.resolution > 0:
        return f"ties within {format(entry.resolution * entry.scale, 'g')} {entry.shown_unit}".rstrip()
    return "ties within the noise"


def shade(rank: int, n: int) -> float:
    """0 (rank 1) to 1 (rank ``n``, the last place of a group of ``n``)."""
    return 0.0 if n <= 1 else min(1.0, max(0.0, (rank - 1) / (n - 1)))


def cell_colour(cell: Cell) -> tuple[float, float, float]:
    if not cell.has_value:
        return NO_VALUE_RGB
    return tuple(b + cell.shade * (w - b) for b, w in zip(BEST_RGB, WORST_RGB))


def text_colour(rgb) -> str:
    """Black or white, whichever reads on ``rgb`` (its relative luminance, sRGB)."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    luminance = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    return "white" if luminance < 0.14 else "black"


def rank_map_data(part: pd.DataFrame, metrics=SUMMARY_METRICS) -> RankMap:
    """The rank map of one case from its ``summary.csv`` rows (``part``: one plant, case,
    condition and metric set), its ranks as they are.

    A winner is a controller ranked 1 with a value (the report's answers name the same); a
    controller without a value (every run unsettled or failed) has a grey cell and ``-``."""
    part = part[part["metric"].isin(metrics)]
    plants, cases, sets = (list(dict.fromkeys(part[k])) for k in ("plant", "case", SET_COLUMN))
    if len(plants) != 1 or len(cases) != 1 or len(sets) != 1 or part["condition"].nunique() != 1:
        raise ValueError("a rank map is of one plant, case, condition and metric set")
    groups = []
    for g in [g for g in list(GROUPS) + ["other"] if (part["group"] == g).any()]:
        groups.append((g, tuple(dict.fromkeys(part.loc[part["group"] == g, "controller"]))))
    columns, cells = [], {}
    for m in metrics:
        entry = metric_entry(m)
        columns.append(Column(m, entry.heading, better_words(entry), tie_words(entry)))
        for g, members in groups:
            for c in members:
                r = part[(part["controller"] == c) & (part["metric"] == m)]
                if r.empty:
                    cells[(c, m)] = Cell(c, m, len(members), False, False, "-", 1.0, False)
                    continue
                r = r.iloc[0]
                mean, rank = float(r["mean"]), int(r["rank"])
                value = math.isfinite(mean)
                cells[(c, m)] = Cell(c, m, rank, bool(r["rank_shared"]), value,
                                     _display(entry, mean) if value else "-", shade(rank, len(members)),
                                     value and rank == 1)
    n_seeds = int(part["n_runs"].max()) if len(part) else 0
    return RankMap(plants[0], cases[0], sets[0], tuple(groups), tuple(columns), cells, n_seeds)


@dataclass(frozen=True)
class Layout:
    """Where everything of a rank map goes, in figure inches from the top left."""

    width_in: float
    height_in: float
    label_in: float
    column_in: float
    title: tuple[str, ...]
    header_top_in: float
    rows: tuple[tuple[str, str, float], ...]
    """(``group`` or ``controller``, its name, top of its row)."""

    @property
    def width_px(self) -> int:
        return math.ceil(self.width_in * PX_PER_INCH)

    @property
    def height_px(self) -> int:
        return math.ceil(self.height_in * PX_PER_INCH)


def _short(name: str, chars: int) -> str:
    return name if len(name) <= chars else name[:chars - 1] + "\u2026"


def layout(rm: RankMap) -> Layout:
    """The rank map's size and rows from its counts: a label column as wide as the longest
    name (within bounds), a column per metric (narrower when many would not fit in
    :data:`MAX_WIDTH_PX`), a row per controller and per group."""
    longest = max((len(c) for c in rm.controllers), default=8)
    label_in = min(LABEL_MAX_IN, max(LABEL_MIN_IN, 0.25 + CHAR_IN * longest))
    room = MAX_WIDTH_PX / PX_PER_INCH - 2 * MARGIN_IN - label_in
    column_in = max(MIN_COLUMN_IN, min(COLUMN_IN, room / max(1, len(rm.columns))))
    width = 2 * MARGIN_IN + label_in + column_in * len(rm.columns)
    if width * PX_PER_INCH > MAX_WIDTH_PX:  # too many columns even at the narrowest: all shrink
        column_in = room / len(rm.columns)
        width = MAX_WIDTH_PX / PX_PER_INCH
    words = (f"{rm.case} on the {rm.plant}: rank within each group, faulted runs, metric set {rm.metric_set}, "
             f"mean over {rm.n_seeds} seed{'s' if rm.n_seeds != 1 else ''}; framed: the winner of the metric "
             "(rank 1; several when shared within the noise, =)")
    title = tuple(textwrap.wrap(words, max(30, int((width - 2 * MARGIN_IN) / (0.6 * TITLE_PT / 72)))))
    y = MARGIN_IN + TITLE_LINE_IN * len(title) + 0.06
    header_top = y
    y += HEADER_IN
    rows = []
    chars = int((label_in - 0.15) / CHAR_IN)
    for g, members in rm.groups:
        rows.append(("group", GROUP_TITLES.get(g, g), y))
        y += GROUP_ROW_IN
        for c in members:
            rows.append(("controller", _short(c, chars), y))
            y += ROW_IN
    return Layout(width, y + MARGIN_IN, label_in, column_in, title, header_top, tuple(rows))


def rank_map_figure(rm: RankMap, svg: bool = False) -> tuple[bytes, bytes | None]:
    """(PNG, SVG or None) of ``rm`` (:func:`.figures.render`: byte-reproducible; the SVG with ``svg``)."""
    plt = figures._pyplot()
    Rectangle = plt.Rectangle
    lay = layout(rm)
    fig = plt.figure(figsize=(lay.width_in, lay.height_in))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0.0, lay.width_in)
    ax.set_ylim(lay.height_in, 0.0)
    ax.axis("off")
    for i, line in enumerate(lay.title):
        ax.text(MARGIN_IN, MARGIN_IN + i * TITLE_LINE_IN, line, fontsize=TITLE_PT, va="top", ha="left",
                weight="bold" if i == 0 else "normal")
    x0 = MARGIN_IN + lay.label_in
    for j, col in enumerate(rm.columns):
        x = x0 + (j + 0.5) * lay.column_in
        ax.text(x, lay.header_top_in + 0.02, col.heading, fontsize=HEADER_PT, ha="center", va="top", weight="bold")
        ax.text(x, lay.header_top_in + 0.22, col.better, fontsize=HEADER_PT - 1, ha="center", va="top")
        ax.text(x, lay.header_top_in + 0.38, col.ties, fontsize=HEADER_PT - 1, ha="center", va="top", color="0.35")
    members = iter(rm.controllers)
    for kind, name, top in lay.rows:
        if kind == "group":
            ax.text(MARGIN_IN, top + GROUP_ROW_IN - 0.05, name, fontsize=GROUP_PT, style="italic", va="bottom",
                    ha="left", color="0.25")
            continue
        controller = next(members)
        ax.text(x0 - 0.08, top + ROW_IN / 2, name, fontsize=VALUE_PT, ha="right", va="center")
        for j, col in enumerate(rm.columns):
            cell = rm.cells[(controller, col.metric)]
            rgb = cell_colour(cell)
            left = x0 + j * lay.column_in
            ax.add_patch(Rectangle((left, top), lay.column_in, ROW_IN, facecolor=rgb, edgecolor="white", lw=1.0))
            if cell.winner:
                ax.add_patch(Rectangle((left + 0.025, top + 0.025), lay.column_in - 0.05, ROW_IN - 0.05,
                                       facecolor="none", edgecolor=WINNER_RGB, lw=2.2))
            text = f"{cell.text}  {cell.label}" if cell.label else cell.text
            ax.text(left + lay.column_in / 2, top + ROW_IN / 2, text, fontsize=VALUE_PT, ha="center", va="center",
                    color=text_colour(rgb), weight="bold" if cell.winner else "normal")
    return figures.render(fig, svg)


def file_stem(plant: str, case: str) -> str:
    """``rankmap_PLANT--CASE`` (slugged as the overlays are)."""
    return f"rankmap_{slug(plant)}--{slug(case)}"


def rank_map_figures(summary: pd.DataFrame, metric_set: str,
                     svg: bool = False) -> dict[tuple[str, str], tuple[bytes, bytes | None]]:
    """(plant, case) -> (PNG, SVG or None) of the rank map of every case, faulted runs in
    ``metric_set`` (a set's name), in the summary's order; the SVG with ``svg``."""
    part = summary[(summary["condition"] == "faulted") & (summary[SET_COLUMN] == metric_set)
                   & summary["metric"].isin(SUMMARY_METRICS)]
    return {(plant, case): rank_map_figure(rank_map_data(rows), svg)
            for (plant, case), rows in part.groupby(["plant", "case"], sort=False)}


def display_width_px(png: bytes) -> int:
    """The CSS width a rank map's PNG is shown at: its pixels at :data:`.figures.DPI` as
    :data:`PX_PER_INCH`."""
    width = struct.unpack(">I", png[16:20])[0]
    return math.ceil(width * PX_PER_INCH / figures.DPI)
