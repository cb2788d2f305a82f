"""First-order Sugeno ANFIS (thesis Eq. 4.22-4.27): the FIS, its genfis3-style initial
structure, Jang's (1993) hybrid learning, and the in-loop ANFIS controller.

The FIS, five layers::

    mu_im(x_i) = exp(-((x_i - c_im) / sigma_im)^2)          (1) premise memberships
    w_r = prod_i mu_i,m(r,i)(x_i)                            (2) firing strength, product
    wn_r = w_r / sum(w)                                      (3) normalised
    f_r = p_r x_1 + q_r x_2 + r_r                            (4) linear consequents
    y = sum_r wn_r f_r                                       (5) output

Rule r uses membership m(r, i) of input i (:attr:`AnfisParams.rules`). genfis3's structure,
the thesis's, gives every rule its own membership per input (m(r, i) = r); grid partitions
(every combination, Jang's benchmarks) are rules too. The firing strengths are computed as
``exp(-(z_r - min z))``, z_r the summed squared distances, which leaves wn unchanged and never
underflows to 0/0 far from the data.

Initial FIS (:func:`genfis3`), as MATLAB's genfis3 (Sugeno, 5 clusters): fuzzy c-means on the
data [inputs, target] by ``skfuzzy.cluster.cmeans`` (exponent 2, at most 100 iterations,
stopping when the partition matrix moves less than 1e-5: skfuzzy's criterion, where MATLAB's
fcm stops on a change of its objective below 1e-5), its random initial partition drawn from
``numpy.random.default_rng(seed)`` and passed in, so numpy's global generator is not touched
(its state is also saved and restored around the call). Centre of membership (i, r): the
cluster centre's coordinate i. Width: genfis3's per-point inversion of the Gaussian,
``sqrt(-(x - c)^2 / (2 ln u))`` averaged over all N points (points with u = 1 skipped), which is
MATLAB's gaussmf sigma; the thesis's form exp(-((x - c)/sigma)^2) takes sqrt(2) times it.
Consequents: one least-squares plane of the target on the inputs, the same for every rule, as
genfis3; the first epoch's least squares replaces them.

Hybrid learning (:func:`hybrid_learning`), Jang 1993, per epoch: with the premise fixed, the
consequents are the least-squares solution (batch, ``numpy.linalg.lstsq``, where Jang runs the
equivalent recursive estimator); then, with those fixed, one gradient step on the premise
parameters of E = sum (y - out)^2, of length k (eta = k / |dE/dalpha|). The step size k starts
at 0.01 and grows by 10 % after four reductions of the error in a row and shrinks by 10 % after
two up-down swings in a row (Jang's rules, MATLAB's anfis defaults). The result is the FIS of
the epoch with the lowest checking error (training error without checking data), as MATLAB's
anfis returns. Our guard: a width never falls below 1e-3 of its input's span in the data.

Controller (:class:`AnfisController`): the FIS maps two signals made from the error voltage
to the output U (V), in pure-Python scalars. ``inputs="e_ie"`` (default): e (V) and its
integral (V s), the integral with conditional integration as :class:`.pid.PIDController`;
``inputs="e_de"``: e and its filtered rate (V/s, the PID's derivative filter).
``inputs="e_de_i"``: the FIS sees e and its filtered rate, as the fuzzy controllers' rule
tables do, and the integral of the error is added outside it with the base gains' ki; the
FIS is taken relative to its value at rest, FIS(e, de) - FIS(0, 0), so a zero error holds
the engaged trim. docs/controllers.md gives the reasons for each; :func:`anfis_features` makes the same signals from a logged
teacher flight, so the training inputs are exactly what the ANFIS will see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pitchlab.controllers.pid import PIDGains, limit_with_conditional_integration
from pitchlab.controllers.kinds import GROUP_BASE, ControllerKind, _pid_text
from pitchlab.core.errors import PitchlabError
from pitchlab.controllers.small_signal import SmallSignal, partial, solve_root

INPUT_MODES = {"e_ie": ("error_v", "error_integral_v_s"), "e_de": ("error_v", "error_rate_v_per_s"),
               "e_de_i": ("error_v", "error_rate_v_per_s")}
"""Controller input signals: the error and its integral, or the error and its rate (``e_de_i``:
with an integral path ki integral(e) outside the FIS)."""
GENFIS3_CLUSTERS = 5
FCM_EXPONENT = 2.0
FCM_MAX_ITERATIONS = 100
FCM_MIN_IMPROVEMENT = 1e-5
"""The thesis appendix's genfis3 options."""
STEP_SIZE = 0.01
STEP_DECREASE = 0.9
STEP_INCREASE = 1.1
"""MATLAB anfis defaults for Jang's step-size rules."""
SIGMA_FLOOR_FRACTION = 1e-3
"""Smallest width during training, as a fraction of the input's span (our guard)."""


