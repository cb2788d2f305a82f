"""The thesis's optimised variants made as its appendix made them: the fit objective, its factor
rule, its reproducibility, and the two styles' artefacts never loaded as each other's."""

import json
import math
import pickle

import numpy as np
import pytest

from pitchlab.controllers import (
    FLIGHT_TUNED,
    OPTIMISED,
    AnfisParams,
    FuzzyPIDParams,
    controller_kind,
)
from pitchlab.controllers.anfis import split_indices
from pitchlab.controllers.fuzzy_pid import mamdani_gain_factors
from pitchlab.controllers.pid import TABLE_4_1_PI, PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.design.artefacts import default_artefact_path, load_artefact
from pitchlab.optimisers import fpa, pso
from pitchlab.optimisers.objectives import FitObjective
from pitchlab.tuning.fit import ReplayFitObjective

DT = 0.01


def _errors(n=200):
    """A smooth error record inside the rule tables' universes (no saturation)."""
    t = np.arange(n) * DT
    return 0.4 * np.exp(-t) * np.cos(7.0 * t) + 0.05 * np.sin(2.0 * t)


def _rates(spec, errors):
    """The backward-Euler filtered rate de/dt the rule tables read (V/s)."""
    tf, rate, previous, out = spec.base.derivative_filter_s, 0.0, errors[0], []
    for e in errors:
        rate = (tf * rate + (e - previous)) / (tf + DT)
        previous = e
        out.append(rate)
    return np.array(out)


def _fuzzy_pi_by_hand(spec, errors):
    """The fuzzy-PI law written out: U = Kp0 g(yp) e + sum(Ki0 g(yi) e dt), with the exact
    centroid (not the controller's lookup grid) and the normalised reading's g(y) = y / 2;
    returns (U, its proportional term)."""
    f = mamdani_gain_factors(np.clip(errors / spec.error_range_v, -1, 1),
                             np.clip(_rates(spec, errors) / spec.error_rate_range_v_per_s, -1, 1), "pi")
    proportional = spec.base.kp * 0.5 * f["kp"] * errors
    return proportional + np.cumsum(spec.base.ki * 0.5 * f["ki"] * errors * DT), proportional


def test_replay_fit_is_the_rmse_of_the_controller_law_on_the_recorded_errors():
    spec = FuzzyPIDParams.from_gains(TABLE_4_1_PI, "pi", "normalised")
    errors = _errors()
    target = 0.3 * errors + 0.01                     # any recorded output
    train, test = split_indices(errors.size, seed=4, train_fraction=0.9)
    assert len(train) == 180 and len(test) == 20 and set(train) | set(test) == set(range(200))
    objective = ReplayFitObjective(spec, errors, target, DT, train)
    by_hand = _fuzzy_pi_by_hand(spec, errors)[0]
    expected = math.sqrt(np.mean((by_hand[train] - target[train]) ** 2))
    assert objective(np.ones(objective.dim)) == pytest.approx(expected, rel=2e-3)  # the lookup grid's error
    assert objective.rmse(spec, test) == pytest.approx(math.sqrt(np.mean((by_hand[test] - target[test]) ** 2)),
                                                       rel=2e-3)
    # its own recording is fitted exactly at x = 1: the fuzzy-PID teacher is its own fit
    own = ReplayFitObjective(spec, errors, objective_outputs(spec, errors), DT, train)
    assert own(np.ones(own.dim)) == 0.0
    assert pickle.loads(pickle.dumps(objective))(np.ones(objective.dim)) == objective(np.ones(objective.dim))
    assert objective(-np.ones(objective.dim)) == math.inf   # negative ranges and gains: not a controller


def objective_outputs(spec, errors):
    controller = spec.build()
    return np.array([controller.step(DT, float(e)) for e in errors])


