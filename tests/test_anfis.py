"""ANFIS against Jang's sinc benchmark and anfis-toolbox, genfis3's formulas, the PI/PD
special cases of the in-loop controller, and the teacher-data signals."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from pitchlab.controllers.anfis import (AnfisController, AnfisControllerParams, AnfisParams, anfis_features,
                                        genfis3, grid_fis, hybrid_learning, premise_gradient,
                                        split_training_data, train_anfis)
from pitchlab.controllers.pid import PIDController, PIDGains

toolbox = pytest.importorskip("anfis_toolbox")
from anfis_toolbox.losses import MSELoss  # noqa: E402
from anfis_toolbox.membership import GaussianMF  # noqa: E402
from anfis_toolbox.model import TSKANFIS  # noqa: E402
from anfis_toolbox.optim.hybrid import HybridTrainer  # noqa: E402

EPOCHS = 100
TOOLBOX_RATES = (0.01, 0.1, 1.0)
"""anfis-toolbox's default learning rate and two larger ones (its hybrid step is a plain
gradient step; ours is Jang's normalised, adaptive one)."""


def sinc_data():
    """Jang (1993), example 1: z = sinc(x) sinc(y) on the 11 x 11 grid of [-10, 10]^2."""
    g = np.linspace(-10.0, 10.0, 11)
    x = np.array([(a, b) for a in g for b in g])
    s = np.where(x == 0.0, 1.0, np.sin(x) / np.where(x == 0.0, 1.0, x))
    return x, s[:, 0] * s[:, 1]


class CorrectedGaussianMF(GaussianMF):
    """anfis-toolbox 0.2.2's GaussianMF with dy/dmean = +y z / sigma: its own has the sign
    reversed (it disagrees with its own finite differences, test below), so its premise
    learning moves the centres the wrong way."""

    def backward(self, dL_dy):
        z = (self.last_input - self.parameters["mean"]) / self.parameters["sigma"]
        y = self.last_output
        self.gradients["mean"] += float(np.sum(dL_dy * y * z / self.parameters["sigma"]))
        self.gradients["sigma"] += float(np.sum(dL_dy * y * z * z / self.parameters["sigma"]))


def toolbox_model(p: AnfisParams, mf=GaussianMF) -> TSKANFIS:
    """The same FIS in anfis-toolbox (its Gaussian is exp(-(x-c)^2 / (2 s^2)): s = sigma / sqrt 2)."""
    c, s, rules, q = p.arrays()
    mfs = {f"x{i}": [mf(float(c[i, m]), float(abs(s[i, m]) / math.sqrt(2.0))) for m in range(p.n_mfs)]
           for i in range(p.n_inputs)}
    model = TSKANFIS(mfs, rules=[tuple(r) for r in rules])
    model.consequent_layer.parameters = q.copy()
    return model


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a).ravel() - np.asarray(b).ravel()) ** 2)))


STRUCTURES = {"grid 4x4 (Jang)": lambda x, y: grid_fis(x, 4), "genfis3 5 clusters": lambda x, y: genfis3(x, y, seed=0)}


@pytest.mark.parametrize("name", sorted(STRUCTURES))
def test_sinc_against_anfis_toolbox(name):
    x, y = sinc_data()
    initial = STRUCTURES[name](x, y)
    # the first epoch is least squares alone: both give the same consequents
    ours_first = hybrid_learning(initial, x, y, 1)
    model = toolbox_model(initial)
    first = HybridTrainer(learning_rate=0.01, epochs=1).fit(model, x, y)["train"][0]
    assert ours_first.train_rmse[0] == pytest.approx(math.sqrt(first), rel=1e-6)
    # training: our best epoch is no worse than anfis-toolbox's best at any of its rates, with
    # its Gaussian as shipped or with the sign of its centre gradient corrected
    ours = hybrid_learning(initial, x, y, EPOCHS)
    assert rmse(ours.params.evaluate(x), y) == pytest.approx(min(ours.train_rmse), rel=1e-9)
    theirs = min(math.sqrt(min(HybridTrainer(learning_rate=lr, epochs=EPOCHS).fit(toolbox_model(initial, mf), x, y)
                                ["train"])) for lr in TOOLBOX_RATES for mf in (GaussianMF, CorrectedGaussianMF))
    assert min(ours.train_rmse) <= theirs, f"{name}: ours {min(ours.train_rmse):.4g}, toolbox {theirs:.4g}"
    assert min(ours.train_rmse) < 0.75 * ours.train_rmse[0]          # the premise learning does work