def _floats(name: str, value, shape: tuple) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"anfis {name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"anfis {name} has a value that is not finite")
    return arr


def _tuples(arr: np.ndarray) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclass(frozen=True)
class AnfisParams:
    """A first-order Sugeno FIS with Gaussian premises.

    Attributes
    ----------
    centers : tuple of tuple of float
        c_im, shape (n_inputs, n_mfs), in the inputs' units.
    sigmas : tuple of tuple of float
        sigma_im of exp(-((x - c)/sigma)^2), same shape; non-zero (its sign has no effect).
    rules : tuple of tuple of int
        m(r, i), shape (n_rules, n_inputs).
    consequents : tuple of tuple of float
        (p_r, q_r, ..., r_r) per rule, shape (n_rules, n_inputs + 1): the coefficients of the
        inputs, then the constant, in the output's units.
    """

    centers: tuple
    sigmas: tuple
    rules: tuple
    consequents: tuple

    def __post_init__(self):
        c = np.asarray(self.centers, dtype=float)
        if c.ndim != 2 or c.size == 0:
            raise ValueError("anfis centers must be a non-empty (n_inputs, n_mfs) table")
        n_in, n_mfs = c.shape
        c = _floats("centers", c, (n_in, n_mfs))
        s = _floats("sigmas", self.sigmas, (n_in, n_mfs))
        if np.any(s == 0.0):
            raise ValueError("anfis sigmas must be non-zero")
        rules = np.asarray(self.rules)
        if rules.ndim != 2 or rules.shape[1] != n_in or rules.shape[0] == 0:
            raise ValueError(f"anfis rules must be a (n_rules, {n_in}) table")
        if not np.issubdtype(rules.dtype, np.integer) or rules.min() < 0 or rules.max() >= n_mfs:
            raise ValueError(f"anfis rules must hold membership indices 0..{n_mfs - 1}")
        q = _floats("consequents", self.consequents, (rules.shape[0], n_in + 1))
        object.__setattr__(self, "centers", _tuples(c))
        object.__setattr__(self, "sigmas", _tuples(s))
        object.__setattr__(self, "rules", tuple(tuple(int(v) for v in row) for row in rules))
        object.__setattr__(self, "consequents", _tuples(q))

    @property
    def n_inputs(self) -> int:
        return len(self.centers)

    @property
    def n_mfs(self) -> int:
        return len(self.centers[0])

    @property
    def n_rules(self) -> int:
        return len(self.rules)

    def arrays(self) -> tuple:
        """(centers, sigmas, rules, consequents) as numpy arrays."""
        return (np.array(self.centers), np.array(self.sigmas), np.array(self.rules, dtype=int),
                np.array(self.consequents))

    # --- evaluation ---------------------------------------------------------------------------
    def normalised_firing(self, inputs) -> np.ndarray:
        """wn, shape (N, n_rules), for inputs of shape (N, n_inputs)."""
        x = self._inputs(inputs)
        c, s, rules, _ = self.arrays()
        return _normalised_firing(x, c, s, rules)

    def evaluate(self, inputs) -> np.ndarray:
        """Outputs, shape (N,), for inputs of shape (N, n_inputs)."""
        x = self._inputs(inputs)
        c, s, rules, q = self.arrays()
        wn = _normalised_firing(x, c, s, rules)
        return (wn * _rule_outputs(x, q)).sum(axis=1)

    def _inputs(self, inputs) -> np.ndarray:
        x = np.asarray(inputs, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(f"anfis inputs must have shape (N, {self.n_inputs}), not {x.shape}")
        return x

    # --- flat vector view ----------------------------------------------------------------------
    def to_vector(self) -> np.ndarray:
        """All parameters: centres (input by input), widths (same order), consequents (rule by
        rule, coefficients then constant)."""
        c, s, _, q = self.arrays()
        return np.concatenate([c.ravel(), s.ravel(), q.ravel()])

    def from_vector(self, p) -> "AnfisParams":
        """A copy with parameters ``p`` in :meth:`to_vector`'s order (ValueError if invalid)."""
        p = np.asarray(p, dtype=float).ravel()
        n_c = self.n_inputs * self.n_mfs
        n_q = self.n_rules * (self.n_inputs + 1)
        if p.size != 2 * n_c + n_q:
            raise ValueError(f"anfis vector has {p.size} values, expected {2 * n_c + n_q}")
        shape = (self.n_inputs, self.n_mfs)
        return AnfisParams(p[:n_c].reshape(shape), p[n_c:2 * n_c].reshape(shape), self.rules,
                           p[2 * n_c:].reshape(self.n_rules, self.n_inputs + 1))

    # --- JSON ----------------------------------------------------------------------------------
    def as_dict(self) -> dict:
        return {"centers": [list(r) for r in self.centers], "sigmas": [list(r) for r in self.sigmas],
                "rules": [list(r) for r in self.rules], "consequents": [list(r) for r in self.consequents]}

    @classmethod
    def from_dict(cls, data: dict) -> "AnfisParams":
        """Inverse of :meth:`as_dict`; ValueError (one line, naming the field) on bad values."""
        try:
            fields = {k: data[k] for k in ("centers", "sigmas", "rules", "consequents")}
        except KeyError as exc:
            raise ValueError(f"anfis field {exc.args[0]} is missing") from None
        for name in ("centers", "sigmas", "consequents"):
            try:
                arr = np.asarray(fields[name], dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"anfis {name} must be a table of numbers") from None
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"anfis {name} has a value that is not finite")
        try:
            rules = np.asarray(fields["rules"])
        except (TypeError, ValueError):
            raise ValueError("anfis rules must be a table of integers") from None
        if rules.dtype.kind not in "iu":
            raise ValueError("anfis rules must be a table of integers")
        return cls(fields["centers"], fields["sigmas"], rules, fields["consequents"])


