"""The campaign report leads with answers: best controllers, sweep curves, seed bands, phase costs, figures."""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pitchlab.campaign import compare
from pitchlab.campaign import rank_map, report as campaign_report
from pitchlab.campaign.figures import DPI, seed_band, sweep_point, sweeps_of, thin
from pitchlab.campaign.runner import _reader
from pitchlab.campaign.store import CampaignStore
from pitchlab.campaign.tables import SUMMARY_METRICS, runs_of, summary_table, to_csv_text
from pitchlab.flight.sweeps import load_scenarios

CONTROLLERS = ("pi", "pid")
SWEEP_VALUES = (0.25, 1.0)


def small_report_campaign(base: Path, seeds: int = 2, svg: bool = True):
    """A short bench case (1.2 s, faults at 0.6 and 0.9 s) and a two-point noise sweep on it:
    (result, the sweep file); with ``svg`` its figures as SVG too."""
    text = (Path(__file__).parents[1] / "scenarios" / "thesis_12p5deg_bench.xml").read_text()
    text = re.sub(r'end="[0-9.]+"', 'end="1.2"', text).replace("ge 2.0 ", "ge 0.6 ").replace("ge 3.0 ", "ge 0.9 ")
    xml = base / "short_bench.xml"
    xml.write_text(text)
    sweep = base / "short_noise.toml"
    sweep.write_text(f'base = "{xml.name}"\nparameter = "noise_scale"\nvalues = [{", ".join(map(str, SWEEP_VALUES))}]\n')
    result = compare([str(xml), str(sweep)], controllers=CONTROLLERS, seeds=seeds, workers=1, out=base / "out",
                     svg=svg)
    return result, sweep


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    result, sweep = small_report_campaign(base)
    return {"result": result, "out": base / "out", "sweep": sweep,
            "page": (base / "out" / "report.html").read_text()}


def _ml(frame):
    return frame[frame["metric_set"] == "matlab"]


def test_the_answers_name_the_controller_with_the_lowest_mean(campaign):
    page, m = campaign["page"], _ml(campaign["result"].metrics)
    ok = m[(m["condition"] == "faulted") & (m["status"] == "ok")]
    words = {"rise_time_s": "rise time", "overshoot_pct": "overshoot", "settling_time_s": "settling time",
             "slew_rate_dps": "slew rate", "rmse_deg": "RMSE"}
    for (plant, case), part in ok.groupby(["plant", "case"]):
        means = part.groupby("controller")[list(SUMMARY_METRICS)].mean()
        block = page.split(f"<h3>{case} ({plant})</h3>", 1)[1].split("<h3>", 1)[0]
        for metric in SUMMARY_METRICS:
            leader = means[metric].idxmin()
            assert re.search(rf"{words[metric]} <b>{leader}</b>", block), (case, metric)
        # overall: the mean rank over the five metrics, from the ranks the page's tables print
        s = campaign["result"].summary
        ranks = s[(s["case"] == case) & (s["condition"] == "faulted") & (s["metric_set"] == "matlab")
                  & s["metric"].isin(SUMMARY_METRICS)].groupby("controller")["rank"].mean()
        best = sorted(c for c in ranks.index if ranks[c] == ranks.min())
        assert re.search(r"Overall, " + " and ".join(f"<b>{c}</b>" for c in best) + " leads?", block)


def test_rank_one_is_highlighted_and_only_rank_one(campaign):
    page = campaign["page"]
    best = re.findall(r"<td class='best'>[^<]*(?:<small>[^<]*</small>)? <b>([^<]+)</b>", page)
    assert best and all(label in ("1", "1=") for label in best)
    others = re.findall(r"<td>[-0-9.e+]+(?: <small>[^<]*</small>)? <b>([^<]+)</b>", page)
    assert "1" not in others and "1=" not in others


def test_an_interval_is_printed_only_when_it_has_width(campaign):
    assert campaign_report.value_text(0.003773, 0.003773, 0.003773) == "0.003773"
    assert campaign_report.value_text(1.5, 1.25, 1.75) == "1.5 <small>[1.25, 1.75]</small>"
    assert campaign_report.value_text(0.5, 0.4, 0.6, 1000.0) == "500 <small>[400, 600]</small>"
    assert campaign_report.value_text(float("nan"), 0, 1) == "-"
    assert not re.search(r"\[([^,\]]+), \1\]", campaign["page"])


