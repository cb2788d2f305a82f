"""Exact zero-order-hold discretisation of small linear systems, for blocks stepped in pure Python."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm as scipy_expm

try:  # the Pade kernels scipy.linalg.expm itself calls (scipy >= 1.9); without them, expm as it is
    from scipy.linalg._matfuncs_expm import pade_UV_calc, pick_pade_structure
except ImportError:  # pragma: no cover - an older or reorganised scipy
    pade_UV_calc = pick_pade_structure = None

_TRIANGLES: dict = {}
"""The masks of the strictly lower and upper triangles, by the shape of a square matrix (np.tril
costs more than the exponential)."""


def expm(m: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(m)``, bit for bit, for a square float64 matrix.

    A small matrix that is neither diagonal nor triangular (the servo's augmented 5 x 5, a
    few times a second of flight) goes straight to the kernels ``scipy.linalg.expm`` calls:
    the same Pade order and scaling (``pick_pade_structure``), the same approximant
    (``pade_UV_calc``) and the same squarings, each one BLAS ``dgemm`` as there (``ndarray.dot``
    calls the same routine as ``@``, with a third of its call overhead). What this skips is
    scipy's checks and batch handling, about two thirds of its time at this size. Anything
    else (another dtype, a triangular or diagonal matrix, a kernel that reports an error)
    is scipy's own call.
    """
    triangles = _TRIANGLES.get(m.shape)
    if triangles is None:
        if pick_pade_structure is None or m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 2:
            return scipy_expm(m)
        lower = np.tri(m.shape[0], k=-1, dtype=bool)
        triangles = _TRIANGLES[m.shape] = (lower, np.ascontiguousarray(lower.T))
    if m.dtype.char != "d" or not (np.count_nonzero(m[triangles[0]]) and np.count_nonzero(m[triangles[1]])):
        return scipy_expm(m)
    n = m.shape[0]
    work = np.empty((5, n, n))
    work[0] = m
    order, squarings = pick_pade_structure(work)
    if order < 0 or pade_UV_calc(work, order) != 0:
        return scipy_expm(m)  # scipy raises what it raises
    e = work[0]
    for _ in range(squarings):
        e = e.dot(e)
    return e


def van_loan(a, b) -> np.ndarray:
    """The augmented matrix ``[[A, B], [0, 0]]`` of ``x' = A x + B u`` (Van Loan 1978), whose
    exponential, scaled by the step, holds Phi and Gamma (:func:`zoh`)."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    return augmented


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discretise ``x' = A x + B u`` exactly for ``u`` held constant over ``dt`` s.

    Returns ``(Phi, Gamma)`` with ``x[k+1] = Phi x[k] + Gamma u[k]``, from the matrix
    exponential of the augmented matrix ``[[A, B], [0, 0]] dt`` (:func:`van_loan`).
    """
    augmented = van_loan(a, b)
    n = len(np.atleast_2d(a))
    e = expm(augmented * dt)
    return e[:n, :n], e[:n, n:]
