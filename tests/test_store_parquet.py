"""The campaign store's Parquet histories, ``pitchlab export`` and ``fly --history-format``."""

from __future__ import annotations

import gzip
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pitchlab.campaign import compare
from pitchlab.campaign.store import CampaignStore
from pitchlab.campaign.worker import history_csv_gz
from pitchlab.core.errors import PitchlabError
from pitchlab.campaign.export import export_campaign, run_filter
from pitchlab.outputs.history import KEY_COLUMNS, history_columns, history_mat, history_parquet, read_history
from pitchlab.flight.metrics import run_metric_sets
from pitchlab.core.files import _jsonable

SCENARIOS = ["thesis_12p5deg_bench", "thesis_12p5deg_aircraft"]
CONTROLLERS = ("pi", "pid")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """2 cases x 2 controllers x 2 conditions x 2 seeds = 16 runs, at the thesis's own lengths."""
    out = tmp_path_factory.mktemp("store") / "c"
    result = compare(SCENARIOS, controllers=CONTROLLERS, seeds=2, workers=2, out=out)
    return {"out": out, "result": result}


def _histories(out: Path) -> list[Path]:
    return sorted((out / "runs" / "history").glob("*.parquet"))


def test_the_history_folder_is_one_dataset_holding_every_run(campaign):
    out, result = campaign["out"], campaign["result"]
    files = _histories(out)
    assert [p.stem for p in files] == sorted(p.stem for p in (out / "runs").glob("*.json"))
    every = pd.read_parquet(out / "runs" / "history")  # the whole campaign, in one call
    assert list(every.columns[:len(KEY_COLUMNS) + 1]) == list(KEY_COLUMNS) + ["time_s"]
    runs = result.runs
    sizes = every.groupby(["plant", "case", "controller", "condition", "seed_index"]).size()
    assert len(sizes) == len(runs) == 16
    for r in runs.itertuples():
        rows = every[(every["plant"] == r.plant) & (every["case"] == r.case) & (every["controller"] == r.controller)
                     & (every["condition"] == r.condition) & (every["seed_index"] == r.seed_index)]
        assert rows["run_id"].nunique() == 1
        assert f"{rows['run_id'].iloc[0]}.parquet" in {p.name for p in files}
    # a column the plant does not have is null on its rows; the bench never has an airspeed
    assert every.loc[every["plant"] == "bench", "cas_kts"].isna().all()
    assert every.loc[every["plant"] == "aircraft", "cas_kts"].notna().all()
    # the copies are not stored; a direct reader gets each stored value in its column's unit,
    # the decimal read_history turns into the nearest float64
    assert not {"theta_ref_deg", "gyro_input_dps", "q_meas_dps"} & set(every.columns)
    one = every[every["run_id"] == files[0].stem]
    history = read_history(files[0])
    for column in ("theta_deg", "q_dps", "servo_voltage_v"):
        assert np.array_equal(one[column].astype(float).to_numpy(), history[column].to_numpy())
    stored_time = one["time_s"].astype(float).to_numpy()  # to the ns; read_history's, the flown grid
    assert np.abs(stored_time - history.index.to_numpy()).max() <= 5e-10


RESOLUTIONS = {"theta_cmd_deg": 1e-5, "theta_deg": 1e-5, "theta_meas_deg": 1e-5, "theta_ref_deg": 1e-4,
               "q_dps": 1e-4, "q_meas_dps": 1e-4, "gyro_input_dps": 1e-4, "gyro_output_dps": 1e-4,
               "gyro_temperature_K": 1e-3, "error_v": 1e-5, "controller_output_v": 1e-5, "servo_voltage_v": 1e-4,
               "servo_current_a": 1e-5, "servo_angle_deg": 1e-4, "servo_rate_dps": 1e-4, "elevator_deg": 1e-4,
               "cas_kts": 1e-4, "alpha_deg": 1e-4, "altitude_m": 1e-3, "load_factor_g": 1e-5, "phi_deg": 1e-4,
               "qbar_pa": 1e-2}
"""docs/campaigns.md's table of the store's resolutions (a copy's is its source's, at most 1e-4)."""


