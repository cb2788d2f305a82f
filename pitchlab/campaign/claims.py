"""The thesis's conclusions (thesis.md section 6), checked against a campaign's summary.

Each claim is a statement about places in one group's ranking (:func:`.tables.summary_table`,
faulted runs) on one plant and case:

- ``holds``: true of the order, and every comparison it makes is beyond the noise and the
  metric's resolution;
- ``within noise``: true of the order, or false only between controllers that share a rank;
- ``does not hold``: false.

A controller without a value (no run ended ok, or its step never settled in the window)
cannot be first: its claims do not hold, and its figure says so. When no controller of the
group has a value, the claim cannot be judged (``no data``); when a controller of the group
was not flown at all, it is not judged (``not flown``, :data:`NOT_FLOWN`). ``figures`` lists the means (``-``: no value, such as a step that never
settled) in ranking order, so a reader sees by how much.

The claims are judged on one metric set (:data:`pitchlab.flight.metrics.METRIC_SETS`), by default
MATLAB's (:data:`CLAIMS_METRIC_SET`): the thesis's figures are MATLAB's. claims.csv names the
set in its ``metric_set`` column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from pitchlab.campaign.tables import GROUPS, group_of
from pitchlab.flight.metric_catalogue import metric as metric_entry

HOLDS, WITHIN_NOISE, FAILS, NO_DATA = "holds", "within noise", "does not hold", "no data"
NOT_FLOWN = "not flown"
"""The verdict of a claim whose group was not flown whole: a claim about places in a group
(the five base controllers, the six variants) is judged only when every controller of that
group was flown in the case, and a comparison of two controllers only when both were."""
BASE_ORDER = ("anfis", "fuzzy-pid", "fuzzy-pi", "pi", "pid")
CLAIMS_METRIC_SET = "matlab"
"""The metric set the claims (and the report's headline tables) use unless told otherwise
(``pitchlab compare --metric-set``): the thesis measured its tables in MATLAB."""


@dataclass(frozen=True)
class Verdict:
    claim: str
    verdict: str
    figures: str


def _fmt(metric: str, value: float) -> str:
    """A mean in a claim's figures, in the metric's catalogue unit: a time under a second in
    ms, else to 3 significant figures; ``-`` without a value."""
    if not math.isfinite(value):
        return "-"
    unit = metric_entry(metric).unit
    if unit == "s":
        return f"{value * 1000:.0f} ms" if value < 1 else f"{value:.2f} s"
    return f"{value:.3g} {unit}" if unit else f"{value:.3g}"


def _ranked(summary: pd.DataFrame, metric: str, controllers) -> pd.DataFrame:
    """Rows of ``metric`` in the groups of ``controllers``, in ranking order."""
    groups = set(summary[summary["controller"].isin(controllers)]["group"])
    part = summary[(summary["metric"] == metric) & summary["group"].isin(groups)]
    return part.sort_values(["position", "controller"])


def _figures(ranked: pd.DataFrame, metric: str) -> str:
    out = []
    for r in ranked.itertuples():
        text = f"{r.controller} {_fmt(metric, r.mean)}" if r.n_ok else f"{r.controller}: no run ended ok"
        if r.n_ok and r.n_values < r.n_ok:
            text += f" ({r.n_ok - r.n_values} of {r.n_ok} without a value)"
        out.append(text)
    return ", ".join(out)


def _present(ranked: pd.DataFrame, controllers) -> bool:
    return set(controllers) <= set(ranked["controller"])


def _not_flown(summary: pd.DataFrame, controllers, label: str):
    """A NOT_FLOWN verdict naming the missing controllers when the claim's groups (those of
    ``controllers``) were not all flown; None when they were."""
    needed = dict.fromkeys(controllers)
    for c in controllers:
        needed.update(dict.fromkeys(GROUPS.get(group_of(c), ())))
    missing = [c for c in needed if c not in set(summary["controller"])]
    if missing:
        return Verdict(label, NOT_FLOWN, f"not flown: {', '.join(missing)}")
    return None


def _no_values(ranked: pd.DataFrame, metric: str, label: str):
    """NO_DATA when no controller of the group has a value (no step settled in its window,
    say): the claim cannot be judged. None otherwise."""
    if (ranked["n_values"] == 0).all():
        return Verdict(label, NO_DATA, f"no controller has a value of {metric}")
    return None


def _without_value(ranked: pd.DataFrame, controllers) -> bool:
    """Some of ``controllers`` have no value at all (no ok run, or never settled)."""
    mine = ranked[ranked["controller"].isin(controllers)]
    return bool((mine["n_values"] == 0).any())


def _top(summary, controllers, metric, label) -> Verdict:
    """``controllers`` take the first len(controllers) places of their group."""
    if _not_flown(summary, controllers, label):
        return _not_flown(summary, controllers, label)
    ranked = _ranked(summary, metric, controllers)
    if not _present(ranked, controllers):
        return Verdict(label, NO_DATA, "")
    k = len(controllers)
    figures = _figures(ranked, metric)
    mine = ranked[ranked["controller"].isin(controllers)]
    if _no_values(ranked, metric, label):
        return _no_values(ranked, metric, label)
    if _without_value(ranked, controllers):
        return Verdict(label, FAILS, figures)
    others = ranked[~ranked["controller"].isin(controllers)]
    if (mine["position"] <= k).all():
        tied = any(int(r.rank) in set(others["rank"]) for r in mine.itertuples())
        return Verdict(label, WITHIN_NOISE if tied else HOLDS, figures)
    # out of place, but only among controllers that share its rank
    if (mine["rank"] <= k).all():
        return Verdict(label, WITHIN_NOISE, figures)
    return Verdict(label, FAILS, figures)


def _place(summary, controller, metric, label, place: int) -> Verdict:
    """``controller`` takes place ``place`` of its group (1 first; -1 last of those with a value)."""
    if _not_flown(summary, [controller], label):
        return _not_flown(summary, [controller], label)
    ranked = _ranked(summary, metric, [controller])
    if not _present(ranked, [controller]):
        return Verdict(label, NO_DATA, "")
    figures = _figures(ranked, metric)
    if _no_values(ranked, metric, label):
        return _no_values(ranked, metric, label)
    r = ranked[ranked["controller"] == controller].iloc[0]
    if r.n_values == 0:
        return Verdict(label, FAILS, figures)
    if place < 0:  # controllers with a value take the first places
        place = int((ranked["n_values"] > 0).sum()) + 1 + place
    if int(r.position) == place:
        return Verdict(label, WITHIN_NOISE if r.rank_shared else HOLDS, figures)
    size = int((ranked["rank"] == r["rank"]).sum())
    if r.rank_shared and r["rank"] <= place <= r["rank"] + size - 1:
        return Verdict(label, WITHIN_NOISE, figures)
    return Verdict(label, FAILS, figures)


def _order(summary, controllers, metric, label) -> Verdict:
    """``controllers`` come in this order (other controllers aside)."""
    if _not_flown(summary, controllers, label):
        return _not_flown(summary, controllers, label)
    ranked = _ranked(summary, metric, controllers)
    if not _present(ranked, controllers):
        return Verdict(label, NO_DATA, "")
    rows = {r.controller: r for r in ranked.itertuples()}
    figures = " < ".join(f"{c} {_fmt(metric, rows[c].mean)}" for c in controllers)
    if _no_values(ranked, metric, label):
        return _no_values(ranked, metric, label)
    if any(rows[c].n_values == 0 for c in controllers):
        return Verdict(label, FAILS, figures)
    verdict = HOLDS
    for a, b in zip(controllers, controllers[1:]):
        if rows[a].rank == rows[b].rank:
            verdict = WITHIN_NOISE
        elif rows[a].position > rows[b].position:
            return Verdict(label, FAILS, figures)
    return Verdict(label, verdict, figures)


def _less(summary, better, worse, metric, label) -> Verdict:
    """``better``'s mean is better than ``worse``'s (in the metric's catalogue direction) by more
    than its catalogue resolution."""
    missing = [c for c in (better, worse) if c not in set(summary["controller"])]
    if missing:
        return Verdict(label, NOT_FLOWN, f"not flown: {', '.join(missing)}")
    rows = {r.controller: r for r in summary[summary["metric"] == metric].itertuples()}
    if better not in rows or worse not in rows:
        return Verdict(label, NO_DATA, "")
    a, b = rows[better], rows[worse]
    figures = f"{better} {_fmt(metric, a.mean)}, {worse} {_fmt(metric, b.mean)}"
    if a.n_values == 0 or b.n_values == 0:
        return Verdict(label, FAILS if a.n_values == 0 else HOLDS, figures)
    entry = metric_entry(metric)
    res, merit_a, merit_b = entry.resolution, entry.merit(a.mean), entry.merit(b.mean)
    if merit_a < merit_b - res:
        return Verdict(label, HOLDS, figures)
    return Verdict(label, WITHIN_NOISE if abs(merit_a - merit_b) <= res else FAILS, figures)


def check_claims(summary: pd.DataFrame) -> list[Verdict]:
    """The section 6 claims on one plant and case (``summary``: its faulted rows of one metric set)."""
    s = summary
    out = []
    for metric in ("overshoot_pct", "settling_time_s", "slew_rate_dps", "rmse_deg"):
        word = metric_entry(metric).label
        out.append(_top(s, ["anfis"], metric, f"ANFIS has the best {word} of the five base controllers"))
    for metric in ("overshoot_pct", "settling_time_s"):
        out.append(_order(s, BASE_ORDER, metric, f"{metric_entry(metric).label}: ANFIS, then fuzzy-PID, fuzzy-PI, "
                          "PI, PID"))
    out.append(_top(s, ["pi", "pid"], "rise_time_s", "PI and PID rise fastest of the base controllers"))
    out.append(_top(s, ["pi", "pid"], "rmse_noise_deg",
                    "fuzzy and ANFIS controllers oscillate more than PI and PID once the noise is on "
                    "(PI and PID lowest RMSE with noise on)"))
    for metric in ("overshoot_pct", "settling_time_s", "rmse_deg"):
        word = metric_entry(metric).label
        out.append(_top(s, ["anfis-pso"], metric, f"ANFIS-PSO has the best {word} of the six variants"))
        out.append(_place(s, "anfis-fpa", metric, f"ANFIS-FPA comes next ({word})", 2))
    out.append(_less(s, "anfis-pso", "anfis", "rmse_noise_deg",
                     "ANFIS-PSO removes ANFIS's remnant oscillation (lower RMSE with noise on)"))
    out.append(_top(s, ["fuzzy-pi-pso"], "slew_rate_dps", "fuzzy-PI-PSO has the gentlest slew rate of the variants"))
    out.append(_place(s, "fuzzy-pi-pso", "rise_time_s", "fuzzy-PI-PSO rises slowest of the variants", -1))
    out.append(_top(s, ["fuzzy-pid-pso", "fuzzy-pid-fpa"], "rise_time_s",
                    "fuzzy-PID-PSO and fuzzy-PID-FPA rise fastest of the variants"))
    return out
