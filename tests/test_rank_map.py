"""The report's rank map: its ranks, winners, text and size, from hand-made tables."""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET

import pandas as pd
import pytest

from pitchlab.campaign import rank_map
from pitchlab.campaign.figures import DPI
from pitchlab.campaign.report import best_by_metric
from pitchlab.campaign.tables import SUMMARY_METRICS, summary_table

NAN = math.nan
# per seed (three seeds), by hand: what each metric's ranking must be (module docstring of .tables)
SEEDS = {
    "pi": {"rise_time_s": [0.100, 0.101, 0.102], "overshoot_pct": [5.0, 5.0, 5.0],
           "settling_time_s": [1.0, 1.2, 1.1], "slew_rate_dps": [10.0, 10.0, 10.0], "rmse_deg": [0.1, 0.2, 0.3]},
    "pid": {"rise_time_s": [0.050, 0.051, 0.052], "overshoot_pct": [10.0, 10.0, 10.0],
            "settling_time_s": [2.0, 2.1, 2.2], "slew_rate_dps": [10.0, 10.0, 10.0], "rmse_deg": [0.5, 0.6, 0.7]},
    "fuzzy-pi": {"rise_time_s": [0.0505, 0.0515, 0.0525], "overshoot_pct": [NAN, NAN, NAN],
                 "settling_time_s": [0.5, 0.6, 0.7], "slew_rate_dps": [10.0, 10.0, 10.0],
                 "rmse_deg": [0.3, 0.4, 0.5]},
    "anfis-pso": {"rise_time_s": [0.02, 0.02, 0.02], "overshoot_pct": [1.0, 2.0, 3.0],
                  "settling_time_s": [0.3, 0.3, 0.3], "slew_rate_dps": [-0.0, 0.0, 0.0], "rmse_deg": [0.2, 0.2, 0.2]},
    "anfis-fpa": {"rise_time_s": [0.04, 0.04, 0.04], "overshoot_pct": [0.0, 0.0, 0.0],
                  "settling_time_s": [0.4, 0.4, 0.4], "slew_rate_dps": [5.0, 5.0, 5.0], "rmse_deg": [0.1, 0.1, 0.1]},
}
# (rank, shared) by hand: rise: pid and fuzzy-pi 0.5 ms apart, under the 10 ms resolution, tie;
# overshoot: fuzzy-pi never has a value, last; anfis-pso - anfis-fpa = 1, 2, 3: paired t = 2 / (1 / sqrt 3)
# = 3.46 on 2 dof, p = 0.074, a tie; slew: all equal, all share rank 1
EXPECTED = {
    "rise_time_s": {"pid": (1, True), "fuzzy-pi": (1, True), "pi": (3, False),
                    "anfis-pso": (1, False), "anfis-fpa": (2, False)},
    "overshoot_pct": {"pi": (1, False), "pid": (2, False), "fuzzy-pi": (3, False),
                      "anfis-fpa": (1, True), "anfis-pso": (1, True)},
    "settling_time_s": {"fuzzy-pi": (1, False), "pi": (2, False), "pid": (3, False),
                        "anfis-pso": (1, False), "anfis-fpa": (2, False)},
    "slew_rate_dps": {"pi": (1, True), "pid": (1, True), "fuzzy-pi": (1, True),
                      "anfis-pso": (1, False), "anfis-fpa": (2, False)},
    "rmse_deg": {"pi": (1, False), "fuzzy-pi": (2, False), "pid": (3, False),
                 "anfis-fpa": (1, False), "anfis-pso": (2, False)},
}


def _summary() -> pd.DataFrame:
    rows = []
    for c, values in SEEDS.items():
        for k in range(3):
            rows.append({"plant": "bench", "case": "hand", "condition": "faulted", "metric_set": "matlab",
                         "controller": c, "seed_index": k, "status": "ok",
                         **{m: values[m][k] for m in SUMMARY_METRICS}})
    return summary_table(pd.DataFrame(rows), SUMMARY_METRICS)


@pytest.fixture(scope="module")
def hand():
    summary = _summary()
    return summary, rank_map.rank_map_data(summary)


def test_the_map_has_the_ranks_and_winners_worked_out_by_hand(hand):
    _, rm = hand
    assert rm.groups == (("base", ("pi", "pid", "fuzzy-pi")), ("optimised", ("anfis-pso", "anfis-fpa")))
    assert [c.metric for c in rm.columns] == list(SUMMARY_METRICS)
    for m, expected in EXPECTED.items():
        for c, (rank, shared) in expected.items():
            cell = rm.cells[(c, m)]
            assert (cell.rank, cell.shared) == (rank, shared), (c, m)
            assert cell.winner == (rank == 1 and cell.has_value), (c, m)
    assert rm.winners("rise_time_s", "base") == ["pid", "fuzzy-pi"]
    assert rm.winners("slew_rate_dps", "base") == ["pi", "pid", "fuzzy-pi"]
    assert rm.winners("overshoot_pct", "optimised") == ["anfis-pso", "anfis-fpa"]
    assert rm.winners("overshoot_pct", "base") == ["pi"]
    assert rm.cells[("pid", "rise_time_s")].label == "#1=" and rm.cells[("pi", "rise_time_s")].label == "#3"
    assert rm.n_seeds == 3


def test_the_winners_are_the_ones_the_answers_name(hand):
    summary, rm = hand
    for group, _ in rm.groups:
        best = best_by_metric(summary, group)
        for m in SUMMARY_METRICS:
            assert sorted(rm.winners(m, group)) == sorted(best[m]), (group, m)