def test_the_first_output_reading_is_the_proportional_term_alone():
    spec = FuzzyPIDParams.from_gains(TABLE_4_1_PI, "pi", "normalised")
    errors = _errors()
    target = np.zeros_like(errors)
    index = np.arange(errors.size)
    objective = ReplayFitObjective(spec, errors, target, DT, index, reading="first-output")
    p = _fuzzy_pi_by_hand(spec, errors)[1]
    assert objective(np.ones(objective.dim)) == pytest.approx(math.sqrt(np.mean(np.square(p))), rel=2e-3)
    with pytest.raises(ValueError, match="fit reading 'nope'"):
        ReplayFitObjective(spec, errors, target, DT, index, reading="nope")


def _one_rule_fis(a, b, c):
    """One rule: its normalised firing is 1 everywhere, so the FIS is the plane a x1 + b x2 + c."""
    return AnfisParams(centers=((0.0,), (0.0,)), sigmas=((1.0,), (1.0,)), rules=((0, 0),),
                       consequents=((a, b, c),))


def test_fis_fit_against_a_hand_computed_rmse_and_the_factor_rule():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (50, 2))
    y = 0.5 * x[:, 0] - x[:, 1] + 0.2
    objective = FitObjective(_one_rule_fis(0.5, -1.0, 0.3), x, y)
    assert objective.dim == 7                              # 2 centres, 2 widths, 3 consequents
    assert objective(np.ones(7)) == pytest.approx(0.1, rel=1e-12)   # |0.3 - 0.2| on every sample
    # factors on (a, b, c): 2, 1, 2/3 -> 1.0 x1 - x2 + 0.2
    plane = 1.0 * x[:, 0] - x[:, 1] + 0.2
    x2 = np.array([1, 1, 1, 1, 2.0, 1.0, 2.0 / 3.0])
    assert objective(x2) == pytest.approx(math.sqrt(np.mean((plane - y) ** 2)), rel=1e-12)
    # the appendix's rule: |x| < 1e-5 is lifted to 1e-5 with its sign, 0 to +1e-5
    for factor, kept in ((0.0, 1e-5), (3e-6, 1e-5), (-3e-6, -1e-5), (-2e-5, -2e-5)):
        xf = np.array([1, 1, 1, 1, factor, 1.0, 1.0])
        lifted = kept * 0.5 * x[:, 0] - x[:, 1] + 0.3
        assert objective(xf) == pytest.approx(math.sqrt(np.mean((lifted - y) ** 2)), rel=1e-12)


def test_a_fit_is_reproduced_from_its_seed_byte_for_byte():
    spec = FuzzyPIDParams.from_gains(TABLE_4_1_PI, "pi", "normalised")
    errors = _errors(120)
    target = objective_outputs(FuzzyPIDParams.from_gains(PIDGains(kp=0.3, ki=1.5), "pi", "normalised"), errors)
    train, _ = split_indices(errors.size, seed=1)
    objective = ReplayFitObjective(spec, errors, target, DT, train)
    for optimiser, size in ((pso, "n_particles"), (fpa, "n_flowers")):
        def run(seed, optimiser=optimiser, size=size):
            seen = []

            def recorded(x):
                seen.append(np.asarray(x).tobytes())
                return objective(x)
            result = optimiser(recorded, objective.dim, (0.0, 4.0), seed=seed, x0=np.ones(objective.dim),
                               iterations=3, **{size: 5})
            return result, seen
        (a, seen_a), (b, seen_b), (_, seen_other) = run(7), run(7), run(8)
        assert seen_a == seen_b and a.best_x.tobytes() == b.best_x.tobytes()  # every candidate, bit for bit
        assert json.dumps(a.history) == json.dumps(b.history) and a.best_cost == b.best_cost
        assert seen_other != seen_a                                           # the seed draws them
        assert a.best_cost <= objective(np.ones(objective.dim))   # the first candidate is the untuned one


def test_the_styles_name_their_variants_and_all_flies_both():
    from pitchlab.campaign.plan import parse_controllers

    assert FLIGHT_TUNED == tuple(f"{n}-flight" for n in OPTIMISED)
    fit, flight = controller_kind("fuzzy-pid-pso"), controller_kind("fuzzy-pid-pso-flight")
    assert (fit.style.key, flight.style.key) == ("fit", "flight")
    assert fit.group == "optimised" and flight.group == "other" and flight.tuned_base() is fit.tuned_base()
    assert parse_controllers("thesis")[-6:] == OPTIMISED
    assert parse_controllers("all")[-6:] == FLIGHT_TUNED and len(parse_controllers("all")) == 17


