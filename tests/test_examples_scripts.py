"""The notebook-style example scripts run (runpy, in a fresh working folder) and write what they say."""

import json
import runpy
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

PNG = b"\x89PNG\r\n\x1a\n"


def _run(script, monkeypatch, cwd, argv=(), env_out=None):
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(sys, "argv", [str(EXAMPLES / script), *map(str, argv)])
    if env_out is None:
        monkeypatch.delenv("PITCHLAB_EXAMPLES_OUT", raising=False)
    else:
        monkeypatch.setenv("PITCHLAB_EXAMPLES_OUT", str(env_out))
    namespace = runpy.run_path(str(EXAMPLES / script), run_name="not_main")
    return namespace["main"]()


def _check_fly(out):
    assert {p.name for p in (out / "fly").iterdir()} == {"history.csv", "metrics.json", "response.png"}
    assert json.loads((out / "fly" / "metrics.json").read_text())["status"] == "ok"
    table = pd.read_csv(out / "fly_step_metrics.csv", index_col="metric_set")
    assert set(table.index) == {"matlab", "python-control"} and "overshoot_pct" in table.columns


def _check_plot(out):
    for name in ("plot_pi.png", "plot_zoom.png", "plot_overlay.png"):
        assert (out / name).read_bytes()[:8] == PNG, name


def _check_compare(out):
    assert (out / "compare" / "report.html").is_file() and (out / "compare" / "metrics.csv").is_file()
    rmse = pd.read_csv(out / "compare_rmse.csv", index_col="controller")
    assert set(rmse.index) == {"pi", "pid"} and set(rmse.columns) == {"faulted", "fault-free"}
    assert (rmse > 0).all().all()


def _check_export(out):
    history = pd.read_csv(out / "export_history.csv", index_col="time_s")
    assert {"theta_cmd_deg", "theta_deg"} <= set(history.columns) and len(history) > 1000
    records = json.loads((out / "export_history.json").read_text())
    assert len(records) == (len(history) + 9) // 10 and set(records[0]) == {"time_s", "theta_cmd_deg", "theta_deg",
                                                                              "theta_meas_deg"}
    metrics = pd.read_csv(out / "export_metrics.csv")
    assert len(metrics) == 1 and metrics.loc[0, "status"] == "ok" and "rmse_fault_free_deg" in metrics.columns


SCRIPTS = {"notebook_fly.py": _check_fly, "notebook_plot.py": _check_plot,
           "notebook_compare.py": _check_compare, "notebook_export.py": _check_export}


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_example_script_writes_into_the_folder_it_is_given(script, tmp_path, monkeypatch):
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    assert _run(script, monkeypatch, cwd, env_out=out) == out
    SCRIPTS[script](out)
    assert list(cwd.iterdir()) == []  # nothing written where it was run


def test_argv_wins_and_the_default_is_a_new_temporary_folder(tmp_path, monkeypatch):
    import tempfile

    cwd = tmp_path / "cwd"
    cwd.mkdir()
    given = tmp_path / "given"
    assert _run("notebook_export.py", monkeypatch, cwd, argv=[given], env_out=tmp_path / "env") == given
    assert not (tmp_path / "env").exists()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    out = _run("notebook_export.py", monkeypatch, cwd)
    assert out.parent == tmp_path / "tmp" and out.name.startswith("pitchlab-examples-")
    _check_export(out)


def test_the_examples_are_listed_in_the_usage_page():
    usage = (ROOT / "docs" / "usage.md").read_text()
    for script in SCRIPTS:
        assert f"examples/{script}" in usage
