"""Comparison campaigns: seeds, statistics, executors, resuming, failures and bad input."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from pitchlab.campaign import compare
from pitchlab.campaign.executors import DaskExecutor, LocalExecutor
from pitchlab.campaign.plan import parse_controllers, run_seed, without_faults
from pitchlab.campaign.tables import mean_interval, paired_different, rank_within_noise
from pitchlab.campaign.worker import execute
from pitchlab.controllers import PIDGains
from pitchlab.outputs.history import read_history
from pitchlab.core.errors import PitchlabError
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings
from short_cases import short_case

CONTROLLERS = ("pi", "fuzzy-pid")
TABLES = ("metrics.csv", "summary.csv", "claims.csv")


def short_scenarios(tmp_path: Path) -> list[str]:
    """The two thesis cases cut short (aircraft 6 s, bench 1.2 s), faults kept."""
    return [str(short_case(name, tmp_path)) for name in ("thesis_12p5deg_aircraft", "thesis_12p5deg_bench")]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A small campaign (2 cases x 2 controllers x 2 conditions x 2 seeds = 16 runs), flown once
    on one local worker: the reference the other executors must match byte for byte."""
    base = tmp_path_factory.mktemp("campaign")
    scenarios = short_scenarios(base)
    out = base / "serial"
    result = compare(scenarios, controllers=CONTROLLERS, seeds=2, workers=1, out=out)
    return {"scenarios": scenarios, "out": out, "result": result, "base": base}


def table_bytes(out: Path) -> dict[str, bytes]:
    return {name: (Path(out) / name).read_bytes() for name in TABLES}


def test_run_seed_depends_on_identity_not_on_controller_or_order():
    a = run_seed(1, "aircraft", "thesis_12p5deg_aircraft", 0)
    assert a == run_seed(1, "aircraft", "thesis_12p5deg_aircraft", 0)
    others = {run_seed(2, "aircraft", "thesis_12p5deg_aircraft", 0), run_seed(1, "bench", "thesis_12p5deg_aircraft", 0),
              run_seed(1, "aircraft", "thesis_33deg_aircraft", 0), run_seed(1, "aircraft", "thesis_12p5deg_aircraft", 1)}
    assert a not in others and len(others) == 4
    assert 0 <= a < 2 ** 31


def test_fault_free_baseline_drops_only_the_fault_switches():
    sc = load_scenario("thesis_12p5deg_aircraft")
    free = without_faults(sc)
    assert [s.prop for e in free.events for s in e.sets] == ["pitchlab/cmd/theta-deg"]
    assert free.event_times("pitchlab/cmd/theta-deg") == sc.event_times("pitchlab/cmd/theta-deg")


def test_interval_and_paired_test_match_scipy():
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 0.5, 7)
    n, mean, low, high = mean_interval(x)
    ref = stats.t.interval(0.95, 6, loc=np.mean(x), scale=stats.sem(x))
    assert n == 7 and mean == pytest.approx(np.mean(x)) and (low, high) == pytest.approx(ref)
    for shift in (0.05, 0.3, 1.0):
        y = x + shift + rng.normal(0, 0.2, 7)
        expected = stats.ttest_rel(x, y).pvalue < 0.05
        assert paired_different(pd.Series(x), pd.Series(y)) == expected


def test_ranking_shares_ranks_within_noise_and_puts_missing_values_last():
    seeds = range(5)
    noise = np.array([0.0, 0.1, -0.1, 0.05, -0.05])
    series = {"a": pd.Series(1.0 + noise, index=seeds), "b": pd.Series(1.01 + noise[::-1], index=seeds),
              "c": pd.Series(3.0 + noise, index=seeds), "d": pd.Series([0.5, np.nan, 0.5, 0.5, 0.5], index=seeds)}
    ranks = rank_within_noise(series)
    assert ranks["a"][:2] == (1, True) and ranks["b"][:2] == (1, True)
    assert ranks["c"][:2] == (3, False)
    assert ranks["d"][0] == 4  # lowest mean, but one run has no value
    # a difference below the resolution is a tie even with no spread at all
    flat = {"x": pd.Series([2.0] * 3), "y": pd.Series([2.004] * 3)}
    assert rank_within_noise(flat, resolution=0.01)["y"][:2] == (1, True)
    assert rank_within_noise(flat)["y"][:2] == (2, False)


