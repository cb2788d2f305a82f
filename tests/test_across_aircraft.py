"""One base case on several aircraft (pitchlab.campaign.across): ranks, claims, HTML and Markdown."""

from __future__ import annotations

import math
from html.parser import HTMLParser

import pandas as pd

from pitchlab.campaign.across import (ALL_GROUP, FAILS_ON, HOLDS_ON_ALL, HOLDS_OR_NOISE_ON_ALL, NOT_JUDGED_ON_ALL,
                                      across_html, across_markdown, claims_across_frame, ranking_frame)
from pitchlab.campaign.report import claims_frame
from pitchlab.campaign.tables import SUMMARY_METRICS, summary_table

VARIANTS = {"b@a1": ("b", "a1"), "b@a2": ("b", "a2"), "b@a3": ("b", "a3"),
            "c@a1": ("c", "a1"), "c@a2": ("c", "a2")}
GROUP = {"pi": "base", "pid": "base", "anfis": "base", "anfis-pso": "optimised", "anfis-fpa": "optimised"}


def _row(case, controller, metric, position, rank, shared=False, n_values=5, condition="faulted",
         metric_set="matlab", plant="aircraft"):
    return {"plant": plant, "case": case, "condition": condition, "metric_set": metric_set,
            "group": GROUP[controller], "controller": controller, "metric": metric, "n_runs": 5, "n_ok": 5,
            "n_values": n_values, "mean": 1.0 if n_values else math.nan, "ci95_low": math.nan,
            "ci95_high": math.nan, "position": position, "rank": rank, "rank_shared": shared}


def _summary() -> pd.DataFrame:
    R, O = "rise_time_s", "overshoot_pct"
    rows = [
        _row("c@a1", "pi", R, 1, 1), _row("c@a2", "pi", R, 1, 1),  # base case c comes first in the summary
        # rise time: the order changes between aircraft; anfis has no value on a3
        _row("b@a1", "pi", R, 1, 1), _row("b@a1", "pid", R, 2, 2, True), _row("b@a1", "anfis", R, 3, 2, True),
        _row("b@a2", "pi", R, 1, 1), _row("b@a2", "pid", R, 2, 2), _row("b@a2", "anfis", R, 3, 3),
        _row("b@a3", "pid", R, 1, 1), _row("b@a3", "pi", R, 2, 2), _row("b@a3", "anfis", R, 3, 3, n_values=0),
        # overshoot: the same positions everywhere, shared on a1 only
        *[_row(f"b@{a}", c, O, p, r, s) for a in ("a1", "a2", "a3")
          for c, p, r, s in (("pi", 1, 1, False), ("pid", 2, 2, a == "a1"), ("anfis", 3, 2 if a == "a1" else 3, a == "a1"))],
        # the variants: anfis-pso not flown on a3, anfis-fpa not on a1
        _row("b@a1", "anfis-pso", R, 1, 1), _row("b@a2", "anfis-pso", R, 2, 2),
        _row("b@a2", "anfis-fpa", R, 1, 1), _row("b@a3", "anfis-fpa", R, 1, 1),
        # not read: fault-free, the other metric set, a case without an aircraft, a metric not the thesis's five
        _row("b@a1", "pi", R, 3, 3, condition="fault-free"), _row("b@a1", "pi", R, 3, 3, metric_set="python-control"),
        _row("b_aircraft", "pi", R, 3, 3), _row("b@a1", "pi", "rmse_noise_pct", 3, 3),
    ]
    return pd.DataFrame(rows)


def _ranks(frame):
    return {(r["base_case"], r["controller"], r["metric"]): (r["a1"], r["a2"], r["a3"], r["same_order_on_all"])
            for r in frame.to_dict("records")}


