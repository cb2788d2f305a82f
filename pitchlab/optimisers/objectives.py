"""The thesis appendix's "fit" objective: training-data RMSE of a FIS tuned by factors.

The appendix searches multiplicative factors ``x`` on all the parameters ``p0`` of a FIS: the
FIS is evaluated with ``p = x * p0``, element by element, after any factor with
``|x| < 1e-5`` is set to ``+-1e-5`` (its sign kept; an exact 0 becomes ``+1e-5``), and the cost
is the RMSE of its output against the training target. ``x = 1`` everywhere is the untuned
FIS, the start of the appendix's first PSO particle.

A FIS here is anything with ``to_vector()`` (its parameters as a flat array),
``from_vector(p)`` (a copy with parameters ``p``; ValueError if they are invalid) and
``evaluate(inputs)`` (outputs for an (N, n_inputs) array), such as
:class:`pitchlab.controllers.anfis.AnfisParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FACTOR_FLOOR = 1e-5
"""Smallest factor magnitude, the appendix's."""


def apply_factors(x, p0) -> np.ndarray:
    """``x * p0`` after lifting every ``|x| < 1e-5`` to ``+-1e-5`` (0 to +1e-5)."""
    x = np.asarray(x, dtype=float)
    p0 = np.asarray(p0, dtype=float)
    if x.shape != p0.shape:
        raise ValueError(f"factors have shape {x.shape}, parameters {p0.shape}")
    small = np.abs(x) < FACTOR_FLOOR
    x = np.where(small, np.where(x < 0, -FACTOR_FLOOR, FACTOR_FLOOR), x)
    return x * p0


def rmse(model, inputs: np.ndarray, target: np.ndarray) -> float:
    """Root-mean-square error of ``model.evaluate(inputs)`` against ``target``."""
    out = np.asarray(model.evaluate(inputs), dtype=float)
    return float(np.sqrt(np.mean((out - target) ** 2)))


@dataclass(frozen=True, eq=False)
class FitObjective:
    """Cost of a factor vector: the training RMSE of ``model`` with parameters ``x * p0``.

    Parameters
    ----------
    model
        The untuned FIS (``p0 = model.to_vector()``).
    inputs : numpy.ndarray
        Training inputs, shape (N, n_inputs).
    target : numpy.ndarray
        Training target, shape (N,).

    A factor vector that makes the FIS invalid, or its output not finite, costs +inf.
    Instances pickle, so a process pool can evaluate them.
    """

    model: object
    inputs: np.ndarray
    target: np.ndarray

    def __post_init__(self):
        inputs = np.array(self.inputs, dtype=float)
        target = np.array(self.target, dtype=float).ravel()
        if inputs.ndim != 2 or inputs.shape[0] != target.shape[0] or inputs.shape[0] == 0:
            raise ValueError(f"inputs {inputs.shape} and target {target.shape} do not match")
        if not (np.all(np.isfinite(inputs)) and np.all(np.isfinite(target))):
            raise ValueError("training inputs and target must be finite")
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "_p0", np.asarray(self.model.to_vector(), dtype=float))

    @property
    def dim(self) -> int:
        """Number of factors, one per FIS parameter."""
        return int(self._p0.size)

    def params(self, x):
        """The FIS with parameters ``x * p0`` (ValueError if invalid)."""
        return self.model.from_vector(apply_factors(x, self._p0))

    def __call__(self, x) -> float:
        try:
            model = self.params(x)
        except ValueError:
            return math.inf
        cost = rmse(model, self.inputs, self.target)
        return cost if math.isfinite(cost) else math.inf
