"""Users' controller code behind one boundary (issue 21, D1 and D2; pitchlab.controllers.boundary).

A user's controller file that fails, whatever it raises (``sys.exit()`` included), never gives a
false exit 0 or a traceback: at load or design it is refused in one line (exit 2, nothing
written); while flying the run ends with status ``error`` and its files (exit 1 for ``fly``); in
``tune`` a failing candidate costs what a failed flight costs and is counted in the tuning's
``failed_candidates``; a worker that dies is one line; a ``small_signal()`` that raises or gives
NaN is refused by ``analyse`` and charged its cap by a margin-constrained tuning.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from short_cases import short_case

ROOT = Path(__file__).resolve().parent.parent

CONTROLLER = '''
import os, sys
from dataclasses import dataclass

MODE = {mode!r}
COUNTER = {counter!r}
if MODE == "exit-import":
    sys.exit(0)


@dataclass(frozen=True)
class P:
    name = "uc"
    bounds = (0.5, 2.0)
    kp: float
    limit_v: float
    tuned: bool = False

    @classmethod
    def design(cls, plant):
        if MODE == "exit-design":
            sys.exit(0)
        g = plant.pid_gains("pi")
        return cls(g.kp, plant.drive_output_limit_v)

    def build(self):
        if MODE == "raise-build":
            raise RuntimeError("boom in build")
        return B(self)

    def as_dict(self):
        return {{"kp": self.kp, "limit_v": self.limit_v, "tuned": self.tuned}}

    @classmethod
    def from_dict(cls, d):
        return cls(float(d["kp"]), float(d["limit_v"]), bool(d.get("tuned", False)))

    def to_vector(self):
        return [self.kp]

    def from_vector(self, x):
        return P(float(x[0]), self.limit_v, abs(float(x[0]) - self.kp) > 1e-12 or self.tuned)

    def small_signal(self):
        from pitchlab.controllers.small_signal import SmallSignal
        if MODE == "ss-raise" or (MODE == "ss-raise-tuned" and self.tuned):
            raise RuntimeError("no small signal here")
        return SmallSignal(kp=float("nan") if MODE == "ss-nan" else self.kp, ki=0.0, kd=0.0)


class B:
    def __init__(self, p):
        self.p = p
        self.n = 0
        self.fails = MODE.endswith("-tuned") and p.tuned or not MODE.endswith("-tuned")
        if COUNTER:  # fail from the third tuned candidate's flight on
            self.fails = False
            if p.tuned:
                with open(COUNTER, "ab") as f:
                    f.write(b"x")
                self.fails = os.path.getsize(COUNTER) > 2
        self.reset()

    def reset(self):
        self.output = 0.0

    def step(self, dt, u):
        self.n += 1
        if self.n > 200 and self.fails:
            if MODE == "exit-step":
                sys.exit(3)
            if MODE.startswith("raise-step"):
                raise RuntimeError("boom in step")
            if MODE == "str-step":
                self.output = "abc"
                return "abc"
            if MODE.startswith("die-step"):
                os._exit(7)
        self.output = max(-self.p.limit_v, min(self.p.limit_v, self.p.kp * u))
        return self.output
'''


def controller(tmp_path: Path, mode: str, counter: str = "") -> str:
    path = tmp_path / f"uc_{mode}.py"
    path.write_text(CONTROLLER.format(mode=mode, counter=counter))
    return f"{path}:P"


def run(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ), timeout=timeout)


def last_lines(p) -> list[str]:
    """stderr's lines, progress lines (ending in carriage returns) left out."""
    return [line.split("\r")[-1] for line in p.stderr.splitlines() if line.split("\r")[-1].strip()
            and not line.split("\r")[-1].startswith(("flying:", "linearising:", "tuning", "uc-pso"))]


def assert_refused(p, out: Path, *phrases: str) -> None:
    lines = last_lines(p)
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr[-3000:]
    assert len(lines) == 1, p.stderr
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    assert not out.exists()


# -- D1 and D2 in fly ---------------------------------------------------------------------------


@pytest.mark.parametrize("mode,phrases", [
    ("exit-import", ["does not import", "SystemExit(0)", "uc_exit-import.py:P"]),
    ("exit-design", ["design() failed", "SystemExit(0)", "uc_exit-design.py:P"]),
])
def test_a_sys_exit_at_load_or_design_is_refused_in_one_line(mode, phrases, tmp_path):
    out = tmp_path / "out"
    p = run("fly", "thesis_12p5deg_bench", "--controller", controller(tmp_path, mode), "--out", str(out))
    assert_refused(p, out, *phrases)


@pytest.mark.parametrize("mode,phrases", [
    ("raise-build", ["build() failed: RuntimeError: boom in build"]),
    ("raise-step", ["step() failed: RuntimeError: boom in step"]),
    ("exit-step", ["step() failed: SystemExit(3)", "sys.exit()"]),
    ("str-step", ["step() gave 'abc' (type str), not a finite number"]),
])
def test_a_controller_failing_in_flight_ends_the_run_error_with_its_files(mode, phrases, tmp_path, cli_here):
    """In this process, but for sys.exit() in step(): the real command's exit status."""
    out = tmp_path / "out"
    ref = controller(tmp_path, mode)
    args = ("fly", "thesis_12p5deg_bench", "--controller", ref, "--out", str(out))
    p = run(*args) if mode == "exit-step" else cli_here(*args, cwd=ROOT)
    assert p.returncode == 1, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr[-3000:]
    assert {"history.csv", "metrics.json"} <= {f.name for f in out.iterdir()}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "error"
    assert ref in metrics["message"]
    for phrase in phrases:
        assert phrase in metrics["message"], metrics["message"]
    assert "ERROR" in p.stdout


