"""Issue 12, parts 4 and 5: --version, help on every option, one progress convention, `list`'s
artefact marks, the fault-phase wording, the top-level API and the plot helpers."""

import argparse
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

import pitchlab
from pitchlab import cli
from pitchlab.core.progress import LOG_INTERVAL_S, ProgressLine, format_duration
from pitchlab.design.artefacts import default_artefact_path

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


# --- the parser ------------------------------------------------------------------------------------

def _parsers(parser, path=("pitchlab",)):
    """(command path, parser) of ``parser`` and every subparser under it."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helped = {a.dest for a in action._choices_actions if a.help}
            for name, sub in action.choices.items():
                assert name in helped, f"{' '.join(path)} {name}: the subcommand has no help"
                yield from _parsers(sub, path + (name,))


def test_every_option_of_every_subcommand_has_help():
    missing = []
    commands = set()
    for path, parser in _parsers(cli.build_parser()):
        commands.add(" ".join(path[1:]))
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not (action.help or "").strip():
                missing.append(f"{' '.join(path)} {'/'.join(action.option_strings) or action.dest}")
    assert not missing, f"options without help: {missing}"
    assert {"fly", "tune", "train-anfis", "compare", "list", "gyro characterise"} <= commands


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"pitchlab {pitchlab.__version__}"
    p = run("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"pitchlab {pitchlab.__version__}"


def test_help_of_tune_and_train_anfis_names_every_option():
    for command, words in (("tune", ("optimiser", "objective", "overwrite")),
                           ("train-anfis", ("teacher", "seed", "overwrite"))):
        p = run(command, "--help")
        assert p.returncode == 0
        for word in words:
            assert word in p.stdout, (command, word)


# --- progress --------------------------------------------------------------------------------------

class FakeStream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _count_run(tty, n=100, dt=1.0):
    stream, clock = FakeStream(tty), FakeClock()
    with ProgressLine(stream, clock=clock) as progress:
        progress.start("tune", "tune: designing")
        for i in range(1, n + 1):
            clock.t += dt
            progress.count("tune", i, n, unit="iteration", detail=f"best cost {1.0 / i:.3g}")
    return stream.getvalue()


def test_progress_in_a_log_is_plain_lines_at_most_every_10_s_and_the_last():
    text = _count_run(tty=False, n=100, dt=1.0)  # 100 s of iterations
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0] == "tune: designing"
    assert lines[-1].startswith("tune: iteration 100 of 100 (100 %), best cost 0.01, ETA 0:00")
    assert 5 <= len(lines) <= 100 / LOG_INTERVAL_S + 2
    assert "iteration 50 of 100 (50 %)" in text and "ETA 0:50" in text  # 1 s an iteration, 50 to go


def test_progress_on_a_terminal_rewrites_one_line():
    text = _count_run(tty=True, n=20, dt=1.0)
    assert text.count("\n") == 1 and text.endswith("\n")  # one line, ended once
    assert text.count("\r") >= 20
    last = text.rstrip("\n").split("\r")[-1].strip()
    assert last.startswith("tune: iteration 20 of 20 (100 %)")


def test_progress_in_a_log_writes_the_held_back_last_state_on_close():
    stream, clock = FakeStream(False), FakeClock()
    progress = ProgressLine(stream, clock=clock)
    for i in range(1, 6):  # no total: the count and the time spent, no percentage
        clock.t += 0.5
        progress.count("Ziegler-Nichols search", i, None, unit="trial", detail=f"Kc {i}")
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines == ["Ziegler-Nichols search: trial 1, Kc 1, 0:00 elapsed",
                     "Ziegler-Nichols search: trial 5, Kc 5, 0:02 elapsed"]
    assert "%" not in stream.getvalue()


def test_notes_are_kept_and_a_new_stage_is_shown_at_once():
    stream, clock = FakeStream(True), FakeClock()
    with ProgressLine(stream, clock=clock) as progress:
        progress.fraction("flying", 0.5)
        progress.note("campaign: 4 runs, 0 already finished")
        progress.fraction("writing", 0.1)
    text = stream.getvalue()
    assert "\rflying: 50 %" in text and "campaign: 4 runs, 0 already finished\n" in text and "\rwriting: 10 %" in text


def test_the_ziegler_nichols_stage_of_fly_has_no_stuck_percentage():
    stream, clock = FakeStream(False), FakeClock()
    with ProgressLine(stream, clock=clock) as progress:
        report = cli._stage_progress(progress)
        for n in range(1, 15):
            clock.t += 0.2
            report(f"Ziegler-Nichols trial {n}, Kc {n * 0.1:.3g}", 0.0)
        for f in (0.0, 0.5, 1.0):
            clock.t += 1.0
            report("flying", f)
    text = stream.getvalue()
    zn = [line for line in text.splitlines() if line.startswith("Ziegler")]
    assert zn[0].startswith("Ziegler-Nichols search: trial 1,") and zn[-1].startswith("Ziegler-Nichols search: trial 14,")
    assert not any("%" in line for line in zn)
    assert text.splitlines()[-1] == "flying: 100 %, ETA 0:00"


def test_campaign_lines_follow_the_convention():
    stream, clock = FakeStream(False), FakeClock()
    with ProgressLine(stream, clock=clock) as line:
        progress = cli._campaign_progress(line)
        progress("campaign: 30 runs, 0 already finished, 30 to fly on local x 2")
        for i in range(1, 31):
            clock.t += 1.0
            progress(f"campaign: {i}/30 runs, 0 not ok, 1.0 runs/s, ETA 0:{30 - i:02d}")
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("campaign: 30 runs") and lines[-1].startswith("campaign: 30/30 runs")
    assert len(lines) <= 2 + 30 / LOG_INTERVAL_S + 1


def test_format_duration():
    assert format_duration(0) == "0:00" and format_duration(61.4) == "1:01" and format_duration(3725) == "1:02:05"
    assert format_duration(float("nan")) == "-"


def test_tune_and_train_anfis_progress_in_a_log(tmp_path):
    p = run("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--scenario", "thesis_12p5deg_bench",
            "--plant", "bench", "--population", "2", "--iterations", "3", "--out", str(tmp_path / "t"))
    assert p.returncode == 0, p.stderr
    assert "\r" not in p.stderr
    assert "fuzzy-pi-pso on the bench: iteration 3 of 3 (100 %), best cost" in p.stderr and "ETA" in p.stderr
    p = run("train-anfis", "--scenario", "thesis_12p5deg_bench", "--plant", "bench", "--out", str(tmp_path / "a"))
    assert p.returncode == 0, p.stderr
    assert "\r" not in p.stderr and "train-anfis: step 1 of 3" in p.stderr


def test_default_iterations_are_the_optimisers():
    assert cli._default_iterations("pso") == 50 and cli._default_iterations("fpa") == 100
    assert cli._default_iterations("ga") == 50


# --- list ------------------------------------------------------------------------------------------

def test_list_marks_controllers_that_need_an_artefact(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ") and line.split()}
    from pitchlab.controllers import controller_kind

    for name in ("pi", "pid", "fuzzy-pi", "fuzzy-pid"):
        assert "needs an artefact" not in lines[name]
    for name in ("anfis", "fuzzy-pi-pso", "fuzzy-pi-ga", "anfis-ga"):
        kind = controller_kind(name)
        shipped = [default_artefact_path(kind.name, p, None, None).is_file() for p in ("bench", "aircraft")]
        assert "needs an artefact" in lines[name]
        if not any(shipped):
            assert lines[name].endswith("(needs an artefact: none shipped)")
        elif all(shipped):
            assert lines[name].endswith("(needs an artefact: shipped for the default aircraft and the bench)")


# --- one flight: the wording, the plot helpers -----------------------------------------------------

@pytest.fixture(scope="module")
def bench_flight():
    return pitchlab.fly("thesis_12p5deg_bench", controller="pi")


def test_summary_says_before_the_faults_and_keeps_the_key(bench_flight):
    from pitchlab.outputs.flight_report import flight_summary, summary_text

    text = summary_text(bench_flight)
    rmse = next(line for line in text.splitlines() if line.strip().startswith("RMSE"))
    assert "(before the faults " in rmse and "fault-free" not in text
    assert "rmse_fault_free_deg" in flight_summary(bench_flight)["metrics"]


def test_plot_flight_returns_the_figure_and_writes_only_when_asked(bench_flight, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from pitchlab.outputs.flight_report import PLOT_FILE, plot_flight, write_flight_files

    monkeypatch.chdir(tmp_path)
    fig = plot_flight(bench_flight)
    assert isinstance(fig, Figure) and len(fig.axes) >= 5
    assert list(tmp_path.iterdir()) == []
    written = plot_flight(bench_flight, tmp_path / "p.png")
    assert isinstance(written, Figure)
    (tmp_path / "files").mkdir()
    write_flight_files(bench_flight, tmp_path / "files")
    assert (tmp_path / "p.png").read_bytes() == (tmp_path / "files" / PLOT_FILE).read_bytes()
    assert plot_flight(tmp_path / "old.png", bench_flight) is not None  # the earlier order
    assert (tmp_path / "old.png").read_bytes() == (tmp_path / "p.png").read_bytes()
    metrics = json.loads((tmp_path / "files" / "metrics.json").read_text())
    assert metrics["status"] == "ok"


# --- the top-level API -----------------------------------------------------------------------------

def test_import_pitchlab_is_cheap_and_names_load_lazily():
    code = ("import sys, pitchlab; heavy = [m for m in ('numpy', 'pandas', 'jsbsim', 'matplotlib') if m in sys.modules]; "
            "assert not heavy, heavy; "
            "from pitchlab import fly, compare, Flight, RunResult, CampaignResult, controller_kind; "
            "import pitchlab.api, pitchlab.flight.run, pitchlab.campaign; "
            "assert fly is pitchlab.api.fly and Flight is pitchlab.api.Flight and RunResult is pitchlab.flight.run.RunResult; "
            "assert compare is pitchlab.campaign.compare and CampaignResult is pitchlab.campaign.CampaignResult; "
            "print('ok')")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr


def test_all_names_resolve():
    import pitchlab.api

    for name in pitchlab.__all__:
        assert getattr(pitchlab, name) is not None, name
    for name in pitchlab.api.__all__:
        assert hasattr(pitchlab.api, name), name
    assert {"fly", "compare", "Flight", "RunResult", "CampaignResult", "controller_kind"} <= set(pitchlab.__all__)
    with pytest.raises(AttributeError):
        pitchlab.no_such_name


def test_py_typed_is_shipped():
    assert (ROOT / "pitchlab" / "py.typed").is_file()
    assert '"pitchlab": ["py.typed"]' in (ROOT / "setup.py").read_text()  # the wheel's (tests/test_wheel.py)
