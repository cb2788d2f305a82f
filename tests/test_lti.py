"""The zero-order hold's matrix exponential: scipy.linalg.expm's own bits, faster."""

import warnings

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from pitchlab.blocks import lti
from pitchlab.blocks.servo import ServoParams, state_space
from pitchlab.plants.aircraft import aircraft_servo_params


def _servo_augmented(params, load, dt):
    a, b, _ = state_space(params, load)
    m = np.zeros((5, 5))
    m[:3, :3] = a
    m[:3, 3:4] = b
    m[2, 4] = 1.0 / params.inertia_kg_m2
    return m * dt


@pytest.mark.parametrize("params", [ServoParams(), aircraft_servo_params()], ids=["bench", "aircraft"])
def test_the_servo_exponential_is_scipys_bit_for_bit(params):
    for dt in (1.0 / 120.0, 1.0 / 60.0, 0.001):
        for load in np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 200)]):
            m = _servo_augmented(params, float(load), dt)
            assert np.array_equal(lti.expm(m), scipy_expm(m))


def test_any_square_matrix_is_scipys_bit_for_bit():
    """Dense, triangular, diagonal, 2 x 2 to 6 x 6, over seven decades of norm (overflowing
    ones too: NaN where scipy's is)."""
    rng = np.random.default_rng(11)
    shapes = {"dense": lambda m: m, "upper": np.triu, "lower": np.tril, "diagonal": lambda m: np.diag(np.diag(m))}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(400):
            n = int(rng.integers(2, 7))
            base = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-4, 3)
            for shape in shapes.values():
                m = shape(base)
                assert np.array_equal(lti.expm(m), scipy_expm(m), equal_nan=True)


def test_the_zoh_is_the_exponential_of_van_loans_matrix():
    """x' = -x + u held over dt: Phi = exp(-dt), Gamma = 1 - exp(-dt)."""
    phi, gamma = lti.zoh([[-1.0]], [1.0], 0.5)
    assert phi[0, 0] == pytest.approx(np.exp(-0.5), rel=1e-14)
    assert gamma[0, 0] == pytest.approx(1.0 - np.exp(-0.5), rel=1e-14)


def test_one_kept_buffer_gives_scipys_bits_matrix_after_matrix():
    """GeneralExpm reuses its work buffer: what the last matrix left there changes nothing."""
    rng = np.random.default_rng(5)
    exp = lti.GeneralExpm(5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(300):
            m = rng.normal(size=(5, 5)) * 10.0 ** rng.uniform(-4, 3)
            assert lti.is_general(m)
            exp.matrix[...] = m
            assert np.array_equal(exp(), scipy_expm(m), equal_nan=True)


def test_triangular_and_diagonal_matrices_are_not_general():
    m = np.arange(1.0, 10.0).reshape(3, 3)
    assert lti.is_general(m)
    assert not lti.is_general(np.triu(m)) and not lti.is_general(np.tril(m)) and not lti.is_general(np.diag([1.0, 2.0]))
    assert not lti.is_general(m.astype(np.float32)) and not lti.is_general(np.ones(3))