def _normalised_firing(x, c, s, rules) -> np.ndarray:
    z = np.zeros((x.shape[0], rules.shape[0]))
    for i in range(x.shape[1]):
        d = (x[:, i:i + 1] - c[i]) / s[i]
        z += (d * d)[:, rules[:, i]]
    z -= z.min(axis=1, keepdims=True)
    w = np.exp(-z)
    return w / w.sum(axis=1, keepdims=True)


def _rule_outputs(x, q) -> np.ndarray:
    """f_r for every sample, shape (N, n_rules); elementwise (no BLAS), so bit-reproducible."""
    f = np.broadcast_to(q[:, -1], (x.shape[0], q.shape[0])).copy()
    for i in range(x.shape[1]):
        f += x[:, i:i + 1] * q[:, i]
    return f


# --- initial FIS ---------------------------------------------------------------------------------

def _training_arrays(inputs, target) -> tuple:
    x = np.asarray(inputs, dtype=float)
    y = np.asarray(target, dtype=float).ravel()
    if x.ndim != 2 or x.shape[0] != y.shape[0] or x.shape[0] < 2:
        raise ValueError(f"anfis training inputs {x.shape} and target {y.shape} do not match")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("anfis training inputs and target must be finite")
    return x, y


def genfis3(inputs, target, seed: int, n_clusters: int = GENFIS3_CLUSTERS, exponent: float = FCM_EXPONENT,
            max_iterations: int = FCM_MAX_ITERATIONS, min_improvement: float = FCM_MIN_IMPROVEMENT) -> AnfisParams:
    """Initial Sugeno FIS from fuzzy c-means clustering, as MATLAB's genfis3 (module docstring).

    Parameters
    ----------
    inputs : array, shape (N, n_inputs)
    target : array, shape (N,)
    seed : int
        Seed of the initial partition matrix.
    n_clusters, exponent, max_iterations, min_improvement
        The FCM options.
    """
    from skfuzzy.cluster import cmeans

    x, y = _training_arrays(inputs, target)
    n, n_in = x.shape
    if n < n_clusters:
        raise ValueError(f"anfis needs at least {n_clusters} samples, got {n}")
    data = np.column_stack([x, y])
    rng = np.random.default_rng(seed)
    u0 = rng.random((n_clusters, n))
    u0 /= u0.sum(axis=0)
    state = np.random.get_state()
    try:
        centre, u = cmeans(data.T, n_clusters, exponent, min_improvement, max_iterations, init=u0)[:2]
    finally:
        np.random.set_state(state)
    centers = centre[:, :n_in].T                                       # (n_inputs, n_clusters)
    sigmas = np.empty_like(centers)
    for i in range(n_in):
        for j in range(n_clusters):
            m = u[j]
            keep = m < 1.0
            sigma_matlab = np.sum(np.sqrt(-(x[keep, i] - centers[i, j]) ** 2 / (2.0 * np.log(m[keep])))) / n
            sigmas[i, j] = math.sqrt(2.0) * sigma_matlab
    span = np.ptp(x, axis=0)
    floor = SIGMA_FLOOR_FRACTION * np.where(span > 0, span, 1.0)
    sigmas = np.maximum(sigmas, floor[:, None])
    plane = np.linalg.lstsq(np.column_stack([x, np.ones(n)]), y, rcond=None)[0]
    rules = np.repeat(np.arange(n_clusters)[:, None], n_in, axis=1)
    return AnfisParams(centers, sigmas, rules, np.tile(plane, (n_clusters, 1)))


