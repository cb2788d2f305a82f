"""PSO, FPA and GA against niapy, their appendix mechanics, executors and the fit objective."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from pitchlab.controllers.anfis import genfis3
from pitchlab.optimisers import (FitObjective, ProcessExecutor, SerialExecutor, apply_factors, fpa, ga, pso,
                                 worker_context)
from pitchlab.optimisers.fpa import levy_steps

niapy = pytest.importorskip("niapy")
from niapy.algorithms.basic import (FlowerPollinationAlgorithm, GeneticAlgorithm,  # noqa: E402
                                    ParticleSwarmAlgorithm)
from niapy.problems import Rastrigin, Sphere  # noqa: E402
from niapy.task import Task  # noqa: E402

DIM = 10
BUDGET = 1500
SEEDS = range(5)
BOUNDS = (-5.12, 5.12)


def sphere(x):
    return float(np.sum(x * x))


def rastrigin(x):
    return float(10.0 * x.size + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x)))


PROBLEMS = {"sphere": (sphere, Sphere), "rastrigin": (rastrigin, Rastrigin)}

# Iterations that spend the budget: PSO 30 (1 + 49), FPA 20 (1 + 74), GA 30 + 44 x 33 = 1482.
OURS = {
    "pso": lambda f, seed: pso(f, DIM, BOUNDS, seed, iterations=49),
    "fpa": lambda f, seed: fpa(f, DIM, BOUNDS, seed, iterations=74),
    "ga": lambda f, seed: ga(f, DIM, BOUNDS, seed, iterations=44),
}
SPAN = BOUNDS[1] - BOUNDS[0]
# niapy with the thesis's settings where it has the knob (it has no inertia damping: w its 0.7)
NIAPY = {
    "pso": (ParticleSwarmAlgorithm, dict(population_size=30, c1=1.0, c2=2.0, min_velocity=-0.1 * SPAN,
                                         max_velocity=0.1 * SPAN)),
    "fpa": (FlowerPollinationAlgorithm, dict(population_size=20, p=0.8)),
    "ga": (GeneticAlgorithm, dict(population_size=30)),
}
FPA_SEEDS = range(30)
FPA_MEDIAN_MARGIN = 1.05
"""Our FPA is niapy's (both follow Yang's code: global when rand > p, local steps added to the
previous trial), except that ours is synchronous: a generation is evaluated as one batch, as
the executor needs, so every flower sees the best as it was at the generation's start, where
niapy's sees it updated after each flower. The two are then different sample paths of one
algorithm. The ratio of two 5-seed medians scatters by about +-25 % (5 seeds gave sphere 8.6
against 6.8), so "no worse" is judged over 30 seeds: ours must not be significantly worse
(one-sided Mann-Whitney U, 5 %), and its median must be within 5 % of niapy's. Measured:
sphere 7.35 against 7.56, Rastrigin 75.2 against 74.7. On the sphere, random search (median
19.6) and an FPA that never accepts a trial (18.3) fail both."""


def niapy_best(alg: str, problem: str, seed: int) -> float:
    cls, kwargs = NIAPY[alg]
    task = Task(problem=PROBLEMS[problem][1](dimension=DIM, lower=BOUNDS[0], upper=BOUNDS[1]), max_evals=BUDGET)
    return float(cls(seed=seed, **kwargs).run(task)[1])


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
@pytest.mark.parametrize("alg", ["pso", "ga"])
def test_median_no_worse_than_niapy(alg, problem):
    f = PROBLEMS[problem][0]
    results = [OURS[alg](f, s) for s in SEEDS]
    assert all(r.n_evaluations <= BUDGET for r in results)
    assert all(r.best_cost == pytest.approx(f(r.best_x), rel=1e-12, abs=1e-300) for r in results)
    ours = np.median([r.best_cost for r in results])
    theirs = np.median([niapy_best(alg, problem, s) for s in SEEDS])
    assert ours <= theirs, f"{alg} {problem}: our median {ours:.4g}, niapy's {theirs:.4g}"


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
def test_fpa_no_worse_than_niapy(problem):
    """FPA over 30 seeds (FPA_SEEDS' docstring says why)."""
    from scipy import stats

    f = PROBLEMS[problem][0]
    results = [OURS["fpa"](f, s) for s in FPA_SEEDS]
    assert all(r.n_evaluations <= BUDGET for r in results)
    ours = [r.best_cost for r in results]
    theirs = [niapy_best("fpa", problem, s) for s in FPA_SEEDS]
    worse = stats.mannwhitneyu(ours, theirs, alternative="greater").pvalue
    assert worse >= 0.05, f"FPA {problem}: ours significantly worse (p {worse:.3g})"
    assert np.median(ours) <= FPA_MEDIAN_MARGIN * np.median(theirs), \
        f"FPA {problem}: our median {np.median(ours):.4g}, niapy's {np.median(theirs):.4g}"


class Recorder:
    """An objective that keeps every position it is asked about."""

    def __init__(self, f):
        self.f = f
        self.seen = []

    def __call__(self, x):
        self.seen.append(np.array(x))
        return self.f(x)


def test_pso_appendix_mechanics():
    rec = Recorder(sphere)
    x0 = np.full(DIM, 0.25)
    n, iters = 30, 12
    res = pso(rec, DIM, (-40.0, 40.0), seed=3, n_particles=n, iterations=iters, x0=x0)
    pos = np.array(rec.seen).reshape(iters + 1, n, DIM)
    assert res.n_evaluations == len(rec.seen) == n * (iters + 1)
    assert np.array_equal(pos[0, 0], x0)                                   # the first particle starts at x0
    assert np.all(pos >= -40.0) and np.all(pos <= 40.0)
    assert np.all(np.abs(np.diff(pos, axis=0)) <= 0.1 * 80.0 + 1e-12)     # velocity limit
    assert np.all(np.diff(res.best_costs) <= 0.0)
    assert res.best_cost <= sphere(x0)
    assert [h[1] for h in res.history] == [n * (k + 1) for k in range(iters + 1)]


def test_fpa_and_ga_budgets_and_bounds():
    rec = Recorder(rastrigin)
    res = fpa(rec, DIM, BOUNDS, seed=1, iterations=10)
    assert res.n_evaluations == len(rec.seen) == 20 * 11
    assert np.all(np.abs(np.array(rec.seen)) <= 5.12)
    assert np.all(np.diff(res.best_costs) <= 0.0)
    rec = Recorder(rastrigin)
    res = ga(rec, DIM, BOUNDS, seed=1, iterations=10)
    # 30 individuals; each iteration 2 round(0.4 x 30 / 2) = 12 children and round(0.7 x 30) = 21 mutants
    assert res.n_evaluations == len(rec.seen) == 30 + 10 * 33
    assert np.all(np.abs(np.array(rec.seen)) <= 5.12)
    assert np.all(np.diff(res.best_costs) <= 0.0)


def test_fpa_switch_direction():
    """p = 1: with the appendix's switch (global when r > p) every move is local,
    eps (Sol_j - Sol_k); with the text's (global when r < p) every move is global,
    L (Sol - best), so the best flower stays where it is."""
    def moves(switch):
        rec = Recorder(sphere)
        fpa(rec, 2, (-10.0, 10.0), seed=0, n_flowers=6, iterations=1, p=1.0, switch=switch)
        return np.array(rec.seen[:6]), np.array(rec.seen[6:])

    first, second = moves("code")
    inside = np.all(np.abs(second) < 10.0, axis=1)             # not clamped to the bounds
    assert inside.sum() >= 2
    for move in (second - first)[inside]:
        pairs = [(j, k) for j in range(6) for k in range(6) if j != k]
        eps = [move[0] / (first[j, 0] - first[k, 0]) for j, k in pairs]
        assert any(0.0 <= e <= 1.0 and np.allclose(move, e * (first[j] - first[k]), rtol=1e-9, atol=1e-12)
                   for e, (j, k) in zip(eps, pairs))
    first, second = moves("text")
    b = int(np.argmin([sphere(x) for x in first]))
    assert np.array_equal(second[b], first[b])
    assert all(not np.array_equal(second[i], first[i]) for i in range(6) if i != b)


def test_levy_steps_match_mantegna():
    """Mantegna's u / |v|^(1/beta) is symmetric and heavy-tailed: its median |step| equals the
    median of sigma_u |N| / |N|^(2/3) (checked against an independent draw of that ratio)."""
    rng = np.random.default_rng(0)
    steps = levy_steps(rng, 200000, beta=1.5, scale=1.0)
    sigma = (math.gamma(2.5) * math.sin(0.75 * math.pi) / (math.gamma(1.25) * 1.5 * 2 ** 0.25)) ** (1 / 1.5)
    ref = np.random.default_rng(1)
    ratio = sigma * np.abs(ref.standard_normal(200000)) / np.abs(ref.standard_normal(200000)) ** (1 / 1.5)
    assert abs(np.mean(steps > 0) - 0.5) < 0.01
    assert np.median(np.abs(steps)) == pytest.approx(np.median(ratio), rel=0.02)


@pytest.mark.parametrize("opt", [pso, fpa, ga])
def test_seeded(opt):
    a = opt(rastrigin, 4, BOUNDS, seed=7, iterations=5)
    b = opt(rastrigin, 4, BOUNDS, seed=7, iterations=5)
    c = opt(rastrigin, 4, BOUNDS, seed=8, iterations=5)
    assert a.best_x.tobytes() == b.best_x.tobytes() and a.history == b.history
    assert a.best_x.tobytes() != c.best_x.tobytes()


def test_nan_and_inf_costs_are_worst():
    def f(x):
        return math.nan if x[0] > 0 else sphere(x)
    for opt in (pso, fpa, ga):
        res = opt(f, 3, (-1.0, 1.0), seed=0, iterations=5)
        assert math.isfinite(res.best_cost) and res.best_x[0] <= 0


# --- the fit objective -------------------------------------------------------------------------

def anfis_problem():
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (300, 2))
    y = np.tanh(2 * x[:, 0]) + 0.3 * x[:, 1]
    return genfis3(x, y, seed=0), x, y