def test_small_campaign_tables_and_report(small):
    out, result = small["out"], small["result"]
    every = result.metrics
    m = result.runs
    assert len(m) == 16 and (m["status"] == "ok").all()
    assert list(every.columns[:9]) == ["plant", "case", "scenario", "design_scenario", "controller", "condition",
                                       "seed_index", "run_seed", "metric_set"]
    # metrics.csv: a row per run and metric set, each run's rows together, in the registry's order
    assert len(every) == 32 and list(every["metric_set"][:2]) == ["python-control", "matlab"]
    assert (every.groupby(list(every.columns[:8]))["metric_set"].apply(tuple) == ("python-control", "matlab")).all()
    assert pd.read_csv(out / "metrics.csv").shape == every.shape
    pc, ml = (every[every["metric_set"] == name].reset_index(drop=True) for name in ("python-control", "matlab"))
    for column in ("rmse_deg", "rmse_noise_deg", "rmse_noise_pct", "final_10pct_max_error_deg"):
        assert pc[column].equals(ml[column])
    assert ml["scope_rise_time_s"].notna().all() and pc["scope_rise_time_s"].isna().all()
    assert ml["state_high_deg"].notna().all()
    faulted = ml[ml["condition"] == "faulted"]
    amplitude = (faulted["target_theta_deg"] - faulted["initial_theta_deg"]).abs()
    assert np.allclose(faulted["rmse_noise_pct"], 100 * faulted["rmse_noise_deg"] / amplitude)
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary.columns[:4]) == ["plant", "case", "condition", "metric_set"]
    assert set(summary["metric_set"]) == {"python-control", "matlab"} and "rmse_noise_pct" in set(summary["metric"])
    per_set = summary.groupby("metric_set").size()
    assert per_set["matlab"] == per_set["python-control"]
    one = summary[(summary["metric_set"] == "matlab") & (summary["plant"] == "bench") & (summary["controller"] == "pi")
                  & (summary["condition"] == "faulted") & (summary["metric"] == "overshoot_pct")].iloc[0]
    ml_values = ml[(ml["plant"] == "bench") & (ml["controller"] == "pi") & (ml["condition"] == "faulted")]
    assert one["mean"] == pytest.approx(ml_values["overshoot_pct"].mean())
    claims = pd.read_csv(out / "claims.csv")
    assert list(claims.columns[:3]) == ["plant", "case", "metric_set"] and set(claims["metric_set"]) == {"matlab"}
    # common random numbers: every controller of a seed meets the same seed
    seeds = m.groupby(["plant", "case", "seed_index"])["run_seed"].nunique()
    assert (seeds == 1).all()
    # the baseline never sees a fault, the faulted run does
    for r in m.itertuples():
        h = read_history(out / "runs" / "history" / f"{r.plant}--{r.case}--{r.controller}--{r.condition}--seed{r.seed_index}.parquet")
        assert (h["fault_noise"].max() == 1) == (r.condition == "faulted")
        # the tidy row holds the metrics of its own history
        if r.condition == "faulted":
            tail = h[h.index >= h.index[-1] * 0.9]
            assert r.final_10pct_max_error_deg == pytest.approx((tail["theta_deg"] - tail["theta_cmd_deg"]).abs().max(),
                                                                 abs=1e-5)  # the store keeps 1e-5 deg
    s = result.summary
    one = s[(s["plant"] == "aircraft") & (s["condition"] == "faulted") & (s["controller"] == "pi")
            & (s["metric"] == "rmse_deg")].iloc[0]
    values = m[(m["plant"] == "aircraft") & (m["condition"] == "faulted") & (m["controller"] == "pi")]["rmse_deg"]
    assert one["mean"] == pytest.approx(values.mean()) and one["n_ok"] == 2
    page = (out / "report.html").read_text()
    assert page.count("<img") == 4 and "data:image/png;base64," in page  # an overlay and a rank map per case
    assert "Table 4.5 layout" in page and "claims" in page
    assert "Metric set <b>matlab</b>" in page and "The same runs in metric set python-control" in page
    # self-contained: nothing fetched from elsewhere
    assert not re.search(r"""(src|href)=["'](?!data:)""", page)
    assert {p.name for p in (out / "plots").iterdir()} == {
        f"{kind}_{plant}--{Path(sc).stem}.png" for plant, sc in zip(("aircraft", "bench"), small["scenarios"])
        for kind in ("overlay", "rankmap")}
    assert not (out / "svg").exists()  # SVG copies only with --svg


