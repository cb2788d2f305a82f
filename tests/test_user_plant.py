"""A user's plant kind loaded by reference (pitchlab.plants.loading), and examples/linear_airframe_plant.py."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from pitchlab.controllers.pid import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.design.plant import drive_output_limit_v
from pitchlab.flight.run import simulate
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings
from pitchlab.plants import DEFAULT_PLANT, PLANTS, plant_kind
from pitchlab.plants.jsbsim_model import ModelCache

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "linear_airframe_plant.py"
REFERENCE = f"{EXAMPLE}:LinearAirframe"


def run(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("PITCHLAB_USER_PLANTS", None)
    return subprocess.run([sys.executable, "-m", "pitchlab.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env)


def test_default_plant_is_a_registered_one():
    assert DEFAULT_PLANT in PLANTS and RunSettings().plant == DEFAULT_PLANT


BROKEN = {
    "syntax.py": ("class K(:\n", "does not import: SyntaxError"),
    "raises.py": ("raise RuntimeError('boom')\n", "does not import: RuntimeError: boom"),
    "no_class.py": ("x = 1\n", "has no class K"),
    "not_class.py": ("K = 3\n", "K is not a class"),
    "lacks.py": ("class K:\n    name = 'k'\n", "K lacks needs_models"),
    "init_fails.py": ("class K:\n    def __init__(self, x):\n        pass\n", "K() fails"),
}


@pytest.mark.parametrize("file", sorted(BROKEN))
def test_a_bad_plant_file_is_refused_in_one_line(tmp_path, file):
    code, expected = BROKEN[file]
    (tmp_path / file).write_text(code)
    with pytest.raises(PitchlabError) as exc:
        plant_kind(f"{tmp_path / file}:K")
    message = str(exc.value)
    assert expected in message and "\n" not in message and file in message


def test_other_bad_references_are_refused(tmp_path):
    with pytest.raises(PitchlabError, match="file .*nowhere.py does not exist; a user's plant is named"):
        plant_kind(f"{tmp_path}/nowhere.py:K")
    with pytest.raises(PitchlabError, match="module no_such_module_xyz does not import"):
        plant_kind("no_such_module_xyz:K")
    with pytest.raises(PitchlabError, match="unknown plant 'boat'; allowed: aircraft, bench, an entry point"):
        plant_kind("boat")
    taken = (EXAMPLE.read_text().replace('name = "linear_airframe"', 'name = "bench"'))
    (tmp_path / "taken.py").write_text(taken)
    with pytest.raises(PitchlabError, match="name = 'bench' is taken by a built-in plant"):
        plant_kind(f"{tmp_path / 'taken.py'}:LinearAirframe")
    with pytest.raises(PitchlabError, match="option: plant 'x.py:K': file x.py does not exist"):
        RunSettings().with_text_values({"plant": "x.py:K"}, "option")


def test_the_cli_refuses_a_bad_plant_reference_in_one_line(tmp_path):
    result = run("fly", "thesis_12p5deg_bench", "--plant", "nowhere.py:K", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "pitchlab: error: argument --plant: plant 'nowhere.py:K': file nowhere.py does not exist; a user's plant "
        "is named package.module:Class or path/to/file.py:Class, a class implementing pitchlab.plants.base.PlantKind"]


def test_the_example_resolves_by_reference_and_then_by_its_name():
    kind = plant_kind(REFERENCE)
    assert kind.name == "linear_airframe" and plant_kind("linear_airframe") is kind
    assert RunSettings(plant=REFERENCE).placement == "feedback"


def test_the_linear_airframe_follows_the_c172x_in_the_first_seconds():
    """Same PI (the c172x's Ziegler-Nichols gains), ideal gyro, 12.5 deg step at 1 s, 3 s flown.

    The linear model is the c172x's own FGLinearization about this trim, so for a small excursion
    the two agree closely; as the step grows, the airspeed falls and alpha rises (the linear model
    keeps the trim's dynamic pressure, so its pitch stiffness and damping and the servo's hinge load
    stay at their trimmed values) and the linear response overshoots more. Bounds, of the 11.7 deg
    step: within 0.05 deg before it (JSBSim's trim drifts a little, the model's cannot), 0.25 deg (2 %) over its
    first 0.3 s (measured 0.16), the linear regime; within 1 deg (8.5 %) to 3 s,
    measured 0.62 deg at the peak (13.6 vs 14.2 deg)."""
    sc = replace(load_scenario("thesis_12p5deg_aircraft"), end_s=3.0)
    models = ModelCache()
    spec = PIDGains(kp=0.7192, ki=0.8928, output_limit_v=drive_output_limit_v("aircraft", scenario=sc))
    theta = {}
    for plant in ("aircraft", REFERENCE):
        result = simulate(sc, RunSettings(plant=plant, controller="pi", gyro_preset="ideal"), spec, models=models)
        assert result.ok
        theta[plant] = result.history["theta_deg"]
    jsbsim, linear = theta["aircraft"], theta[REFERENCE]
    assert abs(jsbsim.iloc[0] - linear.iloc[0]) < 1e-9  # both start at the trim attitude
    diff = (jsbsim - linear).abs()
    assert diff[diff.index <= 1.0].max() < 0.05  # before the step: the trims agree
    assert diff[diff.index <= 1.3].max() < 0.25
    assert diff.max() < 1.0
    assert 12.5 < linear.max() < 15.0 and 12.5 < jsbsim.max() < 15.0


def _short(tmp_path) -> Path:
    text = (REPO / "scenarios" / "thesis_12p5deg_aircraft.xml").read_text()
    short = tmp_path / "short_12p5deg.xml"
    short.write_text(text.replace('<runscript name="thesis_12p5deg_aircraft">', '<runscript name="short_12p5deg">')
                     .replace('end="11.0"', 'end="3.0"'))
    return short


def test_fly_the_example_plant_from_the_cli(tmp_path):
    result = run("fly", str(_short(tmp_path)), "--plant", "examples/linear_airframe_plant.py:LinearAirframe",
                 "--controller", "pi", "--out", str(tmp_path / "fly"), cwd=REPO)
    assert result.returncode == 0, result.stderr
    history = pd.read_csv(tmp_path / "fly" / "history.csv")
    assert history["theta_deg"].max() > 12.5


def test_compare_flies_the_example_plant_in_spawned_workers(tmp_path):
    """The campaign resolves the reference, names the plant linear_airframe in its rows and files, and
    its workers (fresh processes) load the file again."""
    out = tmp_path / "cmp"
    result = run("compare", str(_short(tmp_path)), "--plant", "examples/linear_airframe_plant.py:LinearAirframe",
                 "--controllers", "pi", "--seeds", "1", "--out", str(out), cwd=REPO)
    assert result.returncode == 0, result.stderr
    metrics = pd.read_csv(out / "metrics.csv")
    assert set(metrics["plant"]) == {"linear_airframe"} and set(metrics["status"]) == {"ok"}
    assert (out / "plots" / "overlay_linear_airframe--short_12p5deg.png").is_file()