def test_a_cell_reads_the_value_as_the_catalogue_shows_it(hand):
    _, rm = hand
    # rise time in ms to .1f; overshoot %, .2f; settling s, .3f; slew deg/s, .1f; RMSE deg, .3f
    assert rm.cells[("pid", "rise_time_s")].text == "51.0"
    assert rm.cells[("pi", "overshoot_pct")].text == "5.00"
    assert rm.cells[("fuzzy-pi", "settling_time_s")].text == "0.600"
    assert rm.cells[("pi", "slew_rate_dps")].text == "10.0"
    assert rm.cells[("pi", "rmse_deg")].text == "0.200"
    assert rm.cells[("anfis-pso", "slew_rate_dps")].text == "0.0"  # not "-0.0"
    missing = rm.cells[("fuzzy-pi", "overshoot_pct")]
    assert (missing.text, missing.has_value, missing.winner, missing.label) == ("-", False, False, "")
    assert rank_map.cell_colour(missing) == rank_map.NO_VALUE_RGB
    headings = {c.metric: c for c in rm.columns}
    assert headings["rise_time_s"].heading == "rise time, ms"
    assert headings["rise_time_s"].ties == "ties within 10 ms"  # 0.01 s shown in ms
    assert headings["overshoot_pct"].better == "lower is better"


def test_the_map_reads_the_tables_ranks_and_does_not_rank_again(hand):
    summary, _ = hand
    flipped = summary.copy()  # a table whose ranks disagree with its means: the map follows the ranks
    rows = (flipped["metric"] == "rmse_deg") & (flipped["group"] == "base")
    flipped.loc[rows & (flipped["controller"] == "pi"), ["rank", "rank_shared"]] = [3, False]
    flipped.loc[rows & (flipped["controller"] == "pid"), ["rank", "rank_shared"]] = [1, False]
    rm = rank_map.rank_map_data(flipped)
    assert rm.winners("rmse_deg", "base") == ["pid"]
    assert rm.cells[("pi", "rmse_deg")].rank == 3 and rm.cells[("pi", "rmse_deg")].shade == 1.0


def test_the_colour_runs_from_rank_one_to_the_last_place_and_its_text_reads():
    assert rank_map.shade(1, 5) == 0.0 and rank_map.shade(5, 5) == 1.0 and rank_map.shade(3, 5) == 0.5
    assert rank_map.shade(1, 1) == 0.0
    assert rank_map.text_colour(rank_map.BEST_RGB) == "white"
    assert rank_map.text_colour(rank_map.WORST_RGB) == "black"
    assert rank_map.text_colour(rank_map.NO_VALUE_RGB) == "black"


def _many(n_other: int, name_chars: int = 12) -> pd.DataFrame:
    """A summary of the eleven thesis controllers and ``n_other`` users' ones, ranked by their
    order (one seed each)."""
    from pitchlab.campaign.tables import GROUPS

    names = list(GROUPS["base"]) + list(GROUPS["optimised"]) + [f"user{i:02d}".ljust(name_chars, "x")
                                                                 for i in range(n_other)]
    rows = [{"plant": "aircraft", "case": "thesis_33deg_aircraft", "condition": "faulted", "metric_set": "matlab",
             "controller": c, "seed_index": 0, "status": "ok",
             **{m: 0.1 * (i + 1) + 1000.0 * (m == "slew_rate_dps") for m in SUMMARY_METRICS}}
            for i, c in enumerate(names)]
    return summary_table(pd.DataFrame(rows), SUMMARY_METRICS)


@pytest.mark.parametrize("n_other", [0, 11])
def test_the_map_fits_the_page_and_its_rows_stay_readable(n_other):
    rm = rank_map.rank_map_data(_many(n_other, name_chars=40))
    lay = rank_map.layout(rm)
    assert lay.width_px <= rank_map.MAX_WIDTH_PX < 1400
    controllers = [top for kind, _, top in lay.rows if kind == "controller"]
    assert len(controllers) == 11 + n_other and len([k for k, _, _ in lay.rows if k == "group"]) == len(rm.groups)
    # a row is at least twice the value's font high (points -> page pixels), and rows do not overlap
    assert rank_map.ROW_IN * rank_map.PX_PER_INCH >= 2 * rank_map.VALUE_PT / 72 * rank_map.PX_PER_INCH
    assert all(b - a >= rank_map.ROW_IN - 1e-12 for a, b in itertools.pairwise(controllers))
    assert lay.height_in >= controllers[-1] + rank_map.ROW_IN
    widest = max(len(f"{c.text}  {c.label}") for c in rm.cells.values())
    assert widest * rank_map.CHAR_IN <= lay.column_in  # every cell's text within its column
    assert all(len(name) * rank_map.CHAR_IN <= lay.label_in for kind, name, _ in lay.rows if kind == "controller")


def test_many_metrics_still_fit():
    summary = _many(0)
    rm = rank_map.rank_map_data(summary)
    wide = rank_map.RankMap(rm.plant, rm.case, rm.metric_set, rm.groups, rm.columns * 4, rm.cells, rm.n_seeds)
    assert rank_map.layout(wide).width_px <= rank_map.MAX_WIDTH_PX


def test_the_drawn_map_has_the_laid_out_size():
    rm = rank_map.rank_map_data(_many(11))
    lay = rank_map.layout(rm)
    png, svg = rank_map.rank_map_figure(rm, svg=True)  # byte reproducibility: test_campaign_report, on a campaign's maps
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert width == pytest.approx(lay.width_in * DPI, abs=1) and height == pytest.approx(lay.height_in * DPI, abs=1)
    assert rank_map.display_width_px(png) <= rank_map.MAX_WIDTH_PX
    ET.fromstring(svg)