def grid_fis(inputs, n_mfs: int, overlap: float = 0.5) -> AnfisParams:
    """Grid-partition initial FIS (MATLAB genfis1's layout, Gaussian): ``n_mfs`` memberships per
    input evenly spread over the data's range, every combination a rule, consequents zero.
    Neighbouring memberships cross at ``overlap``."""
    x = np.asarray(inputs, dtype=float)
    lo, hi = x.min(axis=0), x.max(axis=0)
    centers = np.array([np.linspace(a, b, n_mfs) for a, b in zip(lo, hi)])
    spacing = (hi - lo) / (n_mfs - 1)
    sigmas = np.repeat((spacing / (2.0 * math.sqrt(-math.log(overlap))))[:, None], n_mfs, axis=1)
    rules = np.array(np.meshgrid(*[np.arange(n_mfs)] * x.shape[1], indexing="ij")).reshape(x.shape[1], -1).T
    return AnfisParams(centers, sigmas, rules, np.zeros((rules.shape[0], x.shape[1] + 1)))


# --- hybrid learning -------------------------------------------------------------------------------

@dataclass(frozen=True)
class AnfisTraining:
    """The outcome of :func:`hybrid_learning`.

    Attributes
    ----------
    params : AnfisParams
        The FIS of the best epoch (lowest checking RMSE, or training RMSE without checking data).
    best_epoch : int
        Its epoch, from 0.
    train_rmse, check_rmse : tuple of float
        Per epoch (check_rmse empty without checking data).
    step_sizes : tuple of float
        Step size k used in each epoch.
    """

    params: AnfisParams
    best_epoch: int
    train_rmse: tuple
    check_rmse: tuple
    step_sizes: tuple