def test_ranks_per_aircraft_and_whether_the_order_is_the_same():
    frame = ranking_frame(_summary(), VARIANTS, "matlab")
    frame = frame[frame["group"] != ALL_GROUP]
    assert list(frame.columns) == ["plant", "base_case", "metric_set", "group", "controller", "metric",
                                   "a1", "a2", "a3", "same_order_on_all"]
    assert frame["same_order_on_all"].dtype == bool
    assert set(frame["plant"]) == {"aircraft"} and set(frame["metric_set"]) == {"matlab"}
    assert _ranks(frame) == {
        ("c", "pi", "rise_time_s"): ("1", "1", "-", True),  # c was not flown on a3
        ("b", "pi", "rise_time_s"): ("1", "1", "2", False),
        ("b", "pid", "rise_time_s"): ("2=", "2", "1", False),
        ("b", "anfis", "rise_time_s"): ("2=", "3", "-", False),  # third everywhere, but without a value on a3
        ("b", "pi", "overshoot_pct"): ("1", "1", "1", True),
        ("b", "pid", "overshoot_pct"): ("2=", "2", "2", True),  # same position; shared or not does not matter
        ("b", "anfis", "overshoot_pct"): ("2=", "3", "3", True),
        ("b", "anfis-pso", "rise_time_s"): ("1", "2", "-", False),  # judged on a1 and a2, which flew it
        ("b", "anfis-fpa", "rise_time_s"): ("-", "1", "1", True),
    }
    # base cases in the summary's order, then group, metric, position on the first aircraft (not flown: last)
    assert list(zip(frame["base_case"], frame["group"], frame["metric"], frame["controller"])) == [
        ("c", "base", "rise_time_s", "pi"),
        ("b", "base", "rise_time_s", "pi"), ("b", "base", "rise_time_s", "pid"), ("b", "base", "rise_time_s", "anfis"),
        ("b", "base", "overshoot_pct", "pi"), ("b", "base", "overshoot_pct", "pid"),
        ("b", "base", "overshoot_pct", "anfis"),
        ("b", "optimised", "rise_time_s", "anfis-pso"), ("b", "optimised", "rise_time_s", "anfis-fpa")]


def test_ranks_from_the_real_summary_table():
    """summary_table's own ranks (paired t-test and resolution), hand-computed."""
    noise = [0.0, 0.1, -0.1, 0.05, -0.05]
    mirrored = [-0.05, 0.05, -0.1, 0.1, 0.0]
    rise = {"a1": {"pi": 1.0, "pid": 2.0, "fuzzy-pi": 3.0},  # constant differences: 1, 2, 3
            "a2": {"pid": 1.0, "pi": 2.0, "fuzzy-pi": math.nan}}  # fuzzy-pi never rises on a2: no value
    rows = []
    for a in ("a1", "a2"):
        for c in ("pi", "pid", "fuzzy-pi"):
            for k in range(5):
                # overshoot: pi 5.0 and pid 5.05 differ by less than its resolution (0.1 %): tied, "1="
                overshoot = {"pi": 5.0 + noise[k], "pid": 5.05 + mirrored[k], "fuzzy-pi": 9.0 + noise[k]}[c]
                for condition, sign in (("faulted", 1.0), ("fault-free", -1.0)):  # fault-free reversed: not read
                    rows.append({"plant": "aircraft", "case": f"b@{a}", "scenario": "b", "design_scenario": "b",
                                 "controller": c, "condition": condition, "seed_index": k, "run_seed": k,
                                 "metric_set": "matlab", "status": "ok", "message": "",
                                 "rise_time_s": 10.0 + sign * (rise[a][c] + noise[k]), "overshoot_pct": overshoot})
    summary = summary_table(pd.DataFrame(rows), metric_names=("rise_time_s", "overshoot_pct"))
    variants = {"b@a1": ("b", "a1"), "b@a2": ("b", "a2")}
    frame = ranking_frame(summary, variants, "matlab")
    frame = frame[frame["group"] != ALL_GROUP]
    got = {(r["controller"], r["metric"]): (r["a1"], r["a2"], r["same_order_on_all"]) for r in frame.to_dict("records")}
    assert got == {("pi", "rise_time_s"): ("1", "2", False), ("pid", "rise_time_s"): ("2", "1", False),
                   ("fuzzy-pi", "rise_time_s"): ("3", "-", False),  # third on both, without a value on a2
                   ("pi", "overshoot_pct"): ("1=", "1=", True), ("pid", "overshoot_pct"): ("1=", "1=", True),
                   ("fuzzy-pi", "overshoot_pct"): ("3", "3", True)}
    assert list(frame["controller"]) == ["pi", "pid", "fuzzy-pi", "pi", "pid", "fuzzy-pi"]
    # with 3 of the 5 base controllers flown, every claim is "not flown" on both: not judged on all
    across = claims_across_frame(claims_frame(summary, "matlab"), variants)
    assert len(across) == len(claims_frame(summary, "matlab")) // 2
    assert set(across["a1"]) == set(across["a2"]) == {"not flown"}
    assert set(across["on_all"]) == {NOT_JUDGED_ON_ALL}