def test_apply_factors_floor():
    x = np.array([0.0, 5e-6, -5e-6, 2.0, -1e-5])
    p0 = np.array([2.0, 2.0, 2.0, 2.0, 2.0])
    assert apply_factors(x, p0).tolist() == [2e-5, 2e-5, -2e-5, 4.0, -2e-5]


def test_fit_objective():
    fis, x, y = anfis_problem()
    obj = FitObjective(fis, x, y)
    assert obj.dim == fis.to_vector().size
    assert obj(np.ones(obj.dim)) == pytest.approx(float(np.sqrt(np.mean((fis.evaluate(x) - y) ** 2))), rel=1e-12)
    bad = np.ones(obj.dim)
    bad[0] = math.nan
    assert obj(bad) == math.inf
    clone = pickle.loads(pickle.dumps(obj))
    assert clone(np.ones(obj.dim)) == obj(np.ones(obj.dim))
    # the appendix's PSO from the untuned FIS can only improve it
    res = pso(obj, obj.dim, (-40.0, 40.0), seed=0, n_particles=10, iterations=5, x0=np.ones(obj.dim))
    assert res.best_cost <= obj(np.ones(obj.dim))


# --- executors -------------------------------------------------------------------------------

def make_offset(value):
    """A worker initializer: the 'expensive object' each process builds once."""
    return {"offset": value}