@pytest.mark.parametrize("name", ["thesis_12p5deg_bench", "thesis_33deg_aircraft"])
def test_a_stored_history_is_the_flown_one_within_half_its_resolution(name):
    """The store's precision touches no result: the worker measures the flown float64 history,
    and what it stores is that history within half of each column's stated resolution (the
    times, the fault switches and the NaNs exact)."""
    import pyarrow.parquet as pq

    from pitchlab.campaign.plan import RunTask
    from pitchlab.campaign.worker import execute
    from pitchlab.controllers.pid import PIDGains
    from pitchlab.flight.run import simulate
    from pitchlab.flight.scenarios import load_scenario
    from pitchlab.flight.settings import RunSettings

    sc = load_scenario(name)
    plant = sc.settings.get("plant", "aircraft")
    task = RunTask("r", plant, sc.name, "pi", "faulted", 0, sc, RunSettings(plant=plant, controller="pi"),
                   PIDGains(kp=1.0, ki=0.5))
    record = execute(task)
    flown = simulate(task.scenario, task.settings, task.spec).history
    assert record["metric_sets"] == _jsonable(run_metric_sets(flown))  # measured before storing
    stored = read_history(io.BytesIO(record["history_parquet"]))
    assert list(stored.columns) == list(flown.columns) == list(history_columns(plant))
    assert np.array_equal(stored.index.to_numpy(), flown.index.to_numpy())
    for column in flown.columns:
        a, b = flown[column].to_numpy(dtype=float), stored[column].to_numpy(dtype=float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), column
        error = np.nanmax(np.abs(a - b)) if np.isfinite(a).any() else 0.0
        if column in ("fault_temperature", "fault_noise"):
            assert error == 0.0
        else:
            assert error <= 0.5 * RESOLUTIONS[column] * (1 + 1e-9), (column, error)
    schema = pq.read_schema(io.BytesIO(record["history_parquet"]))
    assert {f.name: 10.0 ** -f.type.scale for f in schema if hasattr(f.type, "scale") and f.name != "time_s"} \
        == {c: r for c, r in RESOLUTIONS.items() if c not in ("theta_ref_deg", "gyro_input_dps", "q_meas_dps")}


def test_a_value_beyond_the_decimals_is_null_not_wrapped():
    from pitchlab.outputs.history_encoding import LIMIT, quantise

    integers, valid = quantise(np.array([1.234565, -np.inf, np.nan, LIMIT * 1e-5 * 2, 2.5e-5]), 5)
    assert list(valid) == [True, False, False, False, True]
    assert integers[0] == 123456 and integers[-1] == 2  # half to even


def test_other_readers_read_the_dataset(campaign):
    import pyarrow.dataset as ds

    out = campaign["out"]
    table = ds.dataset(out / "runs" / "history", format="parquet").to_table()
    assert table.num_rows == sum(len(read_history(p)) for p in _histories(out))
    for module in ("polars", "duckdb"):
        try:
            lib = __import__(module)
        except ImportError:
            continue
        glob = str(out / "runs" / "history" / "*.parquet")
        n = (lib.read_parquet(glob).height if module == "polars"
             else lib.sql(f"select count(*) from read_parquet('{glob}')").fetchall()[0][0])
        assert n == table.num_rows


class _FlownCsv:
    """An in-process executor that also keeps the gzip CSV (%.9g, the store before Parquet) of
    each flown float64 history: what the store is compared with."""

    name, workers = "in-process", 1

    def __init__(self):
        self.csv_gz: dict[str, int] = {}

    def check(self) -> None:
        pass

    def run(self, tasks, on_record) -> None:
        from pitchlab.campaign.worker import execute
        from pitchlab.flight.run import simulate

        for task in tasks:
            flown = simulate(task.scenario, task.settings, task.spec).history
            self.csv_gz[task.run_id] = len(history_csv_gz(flown))
            on_record(execute(task))


def test_the_store_is_five_times_smaller_than_the_gzip_csv(tmp_path):
    """Issue 12's target, on the 16 runs of the fixture's campaign (6.0 times; the default
    campaign's 440 runs: 5.2 times, docs/campaigns.md)."""
    runner = _FlownCsv()
    out = tmp_path / "c"
    compare(SCENARIOS, controllers=CONTROLLERS, seeds=2, out=out, runner=runner)
    files = _histories(out)
    assert sorted(p.stem for p in files) == sorted(runner.csv_gz) and len(files) == 16
    parquet = sum(p.stat().st_size for p in files)
    assert parquet * 5 <= sum(runner.csv_gz.values())


def test_history_bytes_are_reproducible(campaign):
    for path in _histories(campaign["out"])[:3]:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        keys = {k: table.column(k)[0].as_py() for k in KEY_COLUMNS}
        assert history_parquet(read_history(path), keys) == path.read_bytes()


def test_reading_some_columns_gives_those_of_the_whole_read(campaign):
    """What the report reads back (a few columns, copies among them) is the full read's values."""
    wanted = ("theta_deg", "theta_cmd_deg", "fault_noise", "q_meas_dps", "gyro_input_dps", "alpha_deg")
    for path in _histories(campaign["out"])[::5]:
        full, part = read_history(path), read_history(path, columns=wanted)
        assert list(part.columns) == [c for c in full.columns if c in wanted]
        assert part.index.equals(full.index)
        for c in part.columns:
            assert part[c].dtype == full[c].dtype
            assert np.array_equal(part[c].to_numpy(), full[c].to_numpy(), equal_nan=True), c