def _claims() -> pd.DataFrame:
    verdicts = {  # claim: verdicts on a1, a2, a3 (None: no row)
        "z: holds everywhere": ("holds", "holds", "holds"),
        "y: within noise somewhere": ("holds", "within noise", "holds"),
        "x < y & z: not judged somewhere": ("holds", "no data", "not flown"),
        "w: not judged, within noise": ("within noise", "no data", "holds"),
        "v: fails on two": ("does not hold", "holds", "does not hold"),
        "u: fails, not judged": ("does not hold", "no data", "holds"),
        "t: no verdict on a3": ("holds", "holds", None),
    }
    rows = []
    for claim, vs in verdicts.items():
        for a, v in zip(("a1", "a2", "a3"), vs):
            if v is not None:
                rows.append({"plant": "aircraft", "case": f"b@{a}", "metric_set": "matlab", "claim": claim,
                             "verdict": v, "figures": "pi 1 deg, pid 2 deg"})
    rows.append({"plant": "aircraft", "case": "b_aircraft", "metric_set": "matlab", "claim": "z: holds everywhere",
                 "verdict": "does not hold", "figures": ""})  # no aircraft variant: not read
    return pd.DataFrame(rows)


EXPECTED_ON_ALL = {"z: holds everywhere": HOLDS_ON_ALL, "y: within noise somewhere": HOLDS_OR_NOISE_ON_ALL,
                   "x < y & z: not judged somewhere": NOT_JUDGED_ON_ALL, "w: not judged, within noise": NOT_JUDGED_ON_ALL,
                   "v: fails on two": "fails on: a1, a3", "u: fails, not judged": "fails on: a1",
                   "t: no verdict on a3": NOT_JUDGED_ON_ALL}


def test_claims_across_aircraft_each_wording():
    variants = {k: v for k, v in VARIANTS.items() if v[0] == "b"}
    frame = claims_across_frame(_claims(), variants)
    assert list(frame.columns) == ["plant", "base_case", "metric_set", "claim", "a1", "a2", "a3", "on_all"]
    assert list(frame["claim"]) == list(EXPECTED_ON_ALL)  # the claims' order
    assert dict(zip(frame["claim"], frame["on_all"])) == EXPECTED_ON_ALL
    assert FAILS_ON == "fails on: "
    row = frame[frame["claim"] == "x < y & z: not judged somewhere"].iloc[0]
    assert (row["a1"], row["a2"], row["a3"]) == ("holds", "no data", "not flown")
    assert frame[frame["claim"] == "t: no verdict on a3"].iloc[0]["a3"] == "-"
    assert set(frame["base_case"]) == {"b"} and set(frame["metric_set"]) == {"matlab"}


class _Checker(HTMLParser):
    """Tags must nest and close (void elements aside); collects text per tag."""

    VOID = {"br", "img", "meta", "hr"}

    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.count, self.text = [], [], {}, {}

    def handle_starttag(self, tag, attrs):
        self.count[tag] = self.count.get(tag, 0) + 1
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        if self.stack:
            self.text.setdefault(self.stack[-1], []).append(data)


def _frames():
    ranking = ranking_frame(_summary(), VARIANTS, "matlab")
    return ranking[ranking["group"] != ALL_GROUP], claims_across_frame(_claims(), VARIANTS)