def test_premise_gradient_against_finite_differences_and_toolbox():
    x, y = sinc_data()
    p = hybrid_learning(genfis3(x, y, seed=1), x, y, 3).params
    gc, gs = premise_gradient(p, x, y)
    ours = np.concatenate([gc.ravel(), gs.ravel()])
    v = p.to_vector()
    n = 2 * p.n_inputs * p.n_mfs

    def energy(vec):
        return float(np.sum((p.from_vector(vec).evaluate(x) - y) ** 2))

    numeric = []
    for k in range(n):
        h = 1e-6 * max(1.0, abs(v[k]))
        a, b = v.copy(), v.copy()
        a[k] += h
        b[k] -= h
        numeric.append((energy(a) - energy(b)) / (2 * h))
    assert ours == pytest.approx(np.array(numeric), rel=1e-5, abs=1e-8 * np.abs(numeric).max())
    # anfis-toolbox's backward pass of its MSE (= E / N), with its sigma = ours / sqrt 2
    model = toolbox_model(p)
    model.reset_gradients()
    pred = model.forward(x)
    model.backward(MSELoss().gradient(y.reshape(-1, 1), pred))
    grads = model.get_gradients()["membership"]
    tc = np.array([[g["mean"] for g in grads[f"x{i}"]] for i in range(2)])
    ts = np.array([[g["sigma"] for g in grads[f"x{i}"]] for i in range(2)])
    assert gs * math.sqrt(2.0) / len(y) == pytest.approx(ts, rel=1e-6, abs=1e-12)
    # its centre gradient has the right size; its sign is reversed in 0.2.2 (CorrectedGaussianMF)
    assert np.abs(gc) / len(y) == pytest.approx(np.abs(tc), rel=1e-6, abs=1e-12)


def test_genfis3_formulas_and_global_rng():
    from skfuzzy.cluster import cmeans

    rng = np.random.default_rng(9)
    x = rng.normal(size=(400, 2)) * [1.0, 0.2]
    y = np.sin(x[:, 0]) + x[:, 1]
    np.random.seed(1234)
    expected_next = np.random.random()
    np.random.seed(1234)
    fis = genfis3(x, y, seed=42)
    assert np.random.random() == expected_next                         # the global generator untouched
    assert genfis3(x, y, seed=42) == fis and genfis3(x, y, seed=43) != fis
    # MATLAB genfis3: FCM on [X Y]; centre = cluster centre; sigma = mean_k sqrt(-(x-c)^2 / (2 ln u)),
    # in MATLAB's exp(-(x-c)^2/(2 s^2)); ours is exp(-((x-c)/sigma)^2): sigma = sqrt(2) s
    u0 = np.random.default_rng(42).random((5, 400))
    u0 /= u0.sum(axis=0)
    centre, u = cmeans(np.column_stack([x, y]).T, 5, 2.0, 1e-5, 100, init=u0)[:2]
    c, s, rules, q = fis.arrays()
    assert c == pytest.approx(centre[:, :2].T, rel=1e-12)
    for i in range(2):
        for j in range(5):
            s_matlab = np.mean(np.sqrt(-(x[:, i] - centre[j, i]) ** 2 / (2 * np.log(u[j]))))
            assert s[i, j] == pytest.approx(math.sqrt(2) * s_matlab, rel=1e-12)
    assert rules.tolist() == [[j, j] for j in range(5)]
    plane = np.linalg.lstsq(np.column_stack([x, np.ones(400)]), y, rcond=None)[0]
    assert q == pytest.approx(np.tile(plane, (5, 1)), rel=1e-10)