def least_squares_consequents(wn: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Consequents (n_rules, n_inputs + 1) minimising sum (y - sum_r wn_r f_r)^2."""
    n, n_rules = wn.shape
    xb = np.column_stack([x, np.ones(n)])
    a = (wn[:, :, None] * xb[:, None, :]).reshape(n, -1)
    theta = np.linalg.lstsq(a, y, rcond=None)[0]
    return theta.reshape(n_rules, x.shape[1] + 1)


def premise_gradient(params: AnfisParams, inputs, target) -> tuple:
    """dE/dc and dE/dsigma (each (n_inputs, n_mfs)) of E = sum (y - out)^2, consequents fixed."""
    x, y = _training_arrays(inputs, target)
    c, s, rules, q = params.arrays()
    return _premise_gradient(x, y, c, s, rules, q)


def _premise_gradient(x, y, c, s, rules, q):
    wn = _normalised_firing(x, c, s, rules)
    f = _rule_outputs(x, q)
    out = (wn * f).sum(axis=1)
    gz = 2.0 * (y - out)[:, None] * wn * (f - out[:, None])          # dE/dz_r
    gc = np.zeros_like(c)
    gs = np.zeros_like(s)
    n_mfs = c.shape[1]
    for i in range(x.shape[1]):
        m = rules[:, i]
        d = (x[:, i:i + 1] - c[i, m]) / s[i, m]                        # (N, n_rules)
        dzdc = (gz * d).sum(axis=0) * (-2.0 / s[i, m])
        dzds = (gz * d * d).sum(axis=0) * (-2.0 / s[i, m])
        gc[i] = np.bincount(m, weights=dzdc, minlength=n_mfs)
        gs[i] = np.bincount(m, weights=dzds, minlength=n_mfs)
    return gc, gs


def _rmse(x, y, c, s, rules, q) -> float:
    out = (_normalised_firing(x, c, s, rules) * _rule_outputs(x, q)).sum(axis=1)
    return float(np.sqrt(np.mean((y - out) ** 2)))


def hybrid_learning(initial: AnfisParams, inputs, target, epochs: int, check=None, step_size: float = STEP_SIZE,
                    step_decrease: float = STEP_DECREASE, step_increase: float = STEP_INCREASE,
                    progress=None) -> AnfisTraining:
    """Jang's hybrid learning (module docstring).

    Parameters
    ----------
    initial : AnfisParams
    inputs : array, shape (N, n_inputs)
    target : array, shape (N,)
    epochs : int
    check : (inputs, target), optional
        Checking data; the FIS with the lowest checking RMSE is returned.
    step_size, step_decrease, step_increase : float
        Jang's k and its rates.
    progress : callable, optional
        ``progress(epoch, train_rmse)`` after each epoch.
    """
    if int(epochs) != epochs or epochs < 1:
        raise ValueError(f"anfis epochs = {epochs} must be a positive integer")
    x, y = _training_arrays(inputs, target)
    if x.shape[1] != initial.n_inputs:
        raise ValueError(f"anfis inputs have {x.shape[1]} columns, the FIS {initial.n_inputs}")
    if check is not None:
        xc, yc = _training_arrays(*check)
    c, s, rules, _ = initial.arrays()
    span = np.ptp(x, axis=0)
    floor = (SIGMA_FLOOR_FRACTION * np.where(span > 0, span, 1.0))[:, None]
    k = float(step_size)
    train, checking, steps = [], [], []
    best = (math.inf, -1, None)
    for epoch in range(int(epochs)):
        wn = _normalised_firing(x, c, s, rules)
        q = least_squares_consequents(wn, x, y)
        out = (wn * _rule_outputs(x, q)).sum(axis=1)
        err = float(np.sqrt(np.mean((y - out) ** 2)))
        train.append(err)
        steps.append(k)
        score = err
        if check is not None:
            score = _rmse(xc, yc, c, s, rules, q)
            checking.append(score)
        if score < best[0] or best[2] is None:
            best = (score, epoch, (c.copy(), s.copy(), q))
        if progress is not None:
            progress(epoch, err)
        if epoch == epochs - 1:
            break
        gc, gs = _premise_gradient(x, y, c, s, rules, q)
        norm = math.sqrt(float(np.sum(gc * gc) + np.sum(gs * gs)))
        if norm > 0.0:
            c = c - (k / norm) * gc
            s = s - (k / norm) * gs
            s = np.where(np.abs(s) < floor, np.where(s < 0, -floor, floor), s)
        if len(train) >= 5:
            d = np.sign(np.diff(train[-5:]))
            if np.all(d < 0):
                k *= step_increase
            elif tuple(d) == (1.0, -1.0, 1.0, -1.0):
                k *= step_decrease
    _, best_epoch, (bc, bs, bq) = best
    return AnfisTraining(AnfisParams(bc, bs, rules, bq), best_epoch, tuple(train), tuple(checking), tuple(steps))


def train_anfis(inputs, target, seed: int, epochs: int = 100, check=None, n_clusters: int = GENFIS3_CLUSTERS,
                **learning) -> AnfisParams:
    """genfis3 initial FIS, then hybrid learning; the best FIS (see :func:`hybrid_learning`)."""
    initial = genfis3(inputs, target, seed, n_clusters)
    return hybrid_learning(initial, inputs, target, epochs, check=check, **learning).params


def split_training_data(inputs, target, seed: int, train_fraction: float = 0.9) -> tuple:
    """Shuffle and split, as the thesis's anfis12_5 (90 % training, 10 % checking).

    Returns (train_inputs, train_target, check_inputs, check_target).
    """
    x, y = _training_arrays(inputs, target)
    a, b = split_indices(x.shape[0], seed, train_fraction)
    return x[a], y[a], x[b], y[b]


def split_indices(n: int, seed: int, train_fraction: float = 0.9) -> tuple:
    """The shuffled training and checking indices of ``n`` samples (:func:`split_training_data`'s)."""
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"train_fraction = {train_fraction} must be in (0, 1)")
    order = np.random.default_rng(seed).permutation(n)
    n_train = int(round(train_fraction * n))
    return order[:n_train], order[n_train:]


# --- controller signals from a log ------------------------------------------------------------------

def anfis_features(error_v, output_v, dt: float, mode: str, base: PIDGains) -> np.ndarray:
    """The two ANFIS inputs, shape (N, 2), made from a logged flight of any controller.

    ``error_v`` and ``output_v`` are the error and the controller output at each controller
    update (V), ``dt`` the update interval (s). The signals follow the same recurrences as
    :class:`AnfisController` (``base`` gives the derivative filter and the output limit); the
    integral skips the updates where the logged output sat at the limit with the error pushing
    further, as the teacher's own anti-windup (and the ANFIS's) does. Row k is what the
    controller saw when it produced ``output_v[k]``.
    """
    if mode not in INPUT_MODES:
        raise ValueError(f"anfis inputs {mode!r}: allowed {', '.join(INPUT_MODES)}")
    e = [float(v) for v in np.asarray(error_v, dtype=float).ravel()]
    u = [float(v) for v in np.asarray(output_v, dtype=float).ravel()]
    if len(e) != len(u):
        raise ValueError("error_v and output_v must have the same length")
    limit = base.output_limit_v
    tf = base.derivative_filter_s
    second = []
    integral = 0.0
    rate = 0.0
    prev = None
    for ek, uk in zip(e, u):
        if mode == "e_ie":
            candidate = integral + ek * dt
            second.append(candidate)
            if not ((uk >= limit and ek > 0.0) or (uk <= -limit and ek < 0.0)):
                integral = candidate
        else:
            if prev is None:
                prev = ek
            rate = (tf * rate + (ek - prev)) / (tf + dt)
            prev = ek
            second.append(rate)
    return np.column_stack([np.array(e), np.array(second)]) if e else np.zeros((0, 2))


# --- the controller ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class AnfisControllerParams:
    """An ANFIS pitch controller.

    Attributes
    ----------
    fis : AnfisParams
        Two inputs (see ``inputs``), output U in V.
    base : PIDGains
        ``output_limit_v`` (V) and ``derivative_filter_s`` (s, for ``e_de`` and ``e_de_i``)
        act, and for ``e_de_i`` ``ki`` (1/s), the integral path's gain; otherwise kp, ki, kd
        record the gains of the teacher the FIS was trained on.
    inputs : {"e_ie", "e_de", "e_de_i"}
        The input signals (module docstring).
    """

    fis: AnfisParams
    base: PIDGains
    inputs: str = "e_ie"

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        if self.inputs not in INPUT_MODES:
            raise ValueError(f"anfis inputs {self.inputs!r}: allowed {', '.join(INPUT_MODES)}")
        if not isinstance(self.fis, AnfisParams) or self.fis.n_inputs != 2:
            raise ValueError("anfis fis must be an AnfisParams with two inputs")
        if not isinstance(self.base, PIDGains):
            raise ValueError("anfis base must be a PIDGains")
        self.base.validate()

    def to_vector(self) -> np.ndarray:
        """The FIS's parameters (:meth:`AnfisParams.to_vector`)."""
        return self.fis.to_vector()

    def from_vector(self, x) -> "AnfisControllerParams":
        return replace(self, fis=self.fis.from_vector(x))

    def build(self) -> "AnfisController":
        """A fresh controller."""
        return AnfisController(self)

    def small_signal(self, output_v: float = 0.0):
        """The local description of the FIS at the steady point that holds ``output_v`` (V;
        0 holds the trim): a :class:`.small_signal.SmallSignal` from the FIS's partial
        derivatives there (central differences, half-width 1e-6 V or V s or V/s).

        - ``e_ie``: U = F(e, ie), ie the integral of e. Steady means e = 0 and ie = ie0 with
          F(0, ie0) = output_v: kp = dF/de, ki = dF/d(ie).
        - ``e_de``: U = F(e, de). Steady means de = 0 and e = e0 with F(e0, 0) = output_v (a
          steady error, the law has no integral): kp = dF/de, kd = dF/d(de).
        - ``e_de_i``: U = F(e, de) - F(0, 0) + ki integral(e): e = de = 0, kp = dF/de,
          kd = dF/d(de), ki the base's.

        PitchlabError when no such steady point is found (the FIS cannot hold that output).
        """
        ctl = AnfisController(self)
        f = ctl.fis_output
        h = 1e-6
        if self.inputs == "e_ie":
            span = max(abs(c) for c in self.fis.centers[1]) or 1.0
            ie0 = solve_root(lambda x: f(0.0, x) - output_v, -span, span)
            if ie0 is None:
                raise PitchlabError(f"anfis: the FIS never gives {output_v:g} V at zero error; it has no steady point")
            point = (0.0, ie0)
            return SmallSignal(kp=partial(f, point, 0, h), ki=partial(f, point, 1, h), kd=0.0,
                               derivative_filter_s=self.base.derivative_filter_s, exact=False,
                               operating_point={"error_v": 0.0, "error_integral_v_s": ie0, "output_v": output_v},
                               note="anfis (e_ie): partial derivatives of the FIS at its steady point (a local description)")
        if self.inputs == "e_de":
            span = max(abs(c) for c in self.fis.centers[0]) or 1.0
            e0 = solve_root(lambda x: f(x, 0.0) - output_v, -span, span)
            if e0 is None:
                raise PitchlabError(f"anfis: the FIS never gives {output_v:g} V at zero error rate; it has no steady point")
            point = (e0, 0.0)
            ki = 0.0
        else:
            point = (0.0, 0.0)
            ki = self.base.ki
        return SmallSignal(kp=partial(f, point, 0, h), ki=ki, kd=partial(f, point, 1, h),
                           derivative_filter_s=self.base.derivative_filter_s, exact=False,
                           operating_point={"error_v": point[0], "error_rate_v_per_s": 0.0, "output_v": output_v},
                           note=f"anfis ({self.inputs}): partial derivatives of the FIS at its steady point "
                                "(a local description)")

    def as_dict(self) -> dict:
        """JSON-ready; ``type`` is ``anfis``."""
        return {"type": "anfis", "inputs": self.inputs, "base": self.base.as_dict(), "fis": self.fis.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> "AnfisControllerParams":
        """Inverse of :meth:`as_dict`; ValueError (one line, naming the field) on bad values."""
        try:
            base = {}
            for key, value in data["base"].items():
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"anfis base.{key} = {value!r} is not a number")
                if not math.isfinite(value):
                    raise ValueError(f"anfis base.{key} = {value} is not finite")
                base[key] = float(value)
            return cls(AnfisParams.from_dict(data["fis"]), PIDGains(**base), str(data.get("inputs", "e_ie")))
        except KeyError as exc:
            raise ValueError(f"anfis controller field {exc.args[0]} is missing") from None
        except TypeError as exc:
            raise ValueError(f"anfis controller: {exc}") from None


class AnfisController:
    """ANFIS: error voltage (V) in, controller output (V) out, pure-Python scalars.

    Attributes
    ----------
    output : float
        Latest output, V.
    integral : float
        Integral of the error, V s (``e_ie``); the integral path's output ki integral(e), V
        (``e_de_i``).
    error_rate : float
        Filtered de/dt, V/s (``e_de``, ``e_de_i``).
    x2 : float
        The FIS's second input at the latest step.
    """

    def __init__(self, params: AnfisControllerParams):
        params.validate()
        self.params = params
        fis = params.fis
        self._rules = tuple(
            (fis.centers[0][m1], 1.0 / fis.sigmas[0][m1], fis.centers[1][m2], 1.0 / fis.sigmas[1][m2], p, q, r)
            for (m1, m2), (p, q, r) in zip(fis.rules, fis.consequents))
        self._integral_mode = params.inputs == "e_ie"
        self._integral_path = params.inputs == "e_de_i"
        self._tf = params.base.derivative_filter_s
        self._ki = params.base.ki
        self._limit = params.base.output_limit_v
        self._rest = self.fis_output(0.0, 0.0) if self._integral_path else 0.0
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.error_rate = 0.0
        self._previous_error = None
        self.x2 = 0.0
        self.output = 0.0

    def fis_output(self, x: float, y: float) -> float:
        """The FIS at one point."""
        num = 0.0
        den = 0.0
        exp = math.exp
        for c1, k1, c2, k2, p, q, r in self._rules:
            a = (x - c1) * k1
            b = (y - c2) * k2
            w = exp(-(a * a + b * b))
            num += w * (p * x + q * y + r)
            den += w
        if den > 1e-200:
            return num / den
        z = [((x - c1) * k1) ** 2 + ((y - c2) * k2) ** 2 for c1, k1, c2, k2, _, _, _ in self._rules]
        zmin = min(z)
        num = den = 0.0
        for zr, (_, _, _, _, p, q, r) in zip(z, self._rules):
            w = exp(zmin - zr)
            num += w * (p * x + q * y + r)
            den += w
        return num / den

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` s with error ``u`` (V); return the output (V)."""
        e = u
        limit = self._limit
        if self._integral_mode:
            candidate = self.integral + e * dt
            self.x2 = candidate
            out, self.integral = limit_with_conditional_integration(
                self.fis_output(e, candidate), candidate, self.integral, e, limit)
        else:
            prev = self._previous_error
            if prev is None:
                prev = e
            tf = self._tf
            rate = (tf * self.error_rate + (e - prev)) / (tf + dt)
            self.error_rate = rate
            self._previous_error = e
            self.x2 = rate
            out = self.fis_output(e, rate)
            if self._integral_path:
                candidate = self.integral + self._ki * e * dt
                out, self.integral = limit_with_conditional_integration(
                    out - self._rest + candidate, candidate, self.integral, e, limit)
            elif out > limit:
                out = limit
            elif out < -limit:
                out = -limit
        self.output = out
        return out


class AnfisKind(ControllerKind):
    """The thesis's ANFIS: trained on a fuzzy-PID teacher's flight (``pitchlab train-anfis``),
    so flown from its artefact; tuned by factors on its FIS parameters in the appendix's
    [-40, 40]."""

    name = "anfis"
    params_type = AnfisControllerParams
    group = GROUP_BASE
    needs_artefact = True
    bounds = (-40.0, 40.0)
    rank = 5
    fits_training_data = True
    fit_form = "fis"
    family = "anfis"

    def reads_dict(self, data: dict) -> bool:
        return data.get("type") == "anfis"

    def describe(self, spec) -> str:
        return f"anfis ({spec.inputs}, {spec.fis.n_rules} rules) on base gains {_pid_text(spec.base)}"


KINDS = (AnfisKind(),)
