"""One base case flown on several aircraft (``pitchlab compare --aircraft``): do the results travel?

With ``--aircraft c172x,c310,J3Cub`` each aircraft case becomes one case per aircraft profile,
named ``BASECASE@AIRCRAFT``; the runner's ``variants`` maps each such case to its (base case,
aircraft), in the order the aircraft were given. From the campaign's summary
(:func:`.tables.summary_table`) and claims (:func:`.report.claims_frame`) this module sets the
aircraft of a base case side by side:

- :func:`ranking_frame`: each controller's rank within its thesis group on each aircraft, for the
  thesis's five metrics (faulted runs, one metric set), and whether its place is the same on all;
- :func:`claims_across_frame`: each thesis claim's verdict on each aircraft, and one wording of
  the lot (:data:`HOLDS_ON_ALL`, :data:`HOLDS_OR_NOISE_ON_ALL`, :data:`NOT_JUDGED_ON_ALL`, or
  ``fails on: ...``);
- :func:`across_html` and :func:`across_markdown`: both as a section of ``report.html`` and of
  ``results.md``.

Both frames key their rows by plant and base case (a base case could be flown on more than
one plant) and carry the metric set they were read in. Ranks are strings: ``1``, ``2=`` (shared
within the noise, :mod:`.tables`), ``-`` (no value: no run ended ok, the step never settled, or
the controller was not flown on that aircraft). Nothing here reads or writes a file.
"""

from __future__ import annotations

import html
import math

import pandas as pd

from pitchlab.flight.metric_catalogue import metric as metric_entry
from pitchlab.flight.metrics import metric_set_named
from pitchlab.campaign.claims import FAILS, HOLDS, NO_DATA, NOT_FLOWN, WITHIN_NOISE
from pitchlab.campaign.report import set_caption
from pitchlab.campaign.tables import GROUPS, SET_COLUMN, SUMMARY_METRICS, rank_label

NO_VALUE = "-"
"""A rank (or verdict) cell without a value: no value of the metric, or nothing flown there."""
HOLDS_ON_ALL = "holds on all"
HOLDS_OR_NOISE_ON_ALL = "holds or within noise on all"
NOT_JUDGED_ON_ALL = "not judged on all"
FAILS_ON = "fails on: "
"""``on_all`` of a claim that does not hold on some aircraft: followed by their names, ``, ``-separated."""
RANKING_KEYS = ("plant", "base_case", SET_COLUMN, "group", "controller", "metric")
CLAIMS_KEYS = ("plant", "base_case", SET_COLUMN, "claim")
ALL_GROUP = "all"
"""Every controller flown, ranked together by its mean (no significance test): how a user's
controller places against the thesis's on each aircraft."""
GROUP_ORDER = (*GROUPS, "other", ALL_GROUP)
GROUP_TITLES = {"base": "the five base controllers (Table 4.5)",
                "optimised": "the six optimised variants (Tables 5.1/5.2)", "other": "other controllers",
                ALL_GROUP: "every controller flown, by its mean"}
_NOT_JUDGED = (NO_DATA, NOT_FLOWN, NO_VALUE)
_VERDICT_CLASS = {HOLDS: "holds", WITHIN_NOISE: "noise", FAILS: "fails",
                  HOLDS_ON_ALL: "holds", HOLDS_OR_NOISE_ON_ALL: "noise"}
"""CSS classes of report.py's page for a verdict or an ``on_all`` wording (``fails on``: ``fails``)."""


def aircraft_of(variants: dict[str, tuple[str, str]], base: str | None = None) -> list[str]:
    """The aircraft of ``variants`` (of base case ``base`` only, if given), in the order given.

    Parameters
    ----------
    variants : dict of str to (str, str)
        Case name (``BASECASE@AIRCRAFT``) to (base case, aircraft name).
    base : str, optional
        Only the aircraft this base case was flown on.

    Returns
    -------
    list of str
    """
    return list(dict.fromkeys(a for b, a in variants.values() if base is None or b == base))


def _has_value(row) -> bool:
    if "n_values" in row._fields:
        return int(row.n_values) > 0
    return isinstance(row.mean, (int, float)) and math.isfinite(row.mean)


