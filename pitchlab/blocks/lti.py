"""Exact zero-order-hold discretisation of small linear systems, for blocks stepped in pure Python."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discretise ``x' = A x + B u`` exactly for ``u`` held constant over ``dt`` s.

    Returns ``(Phi, Gamma)`` with ``x[k+1] = Phi x[k] + Gamma u[k]``, from the matrix
    exponential of the augmented matrix ``[[A, B], [0, 0]] dt`` (Van Loan 1978).
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    e = expm(augmented * dt)
    return e[:n, :n], e[:n, n:]