def test_two_workers_and_dask_give_the_same_bytes(small, dask_scheduler):
    reference = table_bytes(small["out"])
    two = small["base"] / "two"
    compare(small["scenarios"], controllers=CONTROLLERS, seeds=2, workers=2, out=two)
    assert table_bytes(two) == reference
    dask_out = small["base"] / "dask"
    compare(small["scenarios"], controllers=CONTROLLERS, seeds=2, executor="dask", scheduler=dask_scheduler,
            out=dask_out)
    assert table_bytes(dask_out) == reference
    # the per-run histories too
    histories = sorted((small["out"] / "runs" / "history").glob("*.parquet"))
    assert len(histories) == 16
    for path in histories:
        assert (dask_out / "runs" / "history" / path.name).read_bytes() == path.read_bytes()


def test_rerun_skips_finished_runs(small):
    result = compare(small["scenarios"], controllers=CONTROLLERS, seeds=2, workers=1, out=small["out"])
    assert result.flown == 0 and result.skipped == 16


def test_killed_campaign_resumes_to_the_same_tables(small, tmp_path, cli_here):
    """SIGKILL the whole campaign (master and worker) midway, rerun the command: the tables
    are those of the fixture's uninterrupted run (16 runs: a middle to kill in). The killed
    command is its own interpreter (a process group to kill); the rerun is the same command in
    this process (the resume is the store's, not the interpreter's)."""
    out = tmp_path / "killed"
    args = ["compare", *small["scenarios"], "--controllers", ",".join(CONTROLLERS), "--seeds", "2", "--workers", "1",
            "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "pitchlab", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "runs").glob("*.json"))) < 5:
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(list((out / "runs").glob("*.json")))
    assert 5 <= done < 16, "the campaign must be killed midway"
    assert not (out / "metrics.csv").exists()
    again = cli_here(*args)
    assert again.returncode == 0, again.stderr
    assert f"{16 - done} flown now, {done} already finished" in again.stdout
    assert table_bytes(out) == table_bytes(small["out"])


def test_a_killed_worker_costs_only_a_retry(small, tmp_path):
    out = tmp_path / "worker-killed"
    ex = LocalExecutor(workers=2)
    state = {}

    def fly():
        state["result"] = compare(small["scenarios"], controllers=CONTROLLERS, seeds=2, runner=ex, out=out)

    thread = threading.Thread(target=fly)
    thread.start()
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "runs").glob("*.json"))) < 3:
        time.sleep(0.02)
    pids = ex.pids()
    assert pids, "the pool should be running"
    os.kill(pids[0], signal.SIGKILL)
    thread.join(timeout=300)
    m = state["result"].runs
    assert len(m) == 16 and (m["status"] == "ok").all()
    assert table_bytes(out) == table_bytes(small["out"])


class _DiesInWorker:
    """A task whose every attempt kills the worker process flying it."""

    run_id = "dies"

    @property
    def scenario(self):
        os._exit(7)


def test_a_run_that_kills_its_worker_twice_is_marked_failed_and_others_go_on():
    sc = load_scenario("thesis_12p5deg_bench")
    from pitchlab.campaign.plan import RunTask

    good = RunTask("good", "bench", sc.name, "pi", "faulted", 0, sc, RunSettings(plant="bench", controller="pi"),
                   PIDGains(kp=1.0, ki=1.0))
    records = []
    LocalExecutor(workers=1).run([_DiesInWorker(), good], records.append)
    by_id = {r["run_id"]: r for r in records}
    assert by_id["dies"]["status"] == "failed" and "exit code 7" in by_id["dies"]["message"]
    assert by_id["dies"]["attempts"] == 2
    assert by_id["good"]["status"] == "ok"


