"""Fuzzy-PI and fuzzy-PID against scikit-fuzzy, the rule tables and the PID law."""

from __future__ import annotations

import functools
import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from pitchlab.controllers.fuzzy_pid import (LEGACY_READING, OUTPUT_TERMS, READINGS, TABLE_4_4_KD, FuzzyPIDController,
                                            FuzzyPIDParams, FuzzyReading, gain_surface, mamdani_gain_factors,
                                            reading_named, skfuzzy_system)
from pitchlab.controllers.pid import TABLE_4_1_PID, PIDGains

ctrl = pytest.importorskip("skfuzzy.control")

N_RANDOM = 10_000
BASE = replace(TABLE_4_1_PID, output_limit_v=1.645)


@functools.lru_cache(maxsize=None)
def system(variant, orientation="rows_e"):
    return skfuzzy_system(variant, orientation)


def skfuzzy_outputs(variant, e_norm, de_norm, orientation="rows_e") -> dict:
    """scikit-fuzzy's outputs at arrays of normalised inputs (a fresh simulation each call)."""
    sim = ctrl.ControlSystemSimulation(system(variant, orientation))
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
    params = replace(FuzzyPIDParams.from_gains(BASE, variant, "factor"), error_range_v=1.0,
                     error_rate_range_v_per_s=20.0)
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


ZTI_RANGES = {"kp": (0.32 / 0.6, 1.0), "ki": (0.8, 2.0), "kd": (0.08 / 0.075, 0.15 / 0.075)}
"""Zhao-Tomizuka-Isaka's Kp in [0.32, 0.6] Ku, Kd in [0.08, 0.15] Ku Tu over the PID's ZN gains
(0.6 Ku, 0.075 Ku Tu), and Ki = Kp^2 / (alpha Kd) at alpha in [2, 5]: 4 / alpha times ZN's Ki."""


def scheduled(reading: FuzzyReading, gain: str, y: np.ndarray) -> np.ndarray:
    """The gain factor a reading makes of scikit-fuzzy's centroid y on [0, 2], written out from
    the reading's definition: y itself, y on [0, 1] (y / 2), or K_min + (K_max - K_min) y / 2."""
    if reading.output == "factor":
        return y
    if reading.output == "normalised":
        return y / 2.0
    low, high = ZTI_RANGES[gain]
    return low + (high - low) * y / 2.0


def reference_controller(params: FuzzyPIDParams, dt: float, errors) -> list:
    """The fuzzy-PID law written out again, with scikit-fuzzy giving the gain factors."""
    g = params.base
    reading = params.reading
    rate, prev, rates, rule_rates = 0.0, None, [], []
    for e in errors:
        prev = e if prev is None else prev
        rate = (g.derivative_filter_s * rate + (e - prev)) / (g.derivative_filter_s + dt)
        rule_rates.append(e - prev if reading.error_rate == "per_sample" else rate)
        prev = e
        rates.append(rate)
    e_arr, r_arr = np.array(errors), np.array(rule_rates)
    f = skfuzzy_outputs(params.variant, np.clip(e_arr / params.error_range_v, -1, 1),
                        np.clip(r_arr / params.error_rate_range_v_per_s, -1, 1), reading.orientation)
    f = {gain: scheduled(reading, gain, y) for gain, y in f.items()}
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


@pytest.mark.parametrize("variant,reading", [("pi", "factor"), ("pid", "factor"),
                                             ("pi", FuzzyReading("normalised", "rows_de", "drive", "filtered")),
                                             ("pid", FuzzyReading("normalised", "rows_e", "drive", "per_sample")),
                                             ("pid", FuzzyReading("zti", "rows_de", "drive", "filtered"))])
def test_controller_law_against_skfuzzy(variant, reading):
    """Every output reading, both orientations and both de inputs, against scikit-fuzzy's
    system (transposed for rows_de) and the reading's map written out in :func:`scheduled`."""
    base = PIDGains(kp=0.8, ki=3.0, kd=0.05 if variant == "pid" else 0.0, output_limit_v=0.6)
    params = replace(FuzzyPIDParams.from_gains(base, variant, reading), error_range_v=1.5,
                     error_rate_range_v_per_s=6.0 if params_rate_is_per_s(reading) else 0.05)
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


def params_rate_is_per_s(reading) -> bool:
    reading = reading_named(reading) if isinstance(reading, str) else reading
    return reading.error_rate == "filtered"


