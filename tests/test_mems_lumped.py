"""Lumped model: T-matrix against an independent phasor solve, modes against eigenvalues, E(T)."""

import math

import numpy as np
import pytest

from pitchlab.gyro.mems.design import DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN
from pitchlab.gyro.mems.lumped import (flat_region, lumped_model, mode_frequencies_Hz, t_matrix, t_matrix_response,
                                  two_dof_amplitude)

DESIGNS = [DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN]


def _complex_solve(model, w, rate, F):
    """Independent reference: q = Re{Z e^(jwt)} for F cos(wt), solved with complex numbers."""
    D = model.C + rate * model.G
    return np.linalg.solve(model.K - w * w * model.M + 1j * w * D, F.astype(complex))


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: d.topology)
@pytest.mark.parametrize("rate", [0.0, 0.218, -5.0])
def test_t_matrix_matches_phasor_solve(design, rate):
    model = lumped_model(design, 268.1, quadrature_N_per_m=1e-4)
    w = 2 * math.pi * np.linspace(500.0, 5000.0, 301)
    A, B, amp = t_matrix_response(model, w, rate, forcing="cos")
    for i, wi in enumerate(w):
        Z = _complex_solve(model, wi, rate, model.drive_force)
        # cos forcing: q = Re Z cos - Im Z sin, so B = Re Z and A = -Im Z
        assert np.max(np.abs(B[i] - Z.real) / np.abs(Z)) < 1e-9
        assert np.max(np.abs(A[i] + Z.imag) / np.abs(Z)) < 1e-9
        assert np.max(np.abs(amp[i] - np.abs(Z)) / np.abs(Z)) < 1e-9
    # the thesis's sine forcing (3.18) gives the same amplitudes
    _, _, amp_sin = t_matrix_response(model, w, rate, forcing="sin")
    assert np.max(np.abs(amp_sin - amp) / amp) < 1e-12


def test_t_matrix_is_3_17():
    m = lumped_model(DEFAULT_DESIGN)
    w, n = 15000.0, m.n
    T = t_matrix(m, w, 0.3)
    Kd = m.K - w * w * m.M
    C = m.C + 0.3 * m.G
    assert np.array_equal(T[:n, :n], Kd) and np.array_equal(T[n:, n:], Kd)
    assert np.allclose(T[:n, n:], -w * C) and np.allclose(T[n:, :n], w * C)


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: d.topology)
@pytest.mark.parametrize("T", [233.15, 300.0, 358.15])
def test_modes_match_eigenvalues_of_Minv_K(design, T):
    m = lumped_model(design, T)
    eig = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.inv(m.M) @ m.K).real)) / (2 * math.pi)
    assert mode_frequencies_Hz(m) == pytest.approx(eig, rel=1e-12)
    # coupled by quadrature: the eigen-solver path
    mq = lumped_model(design, T, quadrature_N_per_m=0.05)
    eigq = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.inv(mq.M) @ mq.K).real)) / (2 * math.pi)
    assert mode_frequencies_Hz(mq) == pytest.approx(eigq, rel=1e-10)


def test_coriolis_both_ways_and_skew():
    for design in DESIGNS:
        m = lumped_model(design)
        assert np.array_equal(m.G, -m.G.T)
        mass = design.m2_kg if design.topology == "2dof-drive" else design.m1_kg
        assert m.G[m.coriolis_index, m.drive_index] == pytest.approx(2 * mass)
        assert m.G[m.drive_index, m.coriolis_index] == pytest.approx(-2 * mass)


def test_temperature_enters_every_spring():
    d = DEFAULT_DESIGN
    m0, m1 = lumped_model(d), lumped_model(d, 268.1, quadrature_N_per_m=1e-3)
    m0q = lumped_model(d, quadrature_N_per_m=1e-3)
    s = 1.0 - d.kE_per_K * (268.1 - 300.0)  # (3.33)
    assert np.allclose(m1.K, m0q.K * s, rtol=1e-14, atol=0)
    # (3.35): wn(T2) ~ wn(T1) (1 - kE (T2 - T1) / 2), to first order in kE dT
    f0, f1 = mode_frequencies_Hz(m0), mode_frequencies_Hz(m1)
    approx = f0 * (1 - d.kE_per_K * (268.1 - 300.0) / 2)
    assert np.max(np.abs(f1 / approx - 1)) < (d.kE_per_K * 31.9) ** 2
    assert np.array_equal(m1.M, m0.M) and np.array_equal(m1.C, m0.C)


@pytest.mark.parametrize("design", DESIGNS, ids=lambda d: d.topology)
def test_flat_region_edges(design):
    m = lumped_model(design)
    low, flat, high = flat_region(m, band=0.05)
    a = two_dof_amplitude(m, [low, flat, high, flat * 0.999, flat * 1.001])
    assert a[0] / a[1] == pytest.approx(1.05, rel=1e-6)
    assert a[2] / a[1] == pytest.approx(1.05, rel=1e-6)
    assert a[3] >= a[1] and a[4] >= a[1]
    # findings.md: 2331-2659 Hz for the default design
    if design is DEFAULT_DESIGN:
        assert (low, high) == pytest.approx((2331.0, 2659.0), abs=1.0)