def _rank_text(row) -> str:
    """summary.csv's rank of ``row`` as text (``1``, ``2=``), or :data:`NO_VALUE` without a value."""
    if not _has_value(row):
        return NO_VALUE
    if isinstance(row.rank, str):  # already a label
        return row.rank
    shared = row.rank_shared if "rank_shared" in row._fields else False
    return rank_label(int(row.rank), str(shared).strip().lower() in ("true", "1"))


def ranking_frame(summary: pd.DataFrame, variants: dict[str, tuple[str, str]], metric_set: str) -> pd.DataFrame:
    """Each controller's rank within its group on every aircraft of a base case.

    Parameters
    ----------
    summary : DataFrame
        The campaign's summary (:func:`.tables.summary_table`, or summary.csv read back); only
        its faulted rows of ``metric_set`` and of the cases in ``variants`` are read.
    variants : dict of str to (str, str)
        Case name to (base case, aircraft), in the order the aircraft were given; empty when no
        aircraft were compared.
    metric_set : str
        The metric set to rank in (a key of :data:`pitchlab.flight.metrics.METRIC_SETS`).

    Returns
    -------
    DataFrame
        One row per plant, base case, group, controller and metric of
        :data:`.tables.SUMMARY_METRICS`: :data:`RANKING_KEYS`, then one column per aircraft (all of
        ``variants``'s, in its order) holding the rank there (``1``, ``2=``, ``-``: no value or not
        flown), then ``same_order_on_all``: True when the controller's position (summary's
        ``position``) and whether it has a value are the same on every aircraft of the base case
        that flew it. Rows in the order of the base cases in ``summary``, then group (base,
        optimised, other), metric (the thesis's order), position on the base case's first
        aircraft (a controller it did not fly last), controller. Empty, with these columns,
        when ``variants`` is.
    """
    aircraft = aircraft_of(variants)
    columns = [*RANKING_KEYS, *aircraft, "same_order_on_all"]
    if not variants or summary.empty:
        return pd.DataFrame(columns=columns)
    name = metric_set_named(metric_set).name
    part = summary[(summary["condition"] == "faulted") & (summary[SET_COLUMN] == name)
                   & summary["case"].isin(list(variants)) & summary["metric"].isin(SUMMARY_METRICS)]
    part = part.assign(base_case=[variants[c][0] for c in part["case"]],
                       aircraft=[variants[c][1] for c in part["case"]])
    rows = []
    for n_base, ((plant, base), by_base) in enumerate(part.groupby(["plant", "base_case"], sort=False)):
        first = aircraft_of(variants, base)[0]
        for (group, controller, metric), mine in by_base.groupby(["group", "controller", "metric"], sort=False):
            on = {r.aircraft: r for r in mine.itertuples()}
            row = {"plant": plant, "base_case": base, SET_COLUMN: name, "group": group, "controller": controller,
                   "metric": metric}
            row.update({a: _rank_text(on[a]) if a in on else NO_VALUE for a in aircraft})
            row["same_order_on_all"] = len({(int(r.position), _has_value(r)) for r in on.values()}) == 1
            place = float(on[first].position) if first in on else math.inf
            order = GROUP_ORDER.index(group) if group in GROUP_ORDER else len(GROUP_ORDER)
            rows.append(((n_base, order, SUMMARY_METRICS.index(metric), place, controller), row))
    rows += _overall_rows(part, variants, aircraft, name)
    rows.sort(key=lambda kr: kr[0])
    frame = pd.DataFrame([r for _, r in rows], columns=columns)
    return frame.astype({"same_order_on_all": bool})


def _overall_rows(part: pd.DataFrame, variants, aircraft: list, metric_set: str) -> list:
    """The :data:`ALL_GROUP` rows: on each aircraft, a controller's place among every controller
    flown, by its mean (1 + the number with a better mean, in the metric's catalogue direction;
    ``-`` without a value)."""
    rows = []
    for n_base, ((plant, base), by_base) in enumerate(part.groupby(["plant", "base_case"], sort=False)):
        first = aircraft_of(variants, base)[0]
        for metric, by_metric in by_base.groupby("metric", sort=False):
            entry = metric_entry(metric)
            places: dict = {}
            for a, on in by_metric.groupby("aircraft", sort=False):
                means = {r.controller: entry.merit(float(r.mean)) for r in on.itertuples() if _has_value(r)}
                for c in on["controller"]:
                    places[(c, a)] = (1 + sum(m < means[c] for m in means.values())) if c in means else None
            for controller in dict.fromkeys(by_metric["controller"]):
                on = {a: places[(controller, a)] for a in aircraft if (controller, a) in places}
                row = {"plant": plant, "base_case": base, SET_COLUMN: metric_set, "group": ALL_GROUP,
                       "controller": controller, "metric": metric}
                row.update({a: NO_VALUE if on.get(a) is None else str(on[a]) for a in aircraft})
                row["same_order_on_all"] = len(set(on.values())) == 1
                place = on.get(first) or math.inf
                rows.append(((n_base, GROUP_ORDER.index(ALL_GROUP), SUMMARY_METRICS.index(metric), place, controller),
                             row))
    return rows


