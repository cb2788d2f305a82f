"""Design description: beam formulas, the derived default design, design rules, validation."""

import dataclasses
import math

import numpy as np
import pytest

from pitchlab.gyro.mems.lumped import design_rules
from pitchlab.gyro.mems.design import (DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN, derive_design,
                                  fixed_guided_stiffness, in_plane_second_moment_m4, operating_frequency_rad_s,
                                  out_of_plane_second_moment_m4, plate_side_m, spring_stiffnesses_T0,
                                  u_turn_stiffness)
from pitchlab.gyro.mems.lumped import lumped_model


def test_u_turn_formula_is_the_thesis_closed_form():
    E, t, w, L = 160e9, 10e-6, 2e-6, 442e-6
    # (3.29)-(3.32) as printed
    assert u_turn_stiffness(E, t, w, L) == pytest.approx(2 * E * t * w ** 3 / L ** 3, rel=1e-14)
    # (3.20)-(3.22) by hand: 12 E (t w^3 / 12) / L^3 per beam
    assert fixed_guided_stiffness(E, in_plane_second_moment_m4(t, w), L) == pytest.approx(E * t * w ** 3 / L ** 3)
    assert out_of_plane_second_moment_m4(t, w) / in_plane_second_moment_m4(t, w) == pytest.approx((t / w) ** 2)


def test_default_design_reproduces_findings_numbers():
    # findings.md, "Gyroscope numbers": k1x 0.296, k2x 0.444, ka 0.296, k2y 0.494 N/m;
    # lengths 442, 386, 442, 373 um; modes 1581, 2500, 3162 Hz
    k = spring_stiffnesses_T0(DEFAULT_DESIGN)
    for name, value in (("k1x", 0.296), ("k2x", 0.444), ("ka", 0.296), ("k2y", 0.494)):
        assert k[name] == pytest.approx(value, rel=2e-3)
    for name, um in (("L1x_m", 442), ("L2x_m", 386), ("La_m", 442), ("L2y_m", 373)):
        assert getattr(DEFAULT_DESIGN, name) * 1e6 == pytest.approx(um, abs=0.5)
    m = lumped_model(DEFAULT_DESIGN)
    f = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.inv(m.M) @ m.K).real)) / (2 * math.pi)
    assert f == pytest.approx([1581.0, 2500.0, 3162.0], abs=1.0)
    # a 3 ug plate of 10 um silicon is about 359 um square
    assert plate_side_m(DEFAULT_DESIGN, 3e-9) * 1e6 == pytest.approx(358.8, abs=0.2)


@pytest.mark.parametrize("design", [DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN], ids=lambda d: d.topology)
def test_design_rules_hold(design):
    rules = design_rules(design)
    assert len(rules) == 5
    for name, value, ok in rules:
        assert ok, (name, value)


def test_design_rules_can_fail():
    # a sense beam 2 % longer pulls the sense resonance 3 % below the flat point
    off = dataclasses.replace(DEFAULT_DESIGN, L2y_m=DEFAULT_DESIGN.L2y_m * 1.02)
    failed = [name for name, _, ok in design_rules(off) if not ok]
    assert "sense at the drive flat point" in failed
    thin = dataclasses.replace(DEFAULT_DESIGN, thickness_m=DEFAULT_DESIGN.flexure_width_m * 3)
    assert not dict((n, ok) for n, _, ok in design_rules(thin))["out-of-plane / in-plane stiffness (t/w)^2"]


def test_derive_design_mode_ratio_sets_the_split():
    d = derive_design("2dof-drive", operating_frequency_Hz=3000.0, mode_ratio=1.5)
    m = lumped_model(d)
    w = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.inv(m.M) @ m.K).real))
    drive = [x for x in w if abs(x - operating_frequency_rad_s(d)) > 1.0]
    assert drive[1] / drive[0] == pytest.approx(1.5, rel=1e-9)
    assert operating_frequency_rad_s(d) / (2 * math.pi) == pytest.approx(3000.0, rel=1e-12)


def test_validation_names_the_field():
    with pytest.raises(ValueError, match="m1_kg"):
        dataclasses.replace(DEFAULT_DESIGN, m1_kg=-1.0).validate()
    with pytest.raises(ValueError, match="L1y_m: not used"):
        dataclasses.replace(DEFAULT_DESIGN, L1y_m=1e-4).validate()
    with pytest.raises(ValueError, match="not finite"):
        dataclasses.replace(DEFAULT_DESIGN, E0_Pa=math.inf).validate()
    with pytest.raises(ValueError, match="topology"):
        dataclasses.replace(DEFAULT_DESIGN, topology="4dof").validate()
    assert dataclasses.replace(DEFAULT_DESIGN, kE_per_K=0.0).problems() == []
