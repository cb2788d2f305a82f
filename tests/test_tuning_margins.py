"""Margin and Level constraints of a robust tuning (pitchlab.tuning.margin_constraint): the
penalty against hand-computed shortfalls, the cost a violating candidate gains (by exactly the
penalty, against the margin pitchlab.analysis.analyse measures on its own), the validation of
[constraints], the checkpoint identity, and determinism on 1 and 2 workers. Bench flights and
tiny searches."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.tuning.design_set import Constraints, load_design_set
from pitchlab.tuning.margin_constraint import (LEVEL_BEYOND, SHORTFALL_CAPS, CandidateMargins, check_constraints,
                                               margin_penalty, shortfalls)
from pitchlab.tuning.robust import tune_over_set
from short_cases import short_case

ROOT = Path(__file__).resolve().parent.parent
HELD = 'seeds = [7]\n[[condition]]\nname = "mid"\nscenario = "short_thesis_12p5deg_bench.xml"\nset = { noise_scale = 0.5 }\n'
DESIGN = """
seeds = [1]
heldout = "held.toml"

[constraints]
min_gain_margin_db = 60.0
min_phase_margin_deg = 80.0
margin_penalty = 0.25

[[condition]]
name = "quiet"
scenario = "short_thesis_12p5deg_bench.xml"
set = { noise_scale = 0.25 }
"""
SMALL = {"population": 3, "iterations": 2, "plant": "bench"}
"""A tiny search over the bench case cut to 1.2 s and designed on the shipped one
(tests/short_cases.py): the margins are the design trim's, whatever the flights' length."""


def _set(folder: Path, text: str = DESIGN) -> Path:
    short_case("thesis_12p5deg_bench", folder, design=True)
    (folder / "held.toml").write_text(HELD)
    path = folder / "set.toml"
    path.write_text(text)
    return path


# -- the penalty's arithmetic ------------------------------------------------------------------

def test_the_penalty_is_the_weight_times_the_hand_computed_shortfalls():
    c = Constraints(min_gain_margin_db=6.0, min_phase_margin_deg=45.0, handling_level=2, margin_penalty=0.5)
    m = CandidateMargins(gain_margin_db=3.5, phase_margin_deg=30.0, level=3)
    assert shortfalls(m, c) == {"gain_margin_db": 2.5, "phase_margin_deg": 15.0, "level": 1.0}
    assert margin_penalty(m, c) == pytest.approx(0.5 * (2.5 + 15.0 + 1.0))
    # met constraints cost nothing; an infinite margin meets any minimum
    assert margin_penalty(CandidateMargins(math.inf, 60.0, 1), c) == 0.0
    # negative margins (an unstable loop) are charged their whole shortfall; beyond Level 3 is 4
    m = CandidateMargins(-4.0, -20.0, LEVEL_BEYOND)
    assert shortfalls(m, c) == {"gain_margin_db": 10.0, "phase_margin_deg": 65.0, "level": 2.0}
    # what cannot be analysed is charged the caps
    assert margin_penalty(CandidateMargins(note="no small signal"), c) == pytest.approx(
        0.5 * (SHORTFALL_CAPS["gain_margin_db"] + SHORTFALL_CAPS["phase_margin_deg"] + SHORTFALL_CAPS["level"]))
    # only the constraints named enter
    only_pm = Constraints(min_phase_margin_deg=45.0, margin_penalty=2.0)
    assert shortfalls(m, only_pm) == {"phase_margin_deg": 65.0} and margin_penalty(m, only_pm) == 130.0
    assert margin_penalty(m, Constraints()) == 0.0 and not Constraints().needs_analysis


def test_a_violating_candidate_costs_exactly_the_penalty_more(tmp_path):
    """The untuned bench fuzzy-PI, with and without the constraints: its cost rises by the
    weight times the shortfall of the margins pitchlab.analysis.analyse gives independently."""
    from pitchlab.analysis.analyse import analyse
    from pitchlab.api import resolve_settings
    from pitchlab.flight.scenarios import load_scenario
    from pitchlab.tuning.margin_constraint import design_point
    from pitchlab.tuning.robust import _condition_flights
    from pitchlab.tuning.set_objective import DesignSetObjective, fly_task
    from pitchlab.tuning.tune import base_spec, tunable_kind

    ds = load_design_set(_set(tmp_path), plant="bench")
    kind = tunable_kind("fuzzy-pi")
    sc = ds.design_scenario
    settings = resolve_settings(sc, plant="bench", controller=kind.reference, seed=1)
    spec0 = base_spec(sc, settings, kind, None)
    flights = _condition_flights(ds.conditions, kind, None, None)
    free = DesignSetObjective(flights, spec0, "mean", Constraints())
    free = free.with_references([fly_task(t) for t in free.tasks(spec0, 0)])
    bound = replace(free, constraints=ds.constraints,
                    design_point=design_point(sc, settings, spec0, kind, None, None))
    x = np.ones(free.dim) * 1.2  # a candidate off the untuned point
    a = analyse(load_scenario("thesis_12p5deg_bench"), "fuzzy-pi", "bench", gains=free.spec(x), identify=False,
                doublet=False)
    expected = 0.25 * (max(60.0 - a.margins.gain_margin_db, 0) + max(80.0 - a.margins.phase_margin_deg, 0))
    assert expected > 1.0  # the constraints do bind on this candidate
    assert bound(x) - free(x) == pytest.approx(expected, rel=1e-9, abs=1e-9)
    worst_bound, worst_free = replace(bound, objective="worst"), replace(free, objective="worst")
    assert worst_bound(x) - worst_free(x) == pytest.approx(expected, rel=1e-9, abs=1e-9)


# -- validation ----------------------------------------------------------------------------------

@pytest.mark.parametrize("old, new, said", [
    ("min_gain_margin_db = 60.0", "min_gain_margin_db = \"six\"", "min_gain_margin_db = 'six' must be a finite number of dB"),
    ("min_phase_margin_deg = 80.0", "min_phase_margin_deg = 200.0",
     "min_phase_margin_deg = 200.0 must be a finite number of deg, below 180"),
    ("margin_penalty = 0.25", "handling_level = 4", "handling_level = 4 must be 1, 2 or 3"),
    ("margin_penalty = 0.25", "handling_level = 1.5", "handling_level = 1.5 must be 1, 2 or 3"),
    ("margin_penalty = 0.25", "margin_penalty = -1.0", "margin_penalty = -1.0 must be a finite number >= 0"),
    ("margin_penalty = 0.25", "min_gain_margin = 6.0", "unknown key 'min_gain_margin'"),
])
def test_bad_constraints_are_refused_naming_the_field(tmp_path, old, new, said):
    text = DESIGN.replace(old, new)
    assert text != DESIGN
    path = _set(tmp_path, text)
    with pytest.raises(PitchlabError, match=said.replace("(", r"\(").replace(".", r"\.")):
        load_design_set(path)


def test_the_cli_refuses_bad_constraints_and_a_level_on_the_bench_in_one_line(tmp_path):
    for i, line in enumerate(("handling_level = 0", "handling_level = 2")):
        path = _set(tmp_path, DESIGN.replace("margin_penalty = 0.25", line))
        out = tmp_path / f"out{i}"
        r = subprocess.run([sys.executable, "-m", "pitchlab", "tune", "--controller", "fuzzy-pi", "--optimiser",
                            "pso", "--design-set", str(path), "--plant", "bench", "--population", "3",
                            "--iterations", "1", "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                           timeout=300)
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert "handling_level" in r.stderr and not out.exists()
        assert ("must be 1, 2 or 3" if i == 0 else "has no airframe") in r.stderr


def test_a_kind_without_small_signal_is_refused_with_margin_constraints():
    class NoSmallSignal:
        pass

    class Kind:
        name = "lookup-only"
        params_type = NoSmallSignal

    with pytest.raises(PitchlabError, match=r"min_gain_margin_db: controller lookup-only has no small-signal"):
        check_constraints(Kind, Constraints(min_gain_margin_db=6.0), "bench")
    check_constraints(Kind, Constraints(), "bench")  # no margin constraint: nothing to refuse


# -- identity and determinism --------------------------------------------------------------------

@pytest.fixture(scope="module")
def constrained(tmp_path_factory):
    base = tmp_path_factory.mktemp("margins")
    path = _set(base)
    return path, tune_over_set("fuzzy-pi", "pso", path, workers=1, checkpoint_dir=base / "cp", **SMALL)


def test_one_and_two_workers_agree_and_the_artefact_reports_the_margins(constrained):
    path, one = constrained
    two = tune_over_set("fuzzy-pi", "pso", path, workers=2, **SMALL)
    keys = ("params", "factors", "best_search_cost", "history", "flight_cost", "design_costs", "margins")
    assert {k: two.artefact[k] for k in keys} == {k: one.artefact[k] for k in keys}
    m = one.artefact["margins"]
    assert m["constraints"] == {"min_gain_margin_db": 60.0, "min_phase_margin_deg": 80.0, "handling_level": None,
                                "margin_penalty": 0.25}
    for who in ("untuned", "tuned"):
        r = m[who]
        assert r["margin_penalty"] == pytest.approx(0.25 * (max(60 - r["gain_margin_db"], 0)
                                                            + max(80 - r["phase_margin_deg"], 0)))
    cost = one.artefact["flight_cost"]
    assert cost["untuned_design"] == pytest.approx(1.0 + m["untuned"]["margin_penalty"])
    assert cost["tuned_design"] == one.result.best_cost
    held = json.loads((path.parent / "cp" / "fuzzy-pi-pso-robust_checkpoint.json").read_text())
    assert all("margins" in g for g in held["generations"])


def test_changed_constraints_refuse_the_checkpoint_naming_the_difference(constrained):
    path, _ = constrained
    other = path.parent / "set2.toml"
    other.write_text(path.read_text())
    tune_over_set("fuzzy-pi", "pso", other, checkpoint_dir=path.parent / "cp2", **SMALL)
    other.write_text(path.read_text().replace("min_gain_margin_db = 60.0", "min_gain_margin_db = 50.0"))
    with pytest.raises(PitchlabError, match=r"margin_constraints\.min_gain_margin_db differs: checkpoint 60\.0, "
                                            r"this command 50\.0"):
        tune_over_set("fuzzy-pi", "pso", other, checkpoint_dir=path.parent / "cp2", **SMALL)


def test_the_design_point_gives_what_pitchlab_analyse_gives_in_the_aircraft():
    """A candidate's margins and Level from the once-made design point (the untuned fuzzy-PID's
    channel with the candidate's controller swapped in) are pitchlab analyse --linear-only's for
    the shipped fuzzy-pid-pso-robust, computed from scratch."""
    from pitchlab.analysis.analyse import analyse
    from pitchlab.api import resolve_settings
    from pitchlab.plants.jsbsim_model import ModelCache
    from pitchlab.flight.scenarios import load_scenario
    from pitchlab.tuning.margin_constraint import design_point
    from pitchlab.tuning.tune import base_spec, tunable_kind

    sc = load_scenario("thesis_12p5deg_aircraft")
    models = ModelCache(None)
    a = analyse(sc, "fuzzy-pid-pso-robust", "aircraft", identify=False, doublet=False, models=models)
    kind = tunable_kind("fuzzy-pid")
    settings = resolve_settings(sc, plant="aircraft", controller=kind.reference, seed=1)
    spec0 = base_spec(sc, settings, kind, None)
    point = design_point(sc, settings, spec0, kind, None, models)
    untuned = point.margins(spec0)  # first, so a closed loop cached by it would leak into the next
    m = point.margins(a.spec)
    assert m.gain_margin_db == pytest.approx(a.margins.gain_margin_db, abs=1e-9)
    assert m.phase_margin_deg == pytest.approx(a.margins.phase_margin_deg, abs=1e-9)
    level = a.handling["level"]
    assert m.level == (LEVEL_BEYOND if level == "beyond" else level) and m.level is not None
    assert untuned.gain_margin_db != m.gain_margin_db  # the candidate's controller was swapped in
    assert untuned.level != m.level  # 2 and 3: the Level is the candidate's own closed loop's