def test_hybrid_learning_bookkeeping():
    x, y = sinc_data()
    xt, yt, xc, yc = split_training_data(x, y, seed=0)
    assert len(yt) == 109 and len(yc) == 12 and sorted(np.concatenate([yt, yc])) == sorted(y)
    tr = hybrid_learning(genfis3(xt, yt, seed=0), xt, yt, 40, check=(xc, yc))
    assert tr.best_epoch == int(np.argmin(tr.check_rmse))
    assert rmse(tr.params.evaluate(xc), yc) == pytest.approx(min(tr.check_rmse), rel=1e-9)
    # Jang's step-size rules: +10 % after four reductions in a row, -10 % after two up-down swings
    k = tr.step_sizes[0]
    for t in range(1, len(tr.train_rmse)):
        if t >= 5:
            d = np.sign(np.diff(tr.train_rmse[t - 5:t]))
            if np.all(d < 0):
                k *= 1.1
            elif tuple(d) == (1, -1, 1, -1):
                k *= 0.9
        assert tr.step_sizes[t] == pytest.approx(k, rel=1e-12)
    assert max(tr.step_sizes) > tr.step_sizes[0]


def random_fis(seed: int, consequents=None) -> AnfisParams:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(5, 3)) if consequents is None else np.tile(consequents, (5, 1))
    return AnfisParams(rng.normal(size=(2, 5)), rng.uniform(0.3, 2.0, (2, 5)), [[j, j] for j in range(5)], q)


def test_scalar_forward_pass_matches_numpy():
    fis = random_fis(0)
    c = AnfisController(AnfisControllerParams(fis, PIDGains(kp=1.0, ki=1.0)))
    rng = np.random.default_rng(1)
    pts = np.vstack([rng.normal(size=(500, 2)) * 3, [[1e3, -1e3], [40.0, 40.0]]])   # and far away: no 0/0
    scalar = np.array([c.fis_output(a, b) for a, b in pts])
    assert np.all(np.isfinite(scalar))
    assert scalar == pytest.approx(fis.evaluate(pts), rel=1e-12, abs=1e-12)


def error_sequence(n=1500, dt=1 / 120):
    t = np.arange(n) * dt
    return (1.25 * np.exp(-t / 2.0) * np.cos(3 * t) + 0.4 * np.sin(11 * t) + 0.3).tolist()


def test_exact_pi_and_pd_fis_fly_as_pid():
    """Equal consequents make the FIS that linear map: (kp, ki, 0) on (e, integral e) is a PI,
    (kp, kd, 0) on (e, de) a filtered PD, saturation and anti-windup included."""
    dt = 1 / 120
    errors = error_sequence()
    pi = PIDGains(kp=0.9, ki=2.5, output_limit_v=0.55)
    anfis = AnfisController(AnfisControllerParams(random_fis(2, (0.9, 2.5, 0.0)), pi, "e_ie"))
    pid = PIDController(pi)
    a = [anfis.step(dt, e) for e in errors]
    b = [pid.step(dt, e) for e in errors]
    assert max(b) == pytest.approx(0.55) and a == pytest.approx(b, rel=1e-10, abs=1e-12)
    pd = PIDGains(kp=0.9, ki=0.0, kd=0.05, output_limit_v=0.55)
    anfis = AnfisController(AnfisControllerParams(random_fis(3, (0.9, 0.05, 0.0)), pd, "e_de"))
    pid = PIDController(pd)
    assert [anfis.step(dt, e) for e in errors] == pytest.approx([pid.step(dt, e) for e in errors],
                                                                rel=1e-10, abs=1e-12)


def test_exact_pd_fis_with_the_integral_path_flies_as_pid():
    """``e_de_i``: a plane (kp, kd, r) on (e, de) plus ki integral(e) is a PID; the FIS's value at
    rest (r) is taken off, saturation and anti-windup included."""
    dt = 1 / 120
    errors = error_sequence()
    gains = PIDGains(kp=0.9, ki=2.5, kd=0.05, output_limit_v=0.55)
    anfis = AnfisController(AnfisControllerParams(random_fis(3, (0.9, 0.05, 0.3)), gains, "e_de_i"))
    pid = PIDController(gains)
    a = [anfis.step(dt, e) for e in errors]
    b = [pid.step(dt, e) for e in errors]
    assert max(b) == pytest.approx(0.55) and a == pytest.approx(b, rel=1e-9, abs=1e-12)


