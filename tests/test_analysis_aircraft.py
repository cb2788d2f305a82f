"""pitchlab analyse in the aircraft (slow: JSBSim): PI's identified broken loop against the linear one
(issue 13's done-when), the linear closed loop against the flown one, the CLI's files, time and refusals."""

import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control")

from pitchlab.analysis.analyse import analyse  # noqa: E402
from pitchlab.analysis.report import ALL_FILES, AIRFRAME_FILES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pi():
    return analyse("thesis_12p5deg_aircraft", "pi")


def test_pi_identified_broken_loop_agrees_with_the_linear_within_1_db_and_5_deg(pi):
    """Issue 13: 0.3 to 10 rad/s, wherever the coherence exceeds 0.9."""
    est = pi.loop_identified
    lin = pi.model.channel.broken_loop(est.omega)
    band = (est.omega >= 0.3) & (est.omega <= 10.0) & (est.coherence > 0.9)
    assert band.sum() >= 15  # most of the band's lines count
    ratio = est.response[band] / lin[band]
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) <= 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) <= 5.0
    assert pi.agreement["within_1db_5deg"]
    # the identified margins say what the linear ones say
    assert pi.identified_margins.gain_margin_db == pytest.approx(pi.margins.gain_margin_db, abs=0.5)
    assert pi.identified_margins.phase_margin_deg == pytest.approx(pi.margins.phase_margin_deg, abs=2.0)


def test_pi_linear_closed_loop_step_is_the_flown_one(pi):
    """A 0.2 deg attitude step flown in JSBSim (ideal gyro) against the linear closed loop."""
    from pitchlab.analysis.model import linear_channel
    from pitchlab.api import probe_scenario
    from pitchlab.flight.run import simulate

    sc = probe_scenario(pi.scenario, 0.2, 8.0)
    settings = replace(pi.settings, gyro_preset="ideal")
    run = simulate(sc, settings, pi.spec)
    assert run.ok
    h = run.history
    theta = h["theta_deg"].to_numpy() - h["theta_deg"].iloc[0]
    cmd = np.radians(h["theta_cmd_deg"].to_numpy() - h["theta_cmd_deg"].iloc[0])
    sys_ = linear_channel(pi.scenario, settings, pi.spec).channel.closed_loop()
    lin = np.degrees(control.forced_response(sys_, T=np.arange(len(cmd)) * sc.dt_s,
                                             U=np.vstack([cmd, np.zeros_like(cmd)])).outputs[0])
    assert np.max(np.abs(theta - lin)) < 0.03 * 0.2


def test_pi_modes_and_handling(pi):
    names = [(m.source, m.name) for m in pi.modes]
    assert ("linearisation", "short period") in names and ("doublet", "phugoid") in names
    assert ("closed loop", "short period") in names
    hq = pi.handling
    assert hq["level"] in (1, 2, 3, "beyond")
    assert hq["omega_bw_rad_s"] > 0 and hq["tau_p_s"] > 0
    assert hq["identified"]["omega_bw_rad_s"] == pytest.approx(hq["omega_bw_rad_s"], rel=0.05)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pitchlab", "analyse", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


def test_cli_analyse_pid_writes_every_file_in_under_a_minute(tmp_path):
    out = tmp_path / "pid"
    start = time.monotonic()
    run = _cli("thesis_12p5deg_aircraft", "--controller", "pid", "--out", str(out))
    elapsed = time.monotonic() - start
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(ALL_FILES)
    assert elapsed < 60.0
    margins = json.loads((out / "margins.json").read_text())
    assert margins["broken_loop_servo_input"]["phase_margin_deg"] > 0
    assert margins["handling_qualities"]["level"] in (1, 2, 3, "beyond")
    assert "Level" in run.stdout and "margins" in run.stdout


@pytest.mark.parametrize("args, message", [
    (("thesis_12p5deg_aircraft", "--controller", "pi", "--band", "0.3,200"), "frame rate allows"),
    (("thesis_12p5deg_aircraft", "--controller", "pi", "--band", "0.0001,10"), "resolves"),
    (("thesis_12p5deg_aircraft", "--controller", "pi", "--injection-deg", "8"), "not an identification"),
    (("thesis_33deg_aircraft", "--aircraft", "c310", "--controller", "pi"), "cannot trim"),
])
def test_cli_analyse_refuses_bad_input_in_one_line_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "bad" / "x"
    run = _cli(*args, "--out", str(out))
    assert run.returncode == 2
    errors = [line for line in run.stderr.splitlines() if line.startswith("pitchlab: error")]
    assert len(errors) == 1 and message in errors[0]
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "bad").exists()


def test_analyse_on_the_bench_gives_margins_and_no_level(tmp_path):
    a = analyse("thesis_12p5deg_bench", "pi", identify=False)
    assert a.handling is None and a.modes == []
    assert a.margins.phase_margin_deg > 0 and a.bandwidth_rad_s > 0
    from pitchlab.analysis.report import write_analysis_files

    names = sorted(p.name for p in write_analysis_files(a, tmp_path))
    assert names == sorted(f for f in ALL_FILES if f not in AIRFRAME_FILES)


def test_compare_analyse_table_report_and_chart():
    """compare --analyse's pieces on one case: the linear table, its HTML (with the criterion
    chart embedded) and markdown sections, without flying the campaign."""
    from pitchlab.api import designed_controller
    from pitchlab.campaign.analysis import COLUMNS, analysis_html, analysis_markdown, analysis_table, criterion_charts
    from pitchlab.flight.scenarios import load_scenario

    sc = load_scenario("thesis_12p5deg_aircraft")
    specs = {("aircraft", sc.case, c): designed_controller(sc, "aircraft", c)[0] for c in ("pi", "pid")}
    table = analysis_table([("aircraft", sc)], ["pi", "pid"], specs)
    assert tuple(table.columns) == COLUMNS and list(table["controller"]) == ["pi", "pid"]
    pi = analyse("thesis_12p5deg_aircraft", "pi", identify=False, doublet=False)
    assert table["phase_margin_deg"].iloc[0] == pytest.approx(pi.margins.phase_margin_deg, rel=1e-9)
    charts = criterion_charts(table)
    assert set(charts) == {("aircraft", sc.case)}
    page = analysis_html(table, charts)
    assert "criterion chart aircraft thesis_12p5deg_aircraft" in page and page.count("<tr>") == 3
    assert "| pid |" in analysis_markdown(table)
