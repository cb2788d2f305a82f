"""The command line: results written, and every bad input a single line with exit status 2."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pitchlab.controllers.fuzzy_pid import READINGS

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


def test_fly_writes_three_files_and_a_summary(tmp_path):
    out = tmp_path / "r"
    p = run("fly", "thesis_12p5deg_bench", "--controller", "pi", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert {f.name for f in out.iterdir()} == {"history.csv", "metrics.json", "response.png"}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok" and metrics["controller"] == "pi"
    assert "overshoot" in p.stdout and "rise" in p.stdout
    # metrics: python-control's set as before; metric_sets: every set, right after it
    keys = list(metrics)
    assert keys[keys.index("metrics") + 1] == "metric_sets"
    assert list(metrics["metric_sets"]) == ["python-control", "matlab"]
    assert metrics["metric_sets"]["python-control"] == metrics["metrics"]
    matlab = metrics["metric_sets"]["matlab"]
    for key in ("rise_time_s", "overshoot_pct", "settling_time_s", "slew_rate_dps", "rmse_noise_pct",
                "scope_rise_time_s", "scope_overshoot_pct", "scope_settling_time_s", "scope_slew_rate_dps",
                "state_low_deg", "state_high_deg"):
        assert isinstance(matlab[key], float), key
    assert matlab["rmse_deg"] == metrics["metrics"]["rmse_deg"]
    # the summary shows both sets, MATLAB's first by default
    assert p.stdout.index("    matlab ") < p.stdout.index("    python-control ")
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    for column in ("time_s", "theta_cmd_deg", "theta_deg", "theta_meas_deg", "q_dps", "q_meas_dps",
                   "gyro_temperature_K", "fault_temperature", "fault_noise", "controller_output_v",
                   "servo_voltage_v", "servo_current_a"):
        assert column in header
    # the same command again is refused and leaves the results as they were
    before = (out / "history.csv").read_bytes()
    again = run("fly", "thesis_12p5deg_bench", "--controller", "pi", "--out", str(out))
    assert again.returncode == 2 and "already holds results" in again.stderr
    assert (out / "history.csv").read_bytes() == before
    forced = run("fly", "thesis_12p5deg_bench", "--controller", "pi", "--out", str(out), "--force")
    assert forced.returncode == 0
    assert (out / "history.csv").read_bytes() == before  # same inputs, same bytes


def test_list():
    p = run("list")
    assert p.returncode == 0
    for word in ("thesis_12p5deg_aircraft", "pid", "bench", "datasheet"):
        assert word in p.stdout


def _bad_files(tmp_path):
    malformed = tmp_path / "malformed.xml"
    malformed.write_text("<runscript><run></runscript")
    text = (ROOT / "scenarios" / "thesis_12p5deg_bench.xml").read_text()
    no_aircraft = tmp_path / "no_aircraft.xml"
    no_aircraft.write_text(text.replace('aircraft="c172x"', 'aircraft="nope"'))
    zero = tmp_path / "zero.xml"
    zero.write_text(text.replace('end="5.0"', 'end="0.0"'))
    neg_dt = tmp_path / "neg_dt.xml"
    neg_dt.write_text(text.replace('dt="0.001"', 'dt="-0.001"'))
    nan = tmp_path / "nan.xml"
    nan.write_text(text.replace('value="12.5"', 'value="nan"'))
    inf = tmp_path / "inf.xml"
    inf.write_text(text.replace('value="12.5"', 'value="inf"'))
    bad_setting = tmp_path / "bad_setting.xml"
    bad_setting.write_text(text.replace('<pitchlab plant="bench"/>', '<pitchlab plant="bench" gyro_preset="shiny"/>'))
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return {"malformed": malformed, "no_aircraft": no_aircraft, "zero": zero, "neg_dt": neg_dt,
            "nan": nan, "inf": inf, "bad_setting": bad_setting, "a_file": a_file}


BAD = [
    (["fly", "no_such_scenario"], "unknown scenario"),
    (["fly", "thesis_12p5deg_bench", "--controller", "lqr"], "unknown controller 'lqr'; allowed: pi, pid"),
    (["fly", "thesis_12p5deg_bench", "--plant", "boat"], "invalid choice"),
    (["fly", "thesis_12p5deg_bench", "--gyro-preset", "shiny"], "invalid choice"),
    (["fly", "thesis_12p5deg_bench", "--controller-rate-hz", "nan"], "positive finite"),
    (["fly", "thesis_12p5deg_bench", "--controller-rate-hz", "inf"], "positive finite"),
    (["fly", "thesis_12p5deg_bench", "--controller-rate-hz", "-5"], "positive finite"),
    (["fly", "thesis_12p5deg_bench", "--controller-rate-hz", "333"], "must divide"),
    (["fly", "thesis_12p5deg_bench", "--seed", "x"], "whole number"),
    (["fly", "thesis_12p5deg_bench", "--metric-set", "simulink"],
     "argument --metric-set: invalid choice: 'simulink' (choose from 'python-control', 'matlab')"),
    (["fly", "thesis_12p5deg_bench", "--fuzzy-reading", "nope"],
     f"argument --fuzzy-reading: invalid choice: 'nope' (choose from {', '.join(map(repr, READINGS))})"),
    (["compare", "--metric-set", "simulink"], "argument --metric-set: invalid choice: 'simulink'"),
    (["compare", "--noise", "common"], "argument --noise: invalid choice: 'common' (choose from 'per-case', 'shared')"),
    (["compare", "--fuzzy-reading", "nope"], "argument --fuzzy-reading: invalid choice: 'nope'"),
    (["fly", "{malformed}"], "malformed XML"),
    (["fly", "{no_aircraft}"], "aircraft 'nope' not found"),
    (["fly", "{zero}"], "must be positive"),
    (["fly", "{neg_dt}"], "dt = -0.001 must be positive"),
    (["fly", "{nan}"], "not finite"),
    (["fly", "{inf}"], "not finite"),
    (["fly", "{bad_setting}"], "unknown gyro preset 'shiny'"),
    (["fly", "thesis_12p5deg_bench", "--out", "{a_file}"], "is a file"),
    (["fly", "thesis_12p5deg_bench", "--out", "{a_file}/sub"], "not writable"),
    (["frobnicate"], "invalid choice"),
]


def _assert_bad_input(p, message, tmp_path):
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert message in lines[0]
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("args,message", BAD)
def test_bad_input_is_one_line_exit_2(tmp_path, args, message, cli_here):
    files = _bad_files(tmp_path)
    args = [a.format(**files) for a in args]
    _assert_bad_input(cli_here(*args, cwd=tmp_path), message, tmp_path)


FROM_THE_COMMAND = [BAD[0], BAD[12], BAD[14], BAD[-1]]  # fly by name and by file, compare, no such command


@pytest.mark.parametrize("args,message", FROM_THE_COMMAND, ids=["unknown-scenario", "compare-noise", "malformed",
                                                                "frobnicate"])
def test_bad_input_is_one_line_exit_2_from_the_command(tmp_path, args, message):
    """Refusals of the list above as the exit status and stderr of the command in a process of its own."""
    files = _bad_files(tmp_path)
    _assert_bad_input(run(*[a.format(**files) for a in args], cwd=tmp_path), message, tmp_path)


def test_missing_aircraft_folder(tmp_path):
    """PITCHLAB_ROOT pointing at a folder without aircraft/ is a one-line error."""
    env = {"PITCHLAB_ROOT": str(tmp_path), "PATH": "/usr/bin:/bin"}
    p = subprocess.run([sys.executable, "-m", "pitchlab", "fly", str(ROOT / "scenarios" / "thesis_12p5deg_bench.xml")],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert p.returncode == 2
    assert "aircraft folder not found" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_fly_metric_set_and_fuzzy_reading(tmp_path):
    """--metric-set python-control leads the summary with python-control's set; --fuzzy-reading
    reaches the controller flown (its parameters in metrics.json)."""
    out = tmp_path / "f"
    p = run("fly", "thesis_12p5deg_bench", "--controller", "fuzzy-pi", "--metric-set", "python-control",
            "--fuzzy-reading", "zti", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert p.stdout.index("    python-control ") < p.stdout.index("    matlab ")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["gains"]["reading"]["output"] == "zti"