# -- tune ---------------------------------------------------------------------------------------

TUNE = ("--optimiser", "pso", "--scenario", "thesis_12p5deg_bench", "--population", "2", "--iterations", "1")


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_failing_candidate_costs_a_failed_flight_and_is_counted(workers, tmp_path):
    out = tmp_path / "out"
    p = run("tune", "--controller", controller(tmp_path, "raise-step-tuned"), *TUNE, "--workers", workers,
            "--out", str(out))
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    artefact = json.loads((out / "uc-pso-flight.json").read_text())
    failed = artefact["failed_candidates"]
    assert list(failed) == ["step() raised RuntimeError"] and 1 <= failed["step() raised RuntimeError"] <= 3
    n = failed["step() raised RuntimeError"]  # every candidate away from x = 1 (4 evaluations, one at x = 1)
    assert f"failed        {n} candidates" in p.stdout and f"step() raised RuntimeError x{n}" in p.stdout
    assert artefact["factors"] == [1.0]  # the untuned controller wins over the failed ones
    assert artefact["history"][-1]["best_cost"] < 1000.0


def test_a_worker_that_dies_is_one_line(tmp_path):
    out = tmp_path / "out"
    p = run("tune", "--controller", controller(tmp_path, "die-step"), *TUNE, "--workers", "2", "--out", str(out))
    assert_refused(p, out, "a worker process died", "os._exit")


DESIGN = """
seeds = [1]
heldout = "held.toml"
{constraints}
[[condition]]
name = "quiet"
scenario = "short_thesis_12p5deg_bench.xml"
set = {{ noise_scale = 0.25 }}
"""
HELD = 'seeds = [7]\n[[condition]]\nname = "mid"\nscenario = "short_thesis_12p5deg_bench.xml"\n'
MARGINS = "[constraints]\nmin_gain_margin_db = 6.0\nmargin_penalty = 0.25\n"


def design_set(tmp_path: Path, constraints: str = "") -> Path:
    """A design set over the bench case cut to 1.2 s, designed on the shipped one
    (tests/short_cases.py): a user's code fails or dies at its first step whatever the length."""
    short_case("thesis_12p5deg_bench", tmp_path, design=True)
    (tmp_path / "held.toml").write_text(HELD)
    path = tmp_path / "set.toml"
    path.write_text(DESIGN.format(constraints=constraints))
    return path


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_failing_candidate_over_a_design_set_is_counted(workers, tmp_path):
    out = tmp_path / "out"
    p = run("tune", "--controller", controller(tmp_path, "raise-step-tuned"), "--optimiser", "pso", "--design-set",
            str(design_set(tmp_path)), "--population", "2", "--iterations", "1", "--workers", workers,
            "--out", str(out))
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    artefact = json.loads((out / "uc-pso-robust.json").read_text())
    failed = artefact["failed_candidates"]
    assert list(failed) == ["step() raised RuntimeError"] and failed["step() raised RuntimeError"] >= 1
    assert f"step() raised RuntimeError x{failed['step() raised RuntimeError']}" in p.stdout


def test_a_worker_dying_in_a_robust_tuning_is_one_line_and_keeps_the_checkpoint(tmp_path):
    out = tmp_path / "out"
    counter = tmp_path / "builds"
    p = run("tune", "--controller", controller(tmp_path, "die-step", str(counter)), "--optimiser", "pso",
            "--design-set", str(design_set(tmp_path)), "--population", "2", "--iterations", "2", "--workers", "2",
            "--out", str(out))
    lines = last_lines(p)
    assert p.returncode == 2, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    assert len(lines) == 1 and "a worker process died" in lines[0] and "resume" in lines[0], p.stderr
    checkpoint = out / "uc-pso-robust_checkpoint.json"
    assert checkpoint.is_file()
    assert json.loads(checkpoint.read_text())["generations"]
    assert not (out / "uc-pso-robust.json").exists()


# -- small_signal -------------------------------------------------------------------------------


@pytest.mark.parametrize("mode,phrase", [
    ("ss-raise", "small_signal() failed: RuntimeError: no small signal here"),
    ("ss-nan", "small_signal() gave kp = nan, not a finite number"),
])
def test_analyse_refuses_a_failing_small_signal_in_one_line(mode, phrase, tmp_path):
    out = tmp_path / "out"
    ref = controller(tmp_path, mode)
    p = run("analyse", "thesis_12p5deg_bench", "--controller", ref, "--out", str(out))
    assert_refused(p, out, ref, phrase)


def test_a_margin_constrained_tuning_charges_a_failing_small_signal_its_cap(tmp_path):
    out = tmp_path / "out"
    p = run("tune", "--controller", controller(tmp_path, "ss-raise-tuned"), "--optimiser", "pso", "--design-set",
            str(design_set(tmp_path, MARGINS)), "--population", "2", "--iterations", "1", "--out", str(out))
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    checkpoint = json.loads((out / "uc-pso-robust_checkpoint.json").read_text())
    margins = [m for generation in checkpoint["generations"] for m in generation["margins"] if m is not None]
    failed = [m for m in margins if "small_signal() failed" in m["note"]]
    assert failed and all(m["margin_penalty"] == 0.25 * 40.0 for m in failed)  # the gain margin's cap, 40 dB
    assert len(failed) < len(margins)  # the untuned controller's margins were computed


def test_a_margin_constrained_tuning_refuses_an_untuned_small_signal_that_fails(tmp_path):
    out = tmp_path / "out"
    p = run("tune", "--controller", controller(tmp_path, "ss-nan"), "--optimiser", "pso", "--design-set",
            str(design_set(tmp_path, MARGINS)), "--population", "2", "--iterations", "1", "--out", str(out))
    assert_refused(p, out, "small_signal() gave kp = nan")