class OffsetObjective:
    """Needs the worker's context, as a flight objective needs its JSBSim instance."""

    def __init__(self, inner):
        self.inner = inner

    def __call__(self, x):
        return self.inner(x) + worker_context()["offset"]


@pytest.fixture(scope="module")
def pool():
    with ProcessExecutor(workers=2, initializer=make_offset, initargs=(0.5,), chunksize=4) as ex:
        yield ex


@pytest.mark.parametrize("opt", [pso, fpa, ga])
def test_serial_and_pool_give_the_same_bytes(opt, pool):
    fis, x, y = anfis_problem()
    obj = OffsetObjective(FitObjective(fis, x, y))
    dim = fis.to_vector().size
    with SerialExecutor(make_offset, (0.5,)) as serial:
        a = opt(obj, dim, (-40.0, 40.0), seed=2, executor=serial, iterations=3, x0=np.ones(dim))
    b = opt(obj, dim, (-40.0, 40.0), seed=2, executor=pool, iterations=3, x0=np.ones(dim))
    assert a.best_x.tobytes() == b.best_x.tobytes()
    assert a.history == b.history
    assert a.best_cost >= 0.5


def blas_threads(_x):
    import os
    return float(os.environ.get("OPENBLAS_NUM_THREADS", "nan"))


def test_pool_workers_run_single_threaded_blas(pool):
    assert pool.map(blas_threads, [0, 1, 2, 3]) == [1.0] * 4


def test_progress_and_as_dict():
    calls = []
    res = pso(sphere, 2, BOUNDS, seed=0, n_particles=5, iterations=3, progress=lambda i, c: calls.append((i, c)))
    assert [c[0] for c in calls] == [1, 2, 3]
    d = res.as_dict()
    assert d["algorithm"] == "pso" and len(d["history"]) == 4 and d["settings"]["c2"] == 2.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="lower bound"):
        pso(sphere, 2, (1.0, -1.0), seed=0)
    with pytest.raises(ValueError, match="switch"):
        fpa(sphere, 2, BOUNDS, seed=0, switch="sideways")
    with pytest.raises(ValueError, match="x0"):
        ga(sphere, 2, BOUNDS, seed=0, x0=[1.0, 2.0, 3.0])