def test_every_controller_is_also_placed_among_all_by_its_mean():
    """The "all" rows: on each aircraft, 1 + the number of controllers with a lower mean (pandas'
    rank, method "min", computed here independently); "-" without a value."""
    summary = _summary()
    frame = ranking_frame(summary, VARIANTS, "matlab")
    overall = frame[frame["group"] == ALL_GROUP]
    part = summary[(summary["condition"] == "faulted") & (summary["metric_set"] == "matlab")
                   & summary["case"].isin(list(VARIANTS)) & summary["metric"].isin(SUMMARY_METRICS)]
    checked = 0
    for (case, metric), rows in part.groupby(["case", "metric"]):
        base, aircraft = VARIANTS[case]
        valued = rows[rows["n_values"] > 0]
        expected = dict(zip(valued["controller"], valued["mean"].rank(method="min").astype(int).astype(str)))
        for r in rows.itertuples():
            got = overall[(overall["base_case"] == base) & (overall["metric"] == metric)
                          & (overall["controller"] == r.controller)][aircraft].item()
            assert got == expected.get(r.controller, "-")
            checked += 1
    assert checked > 10


def test_html_section_is_well_formed_and_escaped():
    ranking, claims = _frames()
    page = across_html(ranking, claims, "matlab")
    checker = _Checker()
    checker.feed(page)
    checker.close()
    assert checker.errors == [] and checker.stack == []
    assert page.startswith("<h2>Across aircraft</h2>") and checker.count["h2"] == 1
    assert checker.count["h3"] == 2  # base cases c and b
    assert checker.count["table"] == 3  # ranks of c; ranks and claims of b (c has no claims)
    # bold: a controller's place differs; 4 such rows in b, each over its 3 aircraft
    bold = [t for t in checker.text["b"] if t != "matlab"]  # the caption names the set in bold
    assert bold == ["1", "1", "2", "2=", "2", "1", "2=", "3", "-", "1", "2", "-"]  # rise time of pi, pid, anfis, anfis-pso
    assert "x < y & z: not judged somewhere" in checker.text["th"]  # escaped in the page, read back whole
    assert "x &lt; y &amp; z" in page
    assert "<td class='fails'>fails on: a1, a3</td>" in page
    assert "<td class='holds'>holds on all</td>" in page
    assert "<td class='noise'>holds or within noise on all</td>" in page
    sentence = ("1 of the 7 conclusions holds on all 3 aircraft (a1, a2, a3) beyond the noise "
                "(1 more holds or is within the noise on all): z: holds everywhere.")
    assert f"<p>{sentence}</p>" in page


def test_markdown_section():
    ranking, claims = _frames()
    text = across_markdown(ranking, claims)
    assert text.startswith("### Across aircraft\n\n") and text.endswith("\n")
    assert "as a1 / a2 / a3" in text and "metric set `matlab`" in text
    lines = text.splitlines()
    assert "#### c (aircraft)" in lines and "#### b (aircraft)" in lines
    assert lines.index("#### c (aircraft)") < lines.index("#### b (aircraft)")
    assert "| base | pi | 1 / 1 / - | - | - | - | - |" in lines
    assert "| base | pi | 1 / 1 / 2 * | 1 / 1 / 1 | - | - | - |" in lines
    assert "| base | anfis | 2= / 3 / - * | 2= / 3 / 3 | - | - | - |" in lines
    assert "| optimised | anfis-pso | 1 / 2 / - * | - | - | - | - |" in lines
    assert "| claim | a1 | a2 | a3 | on all |" in lines
    assert "| v: fails on two | does not hold | holds | does not hold | fails on: a1, a3 |" in lines
    assert ("1 of the 7 conclusions holds on all 3 aircraft (a1, a2, a3) beyond the noise "
            "(1 more holds or is within the noise on all): z: holds everywhere.") in lines


def test_no_aircraft_comparison_gives_empty_frames_and_text():
    ranking = ranking_frame(_summary(), {}, "matlab")
    claims = claims_across_frame(_claims(), {})
    assert ranking.empty and list(ranking.columns)[-1] == "same_order_on_all"
    assert claims.empty and list(claims.columns)[-1] == "on_all"
    assert across_html(ranking, claims, "matlab") == ""
    assert across_markdown(ranking, claims) == ""
    assert ranking_frame(summary_table(pd.DataFrame()), VARIANTS, "matlab").empty  # no finished runs