def test_transposed_tables_swap_the_inputs():
    """rows_de reads the printed tables transposed: its factors at (e, de) are rows_e's at (de, e)."""
    rng = np.random.default_rng(5)
    e, de = rng.uniform(-1, 1, 400), rng.uniform(-1, 1, 400)
    rows_e = mamdani_gain_factors(de, e, "pid", "rows_e")
    rows_de = mamdani_gain_factors(e, de, "pid", "rows_de")
    for gain in ("kp", "ki", "kd"):
        assert rows_de[gain] == pytest.approx(rows_e[gain], abs=1e-12)
    assert gain_surface("pid", orientation="rows_de").lookup(0.3, -0.6) == pytest.approx(
        gain_surface("pid").lookup(-0.6, 0.3), abs=1e-9)


def test_normalised_reading_is_the_factor_reading_at_half_the_gains():
    """y on [0, 1] instead of [0, 2]: the same controller as the factor reading with every base
    gain halved (the centroid of sets evenly spaced on the universe scales with it)."""
    base = PIDGains(kp=0.8, ki=3.0, kd=0.05, output_limit_v=0.6)
    normalised = FuzzyPIDParams("pid", base, 1.5, 6.0, FuzzyReading("normalised"))
    halved = FuzzyPIDParams("pid", replace(base, kp=0.4, ki=1.5, kd=0.025), 1.5, 6.0, LEGACY_READING)
    a, b = normalised.build(), halved.build()
    errors = 1.2 * np.sin(np.arange(400) * 0.05) + 0.2
    for e in errors.tolist():
        assert a.step(0.01, e) == pytest.approx(b.step(0.01, e), rel=1e-12, abs=1e-15)


def test_gains_at_rest_follow_the_reading():
    """At e = de = 0 (Z, Z) the factors are M, M, MS: 1, 1, 2/3 read as factors; half that on [0, 1]."""
    base = PIDGains(kp=0.8, ki=3.0, kd=0.05)
    factor = FuzzyPIDParams("pid", base, 1.0, 1.0, LEGACY_READING).gains_at_rest()
    normalised = FuzzyPIDParams("pid", base, 1.0, 1.0, FuzzyReading("normalised")).gains_at_rest()
    assert (factor.kp, factor.ki, factor.kd) == pytest.approx((0.8, 3.0, 0.05 * 2 / 3))
    assert (normalised.kp, normalised.ki, normalised.kd) == pytest.approx((0.4, 1.5, 0.05 / 3))


def test_readings_round_trip_through_artefacts(tmp_path):
    """Every reading survives JSON and an artefact file; an artefact written before readings
    existed (no ``reading`` field) loads with the reading it was made under, never today's default."""
    from pitchlab.design.artefacts import FORMAT, load_artefact

    for name, reading in READINGS.items():
        p = FuzzyPIDParams.from_gains(BASE, "pid", name)
        assert p.reading == reading
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps({"format": FORMAT, "controller": "fuzzy-pid-pso", "plant": "bench",
                                    "params": p.as_dict()}))
        assert load_artefact(path).spec == p
    old = FuzzyPIDParams.from_gains(BASE, "pid", "normalised").as_dict()
    del old["reading"]
    assert FuzzyPIDParams.from_dict(old).reading == LEGACY_READING
    assert FuzzyPIDParams.from_dict(old).reading != reading_named("normalised")
    bad = FuzzyPIDParams.from_gains(BASE, "pid").as_dict()
    bad["reading"]["output"] = "percent"
    with pytest.raises(ValueError, match="output 'percent': allowed factor, normalised, zti"):
        FuzzyPIDParams.from_dict(bad)
    with pytest.raises(ValueError, match="unknown fuzzy reading 'nope'; allowed: factor"):
        reading_named("nope")


def test_shipped_legacy_artefacts_load_with_the_factor_reading():
    from pitchlab.design.artefacts import load_artefact
    from pitchlab.core.paths import project_root

    for path in sorted((project_root() / "artefacts" / "legacy-factor").glob("*/fuzzy-*.json")):
        assert load_artefact(path).spec.reading == LEGACY_READING


def test_centre_leaves_base_gains():
    """e = de = 0 fires (Z, Z) alone: Kp M, Ki M (factor 1), Kd MS (factor 2/3)."""
    assert gain_surface("pid").lookup(0.0, 0.0) == pytest.approx((1.0, 1.0, 2.0 / 3.0), abs=1e-12)


def test_params_round_trip_and_validation():
    p = FuzzyPIDParams.from_gains(BASE, "pid", "factor")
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
