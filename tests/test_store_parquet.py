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
from pitchlab.errors import PitchlabError
from pitchlab.export import (KEY_COLUMNS, export_campaign, history_columns, history_mat, history_parquet,
                             read_history, run_filter)
from pitchlab.metrics import run_metric_sets
from pitchlab.report import _jsonable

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


def test_the_history_folder_is_one_dataset_holding_every_run_exactly(campaign):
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
    # exact float64: the metrics the worker computed from the flown history, before storing,
    # are those of the history read back, to the bit (the gzip CSV's %.9g is not)
    for path in files:
        record = json.loads((out / "runs" / f"{path.stem}.json").read_text())
        history = read_history(path)
        assert record["metric_sets"] == _jsonable(run_metric_sets(history)), path.stem
    history = read_history(files[0])
    rounded = pd.read_csv(io.BytesIO(gzip.decompress(history_csv_gz(history))), index_col="time_s")
    assert list(rounded.columns) == list(history.columns)
    assert not np.array_equal(rounded.to_numpy(), history.to_numpy(), equal_nan=True)
    assert np.allclose(rounded.to_numpy(), history.to_numpy(), rtol=1e-8, equal_nan=True)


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


def _store_and_csv_bytes(out: Path) -> tuple[int, int]:
    files = _histories(out)
    return sum(p.stat().st_size for p in files), sum(len(history_csv_gz(read_history(p))) for p in files)


def test_the_store_costs_about_what_the_gzip_csv_did(campaign):
    """Exact float64 is ~52 bits of noise a value: the lossless store weighs about what the
    rounded CSV did (measured 1.14 times, the default campaign too; docs/campaigns.md)."""
    parquet, csv_gz = _store_and_csv_bytes(campaign["out"])
    assert parquet <= 1.25 * csv_gz


@pytest.mark.xfail(strict=True, reason="issue 12's 5x target: not reachable with float64 kept exact "
                                       "(the store weighs 1.14 times the %.9g gzip CSV; float32 would be 0.52)")
def test_the_store_is_five_times_smaller_than_the_gzip_csv(campaign):
    parquet, csv_gz = _store_and_csv_bytes(campaign["out"])
    assert parquet * 5 <= csv_gz


def test_history_bytes_are_reproducible(campaign):
    for path in _histories(campaign["out"])[:3]:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        keys = {k: table.column(k)[0].as_py() for k in KEY_COLUMNS}
        assert history_parquet(read_history(path), keys) == path.read_bytes()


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
    expected = pd.concat([pd.read_parquet(p) for p in chosen], ignore_index=True)
    pd.testing.assert_frame_equal(table, expected)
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


def test_export_bad_input_is_one_line_exit_2(campaign, tmp_path):
    out = campaign["out"]
    cases = [
        (["export", str(out), "--format", "xlsx"], "allowed: csv, parquet, mat"),
        (["export", str(tmp_path), "--format", "csv"], "not a pitchlab campaign"),
        (["export", str(out), "--format", "csv", "--runs", "controller=lqr"], "matches none of the 16 runs"),
        (["export", str(out), "--format", "csv", "--runs", "colour=red"], "key=value"),
        (["export", str(_old_campaign(tmp_path / "old")), "--format", "csv"], "older pitchlab"),
    ]
    for args, message in cases:
        run = _cli(*args)
        assert run.returncode == 2 and "Traceback" not in run.stderr, (args, run.stderr)
        assert len(run.stderr.strip().splitlines()) == 1 and message in run.stderr, (args, run.stderr)
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    first = _histories(damaged)[0]
    first.write_bytes(first.read_bytes()[:-100])
    run = _cli("export", str(damaged), "--format", "csv")
    assert run.returncode == 2 and f"run {first.stem} (history damaged)" in run.stderr, run.stderr
    assert not (damaged / "export-csv").exists()
    assert _cli("export", str(out / "metrics.csv"), "--format", "csv").returncode == 2
    target = tmp_path / "held"
    assert _cli("export", str(out), "--format", "parquet", "--out", str(target)).returncode == 0
    kept = (target / "history.parquet").read_bytes()
    run = _cli("export", str(out), "--format", "parquet", "--runs", "plant=bench", "--out", str(target))
    assert run.returncode == 2 and "--force" in run.stderr
    assert (target / "history.parquet").read_bytes() == kept  # nothing already written lost


def test_fly_writes_the_history_formats_asked(tmp_path):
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
    bad = _cli("fly", "thesis_12p5deg_bench", "--out", str(tmp_path / "g"), "--history-format", "csv,xml")
    assert bad.returncode == 2 and "'xml' is not a history format" in bad.stderr and not (tmp_path / "g").exists()
    # --force with fewer formats leaves no stale history of another flight
    again = _cli("fly", "thesis_12p5deg_bench", "--controller", "pid", "--out", str(out), "--force")
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "metrics.json", "response.png"]
