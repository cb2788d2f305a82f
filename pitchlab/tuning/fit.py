"""The thesis appendix's fit objective for controllers whose output has a state: fuzzy-PI and fuzzy-PID.

The appendix fits a FIS by factors x on its parameters (p = x * p0, |x| < 1e-5 lifted to 1e-5)
to the RMSE of its output against a teacher's recording ("anfis12_5", shuffled 90/10). The
ANFIS's FIS has a static output and is fitted by :class:`pitchlab.optimisers.objectives.FitObjective`.
A fuzzy-PI/PID's output depends on its integral state, so "its output" needs a reading
(:data:`FIT_READINGS`, docs/controllers.md):

- ``controller`` (the default): the whole controller, built from the candidate's parameters,
  is replayed on the teacher's recorded error sequence, its filtered rate and integral state
  the candidate's own recurrences run on the recorded errors (teacher forcing); its output u
  is compared with the recorded u. Every factor acts on the cost.
- ``first-output``: the FIS's first rule-table output, read into the proportional gain
  Kp(e, de) = Kp0 g(yp(e, de)), times e, against the recorded u: the appendix's "first output"
  taken literally. It has no integral or derivative term, so it fits only a part of u.

The RMSE is taken over the training indices of the shuffled split; :meth:`ReplayFitObjective.rmse`
gives it over any others (the test split).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pitchlab.optimisers.objectives import apply_factors
from pitchlab.tuning.flight_cost import from_vector


def replay_output(spec, error_v: np.ndarray, dt_s: float) -> np.ndarray:
    """The controller ``spec.build()`` stepped through ``error_v`` (V), its output (V) at each step."""
    controller = spec.build()
    step = controller.step
    return np.array([step(dt_s, e) for e in error_v.tolist()])


def first_output(spec, error_v: np.ndarray, dt_s: float) -> np.ndarray:
    """Kp(e, de) e of a fuzzy controller replayed on ``error_v``: its first rule table's output
    read into the proportional gain (ValueError for a controller without rule tables)."""
    reading = getattr(spec, "reading", None)
    if reading is None:
        raise ValueError(f"{type(spec).__name__} has no rule tables for the first-output reading")
    a, b = reading.gain_map(spec.variant, "kp")
    controller = spec.build()
    out = np.empty(len(error_v))
    for k, e in enumerate(error_v.tolist()):
        controller.step(dt_s, e)
        out[k] = spec.base.kp * (a + b * controller.factors[0]) * e
    return out


FIT_READINGS = {"controller": replay_output, "first-output": first_output}
"""What a fuzzy controller's fitted output is (module docstring)."""
DEFAULT_FIT_READING = "controller"


@dataclass(frozen=True, eq=False)
class ReplayFitObjective:
    """Cost of a factor vector: the RMSE, over ``train_index``, of the controller
    ``spec0.from_vector(x * p0)`` replayed on the recorded errors against the recorded target.

    Parameters
    ----------
    spec0
        The untuned controller's parameters (``p0 = spec0.to_vector()``).
    error_v, target_v : numpy.ndarray
        The recording at each controller update: the error the teacher saw and its output, V.
    dt_s : float
        The update interval, s.
    train_index : numpy.ndarray
        The samples the cost is taken over (the shuffled training split).
    reading : str
        A name of :data:`FIT_READINGS`.

    An invalid factor vector, or an output that is not finite, costs +inf. Instances pickle.
    """

    spec0: object
    error_v: np.ndarray
    target_v: np.ndarray
    dt_s: float
    train_index: np.ndarray
    reading: str = DEFAULT_FIT_READING

    def __post_init__(self):
        if self.reading not in FIT_READINGS:
            raise ValueError(f"fit reading {self.reading!r}: allowed {', '.join(FIT_READINGS)}")
        error = np.array(self.error_v, dtype=float).ravel()
        target = np.array(self.target_v, dtype=float).ravel()
        if error.shape != target.shape or error.size == 0 or not (np.all(np.isfinite(error))
                                                                   and np.all(np.isfinite(target))):
            raise ValueError(f"recorded errors {error.shape} and target {target.shape} must match and be finite")
        object.__setattr__(self, "error_v", error)
        object.__setattr__(self, "target_v", target)
        object.__setattr__(self, "train_index", np.asarray(self.train_index, dtype=int))
        object.__setattr__(self, "_p0", np.asarray(self.spec0.to_vector(), dtype=float))

    @property
    def dim(self) -> int:
        return int(self._p0.size)

    def params(self, x):
        """The controller a factor vector stands for (ValueError if invalid)."""
        return from_vector(self.spec0, apply_factors(x, self._p0))

    def rmse(self, spec, index=None) -> float:
        """RMSE of ``spec``'s replayed output against the target over ``index`` (default the training split)."""
        index = self.train_index if index is None else np.asarray(index, dtype=int)
        out = FIT_READINGS[self.reading](spec, self.error_v, self.dt_s)
        return float(np.sqrt(np.mean((out[index] - self.target_v[index]) ** 2)))

    def __call__(self, x) -> float:
        try:
            spec = self.params(x)
        except (ValueError, ZeroDivisionError):
            return math.inf
        cost = self.rmse(spec)
        return cost if math.isfinite(cost) else math.inf