def on_all(verdicts: dict[str, str]) -> str:
    """One wording of a claim's verdicts on the aircraft of a base case.

    Parameters
    ----------
    verdicts : dict of str to str
        Aircraft to its verdict (:mod:`.claims`; :data:`NO_VALUE`: no verdict there).

    Returns
    -------
    str
        :data:`HOLDS_ON_ALL` when every verdict is ``holds``; :data:`HOLDS_OR_NOISE_ON_ALL` when
        each is ``holds`` or ``within noise``; :data:`NOT_JUDGED_ON_ALL` when some are ``no data``
        or ``not flown`` (or missing) and the rest hold, within the noise or beyond it; otherwise
        :data:`FAILS_ON` and the aircraft where it does not hold.
    """
    failing = [a for a, v in verdicts.items() if v not in (HOLDS, WITHIN_NOISE, *_NOT_JUDGED)]
    if failing:
        return FAILS_ON + ", ".join(failing)
    values = set(verdicts.values())
    if values <= {HOLDS}:
        return HOLDS_ON_ALL
    if values <= {HOLDS, WITHIN_NOISE}:
        return HOLDS_OR_NOISE_ON_ALL
    return NOT_JUDGED_ON_ALL


def claims_across_frame(claims: pd.DataFrame, variants: dict[str, tuple[str, str]]) -> pd.DataFrame:
    """Every thesis claim's verdict on every aircraft of a base case, and their wording.

    Parameters
    ----------
    claims : DataFrame
        The campaign's claims (:func:`.report.claims_frame`, or claims.csv read back); only the
        rows of the cases in ``variants`` are read.
    variants : dict of str to (str, str)
        Case name to (base case, aircraft), as for :func:`ranking_frame`.

    Returns
    -------
    DataFrame
        One row per plant, base case and claim (the claims' order): :data:`CLAIMS_KEYS`, one
        column per aircraft with its verdict (``-``: the case has no verdict, or was not flown
        on that aircraft), and ``on_all`` (:func:`on_all` over the base case's aircraft). Empty,
        with these columns, when ``variants`` is.
    """
    aircraft = aircraft_of(variants)
    columns = [*CLAIMS_KEYS, *aircraft, "on_all"]
    if not variants or claims.empty:
        return pd.DataFrame(columns=columns)
    part = claims[claims["case"].isin(list(variants))]
    part = part.assign(base_case=[variants[c][0] for c in part["case"]],
                       aircraft=[variants[c][1] for c in part["case"]])
    rows = []
    for (plant, base), by_base in part.groupby(["plant", "base_case"], sort=False):
        for claim, mine in by_base.groupby("claim", sort=False):
            verdict = {r.aircraft: r.verdict for r in mine.itertuples()}
            row = {"plant": plant, "base_case": base,
                   SET_COLUMN: mine[SET_COLUMN].iloc[0] if SET_COLUMN in mine else "", "claim": claim}
            row.update({a: verdict.get(a, NO_VALUE) for a in aircraft})
            row["on_all"] = on_all({a: verdict.get(a, NO_VALUE) for a in aircraft_of(variants, base)})
            rows.append(row)
    return pd.DataFrame(rows, columns=columns)


def _aircraft_columns(frame: pd.DataFrame, keys, last: str) -> list[str]:
    return [c for c in frame.columns if c not in keys and c != last]


def _bases(*frames: pd.DataFrame) -> list[tuple[str, str]]:
    """(plant, base case) of the frames' rows, in order of first appearance."""
    return list(dict.fromkeys(k for f in frames if not f.empty for k in zip(f["plant"], f["base_case"])))


def _controllers(rows: pd.DataFrame, group: str) -> list[str]:
    """The group's controllers in the thesis's order (then any others, as they come)."""
    members = GROUPS.get(group, ())
    present = list(dict.fromkeys(rows["controller"]))
    return [c for c in members if c in present] + [c for c in present if c not in members]


