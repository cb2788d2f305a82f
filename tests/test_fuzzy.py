"""Fuzzy-PI and fuzzy-PID against scikit-fuzzy, the rule tables and the PID law."""

from __future__ import annotations

import functools
import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from pitchlab.controllers.fuzzy_pid import (OUTPUT_TERMS, TABLE_4_4_KD, FuzzyPIDController, FuzzyPIDParams,
                                            gain_surface, mamdani_gain_factors, skfuzzy_system)
from pitchlab.controllers.pid import TABLE_4_1_PID, PIDGains

ctrl = pytest.importorskip("skfuzzy.control")

N_RANDOM = 10_000
BASE = replace(TABLE_4_1_PID, output_limit_v=1.645)


@functools.lru_cache(maxsize=None)
def system(variant):
    return skfuzzy_system(variant)


def skfuzzy_outputs(variant, e_norm, de_norm) -> dict:
    """scikit-fuzzy's outputs at arrays of normalised inputs (a fresh simulation each call)."""
    sim = ctrl.ControlSystemSimulation(system(variant))
    sim.input["e"] = np.asarray(e_norm, dtype=float)
    sim.input["de"] = np.asarray(de_norm, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)   # skfuzzy 0.5's np.maximum(a, b, out)
        sim.compute()
    return {k: np.asarray(v, dtype=float) for k, v in sim.output.items()}


@pytest.fixture(scope="module")
def reference():
    """scikit-fuzzy's fuzzy-PID at 10,000 random points of the input universes (about 15 s)."""
    rng = np.random.default_rng(20240601)
    e = rng.uniform(-1.0, 1.0, N_RANDOM)
    de = rng.uniform(-1.0, 1.0, N_RANDOM)
    return e, de, skfuzzy_outputs("pid", e, de)


def test_in_loop_path_within_1_percent_of_skfuzzy(reference):
    """The surface read (the controller inlines the same arithmetic, next test) against
    scikit-fuzzy, as a fraction of each output's range over the sample."""
    e, de, ref = reference
    surface = gain_surface("pid")
    fast = np.array([surface.lookup(a, b) for a, b in zip(e.tolist(), de.tolist())])
    for k, gain in enumerate(("kp", "ki", "kd")):
        span = ref[gain].max() - ref[gain].min()
        worst = np.abs(fast[:, k] - ref[gain]).max() / span
        assert worst <= 0.01, f"{gain}: {worst:.2%} of its range"


@pytest.mark.parametrize("variant", ["pi", "pid"])
def test_controller_reads_the_surface(variant):
    params = replace(FuzzyPIDParams.from_gains(BASE, variant), error_range_v=1.0, error_rate_range_v_per_s=20.0)
    c = FuzzyPIDController(params)
    surface = gain_surface(variant)
    rng = np.random.default_rng(11)
    for e in rng.uniform(-1.3, 1.3, 300).tolist():
        c.step(0.01, e)
        assert c.factors == pytest.approx(surface.lookup(e / 1.0, c.error_rate / 20.0), rel=1e-12, abs=1e-12)


def test_exact_evaluator_matches_skfuzzy(reference):
    e, de, ref = reference
    exact = mamdani_gain_factors(e, de, "pid")
    for gain in ("kp", "ki", "kd"):
        assert np.abs(exact[gain] - ref[gain]).max() < 2e-4      # skfuzzy's universe is a 1/150 grid


def test_fuzzy_pi_is_fuzzy_pid_without_kd():
    pi, pid = gain_surface("pi"), gain_surface("pid")
    assert pi.gains == ("kp", "ki")
    assert pi.tables[0] == pid.tables[0] and pi.tables[1] == pid.tables[1]
    rng = np.random.default_rng(3)
    e, de = rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500)
    ref = skfuzzy_outputs("pi", e, de)
    assert set(ref) == {"kp", "ki"}
    fast = np.array([pi.lookup(a, b) for a, b in zip(e, de)])
    for k, gain in enumerate(("kp", "ki")):
        assert np.abs(fast[:, k] - ref[gain]).max() / np.ptp(ref[gain]) <= 0.01


def centroid_of_term(term: str) -> float:
    """Centroid of one output triangle alone (analytic): its peak, or 1/9 in from the universe
    end for the half triangles Z and VL."""
    k = OUTPUT_TERMS.index(term)
    if k == 0:
        return 1.0 / 9.0
    if k == len(OUTPUT_TERMS) - 1:
        return 2.0 - 1.0 / 9.0
    return k / 3.0


def test_rows_are_the_error():
    """At a pair of input peaks exactly one rule fires, fully: table[row = e][col = de]. Kd's
    table is far from symmetric, so a transposed reading would fail."""
    cells = [(0, 6), (6, 0), (4, 0), (0, 4), (3, 3), (1, 1), (6, 6)]
    e_norm = np.array([-1.0 + r / 3.0 for r, _ in cells])
    de_norm = np.array([-1.0 + c / 3.0 for _, c in cells])
    expected = np.array([centroid_of_term(TABLE_4_4_KD[r][c]) for r, c in cells])
    assert expected[0] != expected[1] and expected[2] != expected[3]   # transposed cells differ
    ref = skfuzzy_outputs("pid", e_norm, de_norm)["kd"]
    fast = np.array([gain_surface("pid").lookup(a, b)[2] for a, b in zip(e_norm, de_norm)])
    assert ref == pytest.approx(expected, abs=1e-9)
    assert fast == pytest.approx(expected, abs=1e-12)


