"""Tuning and artefacts: the variants fly from the shipped artefacts; bad artefacts are refused."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pitchlab.api import drive_output_limit_v, resolve_settings, untuned_spec
from pitchlab.design.artefacts import default_artefact_path, load_artefact
from pitchlab.controllers import FLIGHT_TUNED, OPTIMISED, controller_kind
from pitchlab.flight.scenarios import load_scenario
from pitchlab.tuning.flight_cost import TROUBLE_COST, FlightObjective
from pitchlab.tuning.tune import tune, tuned_name

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=600)


@pytest.mark.parametrize("controller", ("fuzzy-pi", "fuzzy-pid", "anfis") + OPTIMISED)
def test_every_controller_holds_12p5_deg_in_the_aircraft(flight, controller):
    f = flight("thesis_12p5deg_aircraft", controller)
    assert f.run.ok, f.run.message
    tail = f.run.history.iloc[int(0.9 * len(f.run.history)):]
    assert (tail["theta_deg"] - 12.5).abs().max() < 1.0


@pytest.mark.parametrize("controller", ("anfis",) + tuple(c for c in OPTIMISED if c.startswith("anfis")))
def test_anfis_controllers_hold_the_trim_before_the_step(flight, controller):
    """Their FIS is taken relative to its value at rest: no transient at engagement."""
    h = flight("thesis_12p5deg_aircraft", controller).run.history
    before = h.loc[:0.99, "theta_deg"]
    assert (before - before.iloc[0]).abs().max() < 0.05


@pytest.mark.parametrize("controller", ("fuzzy-pid", "anfis") + OPTIMISED)
def test_every_controller_flies_33_deg_with_a_status(flight, controller):
    f = flight("thesis_33deg_aircraft", controller)
    assert f.run.status in ("ok", "stalled", "diverged", "ground contact")


@pytest.mark.parametrize("plant", ["aircraft", "bench"])
@pytest.mark.parametrize("controller", OPTIMISED + FLIGHT_TUNED)
def test_shipped_artefacts_record_how_they_were_made(plant, controller):
    a = load_artefact(default_artefact_path(controller, plant), controller=controller, plant=plant)
    d = a.data
    assert d["command"].startswith("pitchlab tune ")
    assert d["optimiser"] in controller and d["plant"] == plant
    assert d["history"][0]["iteration"] == 0
    costs = [h["best_cost"] for h in d["history"]]
    assert costs == sorted(costs, reverse=True)  # the best cost never rises
    assert d["best_search_cost"] == costs[-1]
    if d["objective"] == "flight":  # the flight-tuned style: its search cost is the flight cost
        assert d["flight_cost"]["tuned_training"] <= d["flight_cost"]["untuned_training"] + 1e-12
    else:  # the fit-made: its search cost is the fit's training RMSE
        assert d["fit"]["train_rmse_v"] == pytest.approx(d["best_search_cost"], rel=1e-12)


def test_flight_objective_is_the_untuned_controller_at_ones():
    sc = load_scenario("thesis_12p5deg_bench")
    settings = resolve_settings(sc, plant="bench", controller="fuzzy-pid")
    spec0 = untuned_spec(sc, settings, "fuzzy-pid")[0]
    objective = FlightObjective(sc, settings, spec0, (1,), drive_output_limit_v("bench"))
    assert objective.spec(np.ones(objective.dim)) == spec0
    assert math.isinf(objective(-np.ones(objective.dim)))  # negative ranges: not a controller
    cost = objective(np.ones(objective.dim))
    assert 0 < cost < TROUBLE_COST
    # wildly high gains end in trouble, and cost more than any flight that ends well
    assert objective(np.full(objective.dim, 40.0)) > cost


def test_tune_is_seeded_and_reproducible_across_workers():
    kw = dict(scenario="thesis_12p5deg_bench", plant="bench", population=4, iterations=2, seed=3)
    a = tune("fuzzy-pi", "pso", workers=1, **kw)
    b = tune("fuzzy-pi", "pso", workers=2, **kw)
    assert json.dumps(a.artefact) == json.dumps(b.artefact)  # the fit, the same bytes alone or in a pool
    assert a.artefact["objective"] == "fit" and a.artefact["fit"]["train_rmse_v"] == a.artefact["best_search_cost"]
    assert tuned_name("fuzzy-pi", "pso", "flight") == "fuzzy-pi-pso-flight" == controller_kind("fuzzy-pi-pso-flight").name
    assert tuned_name("fuzzy-pi", "pso") == "fuzzy-pi-pso"  # the fit, the built-ins' default


def test_tune_cli_writes_artefact_convergence_and_plot(tmp_path):
    p = run("tune", "--controller", "fuzzy-pid", "--optimiser", "fpa", "--scenario", "thesis_12p5deg_bench",
            "--population", "3", "--iterations", "1", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    names = {f.name for f in tmp_path.iterdir()}
    assert names == {"fuzzy-pid-fpa.json", "fuzzy-pid-fpa_convergence.csv", "fuzzy-pid-fpa_convergence.png"}
    data = json.loads((tmp_path / "fuzzy-pid-fpa.json").read_text())
    for key in ("params", "optimiser", "seed", "objective", "scenario", "history", "pitchlab_version"):
        assert key in data
    flown = run("fly", "thesis_12p5deg_bench", "--controller", "fuzzy-pid-fpa", "--params",
                str(tmp_path / "fuzzy-pid-fpa.json"), "--out", str(tmp_path / "fly"))
    assert flown.returncode == 0, flown.stderr


def _artefact(tmp_path, text, name="a.json"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_bad_artefacts_and_options(tmp_path, cli_here):
    """The first case by the command in a process of its own, the others in this process."""
    good = default_artefact_path("fuzzy-pid-pso", "bench").read_text()
    nan = json.loads(good)
    nan["params"]["base"]["kp"] = float("nan")
    cases = [
        (["--controller", "fuzzy-pi-pso", "--params", _artefact(tmp_path, good, "other.json")], "not 'fuzzy-pi-pso'"),
        (["--controller", "fuzzy-pid-pso", "--params", _artefact(tmp_path, good[: len(good) // 2], "cut.json")],
         "not valid JSON"),
        (["--controller", "fuzzy-pid-pso", "--params",
          _artefact(tmp_path, "{\"format\": \"pitchlab-artefact-1\"}", "partial.json")], "incomplete"),
        (["--controller", "fuzzy-pid-pso", "--params", _artefact(tmp_path, json.dumps(nan), "nan.json")], "not finite"),
        (["--controller", "fuzzy-pid-pso", "--params", str(tmp_path / "missing.json")], "artefact not found"),
    ]
    for i, (args, message) in enumerate(cases):
        p = (run if i == 0 else cli_here)("fly", "thesis_12p5deg_bench", *args, "--out", str(tmp_path / "out"),
                                          "--force", cwd=ROOT)
        assert p.returncode == 2, p.stderr
        assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    for args, message in [(["--optimiser", "annealing"], "invalid choice"), (["--workers", "0"], "at least 1")]:
        base = ["tune", "--controller", "fuzzy-pid", "--optimiser", "pso", "--scenario", "thesis_12p5deg_bench",
                "--out", str(tmp_path / "t")]
        p = cli_here(*base, *args, cwd=ROOT)
        assert p.returncode == 2 and message in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_an_interrupted_tune_leaves_no_artefact(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "pitchlab", "tune", "--controller", "fuzzy-pid", "--optimiser",
                             "pso", "--scenario", "thesis_12p5deg_bench", "--out", str(tmp_path)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import signal
    import time

    time.sleep(6)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert not list(tmp_path.glob("*.json")) and not list(tmp_path.glob("*.csv"))