def _holding(claims_across: pd.DataFrame) -> tuple[list[str], int, int]:
    """(claims holding on all the aircraft beyond the noise, how many more hold within it, how many claims)."""
    holding = list(claims_across.loc[claims_across["on_all"] == HOLDS_ON_ALL, "claim"])
    noise = int((claims_across["on_all"] == HOLDS_OR_NOISE_ON_ALL).sum())
    return holding, noise, len(claims_across)


def _sentence(claims_across: pd.DataFrame, aircraft: list[str]) -> str:
    """One sentence (plain text): which claims hold on all ``aircraft``."""
    holding, noise, n = _holding(claims_across)
    where = f"all {len(aircraft)} aircraft ({', '.join(aircraft)})"
    more = f" ({noise} more {'holds or is' if noise == 1 else 'hold or are'} within the noise on all)" if noise else ""
    if not holding:
        return f"None of the {n} conclusions holds on {where} beyond the noise{more}."
    verb = "holds" if len(holding) == 1 else "hold"
    return f"{len(holding)} of the {n} conclusions {verb} on {where} beyond the noise{more}: {'; '.join(holding)}."


def _ranking_html(rows: pd.DataFrame, aircraft: list[str]) -> str:
    heads = "".join(f"<th colspan='{len(aircraft)}'>{metric_entry(m).label}</th>" for m in SUMMARY_METRICS)
    names = "".join(f"<th>{html.escape(a)}</th>" for _ in SUMMARY_METRICS for a in aircraft)
    out = [f"<tr><th rowspan='2'>controller</th>{heads}</tr>", f"<tr>{names}</tr>"]
    for group in GROUP_ORDER:
        mine = rows[rows["group"] == group]
        if mine.empty:
            continue
        out.append(f"<tr><th colspan='{1 + len(SUMMARY_METRICS) * len(aircraft)}'>{GROUP_TITLES[group]}</th></tr>")
        for c in _controllers(mine, group):
            cells = []
            for m in SUMMARY_METRICS:
                r = mine[(mine["controller"] == c) & (mine["metric"] == m)]
                for a in aircraft:
                    text = html.escape(str(r[a].iloc[0])) if len(r) else NO_VALUE
                    cells.append(f"<td><b>{text}</b></td>" if len(r) and not r["same_order_on_all"].iloc[0]
                                 else f"<td>{text}</td>")
            out.append(f"<tr><th>{html.escape(c)}</th>{''.join(cells)}</tr>")
    return f"<table>{''.join(out)}</table>"


def _claims_html(rows: pd.DataFrame, aircraft: list[str]) -> str:
    head = ("<tr><th>thesis claim (section 6)</th>" + "".join(f"<th>{html.escape(a)}</th>" for a in aircraft)
            + "<th>on all the aircraft</th></tr>")
    out = [head]
    for r in rows.to_dict("records"):
        cells = [f"<td class='{_VERDICT_CLASS.get(r[a], '')}'>{html.escape(str(r[a]))}</td>" for a in aircraft]
        cls = "fails" if str(r["on_all"]).startswith(FAILS_ON) else _VERDICT_CLASS.get(r["on_all"], "")
        cells.append(f"<td class='{cls}'>{html.escape(str(r['on_all']))}</td>")
        out.append(f"<tr><th>{html.escape(str(r['claim']))}</th>{''.join(cells)}</tr>")
    return "<table class='claims'>" + "".join(out) + "</table>"