def test_a_diverging_controller_is_marked_not_raised():
    sc = load_scenario("thesis_33deg_aircraft")
    from pitchlab.campaign.plan import RunTask

    wild = RunTask("wild", "aircraft", sc.name, "pid", "faulted", 0, sc, RunSettings(controller="pid"),
                   PIDGains(kp=5.0, ki=50.0))  # pulls beyond the load-factor limits
    record = execute(wild)
    assert record["status"] == "diverged" and "load factor" in record["message"]
    assert record["history_parquet"]


def test_bad_input_is_refused_before_any_run(small, tmp_path, cli_here):
    def cli(*args):  # in this process; the first refusal also by the command's own interpreter
        return cli_here("compare", *args)

    r = subprocess.run([sys.executable, "-m", "pitchlab", "compare", "--controllers", "pi,nosuch"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nosuch" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert cli("--controllers", "pi,nosuch").stderr == r.stderr
    bad = tmp_path / "bad.xml"
    bad.write_text("<runscript><use aircraft='pitchlab_c172x'/></runscript>")
    out = tmp_path / "refused"
    r = cli("nosuch_scenario", str(bad), "sweep_airspeed", "--plant", "bench", "--out", str(out))
    assert r.returncode == 2 and "3 problems" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "nosuch_scenario" in r.stderr and "bad.xml" in r.stderr and "sweep_airspeed" in r.stderr
    assert not out.exists()
    r = cli(*small["scenarios"], "--controllers", ",".join(CONTROLLERS), "--seeds", "3", "--out", str(small["out"]))
    assert r.returncode == 2 and "different campaign" in r.stderr and "seeds" in r.stderr
    assert table_bytes(small["out"])  # untouched
    r = cli("--workers", "0")
    assert r.returncode == 2 and "--workers" in r.stderr
    with pytest.raises(PitchlabError, match="cannot reach the dask scheduler"):
        DaskExecutor("tcp://127.0.0.1:9", connect_timeout_s=1.0).check()
    r = cli("--executor", "dask", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "d"))
    assert r.returncode == 2 and "cannot reach the dask scheduler" in r.stderr


def test_parse_controllers():
    assert len(parse_controllers("thesis")) == 11 and len(parse_controllers("all")) == 17
    assert parse_controllers("pi, anfis-pso") == ("pi", "anfis-pso")
    with pytest.raises(PitchlabError, match="twice"):
        parse_controllers("pi,pi")


def _summary_of(values: dict[str, list[float]], metric: str) -> pd.DataFrame:
    """A faulted summary of one metric from per-seed values per controller (NaN: no value)."""
    rows = []
    for c, v in values.items():
        for k, x in enumerate(v):
            rows.append({"plant": "bench", "case": "c", "scenario": "c", "design_scenario": "c", "controller": c,
                         "condition": "faulted", "seed_index": k, "run_seed": k, "status": "ok", "message": "",
                         metric: x})
    from pitchlab.campaign.tables import summary_table

    m = pd.DataFrame(rows)
    return summary_table(m, metric_names=(metric,))


def test_claims_verdicts_follow_the_ranking():
    from pitchlab.campaign.claims import FAILS, HOLDS, NO_DATA, WITHIN_NOISE, check_claims

    def verdict(values, metric, claim_start):
        out = [v for v in check_claims(_summary_of(values, metric)) if v.claim.startswith(claim_start)]
        return out[0].verdict

    noise = [0.0, 0.1, -0.1, 0.05, -0.05]
    clear = {"anfis": [1 + n for n in noise], "fuzzy-pid": [2 + n for n in noise], "fuzzy-pi": [3 + n for n in noise],
             "pi": [4 + n for n in noise], "pid": [5 + n for n in noise]}
    assert verdict(clear, "overshoot_pct", "ANFIS has the best overshoot") == HOLDS
    assert verdict(clear, "overshoot_pct", "overshoot: ANFIS, then") == HOLDS
    assert verdict(clear, "rise_time_s", "PI and PID rise fastest") == FAILS
    close = dict(clear, **{"fuzzy-pid": [1.01 + n for n in noise[::-1]]})
    assert verdict(close, "overshoot_pct", "ANFIS has the best overshoot") == WITHIN_NOISE
    swapped = dict(close, anfis=[1.02 + n for n in noise])
    assert verdict(swapped, "overshoot_pct", "ANFIS has the best overshoot") == WITHIN_NOISE
    unsettled = dict(clear, anfis=[math.nan] * 5)
    assert verdict(unsettled, "settling_time_s", "ANFIS has the best settling") == FAILS
    nothing = {c: [math.nan] * 5 for c in clear}
    assert verdict(nothing, "settling_time_s", "ANFIS has the best settling") == NO_DATA


def test_a_worker_that_dies_idle_costs_nothing():
    """A worker killed between runs (the OOM killer, say) is replaced; no run is lost or failed."""
    import types

    ex = LocalExecutor(workers=1)
    tasks = [types.SimpleNamespace(run_id=f"t{i}") for i in range(3)]  # each ends as an 'error' record
    seen = []

    def on_record(record):
        seen.append(record["run_id"])
        if len(seen) == 1:
            for pid in ex.pids():
                os.kill(pid, signal.SIGKILL)
            time.sleep(0.3)

    ex.run(tasks, on_record)
    assert sorted(seen) == ["t0", "t1", "t2"]


class _AlsoDies(_DiesInWorker):
    run_id = "also-dies"


def test_workers_that_cannot_start_stop_the_campaign():
    """Three deaths on a first run before any run has finished: the workers cannot run at all
    (a script without a main guard, say), so the campaign stops with one line."""
    with pytest.raises(PitchlabError, match="die before finishing any run"):
        LocalExecutor(workers=1).run([_DiesInWorker(), _AlsoDies()], lambda record: None)


def test_runs_failed_by_a_dead_worker_are_flown_again_on_resume(tmp_path):
    from pitchlab.campaign.store import CampaignStore

    store = CampaignStore(tmp_path / "c", {"x": 1})
    store.open({})
    store.save({"run_id": "a", "status": "ok", "metrics": {}, "history_parquet": b"x"})
    store.save({"run_id": "b", "status": "failed", "metrics": {}, "history_parquet": None})
    store.save({"run_id": "c", "status": "diverged", "metrics": {}, "history_parquet": b"y"})
    assert sorted(store.finished()) == ["a", "c"]
    with pytest.raises(PitchlabError, match="different campaign"):
        CampaignStore(tmp_path / "c", {"x": 2}).check()


def test_runs_that_end_in_trouble_rank_after_those_that_do_not():
    seeds = range(5)
    good = pd.Series([2.0, 2.1, 1.9, 2.05, 1.95], index=seeds)
    flaky = pd.Series([1.0, np.nan, 1.1, np.nan, 0.9], index=seeds)  # two diverged runs
    ranks = rank_within_noise({"good": good, "flaky": flaky})
    assert ranks["good"][0] == 1 and ranks["flaky"][0] == 2
    none = {"a": pd.Series([np.nan] * 3), "b": pd.Series([np.nan] * 3), "c": pd.Series([1.0, 1.1, 0.9])}
    r = rank_within_noise(none)
    assert r["c"][:2] == (1, False) and r["a"][:2] == r["b"][:2] == (2, True)
    # one seed: the resolution decides
    assert rank_within_noise({"x": pd.Series([1.0]), "y": pd.Series([1.5])}, resolution=0.1)["y"][:2] == (2, False)


def test_a_scheduler_that_never_answers_is_refused_in_time():
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(5)
    held = []
    stop = threading.Event()

    def accept():
        listener.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(listener.accept()[0])
            except OSError:
                pass

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    start = time.time()
    try:
        with pytest.raises(PitchlabError, match="cannot reach the dask scheduler"):
            DaskExecutor(f"tcp://127.0.0.1:{listener.getsockname()[1]}", connect_timeout_s=1.0).check()
    finally:
        stop.set()
        thread.join()
        listener.close()
    assert time.time() - start < 20


class _Hangs:
    """A task whose every attempt hangs its worker."""

    run_id = "hangs"

    @property
    def scenario(self):
        time.sleep(3600)


def test_a_hung_run_is_killed_retried_once_and_marked_failed():
    records = []
    LocalExecutor(workers=1, run_timeout_s=1.0).run([_Hangs()], records.append)
    assert records[0]["status"] == "failed" and "no result after 1 s" in records[0]["message"]


def test_shared_noise_gives_both_cases_of_a_plant_the_same_seeds():
    from pitchlab.campaign.plan import plan_runs

    cases = [("bench", load_scenario("thesis_12p5deg_bench")), ("bench", load_scenario("thesis_33deg_bench"))]
    specs = {("bench", sc.case, "pi"): PIDGains(kp=1.0, ki=1.0) for _, sc in cases}

    def seeds(noise):
        tasks = plan_runs(cases, ("pi",), 3, 1, specs, noise=noise)
        return {(t.case, t.seed_index): t.settings.seed for t in tasks}

    per_case, shared = seeds("per-case"), seeds("shared")
    for k in range(3):
        assert shared[("thesis_12p5deg_bench", k)] == shared[("thesis_33deg_bench", k)] == run_seed(1, "bench", None, k)
        assert per_case[("thesis_12p5deg_bench", k)] != per_case[("thesis_33deg_bench", k)]
        assert per_case[("thesis_33deg_bench", k)] == run_seed(1, "bench", "thesis_33deg_bench", k)
    assert len({shared[("thesis_12p5deg_bench", k)] for k in range(3)}) == 3
    with pytest.raises(PitchlabError, match="allowed: per-case, shared"):
        plan_runs(cases, ("pi",), 1, 1, specs, noise="common")


def short_bench_cases(tmp_path: Path) -> list[str]:
    """The two bench cases (12.5 and 33 deg) cut to 1.2 s, faults at 0.6 and 0.9 s."""
    return [str(short_case(name, tmp_path)) for name in ("thesis_12p5deg_bench", "thesis_33deg_bench")]


def test_shared_noise_campaign(tmp_path, cli_here):
    """``--noise shared``: one run seed per plant and seed index across the two cases, so the same
    noise realisation; the mode is in the campaign's identity, so resuming with the other is refused
    (the refusal in this process, the campaign by the command's own interpreter)."""
    scenarios = short_bench_cases(tmp_path)
    out = tmp_path / "shared"
    cmd = [sys.executable, "-m", "pitchlab", "compare", *scenarios, "--controllers", "pi", "--seeds", "2",
           "--workers", "1", "--noise", "shared", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m = pd.read_csv(out / "metrics.csv")
    assert set(m["metric_set"]) == {"python-control", "matlab"} and len(m) == 2 * 2 * 2 * 2
    by_seed = m.groupby("seed_index")["run_seed"].nunique()
    assert (by_seed == 1).all() and m["run_seed"].nunique() == 2
    assert set(m["case"]) == {Path(s).stem for s in scenarios}
    import json

    assert json.loads((out / "campaign.json").read_text())["identity"]["noise"] == "shared"
    again = cli_here(*cmd[3:-4], "--noise", "per-case", "--out", out)
    assert again.returncode == 2 and "different campaign" in again.stderr and "noise" in again.stderr


@pytest.mark.parametrize("args,message", [
    (["--noise", "common"], "argument --noise: invalid choice: 'common'"),
    (["--metric-set", "simulink"], "argument --metric-set: invalid choice: 'simulink'"),
    (["--fuzzy-reading", "nope"], "argument --fuzzy-reading: invalid choice: 'nope'"),
])
def test_bad_campaign_options_are_one_line(tmp_path, cli_here, args, message):
    r = cli_here("compare", *args, "--out", str(tmp_path / "c"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and message in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "c").exists()


def test_compare_api_refuses_unknown_options(tmp_path):
    for kwargs, message in (({"noise": "common"}, "unknown noise mode"), ({"metric_set": "x"}, "unknown metric set"),
                            ({"fuzzy_reading": "x"}, "unknown fuzzy reading")):
        with pytest.raises(PitchlabError, match=message):
            compare(["thesis_12p5deg_bench"], controllers=("pi",), seeds=1, out=tmp_path / "c", **kwargs)
    assert not (tmp_path / "c").exists()
