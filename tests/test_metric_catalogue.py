"""The metric catalogue (pitchlab/flight/metric_catalogue.py): one entry per metric, and every
table, page, claim, figure and summary reading it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pitchlab
from pitchlab.campaign import across, claims, figures, markdown, report, tables
from pitchlab.core.errors import PitchlabError
from pitchlab.flight import metric_catalogue as mc
from pitchlab.flight import metrics
from pitchlab.flight.metric_catalogue import CATALOGUE, HIGHER, LOWER, TARGET, WHOLE_RUN, Metric, metric
from pitchlab.outputs.flight_report import summary_text

EXTENDING = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def _history(t, theta, cmd, temperature_on=None, noise_on=None):
    temp = np.zeros_like(t) if temperature_on is None else (t >= temperature_on).astype(float)
    noise = np.zeros_like(t) if noise_on is None else (t >= noise_on).astype(float)
    return pd.DataFrame({"theta_cmd_deg": cmd, "theta_deg": theta, "fault_temperature": temp, "fault_noise": noise},
                        index=pd.Index(t, name="time_s"))


@pytest.fixture(scope="module")
def history():
    """A 2 deg trim, a step to 14.5 deg at 1 s (tau 0.2 s), the faults at 4 s and 6 s."""
    t = np.round(np.arange(0.0, 10.0, 0.001), 6)
    cmd = np.where(t < 1.0, 2.0, 14.5)
    theta = np.where(t < 1.0, 2.0, 2.0 + 12.5 * (1 - np.exp(-(t - 1.0) / 0.2)))
    theta = theta + np.where(t >= 6.0, 0.05 * np.sin(2 * np.pi * 7 * t), 0.0)
    return _history(t, theta, cmd, temperature_on=4.0, noise_on=6.0)


# --- the catalogue against the metric sets ------------------------------------------------------

def test_every_key_any_metric_set_gives_has_a_catalogue_entry(history):
    for name, ms in metrics.METRIC_SETS.items():
        given = metrics.run_metrics(history, ms)
        assert tuple(given) == metrics.metric_keys(name)
        assert set(given) <= set(CATALOGUE), set(given) - set(CATALOGUE)
        for key in given:
            entry = metric(key)
            assert entry.sets is None or name in entry.sets, key
        assert ms.run_keys == mc.whole_run_keys(name)
        assert all(metric(k).kind == WHOLE_RUN for k in ms.run_keys)


def test_every_entry_is_given_by_a_registered_set(history):
    given = {k for m in metrics.run_metric_sets(history).values() for k in m}
    assert set(CATALOGUE) == given
    assert metrics.table_keys() == tuple(CATALOGUE)


def test_the_key_lists_are_the_catalogues_kinds():
    assert metrics.STEP_KEYS == ("rise_time_s", "overshoot_pct", "peak_time_s", "settling_time_s", "slew_rate_dps")
    assert metrics.RUN_KEYS == ("step_time_s", "initial_theta_deg", "target_theta_deg", "step_window_end_s",
                                "end_time_s")
    assert metrics.COMMON_KEYS == ("rmse_deg", "rmse_fault_free_deg", "rmse_temperature_deg", "rmse_noise_deg",
                                   "rmse_noise_pct", "final_10pct_max_error_deg", "final_10pct_mean_error_deg")
    assert metrics.METRIC_SETS["python-control"].run_keys == ()


def test_metrics_csv_columns_and_summary_metrics_keep_their_order():
    """metrics.csv's columns and summary.csv's metrics, in the order the files have always had."""
    assert tables.METRIC_COLUMNS == (
        "step_time_s", "initial_theta_deg", "target_theta_deg", "rise_time_s", "overshoot_pct", "peak_time_s",
        "settling_time_s", "slew_rate_dps", "rmse_deg", "rmse_fault_free_deg", "rmse_temperature_deg",
        "rmse_noise_deg", "rmse_noise_pct", "final_10pct_max_error_deg", "final_10pct_mean_error_deg",
        "step_window_end_s", "end_time_s", "scope_rise_time_s", "scope_overshoot_pct", "scope_settling_time_s",
        "scope_slew_rate_dps", "state_low_deg", "state_high_deg")
    assert tables.SUMMARY_METRICS == ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps", "rmse_deg")
    assert tables.EXTRA_METRICS == ("final_10pct_max_error_deg", "rmse_noise_deg", "rmse_noise_pct")
    assert mc.summary_keys() == tables.SUMMARY_METRICS + tables.EXTRA_METRICS
    assert figures.SWEEP_METRICS == (*tables.SUMMARY_METRICS, "rmse_noise_deg")
    assert markdown.COLUMNS == (*tables.SUMMARY_METRICS, "rmse_noise_pct", "final_10pct_max_error_deg")


def test_every_summarised_metric_has_a_direction_and_the_thesis_five_are_lower_is_better():
    for key in mc.summary_keys():
        assert metric(key).better in (LOWER, HIGHER, TARGET)
    assert mc.lower_is_better(tables.SUMMARY_METRICS)


def test_an_entry_states_its_unit_in_its_key_and_its_description():
    suffix = {"s": "_s", "deg": "_deg", "%": "_pct", "deg/s": "_dps"}
    for m in CATALOGUE.values():
        assert m.key.endswith(suffix[m.unit]), m.key
        assert m.description, m.key


# --- the entry's own rules -------------------------------------------------------------------------

def test_merit_makes_every_direction_lower_is_better():
    values = pd.Series([1.0, math.nan, 3.0])
    assert metric("rmse_deg").merit(values) is values
    higher = Metric("score_pct", "score", "score", "%", "common", better=HIGHER)
    assert list(higher.merit(values).fillna(-1)) == [-1.0, -1.0, -3.0]
    target = Metric("level_deg", "level", "level", "deg", "common", better=TARGET, target=2.0)
    assert target.merit(3.5) == 1.5 and target.merit(0.5) == 1.5
    with pytest.raises(PitchlabError, match="no direction"):
        metric("step_time_s").merit(1.0)


@pytest.mark.parametrize("bad, words", [
    (dict(kind="sometimes"), "kind"),
    (dict(better="sideways"), "better"),
    (dict(better=TARGET), "target"),
    (dict(kind=WHOLE_RUN), "sets"),
    (dict(sets=("matlab",)), "sets"),
    (dict(summary=9), "direction"),
    (dict(better=LOWER, views=("thesis",)), "summarised"),
    (dict(better=LOWER, views=("nowhere",)), "views"),
])
def test_an_entry_that_breaks_the_rules_is_refused(bad, words):
    fields = dict(key="x_s", label="x", short="x", unit="s", kind="common") | bad
    with pytest.raises(PitchlabError, match=words):
        Metric(**fields)


def test_an_unknown_metric_is_named():
    with pytest.raises(PitchlabError, match="'bogus_s' is not in the catalogue"):
        metric("bogus_s")


def test_a_set_whose_whole_run_keys_have_no_entry_is_refused():
    with pytest.raises(PitchlabError, match="not in the catalogue"):
        metrics.MetricSet("odd", "odd", lambda *a: {}, lambda t, y: {}, run_keys=("no_such_metric_s",))
    with pytest.raises(PitchlabError, match="not one of its whole-run metrics"):
        metrics.MetricSet("odd", "odd", lambda *a: {}, lambda t, y: {}, run_keys=("state_low_deg",))


def test_text_and_display_use_the_entrys_format_scale_and_unit():
    rise = metric("rise_time_s")
    assert rise.text(0.12345) == "0.123 s" and rise.text(math.nan) == "n/a" and rise.text(None) == "n/a"
    assert rise.display(0.12345) == "123.5" and rise.heading == "rise time, ms" and rise.short_heading == "rise, ms"
    assert metric("rmse_noise_pct").short_heading == "RMSE noise, % of step"


# --- every output reads its labels from the catalogue -------------------------------------------

def _summary_rows(metric_names, controllers=("anfis", "pi")):
    rows = []
    for i, c in enumerate(controllers):
        for m in metric_names:
            rows.append({"plant": "bench", "case": "c", "condition": "faulted", "metric_set": "matlab",
                         "group": tables.group_of(c), "controller": c, "metric": m, "n_runs": 2, "n_ok": 2,
                         "n_values": 2, "mean": 0.5 + i, "ci95_low": 0.4 + i, "ci95_high": 0.6 + i,
                         "position": 1 + i, "rank": 1 + i, "rank_shared": False})
    return pd.DataFrame(rows)


def test_every_table_columns_label_comes_from_the_catalogue():
    summary = _summary_rows(mc.summary_keys())
    # results.md
    head = markdown.case_table(summary, "bench", "c", "matlab").splitlines()[0]
    assert head == "| controller | ok runs | " + " | ".join(metric(m).short_heading for m in markdown.COLUMNS) + " |"
    # report.html's headline tables
    page = report.summary_html(summary, "base")
    assert re.findall(r"<th>([^<]+)</th>", page)[1:1 + len(tables.SUMMARY_METRICS)] == \
        [metric(m).heading for m in tables.SUMMARY_METRICS]
    # the answers: label, value in the display scale, display unit
    answers = " ".join(report.answer_sentences(summary))
    assert "rise time <b>anfis</b>, 500 ms" in answers and "slew rate <b>anfis</b>, 0.5 deg/s" in answers
    # across aircraft: the rank tables' headings
    ranking = pd.DataFrame([{"plant": "bench", "base_case": "c", "metric_set": "matlab", "group": "base",
                             "controller": "pi", "metric": m, "c172x": "1", "same_order_on_all": True}
                            for m in tables.SUMMARY_METRICS])
    text = across.across_markdown(ranking, pd.DataFrame())
    assert "| group | controller | " + " | ".join(metric(m).label for m in tables.SUMMARY_METRICS) + " |" in text


def test_the_sweep_panels_take_their_words_and_scale_from_the_catalogue(monkeypatch):
    monkeypatch.setattr(figures, "render", lambda fig, svg=False: fig)
    frame = _summary_rows(figures.SWEEP_METRICS).assign(value=1.0)
    fig = figures.sweep_figure(pd.concat([frame, frame.assign(value=2.0)]), "p", "t")
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_ylabel() for ax in shown] == [metric(m).heading for m in figures.SWEEP_METRICS]
    assert [ax.get_title() for ax in shown] == [metric(m).label for m in figures.SWEEP_METRICS]
    rise = shown[0].lines[0].get_ydata()
    assert list(rise) == [500.0, 500.0]  # 0.5 s in ms
    figures._pyplot().close(fig)


def test_claims_figures_and_words_come_from_the_catalogue():
    assert claims._fmt("rise_time_s", 0.5) == "500 ms" and claims._fmt("settling_time_s", 1.234) == "1.23 s"
    assert claims._fmt("overshoot_pct", 1.234) == "1.23 %" and claims._fmt("slew_rate_dps", 12.34) == "12.3 deg/s"
    assert claims._fmt("rmse_noise_deg", 0.01234) == "0.0123 deg"
    labels = [v.claim for v in claims.check_claims(_summary_rows(mc.summary_keys()))]
    for key in ("overshoot_pct", "settling_time_s", "slew_rate_dps", "rmse_deg"):
        assert f"ANFIS has the best {metric(key).label} of the five base controllers" in labels


def test_a_higher_is_better_metric_ranks_the_highest_first(monkeypatch):
    """The ranking follows the entry's direction: one new entry is all a new metric needs."""
    monkeypatch.setitem(CATALOGUE, "score_pct", Metric("score_pct", "score", "score", "%", "common",
                                                       better=HIGHER, resolution=0.01, summary=99))
    rows = [{"plant": "bench", "case": "c", "condition": "faulted", "metric_set": "matlab", "controller": c,
             "seed_index": s, "status": "ok", "score_pct": value + 0.01 * s}
            for c, value in (("pi", 10.0), ("pid", 50.0)) for s in range(3)]
    summary = tables.summary_table(pd.DataFrame(rows), ("score_pct",))
    ranks = dict(zip(summary["controller"], summary["rank"]))
    assert ranks == {"pid": 1, "pi": 2}
    assert summary.loc[summary["controller"] == "pid", "mean"].iloc[0] == pytest.approx(50.01)