def across_html(ranking: pd.DataFrame, claims_across: pd.DataFrame, metric_set: str) -> str:
    """The report's "Across aircraft" section: per base case, its ranks and claims on every aircraft.

    Parameters
    ----------
    ranking : DataFrame
        :func:`ranking_frame`'s.
    claims_across : DataFrame
        :func:`claims_across_frame`'s.
    metric_set : str
        The metric set both were read in, named in a caption.

    Returns
    -------
    str
        An HTML fragment (an ``<h2>`` and what follows it) in the style and CSS classes of
        :func:`.report.campaign_html`'s page; empty when both frames are.
    """
    if ranking.empty and claims_across.empty:
        return ""
    aircraft = _aircraft_columns(ranking if not ranking.empty else claims_across,
                                 RANKING_KEYS if not ranking.empty else CLAIMS_KEYS,
                                 "same_order_on_all" if not ranking.empty else "on_all")
    parts = ["<h2>Across aircraft</h2>",
             "<p>" + html.escape(
                 f"Each aircraft case flown on every aircraft profile ({', '.join(aircraft)}; a case "
                 "BASE@AIRCRAFT each). Ranks within the thesis's group, faulted runs (= : shared within the "
                 "noise; - : no value), in bold where the controller's place is not the same on every "
                 "aircraft; then the thesis's claims on each aircraft.") + "</p>",
             set_caption(metric_set)]
    for plant, base in _bases(ranking, claims_across):
        parts.append(f"<h3>{html.escape(base)} <small>({html.escape(plant)})</small></h3>")
        rows = ranking[(ranking["plant"] == plant) & (ranking["base_case"] == base)] if not ranking.empty else ranking
        if not rows.empty:
            parts.append(_ranking_html(rows, aircraft))
        claims = claims_across[(claims_across["plant"] == plant) & (claims_across["base_case"] == base)] \
            if not claims_across.empty else claims_across
        if not claims.empty:
            parts.append(_claims_html(claims, aircraft))
            parts.append(f"<p>{html.escape(_sentence(claims, aircraft))}</p>")
    return "\n".join(parts)


def _md(text) -> str:
    return str(text).replace("|", "\\|")


def across_markdown(ranking: pd.DataFrame, claims_across: pd.DataFrame) -> str:
    """The "Across aircraft" section of results.md: the same as :func:`across_html`, as Markdown.

    Parameters
    ----------
    ranking : DataFrame
        :func:`ranking_frame`'s.
    claims_across : DataFrame
        :func:`claims_across_frame`'s.

    Returns
    -------
    str
        Markdown (a ``###`` heading, then a ``####`` per base case), ending in a newline; empty
        when both frames are.
    """
    if ranking.empty and claims_across.empty:
        return ""
    source = ranking if not ranking.empty else claims_across
    aircraft = _aircraft_columns(source, RANKING_KEYS if not ranking.empty else CLAIMS_KEYS,
                                 "same_order_on_all" if not ranking.empty else "on_all")
    metric_set = source[SET_COLUMN].iloc[0]
    out = ["### Across aircraft",
           f"Each aircraft case flown on every aircraft profile, metric set `{metric_set}`, faulted runs. Ranks within "
           f"the thesis's group on each aircraft, as {' / '.join(aircraft)} (`=`: shared within the noise, `-`: no "
           "value), `*` where the controller's place is not the same on every aircraft."]
    for plant, base in _bases(ranking, claims_across):
        out.append(f"#### {base} ({plant})")
        rows = ranking[(ranking["plant"] == plant) & (ranking["base_case"] == base)] if not ranking.empty else ranking
        if not rows.empty:
            lines = ["| group | controller | " + " | ".join(metric_entry(m).label for m in SUMMARY_METRICS) + " |",
                     "|---|---|" + "---|" * len(SUMMARY_METRICS)]
            for group in GROUP_ORDER:
                mine = rows[rows["group"] == group]
                for c in _controllers(mine, group) if not mine.empty else []:
                    cells = []
                    for m in SUMMARY_METRICS:
                        r = mine[(mine["controller"] == c) & (mine["metric"] == m)]
                        if r.empty:
                            cells.append(NO_VALUE)
                            continue
                        text = " / ".join(str(r[a].iloc[0]) for a in aircraft)
                        cells.append(text if r["same_order_on_all"].iloc[0] else f"{text} *")
                    lines.append(f"| {group} | {_md(c)} | " + " | ".join(cells) + " |")
            out.append("\n".join(lines))
        claims = claims_across[(claims_across["plant"] == plant) & (claims_across["base_case"] == base)] \
            if not claims_across.empty else claims_across
        if not claims.empty:
            lines = ["| claim | " + " | ".join(_md(a) for a in aircraft) + " | on all |",
                     "|---|" + "---|" * (len(aircraft) + 1)]
            for r in claims.to_dict("records"):
                lines.append(f"| {_md(r['claim'])} | " + " | ".join(_md(r[a]) for a in aircraft)
                             + f" | {_md(r['on_all'])} |")
            out.append("\n".join(lines))
            out.append(_sentence(claims, aircraft))
    return "\n\n".join(out) + "\n"