def test_every_sweep_has_one_figure_of_its_metrics_against_the_parameter(campaign):
    out, summary = campaign["out"], campaign["result"].summary
    assert sweep_point("short_noise[noise_scale=0.25]").value == 0.25
    assert sweep_point("short_noise[noise_scale=1]@c310").suffix == "@c310"
    assert sweep_point("thesis_12p5deg_bench") is None
    cases = [sc.case for sc in load_scenarios(str(campaign["sweep"]))]
    assert sweeps_of(summary) == {("bench", "short_noise", "noise_scale", ""): cases}
    png = (out / "plots" / "sweep_bench--short_noise.png").read_bytes()
    assert _png_dpi(png) == pytest.approx(DPI, abs=0.1)
    ET.fromstring((out / "svg" / "sweep_bench--short_noise.svg").read_bytes())  # well-formed SVG
    assert campaign["page"].count("alt='sweep ") == 1


def test_the_report_opens_with_a_rank_map_of_each_case(campaign):
    out, page, summary = campaign["out"], campaign["page"], campaign["result"].summary
    cases = list(dict.fromkeys(zip(summary["plant"], summary["case"])))
    top = page.split("<h2>Answers</h2>", 1)[0]
    assert top.count("alt='rank map ") == len(cases) == 3 and page.count("alt='rank map ") == len(cases)
    assert "alt='rank map " in re.search(r"<img[^>]*>", page)[0]  # the first picture on the page
    for plant, case in cases:
        name = rank_map.file_stem(plant, case)
        png = (out / "plots" / f"{name}.png").read_bytes()
        assert _png_dpi(png) == pytest.approx(DPI, abs=0.1)
        ET.fromstring((out / "svg" / f"{name}.svg").read_bytes())
        assert f"width='{rank_map.display_width_px(png)}'" in top.split(f"alt='rank map {plant} {case}'", 1)[1][:40]


def test_the_overlay_band_spans_every_seed(campaign):
    out, runs = campaign["out"], runs_of(campaign["result"].metrics)
    read = _reader(CampaignStore(out, {}))
    rows = runs[(runs["controller"] == "pid") & (runs["condition"] == "faulted") & (runs["case"] == "short_bench")]
    histories = {r.seed_index: read(r) for r in rows.itertuples()}
    assert len(histories) == 2
    band = seed_band(histories)
    theta = np.column_stack([h["theta_deg"].to_numpy() for h in histories.values()])
    assert np.allclose(band["low"], theta.min(axis=1)) and np.allclose(band["high"], theta.max(axis=1))
    assert (band["high"] - band["low"]).max() > 0  # the seeds' noise differs once it is on
    drawn = thin(band, 100)  # what the figure draws: fewer points, the same envelope
    assert len(drawn) == 100 and drawn["low"].min() == band["low"].min() and drawn["high"].max() == band["high"].max()
    assert drawn.index[0] == band.index[0] and drawn["mean"].mean() == pytest.approx(band["mean"].mean(), abs=0.05)
    for name in ("overlay_bench--short_bench", "overlay_bench--short_noise_noise_scale=1"):
        assert _png_dpi((out / "plots" / f"{name}.png").read_bytes()) == pytest.approx(DPI, abs=0.1)
        assert (out / "svg" / f"{name}.svg").stat().st_size > 0


