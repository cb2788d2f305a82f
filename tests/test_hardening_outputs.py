"""Issue 10, part B: refused runs write nothing, I/O failures are one line (exit 3), a result
set appears whole or not at all, an output folder is locked, workers stay quiet on Ctrl-C,
the campaign store re-flies damaged runs, and claims need their whole group flown."""

import errno
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pitchlab import cli
from pitchlab.outputs.outdir import OutputFolder, lock_path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
BENCH = ["fly", "thesis_12p5deg_bench", "--controller", "pi"]


def _main(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _artefact(tmp_path, name, controller, change) -> Path:
    data = json.loads((ROOT / "artefacts" / "bench" / f"{controller}.json").read_text())
    change(data)
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def _scenario(tmp_path, name, source, old, new) -> Path:
    text = (SCENARIOS / f"{source}.xml").read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


def _nan(data):
    data["params"]["error_range_v"] = math.nan


def _wrong(data):
    data["controller"] = "fuzzy-pid-pso"


def _params_list(data):
    data["params"] = [1, 2]


def _base_list(data):
    data["params"]["base"] = [1, 2]


def _refusals(tmp_path):
    (tmp_path / "malformed.json").write_text("{bad")
    fpso = ["fly", "thesis_12p5deg_bench", "--controller", "fuzzy-pi-pso", "--params"]
    return {
        "malformed": (fpso + [tmp_path / "malformed.json"], "not valid JSON"),
        "nan": (fpso + [_artefact(tmp_path, "nan.json", "fuzzy-pi-pso", _nan)], "params.error_range_v = nan"),
        "wrong controller": (fpso + [_artefact(tmp_path, "w.json", "fuzzy-pi-pso", _wrong)],
                             "artefact is for controller 'fuzzy-pid-pso'"),
        "params a list": (fpso + [_artefact(tmp_path, "l.json", "fuzzy-pi-pso", _params_list)], "JSON object"),
        "base a list": (["fly", "thesis_12p5deg_bench", "--controller", "anfis", "--params",
                         _artefact(tmp_path, "b.json", "anfis", _base_list)], "params.base must be a JSON object"),
        "bench property": (["fly", _scenario(tmp_path, "bp.xml", "thesis_12p5deg_bench", "pitchlab/fault/noise-on",
                                             "pitchlab/fault/bogus-on"), "--controller", "pi"],
                           ("bp.xml", "'pitchlab/fault/bogus-on'")),
        "design outside": (["fly", _scenario(tmp_path, "d.xml", "thesis_12p5deg_bench", '<pitchlab plant="bench"/>',
                                             '<pitchlab plant="bench" design="../../../etc/passwd"/>'),
                            "--controller", "pi"], "passwd"),
        "population 0": (["tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--scenario",
                          "thesis_12p5deg_bench", "--population", "0"], "--population 0"),
        "iterations 0": (["tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--scenario",
                          "thesis_12p5deg_bench", "--iterations", "0"], "--iterations 0"),
        "fit reading for anfis": (["tune", "--controller", "anfis", "--optimiser", "pso", "--scenario",
                                   "thesis_12p5deg_bench", "--fit-reading", "first-output"],
                                  "--fit-reading first-output applies to the fit of a fuzzy controller, not to anfis"),
        "fpa population 1": (["tune", "--controller", "fuzzy-pi", "--optimiser", "fpa", "--scenario",
                              "thesis_12p5deg_bench", "--population", "1"], "at least 3 for fpa"),
    }


REFUSALS = ["malformed", "nan", "wrong controller", "params a list", "base a list", "bench property",
            "design outside", "population 0", "iterations 0", "fit reading for anfis", "fpa population 1"]


@pytest.mark.parametrize("case", REFUSALS)
def test_a_refused_run_creates_no_output_folder(tmp_path, capsys, case):
    """Defects 3 and 8: every check comes before the output folder (or its parents, or a lock
    file) is made, and the message names the real cause."""
    argv, message = _refusals(tmp_path)[case]
    place = tmp_path / "place"
    place.mkdir()
    rc, err = _main(argv + ["--out", place / "new" / "out"], capsys)
    assert rc == 2
    line = _one_line(err)
    for part in (message,) if isinstance(message, str) else message:
        assert part in line
    assert _listing(place) == []


def test_an_unknown_aircraft_property_is_refused_before_the_search(tmp_path, capsys):
    scenario = _scenario(tmp_path, "ap.xml", "thesis_12p5deg_aircraft", "pitchlab/fault/noise-on", "fcs/bogus-thing")
    t0 = time.monotonic()
    rc, err = _main(["fly", scenario, "--controller", "pi", "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = _one_line(err)  # no "Ziegler-Nichols ultimate-gain search ..." line before it
    assert "ap.xml" in line and "'fcs/bogus-thing'" in line
    assert time.monotonic() - t0 < 10.0
    assert not (tmp_path / "o").exists()


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_is_one_line_exit_3_and_keeps_the_old_set(tmp_path, capsys, monkeypatch):
    """Defects 4 and 5: a disk that fills while the plot is written: exit 3, one line, and the
    folder holds the previous set untouched (with --force) or nothing at all (a new folder)."""
    out = tmp_path / "o"
    assert _main(BENCH + ["--out", out], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import pitchlab.outputs.flight_report

    monkeypatch.setattr(pitchlab.outputs.flight_report, "plot_flight", _no_space)
    rc, err = _main(["fly", "thesis_12p5deg_bench", "--controller", "pid", "--out", out, "--force"], capsys)
    assert rc == cli.EXIT_IO == 3
    last = err.strip().splitlines()[-1]
    assert "No space left on device" in last and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    rc, err = _main(BENCH + ["--out", tmp_path / "new"], capsys)
    assert rc == 3 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no folder, no staging, no lock


def test_a_full_disk_in_compare_is_one_line_exit_3(tmp_path, capsys, monkeypatch):
    from pitchlab.campaign.store import CampaignStore

    monkeypatch.setattr(CampaignStore, "save", _no_space)
    rc, err = _main(["compare", "thesis_12p5deg_bench", "--controllers", "pi", "--seeds", "1", "--workers", "1",
                     "--out", tmp_path / "c"], capsys)
    assert rc == 3
    assert "No space left on device" in err.strip().splitlines()[-1] and "Traceback" not in err


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs needs root")
def test_a_real_full_disk(tmp_path):
    """The same on a 64 kB tmpfs, where every file system call meets the full disk."""
    small = tmp_path / "small"
    small.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(small)]).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        p = subprocess.run([sys.executable, "-m", "pitchlab", *BENCH, "--out", str(small / "o")],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 3, p.stderr
        assert "Traceback" not in p.stderr and "No space left" in p.stderr.strip().splitlines()[-1]
        assert os.listdir(small) == []
    finally:
        subprocess.run(["umount", str(small)])


@pytest.mark.parametrize("where", ["out", "scenario"])
def test_a_300_character_path_is_one_line(tmp_path, capsys, where):
    long = "a" * 300
    argv = BENCH + ["--out", tmp_path / long] if where == "out" else ["fly", f"{long}.xml", "--out", tmp_path / "o"]
    rc, err = _main(argv, capsys)
    assert rc == 2
    assert "255" in _one_line(err) or "File name too long" in err
    assert list(tmp_path.iterdir()) == []


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def test_ctrl_c_while_plotting_leaves_no_partial_set(tmp_path, capsys, monkeypatch):
    """Defect 5: interrupted into an empty folder, nothing is left and the rerun is not refused;
    interrupted with --force, the old set stays whole."""
    import pitchlab.outputs.flight_report

    out = tmp_path / "o"
    out.mkdir()
    with monkeypatch.context() as m:
        m.setattr(pitchlab.outputs.flight_report, "plot_flight", _interrupt)
        rc, err = _main(BENCH + ["--out", out], capsys)
    assert rc == 130 and err.strip().splitlines()[-1] == "pitchlab: interrupted"
    assert list(out.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert _main(BENCH + ["--out", out], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with monkeypatch.context() as m:
        m.setattr(pitchlab.outputs.flight_report, "plot_flight", _interrupt)
        rc, _ = _main(["fly", "thesis_12p5deg_bench", "--controller", "pid", "--out", out, "--force"], capsys)
    assert rc == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_folder_another_run_is_writing_to_is_refused(tmp_path, capsys):
    """Defect 6: while one run holds --out, a second is refused with a message and writes nothing."""
    out = tmp_path / "o" / "c"
    with OutputFolder(out, False, ("history.csv",)):
        assert lock_path(out).exists()
        rc, err = _main(BENCH + ["--out", out], capsys)
        assert rc == 2 and "in use by another pitchlab run" in _one_line(err)
        assert not out.exists()
    assert not lock_path(out).exists()
    assert _main(BENCH + ["--out", out], capsys)[0] == 0


def test_two_flights_started_together_do_not_mix(tmp_path):
    out = tmp_path / "c"
    procs = [subprocess.Popen([sys.executable, "-m", "pitchlab", "fly", "thesis_12p5deg_bench", "--controller", c,
                               "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in ("pi", "pid")]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results) == [0, 2], results
    refused = [err for rc, err in results if rc == 2][0]
    assert "in use by another pitchlab run" in refused or "already holds results" in refused
    winner = ["pi", "pid"][[rc for rc, _ in results].index(0)]
    assert json.loads((out / "metrics.json").read_text())["controller"] == winner
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]


def test_a_killed_runs_staging_folder_is_cleaned_up(tmp_path, capsys):
    """Defect 11: what a SIGKILLed fly leaves (its staging folder, a temporary file in it) goes
    at the next run into the same folder."""
    out = tmp_path / "o"
    stale = tmp_path / (lock_path(out).name.removesuffix(".lock") + ".staging-x1")
    stale.mkdir()
    (stale / ".history.csv.abc.tmp").write_text("half")
    assert _main(BENCH + ["--out", out], capsys)[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "metrics.json", "response.png"]


def _compare_quietly(tmp_path, argv, timeout_s=300):
    """Start ``pitchlab compare``/``tune`` in its own session, Ctrl-C the whole group once it flies."""
    p = subprocess.Popen([sys.executable, "-m", "pitchlab", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, cwd=tmp_path)
    lines = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        lines.append(line)
        if not line or re.match(r"campaign: \d+/\d+ runs", line):
            break
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)
    rc = p.wait(timeout=60)
    err = "".join(lines) + p.stderr.read()
    return rc, err


def test_ctrl_c_in_compare_is_one_line_and_workers_stay_quiet(tmp_path):
    """Defect 9: Ctrl-C reaches every process of the group; the workers print nothing."""
    rc, err = _compare_quietly(tmp_path, ["compare", "thesis_12p5deg_bench", "thesis_33deg_bench", "--seeds", "3",
                                          "--workers", "2", "--out", "c"])
    assert rc == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines()[-1] == "pitchlab: interrupted"


def _compare_running(tmp_path):
    """A bench campaign started in its own session, returned once its first progress line is out."""
    p = subprocess.Popen([sys.executable, "-m", "pitchlab", "compare", "thesis_12p5deg_bench", "--seeds", "3",
                          "--workers", "2", "--out", "c"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, cwd=tmp_path)
    while not p.stderr.readline().startswith("campaign: "):
        pass
    time.sleep(1.0)
    return p


def test_sigterm_of_compare_leaves_no_worker_tracebacks(tmp_path):
    p = _compare_running(tmp_path)
    p.send_signal(signal.SIGTERM)  # the main process only
    rc = p.wait(timeout=60)
    time.sleep(2.0)  # any worker still alive would write its traceback now
    err = p.stderr.read()
    assert rc == 130 and "Traceback" not in err and "BrokenPipeError" not in err, err


# --- the campaign store -----------------------------------------------------------------------


@pytest.fixture
def fixed_code(monkeypatch):
    """Other work on the tree changes the code digest between two campaigns; fix it."""
    import pitchlab.campaign.runner as runner

    monkeypatch.setattr(runner, "code_digest", lambda: "fixed")


def test_a_damaged_or_deleted_history_is_flown_again(tmp_path, fixed_code):
    """Defect 11: a truncated history (JSON intact) and a deleted one are flown again, and the
    rerun says so in one line; the tables match the first campaign's."""
    from pitchlab.campaign import compare

    out = tmp_path / "c"
    lines = []
    first = compare(["thesis_12p5deg_bench"], controllers=("pi", "pid"), seeds=1, workers=1, out=out)
    histories = sorted((out / "runs" / "history").glob("*.parquet"))
    whole = {p.name: p.read_bytes() for p in histories}
    histories[0].write_bytes(whole[histories[0].name][:1000])
    histories[1].unlink()
    stale = out / "runs" / "history" / ".x.parquet.abc.tmp"
    stale.write_text("half")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    again = compare(["thesis_12p5deg_bench"], controllers=("pi", "pid"), seeds=1, workers=1, out=out,
                    progress=lines.append)
    assert again.flown == 2 and again.skipped == len(whole) - 2
    told = [line for line in lines if "flown again" in line]
    assert len(told) == 1 and "history damaged" in told[0] and "history missing" in told[0]
    assert {p.name: p.read_bytes() for p in (out / "runs" / "history").glob("*.parquet")} == whole
    assert (out / "metrics.csv").read_text() == first.out.joinpath("metrics.csv").read_text()
    assert not stale.exists()


# --- claims -----------------------------------------------------------------------------------


def _summary(values, metric):
    import pandas as pd

    from pitchlab.campaign.tables import summary_table

    rows = [{"plant": "bench", "case": "c", "scenario": "c", "design_scenario": "c", "controller": c,
             "condition": "faulted", "seed_index": k, "run_seed": k, "status": "ok", "message": "", metric: x}
            for c, v in values.items() for k, x in enumerate(v)]
    return summary_table(pd.DataFrame(rows), metric_names=(metric,))


def _verdict(values, metric, start):
    from pitchlab.campaign.claims import check_claims

    return [v for v in check_claims(_summary(values, metric)) if v.claim.startswith(start)][0]


def test_a_claim_needs_its_whole_group_flown():
    """Defect 12: PI and PID alone (with a variant) do not make "PI and PID rise fastest of the
    base controllers" hold, nor "fuzzy and ANFIS oscillate more"; those read "not flown"."""
    from pitchlab.campaign.claims import HOLDS, NOT_FLOWN

    noise = [0.0, 0.1, -0.1]
    partial = {"pi": [1 + n for n in noise], "pid": [1.1 + n for n in noise], "anfis-fpa": [3 + n for n in noise]}
    v = _verdict(partial, "rise_time_s", "PI and PID rise fastest")
    assert v.verdict == NOT_FLOWN and "fuzzy-pi" in v.figures and "anfis" in v.figures
    assert _verdict(partial, "rmse_noise_deg", "fuzzy and ANFIS controllers oscillate").verdict == NOT_FLOWN
    assert _verdict(partial, "rmse_deg", "ANFIS-FPA comes next").verdict == NOT_FLOWN
    assert _verdict(partial, "rmse_noise_deg", "ANFIS-PSO removes").verdict == NOT_FLOWN
    whole = dict(partial, **{c: [5 + n for n in noise] for c in ("fuzzy-pi", "fuzzy-pid", "anfis")})
    assert _verdict(whole, "rise_time_s", "PI and PID rise fastest").verdict == HOLDS


def test_sigkill_of_compare_leaves_no_worker_tracebacks(tmp_path):
    """Workers whose campaign was SIGKILLed finish their run and leave without a BrokenPipeError."""
    p = _compare_running(tmp_path)
    p.kill()
    p.wait(timeout=60)
    err = p.stderr.read()  # EOF once every worker has closed its end too
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_ctrl_c_in_tune_with_workers_is_one_line(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "pitchlab", "tune", "--controller", "fuzzy-pi", "--optimiser", "pso",
                          "--scenario", "thesis_12p5deg_bench", "--workers", "2", "--population", "4",
                          "--iterations", "200", "--out", "t"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, cwd=tmp_path)
    seen = ""
    while not re.search(r"iteration \d+ of \d+", seen):  # the pool is up and evaluating
        char = p.stderr.read(1)
        assert char, seen
        seen += char
    os.killpg(p.pid, signal.SIGINT)
    rc = p.wait(timeout=120)
    err = seen + p.stderr.read()
    assert rc == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].endswith("pitchlab: interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
