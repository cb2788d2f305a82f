"""Exact zero-order-hold discretisation of small linear systems, for blocks stepped in pure Python."""

from __future__ import annotations

import numpy as np

_KERNELS: tuple | None = None
"""``(pick_pade_structure, pade_UV_calc)``, once :func:`has_kernels` has looked for them."""

_TRIANGLES: dict = {}
"""The masks of the strictly lower and upper triangles, by the shape of a square matrix (np.tril
costs more than the exponential)."""


def scipy_expm(m: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(m)`` itself."""
    # imported here: a measured start-up cost, scipy.linalg is 0.13 s of pitchlab.cli's 0.75 s and
    # 0.27 s of a drawing process's 1.34 s, neither of which steps a block
    import scipy.linalg

    return scipy.linalg.expm(m)


def has_kernels() -> bool:
    """Whether this scipy has the Pade kernels ``scipy.linalg.expm`` itself calls (scipy >= 1.9),
    which :class:`GeneralExpm` calls; without them, :func:`expm` is scipy's own."""
    global _KERNELS
    if _KERNELS is None:
        # imported here: a measured start-up cost (scipy.linalg, see scipy_expm)
        try:
            from scipy.linalg._matfuncs_expm import pade_UV_calc, pick_pade_structure
        except ImportError:  # pragma: no cover - an older or reorganised scipy
            _KERNELS = ()
        else:
            _KERNELS = (pick_pade_structure, pade_UV_calc)
    return bool(_KERNELS)


def is_general(m: np.ndarray) -> bool:
    """Whether ``scipy.linalg.expm`` treats ``m`` (square float64) as a general matrix: neither
    triangular nor diagonal, by its bandwidth (an entry below the diagonal and one above are
    nonzero), so that :class:`GeneralExpm` gives its bits."""
    triangles = _TRIANGLES.get(m.shape)
    if triangles is None:
        if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 2:
            return False
        lower = np.tri(m.shape[0], k=-1, dtype=bool)
        triangles = _TRIANGLES[m.shape] = (lower, np.ascontiguousarray(lower.T))
    return m.dtype.char == "d" and bool(np.count_nonzero(m[triangles[0]]) and np.count_nonzero(m[triangles[1]]))


class GeneralExpm:
    """``scipy.linalg.expm`` of general ``n`` x ``n`` float64 matrices (:func:`is_general`), bit
    for bit, one at a time in a kept work buffer.

    It calls the kernels ``scipy.linalg.expm`` itself calls: the same Pade order and scaling
    (``pick_pade_structure``), the same approximant (``pade_UV_calc``) and the same squarings,
    each one BLAS ``dgemm`` as there (``ndarray.dot`` calls the routine ``@`` calls, with a third
    of its call overhead). What it skips is scipy's checks and batch handling, and each call's
    allocations: most of the time of a small exponential, and more so between frames of a
    flight, where every numpy call meets cold caches (the servo's 5 x 5, tens of times a
    flight). Write the matrix into :attr:`matrix`, then call; :attr:`matrix` is overwritten.
    Only where :func:`has_kernels`.
    """

    def __init__(self, n: int):
        if not has_kernels():
            raise RuntimeError("this scipy has no expm kernels to call (see has_kernels)")
        self._pick_pade_structure, self._pade_UV_calc = _KERNELS
        self._work = np.empty((5, n, n))
        self.matrix = self._work[0]
        """Where the next matrix goes (a view of the work buffer)."""

    def __call__(self) -> np.ndarray:
        """exp of :attr:`matrix`; RuntimeError if a kernel reports an error (scipy raises there too)."""
        order, squarings = self._pick_pade_structure(self._work)
        if order < 0 or self._pade_UV_calc(self._work, order) != 0:
            raise RuntimeError(f"scipy's expm kernels failed (order {order})")
        e = self._work[0]
        for _ in range(squarings):
            e = e.dot(e)
        return e


def expm(m: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(m)``, bit for bit: a general matrix through :class:`GeneralExpm`
    (faster), anything else (another dtype, a triangular or diagonal matrix) scipy's own call."""
    if not (has_kernels() and is_general(m)):
        return scipy_expm(m)
    exp = GeneralExpm(m.shape[0])
    exp.matrix[...] = m
    try:
        return exp()
    except RuntimeError:
        return scipy_expm(m)  # scipy raises what it raises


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