def test_a_damaged_parquet_history_is_flown_again(campaign, tmp_path):
    out = tmp_path / "c"
    shutil.copytree(campaign["out"], out)
    files = _histories(out)
    whole = {p.name: p.read_bytes() for p in files}
    data = bytearray(whole[files[0].name])
    data[len(data) // 2] ^= 0xFF  # same size, one byte changed
    files[0].write_bytes(bytes(data))
    lines = []
    again = compare(SCENARIOS, controllers=CONTROLLERS, seeds=2, workers=1, out=out, progress=lines.append)
    assert again.flown == 1 and again.skipped == 15
    assert any("history damaged" in line and files[0].stem in line for line in lines)
    assert {p.name: p.read_bytes() for p in _histories(out)} == whole
    assert (out / "metrics.csv").read_bytes() == (campaign["out"] / "metrics.csv").read_bytes()


def _old_campaign(folder: Path) -> Path:
    (folder / "runs").mkdir(parents=True)
    (folder / "campaign.json").write_text(json.dumps({"format": "pitchlab-campaign-1", "identity": {}}))
    (folder / "runs" / "bench--x--pi--faulted--seed0.csv.gz").write_bytes(gzip.compress(b"time_s\n0\n", mtime=0))
    return folder


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, timeout=300)


def test_an_old_format_campaign_is_refused_in_one_line(tmp_path):
    old = _old_campaign(tmp_path / "old")
    before = sorted(p.name for p in old.rglob("*"))
    with pytest.raises(PitchlabError, match="older pitchlab.*fresh --out"):
        CampaignStore(old, {"x": 1}).check()
    run = _cli("compare", "thesis_12p5deg_bench", "--controllers", "pi", "--seeds", "1", "--out", str(old))
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "fresh --out" in run.stderr
    assert sorted(p.name for p in old.rglob("*")) == before  # nothing written, nothing lost


def test_export_csv_is_fly_history_csv_of_each_selected_run(campaign, tmp_path):
    out = campaign["out"]
    paths = export_campaign(out, "csv", "aircraft--*--pi--*", tmp_path / "e")
    assert sorted(p.name for p in paths) == sorted(f"{p.stem}.csv" for p in _histories(out)
                                                   if p.stem.startswith("aircraft--") and "--pi--" in p.stem)
    for path in paths:
        history = read_history(out / "runs" / "history" / f"{path.stem}.parquet")
        # the same bytes as the store's former encoding, the columns of fly's history.csv
        assert path.read_bytes() == gzip.decompress(history_csv_gz(history))
        assert list(pd.read_csv(path, nrows=1).columns) == ["time_s"] + list(history_columns("aircraft"))
    bench = export_campaign(out, "csv", "plant=bench,controller=pid,condition=faulted", tmp_path / "b")
    assert [p.name for p in bench] == ["bench--thesis_12p5deg_bench--pid--faulted--seed0.csv",
                                       "bench--thesis_12p5deg_bench--pid--faulted--seed1.csv"]
    assert list(pd.read_csv(bench[0], nrows=1).columns) == ["time_s"] + list(history_columns("bench"))


def test_export_parquet_is_one_file_of_the_selected_runs(campaign, tmp_path):
    out = campaign["out"]
    (path,) = export_campaign(out, "parquet", "seed_index=1", tmp_path / "p")
    table = pd.read_parquet(path)
    chosen = [p for p in _histories(out) if p.stem.endswith("--seed1")]
    assert sorted(table["run_id"].unique()) == [p.stem for p in chosen]
    assert list(table.columns[:len(KEY_COLUMNS) + 1]) == list(KEY_COLUMNS) + ["time_s"]
    for p in chosen:  # physical float64, every column (the store's copies too), as read_history gives
        rows = table[table["run_id"] == p.stem].set_index("time_s")
        history = read_history(p)
        assert (rows[history.columns].dtypes == history.dtypes).all()
        pd.testing.assert_frame_equal(rows[history.columns], history, check_exact=True)
    (again,) = export_campaign(out, "parquet", "seed_index=1", tmp_path / "p2")
    assert again.read_bytes() == path.read_bytes()