@pytest.mark.parametrize("plant", ["bench", "aircraft"])
def test_shipped_fit_made_variants_record_their_fit(plant):
    for name in OPTIMISED:
        d = load_artefact(default_artefact_path(name, plant), controller=name, plant=plant).data
        fit = d["fit"]
        assert d["objective"] == "fit" and d["command"].startswith("pitchlab tune ") and fit["split_seed"] == 1
        assert fit["train_rmse_v"] <= fit["untuned_train_rmse_v"]          # the first particle is x = 1
        assert fit["train_samples"] + fit["test_samples"] == fit["samples"]
        assert abs(fit["train_samples"] - 0.9 * fit["samples"]) <= 1
        assert math.isfinite(fit["test_rmse_v"]) and d["history"][0]["iteration"] == 0


def test_an_artefact_of_one_objective_is_never_loaded_as_the_other(tmp_path):
    flight = json.loads(default_artefact_path("fuzzy-pi-pso-flight", "bench").read_text())
    assert flight["objective"] == "flight"
    as_fit = tmp_path / "as_fit.json"
    as_fit.write_text(json.dumps({**flight, "controller": "fuzzy-pi-pso"}))
    with pytest.raises(PitchlabError) as err:
        load_artefact(as_fit, controller="fuzzy-pi-pso")
    message = str(err.value)
    assert message == (f"{as_fit}: made under the 'flight' objective (its flight style is fuzzy-pi-pso-flight); "
                       "fuzzy-pi-pso is made under 'fit'")
    fit = json.loads(default_artefact_path("fuzzy-pi-pso", "bench").read_text())
    as_flight = tmp_path / "as_flight.json"
    as_flight.write_text(json.dumps({**fit, "controller": "fuzzy-pi-pso-flight"}))
    with pytest.raises(PitchlabError, match=r"made under the 'fit' objective \(its fit style is fuzzy-pi-pso\); "
                                            r"fuzzy-pi-pso-flight is made under 'flight'$"):
        load_artefact(as_flight)
    robust = tmp_path / "robust.json"
    robust.write_text(json.dumps({**flight, "controller": "fuzzy-pi-pso-robust"}))
    with pytest.raises(PitchlabError, match="fuzzy-pi-pso-robust is made under 'mean' or 'worst'"):
        load_artefact(robust)


def test_the_flight_style_flies_its_renamed_artefact(flight):
    f = flight("thesis_12p5deg_bench", "fuzzy-pi-pso-flight")
    assert f.run.ok and f.run.meta["artefact"] == "artefacts/bench/fuzzy-pi-pso-flight.json"
    artefact = load_artefact(default_artefact_path("fuzzy-pi-pso-flight", "bench"))
    assert artefact.data["renamed_from"] == "fuzzy-pi-pso" and "--objective flight" in artefact.data["command"]
    # the flight-tuned variant is its parameters flown as they were: the base kind flying them agrees bit for bit
    from pitchlab.api import fly

    same = fly("thesis_12p5deg_bench", controller="fuzzy-pi", gains=artefact.spec)
    assert f.run.history["theta_deg"].to_numpy().tobytes() == same.run.history["theta_deg"].to_numpy().tobytes()


def test_every_shipped_artefact_loads_as_the_style_its_objective_made():
    from pitchlab.core.paths import project_root

    paths = sorted((project_root() / "artefacts").rglob("*.json"))
    assert len(paths) >= 40
    for path in paths:
        artefact = load_artefact(path)
        kind = controller_kind(artefact.controller)
        if kind.tuned_base() is not None:
            assert artefact.data["objective"] in kind.style.objectives, path
            assert (kind.style.key == "flight") == artefact.controller.endswith("-flight"), path