def test_inputs_are_clipped_like_skfuzzy():
    s = gain_surface("pid")
    assert s.lookup(5.0, -7.0) == s.lookup(1.0, -1.0)
    ref = skfuzzy_outputs("pid", np.array([5.0]), np.array([-7.0]))
    assert s.lookup(5.0, -7.0) == pytest.approx([ref[g][0] for g in ("kp", "ki", "kd")], abs=2e-3)


def reference_controller(params: FuzzyPIDParams, dt: float, errors) -> list:
    """The fuzzy-PID law written out again, with scikit-fuzzy giving the gain factors."""
    g = params.base
    rate, prev, rates = 0.0, None, []
    for e in errors:
        prev = e if prev is None else prev
        rate = (g.derivative_filter_s * rate + (e - prev)) / (g.derivative_filter_s + dt)
        prev = e
        rates.append(rate)
    e_arr, r_arr = np.array(errors), np.array(rates)
    f = skfuzzy_outputs(params.variant, np.clip(e_arr / params.error_range_v, -1, 1),
                        np.clip(r_arr / params.error_rate_range_v_per_s, -1, 1))
    integral, out = 0.0, []
    for k, e in enumerate(errors):
        kp, ki = g.kp * f["kp"][k], g.ki * f["ki"][k]
        kd = g.kd * f["kd"][k] if params.variant == "pid" else 0.0
        candidate = integral + ki * e * dt
        u = kp * e + candidate + kd * rates[k]
        if u > g.output_limit_v:
            u = g.output_limit_v
            integral = candidate if e < 0 else integral
        elif u < -g.output_limit_v:
            u = -g.output_limit_v
            integral = candidate if e > 0 else integral
        else:
            integral = candidate
        out.append(u)
    return out


@pytest.mark.parametrize("variant", ["pi", "pid"])
def test_controller_law_against_skfuzzy(variant):
    base = PIDGains(kp=0.8, ki=3.0, kd=0.05 if variant == "pid" else 0.0, output_limit_v=0.6)
    params = replace(FuzzyPIDParams.from_gains(base, variant), error_range_v=1.5, error_rate_range_v_per_s=6.0)
    dt = 1.0 / 120.0
    t = np.arange(600) * dt
    errors = (1.25 * np.exp(-t / 1.5) * np.cos(5.0 * t) + 0.3 * np.sin(23.0 * t)).tolist()
    c = FuzzyPIDController(params)
    ours = [c.step(dt, e) for e in errors]
    ref = reference_controller(params, dt, errors)
    assert max(abs(a) for a in ours) == pytest.approx(0.6)            # it saturates...
    assert np.abs(np.array(ours) - ref).max() <= 0.01 * 0.6           # ...and follows the reference
    assert c.output == ours[-1]
    c.reset()
    assert c.output == 0.0 and c.integral == 0.0 and c.step(dt, errors[0]) == ours[0]


def test_centre_leaves_base_gains():
    """e = de = 0 fires (Z, Z) alone: Kp M, Ki M (factor 1), Kd MS (factor 2/3)."""
    assert gain_surface("pid").lookup(0.0, 0.0) == pytest.approx((1.0, 1.0, 2.0 / 3.0), abs=1e-12)


def test_params_round_trip_and_validation():
    p = FuzzyPIDParams.from_gains(BASE, "pid")
    assert p.error_range_v == pytest.approx(1.645 / 0.207)
    q = FuzzyPIDParams.from_dict(json.loads(json.dumps(p.as_dict())))
    assert q == p
    assert p.from_vector(p.to_vector()) == p
    assert p.vector_names() == ("error_range_v", "error_rate_range_v_per_s", "kp", "ki", "kd")
    pi = FuzzyPIDParams.from_gains(BASE, "pi")
    assert pi.base.kd == 0.0 and pi.to_vector().size == 4
    bad = p.as_dict()
    bad["error_rate_range_v_per_s"] = float("nan")
    with pytest.raises(ValueError, match="error_rate_range_v_per_s"):
        FuzzyPIDParams.from_dict(bad)
    bad = p.as_dict()
    bad["base"]["ki"] = float("inf")
    with pytest.raises(ValueError, match="base.ki"):
        FuzzyPIDParams.from_dict(bad)
    with pytest.raises(ValueError, match="kp"):
        p.from_vector([1.0, 1.0, -0.2, 1.0, 1.0])
    with pytest.raises(ValueError, match="variant"):
        replace(p, variant="pd")
    with pytest.raises(ValueError, match="missing"):
        FuzzyPIDParams.from_dict({"variant": "pid"})
    built = p.build()
    assert isinstance(built, FuzzyPIDController) and built.params is p and math.isfinite(built.step(0.01, 1.0))