def test_training_target_without_the_teachers_integral():
    """Replaying a PID teacher on its errors and taking off its integral leaves kp e + kd de,
    a function of the ``e_de_i`` inputs (the unsaturated samples only)."""
    from pitchlab.tuning.training import without_integral

    dt = 1 / 120
    gains = PIDGains(kp=0.9, ki=2.5, kd=0.05, output_limit_v=0.55)
    e, u = teacher_log(gains)
    feats = anfis_features(e, u, dt, "e_de_i", gains)
    x, y = without_integral(gains, e, u, dt, feats)
    assert 0.2 < len(y) / len(u) < 1.0
    assert y == pytest.approx(gains.kp * x[:, 0] + gains.kd * x[:, 1], rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="replaying"):
        without_integral(gains, e, u + 0.01, dt, feats)


def teacher_log(gains: PIDGains, dt=1 / 120):
    teacher = PIDController(gains)
    errors = error_sequence()
    return np.array(errors), np.array([teacher.step(dt, e) for e in errors])


def test_features_are_what_the_teacher_saw():
    dt = 1 / 120
    gains = PIDGains(kp=0.9, ki=2.5, output_limit_v=0.55)
    e, u = teacher_log(gains)
    feats = anfis_features(e, u, dt, "e_ie", gains)
    free = np.abs(u) < gains.output_limit_v
    assert 0.2 < free.mean() < 1.0                                   # both regimes in the log
    assert gains.kp * feats[free, 0] + gains.ki * feats[free, 1] == pytest.approx(u[free], rel=1e-10)
    exact = AnfisController(AnfisControllerParams(random_fis(4, (0.9, 2.5, 0.0)), gains, "e_ie"))
    seen = []
    for ek in e:
        exact.step(dt, ek)
        seen.append(exact.x2)
    assert feats[:, 1] == pytest.approx(seen, rel=1e-12, abs=1e-15)
    rate = anfis_features(e, u, dt, "e_de", gains)[:, 1]
    pd = PIDController(PIDGains(kp=0.0, ki=0.0, kd=1.0, output_limit_v=1e9))
    assert rate == pytest.approx([pd.step(dt, ek) for ek in e], rel=1e-10, abs=1e-12)


def test_anfis_learns_a_pi_teacher():
    dt = 1 / 120
    gains = PIDGains(kp=0.9, ki=2.5, output_limit_v=0.55)
    e, u = teacher_log(gains)
    xt, yt, xc, yc = split_training_data(anfis_features(e, u, dt, "e_ie", gains), u, seed=0)
    fis = train_anfis(xt, yt, seed=0, epochs=60, check=(xc, yc))
    assert rmse(fis.evaluate(xc), yc) < 0.03 * np.ptp(u)
    params = AnfisControllerParams(fis, gains, "e_ie")
    again = AnfisControllerParams.from_dict(json.loads(json.dumps(params.as_dict())))
    assert again == params
    assert params.from_vector(params.to_vector()) == params
    built = params.build()
    assert isinstance(built, AnfisController) and built.params is params


def test_params_validation():
    fis = random_fis(5)
    d = AnfisControllerParams(fis, PIDGains(kp=1.0, ki=1.0)).as_dict()
    bad = json.loads(json.dumps(d))
    bad["fis"]["sigmas"][1][2] = float("nan")
    with pytest.raises(ValueError, match="sigmas"):
        AnfisControllerParams.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["base"]["output_limit_v"] = float("inf")
    with pytest.raises(ValueError, match="output_limit_v"):
        AnfisControllerParams.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["inputs"] = "e_dde"
    with pytest.raises(ValueError, match="inputs"):
        AnfisControllerParams.from_dict(bad)
    with pytest.raises(ValueError, match="non-zero"):
        fis.from_vector(np.concatenate([fis.to_vector()[:10], np.zeros(10), fis.to_vector()[20:]]))
    with pytest.raises(ValueError, match="expected"):
        fis.from_vector(np.ones(3))
    flipped = fis.from_vector(fis.to_vector() * np.r_[np.ones(10), -np.ones(10), np.ones(15)])
    pts = np.random.default_rng(0).normal(size=(50, 2))
    assert flipped.evaluate(pts) == pytest.approx(fis.evaluate(pts), rel=1e-12)   # sigma's sign is moot
    three_inputs = grid_fis(np.arange(12.0).reshape(4, 3), 2)
    with pytest.raises(ValueError, match="two inputs"):
        replace(AnfisControllerParams(fis, PIDGains(kp=1.0, ki=1.0)), fis=three_inputs)