def test_export_mat_holds_each_run_under_valid_names(campaign, tmp_path):
    import scipy.io

    out = campaign["out"]
    paths = export_campaign(out, "mat", "controller=pi,condition=fault-free,seed_index=0", tmp_path / "m")
    assert len(paths) == 2
    for path in paths:
        mat = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
        history, run = mat["history"], mat["run"]
        flown = read_history(out / "runs" / "history" / f"{path.stem}.parquet")
        assert list(history._fieldnames) == ["time_s"] + list(flown.columns)
        for name in history._fieldnames:
            assert name.isidentifier() and name[0].isalpha() and len(name) <= 63
            values = flown.index.to_numpy() if name == "time_s" else flown[name].to_numpy()
            assert np.array_equal(getattr(history, name), values, equal_nan=True)
        assert run.run_id == path.stem and run.controller == "pi" and run.case_name.startswith("thesis_12p5deg")
        assert run.seed_index == 0 and run.condition == "fault-free"
    again = export_campaign(out, "mat", "controller=pi,condition=fault-free,seed_index=0", tmp_path / "m2")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in paths]


def test_run_filter():
    keys = {"run_id": "aircraft--c--pi--faulted--seed0", "plant": "aircraft", "case": "c", "controller": "pi",
            "condition": "faulted", "seed_index": 0, "status": "ok"}
    assert run_filter(None)(keys) and run_filter("aircraft--*--pi--*")(keys)
    assert not run_filter("bench--*")(keys)
    assert run_filter("controller=pi, seed_index=0")(keys) and run_filter("controller=p*")(keys)
    assert not run_filter("controller=pi,condition=fault-free")(keys)
    with pytest.raises(PitchlabError, match="colour=red"):
        run_filter("colour=red")


def test_export_bad_input_is_one_line_exit_2(campaign, tmp_path, cli_here):
    """In this process; the first refusal also by the command's own interpreter."""
    out = campaign["out"]
    assert _cli("export", str(out), "--format", "xlsx").returncode == 2
    cases = [
        (["export", str(out), "--format", "xlsx"], "allowed: csv, parquet, mat"),
        (["export", str(tmp_path), "--format", "csv"], "not a pitchlab campaign"),
        (["export", str(out), "--format", "csv", "--runs", "controller=lqr"], "matches none of the 16 runs"),
        (["export", str(out), "--format", "csv", "--runs", "colour=red"], "key=value"),
        (["export", str(_old_campaign(tmp_path / "old")), "--format", "csv"], "older pitchlab"),
    ]
    for args, message in cases:
        run = cli_here(*args)
        assert run.returncode == 2 and "Traceback" not in run.stderr, (args, run.stderr)
        assert len(run.stderr.strip().splitlines()) == 1 and message in run.stderr, (args, run.stderr)
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    first = _histories(damaged)[0]
    first.write_bytes(first.read_bytes()[:-100])
    run = cli_here("export", str(damaged), "--format", "csv")
    assert run.returncode == 2 and f"run {first.stem} (history damaged)" in run.stderr, run.stderr
    assert not (damaged / "export-csv").exists()
    assert cli_here("export", str(out / "metrics.csv"), "--format", "csv").returncode == 2
    target = tmp_path / "held"
    assert cli_here("export", str(out), "--format", "parquet", "--out", str(target)).returncode == 0
    kept = (target / "history.parquet").read_bytes()
    run = cli_here("export", str(out), "--format", "parquet", "--runs", "plant=bench", "--out", str(target))
    assert run.returncode == 2 and "--force" in run.stderr
    assert (target / "history.parquet").read_bytes() == kept  # nothing already written lost


def test_fly_writes_the_history_formats_asked(tmp_path, cli_here):
    """The first flight by the command's own interpreter, the others in this process."""
    import scipy.io

    out = tmp_path / "f"
    run = _cli("fly", "thesis_12p5deg_bench", "--controller", "pi", "--out", str(out),
               "--history-format", "parquet,mat")
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "history.mat", "history.parquet",
                                                     "metrics.json", "response.png"]
    csv = pd.read_csv(out / "history.csv", index_col="time_s")
    exact = read_history(out / "history.parquet")
    assert list(exact.columns) == list(csv.columns) == list(history_columns("bench"))
    assert (exact.dtypes == csv.dtypes).all()
    assert np.allclose(exact.to_numpy(), csv.to_numpy(), rtol=1e-8, equal_nan=True)
    assert pd.read_parquet(out / "history.parquet").columns[0] == "time_s"
    mat = scipy.io.loadmat(out / "history.mat", squeeze_me=True, struct_as_record=False)["history"]
    assert np.array_equal(mat.theta_deg, exact["theta_deg"].to_numpy())
    assert (out / "history.mat").read_bytes() == history_mat(exact)  # no time stamp in the header
    bad = cli_here("fly", "thesis_12p5deg_bench", "--out", str(tmp_path / "g"), "--history-format", "csv,xml")
    assert bad.returncode == 2 and "'xml' is not a history format" in bad.stderr and not (tmp_path / "g").exists()
    # --force with fewer formats leaves no stale history of another flight
    again = cli_here("fly", "thesis_12p5deg_bench", "--controller", "pid", "--out", str(out), "--force")
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "metrics.json", "response.png"]