def _pandas_band(histories, column="theta_deg", points=None):
    """The seed band and its thinning as pandas computes them (the reference the figures' numpy follows)."""
    frame = pd.concat({k: h[column] for k, h in sorted(histories.items())}, axis=1)
    band = pd.DataFrame({"mean": frame.mean(axis=1), "low": frame.min(axis=1), "high": frame.max(axis=1),
                         "n": frame.notna().sum(axis=1)})
    if points is None or len(band) <= points:
        return band
    grouped = band.assign(block=np.arange(len(band)) * points // len(band), t=band.index.to_numpy()).groupby("block")
    return pd.DataFrame({"t": grouped["t"].first(), "mean": grouped["mean"].mean(), "low": grouped["low"].min(),
                         "high": grouped["high"].max(), "n": grouped["n"].min()}).set_index("t")


@pytest.mark.parametrize("seeds", [1, 5, 11])
def test_the_band_and_its_thinning_are_pandas_values_exactly(seeds):
    rng = np.random.default_rng(seeds)
    n = 4001
    index = pd.Index(np.arange(n) / 120.0, name="time_s")
    histories = {}
    for k in range(seeds):
        v = rng.normal(size=n) * 10.0 ** rng.uniform(-3, 3)
        v[rng.random(n) < 0.05] = np.nan
        v[:40] = np.nan  # a stretch no seed has: NaN, as pandas gives
        histories[k] = pd.DataFrame({"theta_deg": v}, index=index)
    histories[0].iloc[100, 0] = np.inf
    for points in (None, 1200, 333):
        mine = seed_band(histories) if points is None else thin(seed_band(histories), points)
        ref = _pandas_band(histories, points=points)
        assert list(mine.columns) == list(ref.columns) and np.array_equal(mine.index, ref.index)
        for c in ref.columns:
            assert mine[c].dtype == ref[c].dtype
            assert np.array_equal(mine[c].to_numpy(), ref[c].to_numpy(), equal_nan=True), (points, c)


@pytest.fixture(scope="module")
def figs(campaign):
    """The campaign's figures made again from its tables and histories (through the runner's reader)."""
    out, result = campaign["out"], campaign["result"]
    scenarios = {("bench", sc.case): sc for path in (out.parent / "short_bench.xml", campaign["sweep"])
                 for sc in load_scenarios(str(path))}
    return campaign_report.campaign_figures(result.metrics, result.summary, _reader(CampaignStore(out, {})), scenarios,
                                            svg=True)


def test_the_fault_cost_is_measured_in_the_phase_where_the_fault_acts(campaign, figs):
    out, runs = campaign["out"], runs_of(campaign["result"].metrics)
    read = _reader(CampaignStore(out, {}))
    costs = figs.fault_costs
    assert set(costs["phase"]) == {"temperature", "noise"}
    for r in costs.itertuples():
        key = dict(plant=r.plant, case=r.case, controller=r.controller, seed_index=r.seed_index)
        faulted = read(pd.Series({**key, "condition": "faulted"}))
        free = read(pd.Series({**key, "condition": "fault-free"}))
        on = (faulted["fault_temperature"] == 1) if r.phase == "temperature" else (faulted["fault_noise"] == 1)
        if r.phase == "temperature":
            on &= faulted["fault_noise"] == 0
        t = faulted.index[on.to_numpy()]
        assert t[0] == pytest.approx(0.6 if r.phase == "temperature" else 0.9, abs=2e-3)
        err = free.loc[t, "theta_deg"] - free.loc[t, "theta_cmd_deg"]
        assert r.fault_free_deg == pytest.approx(float(np.sqrt((err ** 2).mean())), rel=1e-9)
        row = runs[(runs["case"] == r.case) & (runs["controller"] == r.controller)
                   & (runs["condition"] == "faulted") & (runs["seed_index"] == r.seed_index)].iloc[0]
        assert r.faulted_deg == row[f"rmse_{r.phase}_deg"]
    assert "temperature-fault phase: RMSE, deg" in campaign["page"]


def test_the_summary_from_the_cases_is_the_summary_of_the_whole(campaign):
    """compare's summary comes from each case's, made in the render processes (report.FigureStream)."""
    result = campaign["result"]
    whole = summary_table(result.metrics)
    pd.testing.assert_frame_equal(result.summary, whole, check_exact=True)
    assert to_csv_text(result.summary) == to_csv_text(whole)
    assert result.summary["case"].nunique() > 1


def test_the_figures_are_byte_reproducible(campaign, figs):
    out = campaign["out"]
    assert figs.files and all((out / name).read_bytes() == data for name, data in figs.files.items())
    svg = next(data for name, data in figs.files.items() if name.endswith(".svg"))
    assert b"<dc:date>" not in svg and b"Matplotlib v" not in svg


def _png_dpi(data: bytes) -> float:
    """The PNG's resolution from its pHYs chunk, dots per inch."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    i = 8
    while i < len(data):
        length, kind = struct.unpack(">I4s", data[i:i + 8])
        body = data[i + 8:i + 8 + length]
        assert zlib.crc32(kind + body) == struct.unpack(">I", data[i + 8 + length:i + 12 + length])[0]
        if kind == b"pHYs":
            x, _, unit = struct.unpack(">IIB", body)
            assert unit == 1
            return x * 0.0254
        i += 12 + length
    raise AssertionError("no pHYs chunk")