@pytest.fixture(scope="module")
def bench_flight():
    return pitchlab.fly("thesis_12p5deg_bench", controller="pi")


def test_the_fly_summary_prints_each_value_in_its_catalogue_format(bench_flight):
    text = summary_text(bench_flight)
    every = metrics.run_metric_sets(bench_flight.run.history)
    for name, ms in every.items():
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(name + " "))
        assert line.split(None, 1)[1] == "   ".join(f"{metric(k).label} {metric(k).text(ms[k])}"
                                                   for k in mc.keys(view=mc.FLY))
    whole = next(ln for ln in text.splitlines() if ln.strip().startswith("whole run"))
    assert whole.endswith(" ".join(f"{metric(k).short} {metric(k).text(every['matlab'][k])}"
                                   for k in metrics.METRIC_SETS["matlab"].run_keys))
    m = bench_flight.metrics
    assert f"RMSE          {metric('rmse_deg').text(m['rmse_deg'])} (" in text
    assert f"= {metric('rmse_noise_pct').text(m['rmse_noise_pct'])} of the step)" in text


# --- docs/extending.md's metric section --------------------------------------------------------

def _metric_section_snippets() -> list[str]:
    text = EXTENDING.read_text()
    section = text.split("## A new metric\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_extending_metric_snippets_run(monkeypatch, history):
    entry_code, set_code = _metric_section_snippets()
    # the catalogue entry, as written in the CATALOGUE literal
    (entry,) = eval(entry_code, dict(vars(mc)))  # noqa: S307 - the documentation's own snippet
    assert isinstance(entry, Metric)
    monkeypatch.setitem(CATALOGUE, entry.key, entry)
    # the set, in metrics.py's namespace (a copy of METRIC_SETS: the registry is left as it is)
    namespace = dict(vars(metrics))
    namespace["METRIC_SETS"] = dict(metrics.METRIC_SETS)
    exec(set_code, namespace)  # noqa: S102 - the documentation's own snippet
    five = namespace["METRIC_SETS"]["five-percent"]
    assert "five-percent" not in metrics.METRIC_SETS
    assert five.run_keys == (entry.key,)
    result = metrics.run_metrics(history, five)
    assert tuple(result) == metrics.metric_keys(five)
    assert set(result) <= set(CATALOGUE)
    assert all(math.isfinite(result[k]) for k in metrics.STEP_KEYS)
    # a 5 % band settles sooner than python-control's 2 %
    assert result["settling_time_s"] < metrics.run_metrics(history)["settling_time_s"]
    assert result[entry.key] == pytest.approx(metrics.run_metrics(history)["slew_rate_dps"], rel=0.05)
