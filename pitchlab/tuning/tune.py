"""Tuning fuzzy-PI, fuzzy-PID and ANFIS (and any tunable kind) with PSO, FPA or GA (thesis Chapter 5, appendix).

The optimiser searches multiplicative factors x on the controller's parameter vector p0 (the
appendix's p = x * p0, |x| < 1e-5 set to +-1e-5), the first particle at x = 1 (the untuned
controller). Two objectives, each a tuning style of :mod:`pitchlab.controllers.styles`:

- ``fit`` (the thesis's names, ``KIND-OPTIMISER``): the appendix's RMSE against the teacher's
  recording of the scenario (the fuzzy-PID's, the ANFIS's teacher), on the training split of the
  shuffled 90/10 split; the test split's RMSE is recorded too. The ANFIS's FIS is fitted on its
  training features (:class:`~pitchlab.optimisers.objectives.FitObjective`), a fuzzy controller
  replayed on the recorded errors (:mod:`.fit`). The default for kinds that fit.
- ``flight`` (``KIND-OPTIMISER-flight``): the closed-loop cost of :mod:`.flight_cost` on the
  scenario, mean over the training seeds. The default for a user's kind (it has no fit).

Either way the result's flight cost is then reported on the training and held-out seeds.

Bounds are the kind's own (:attr:`pitchlab.controllers.kinds.ControllerKind.bounds`): the
appendix's [-40, 40] for ANFIS; [0, 4] for the fuzzy controllers, whose vector (input ranges and
base gains) must stay positive, and whose gains above a few times the plant's own destabilise the
aircraft. A user's kind that declares ``to_vector``, ``from_vector`` and ``bounds`` tunes the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pitchlab import __version__
from pitchlab.design.plant import drive_output_limit_v
from pitchlab.design.controllers import resolve_settings, untuned_spec
from pitchlab.design.artefacts import FORMAT, load_artefact
from pitchlab.controllers import builtin_kinds, controller_kind
from pitchlab.plants import plant_kind
from pitchlab.core.errors import PitchlabError
from pitchlab.optimisers import MIN_POPULATION, OPTIMISERS
from pitchlab.execution.checks import check_workers
from pitchlab.execution.pool import make_executor
from pitchlab.optimisers.objectives import FitObjective, rmse
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.tuning.flight_cost import FailureCount, FlightObjective
from pitchlab.design.artefacts import default_artefact_path
from pitchlab.controllers.fuzzy_pid import gain_surface
from pitchlab.tuning.training import TEACHER, teacher_data
from pitchlab.tuning.fit import DEFAULT_FIT_READING, FIT_READINGS, ReplayFitObjective
from pitchlab.controllers.anfis import split_indices
from pitchlab.controllers.styles import style_for

TRAINING_SEEDS = (1, 2)
HELDOUT_SEEDS = (101, 102, 103)
BOUNDS = {name: kind.bounds for name, kind in builtin_kinds().items() if kind.tunable and kind.tuned_base() is None}
"""The built-in tunable kinds' factor bounds, by name."""
OBJECTIVES = ("fit", "flight")
TRAIN_FRACTION = 0.9
"""The appendix's split: 90 % training, 10 % test."""


def _worker_init(plant: str, dt_s: float, root):
    """Once in each worker: its JSBSim models (a ModelCache), and the fuzzy gain surfaces."""
    gain_surface("pi")
    gain_surface("pid")

    return ModelCache(root) if plant_kind(plant).needs_models else None


@dataclass
class TuneOutcome:
    """An artefact (JSON-ready) and the optimiser's result."""

    artefact: dict
    result: object
    spec: object


def tunable_kind(controller):
    """The tunable kind ``controller`` names (PitchlabError naming the tunable ones otherwise)."""
    kind = controller_kind(controller)
    if not kind.tunable or kind.tuned_base() is not None:
        raise PitchlabError(f"controller {kind.name!r} is not tunable; tunable: {', '.join(BOUNDS)}, or a user's "
                            "controller with to_vector, from_vector and bounds")
    return kind


def base_spec(scenario: Scenario, settings, base, root=None):
    """The untuned controller the search starts from: the kind's artefact when it needs one
    (ANFIS: its training), else its design on the plant."""
    kind = controller_kind(base)
    if kind.needs_artefact:
        return load_artefact(default_artefact_path(kind.name, settings.plant, root, scenario), controller=kind.name, plant=settings.plant,
                             kind=kind).spec
    return untuned_spec(scenario, settings, kind, root)[0]


def default_objective(controller) -> str:
    """``fit`` for a kind that fits the teacher's recording (the built-ins), else ``flight``."""
    return "fit" if tunable_kind(controller).fits_training_data else "flight"


def tuned_name(controller, optimiser: str, objective: str | None = None) -> str:
    """The name of ``controller`` tuned by ``optimiser`` under ``objective`` on one scenario
    (``KIND-OPTIMISER`` for the fit, ``KIND-OPTIMISER-flight`` for the flight cost)."""
    objective = objective or default_objective(controller)
    return style_for(False, objective).variant_name(tunable_kind(controller).name, optimiser)


def check_request(controller: str, optimiser: str, objective: str | None = None, workers: int = 1,
                  population: int | None = None, iterations: int | None = None,
                  fit_reading: str | None = None) -> None:
    """PitchlabError naming the option at fault when a tuning request cannot run (checked
    before anything is flown or written)."""
    kind = tunable_kind(controller)
    objective = objective or default_objective(kind)
    if optimiser not in OPTIMISERS:
        raise PitchlabError(f"unknown optimiser {optimiser!r}; allowed: {', '.join(OPTIMISERS)}")
    if objective not in OBJECTIVES:
        raise PitchlabError(f"unknown objective {objective!r}; allowed: {', '.join(OBJECTIVES)}")
    if objective == "fit" and not kind.fits_training_data:
        raise PitchlabError(f"--objective fit tunes a controller fitted to a teacher's recording (fuzzy-pi, "
                            f"fuzzy-pid, anfis), not {kind.name} (it has no fit); use --objective flight")
    if fit_reading is not None and (objective != "fit" or kind.fit_form != "controller"):
        raise PitchlabError(f"--fit-reading {fit_reading} applies to the fit of a fuzzy controller, not to "
                            f"{kind.name} under the {objective} objective")
    if fit_reading is not None and fit_reading not in FIT_READINGS:
        raise PitchlabError(f"unknown fit reading {fit_reading!r}; allowed: {', '.join(FIT_READINGS)}")
    check_workers(workers, allow_none=False)
    smallest = {"population": MIN_POPULATION[optimiser], "iterations": 1}
    for name, value in (("population", population), ("iterations", iterations)):
        if value is not None and (isinstance(value, bool) or not (isinstance(value, int) and value >= smallest[name])):
            raise PitchlabError(f"--{name} {value}: a whole number of at least {smallest[name]}"
                                + (f" for {optimiser}" if name == "population" else ""))


def tune(controller: str, optimiser: str, scenario: str | Scenario, plant: str | None = None,
         objective: str | None = None, workers: int = 1, seed: int = 1, population: int | None = None,
         iterations: int | None = None, root: Path | None = None, progress=None, command: str = "",
         fuzzy_reading: str | None = None, fit_reading: str | None = None) -> TuneOutcome:
    """Tune ``controller`` (fuzzy-pi, fuzzy-pid, anfis) with ``optimiser`` (pso, fpa, ga).

    ``population`` and ``iterations`` default to the appendix's (PSO 30 x 50, FPA 20 x 100,
    GA 30 x 50). ``progress(iteration, best_cost)`` after each iteration. ``fuzzy_reading`` (a
    name of :data:`pitchlab.controllers.fuzzy_pid.READINGS`; default the scenario's, else the
    default reading) is the reading the fuzzy controllers start from and keep (ANFIS's teacher too).
    ``objective`` defaults to :func:`default_objective`; ``fit_reading`` (a fuzzy controller's
    fit, :data:`pitchlab.tuning.fit.FIT_READINGS`) to ``controller``.
    """
    check_request(controller, optimiser, objective, workers, population, iterations, fit_reading)
    kind = tunable_kind(controller)
    objective = objective or default_objective(kind)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, root)
    settings = resolve_settings(sc, plant=plant, controller=controller, seed=seed, fuzzy_reading=fuzzy_reading)
    spec0 = base_spec(sc, settings, kind, root)
    limit = drive_output_limit_v(settings.plant, scenario=sc, root=root)
    flight = FlightObjective(sc, settings, spec0, TRAINING_SEEDS, limit)
    fit = None
    if objective == "fit":
        teacher = untuned_spec(sc, settings, TEACHER, root)[0]
        data = teacher_data(sc, settings, teacher)
        fit = _fit(kind, spec0, data, fit_reading or DEFAULT_FIT_READING)
        search = fit.search
    else:
        search = flight
    sizes = {"pso": "n_particles", "fpa": "n_flowers", "ga": "n_individuals"}
    options = {}
    if population is not None:
        options[sizes[optimiser]] = population
    if iterations is not None:
        options["iterations"] = iterations
    dim = search.dim
    with make_executor(workers, _worker_init, (settings.plant, sc.dt_s, root)) as executor:
        counted = FailureCount(executor)
        result = OPTIMISERS[optimiser](search, dim, kind.bounds, seed, executor=counted,
                                       x0=np.ones(dim), progress=progress, **options)
        tuned = fit.spec(result.best_x) if fit is not None else flight.spec(result.best_x)
        # training and held-out flight costs of the untuned and the tuned controller
        jobs = [(spec, seeds) for spec in (spec0, tuned) for seeds in (TRAINING_SEEDS, HELDOUT_SEEDS)]
        costs = executor.map(_FlightCostJob(flight), jobs)
    style = style_for(False, objective)
    name = style.variant_name(kind.name, optimiser)
    artefact = {
        "format": FORMAT, "controller": name, "base_controller": kind.name, "plant": settings.plant,
        **plant_kind(settings.plant).artefact_tags(sc),
        "scenario": sc.name, "optimiser": optimiser, "objective": objective, "style": style.key, "seed": seed,
        "optimiser_settings": result.settings, "bounds": list(kind.bounds),
        "training_seeds": list(TRAINING_SEEDS), "heldout_seeds": list(HELDOUT_SEEDS),
        "params": tuned.as_dict(), "untuned_params": spec0.as_dict(),
        "factors": [float(v) for v in result.best_x], "best_search_cost": result.best_cost,
        "flight_cost": {"untuned_training": costs[0], "untuned_heldout": costs[1],
                        "tuned_training": costs[2], "tuned_heldout": costs[3]},
        "history": [{"iteration": int(i), "evaluations": int(n), "best_cost": float(c)} for i, n, c in result.history],
        "n_evaluations": result.n_evaluations, "command": command, "pitchlab_version": __version__,
    }
    if fit is not None:
        artefact["fit"] = fit.record(spec0, tuned)
    if counted.counts:  # candidates a user's controller failed in: {reason: count}, costed as failed flights
        artefact["failed_candidates"] = dict(sorted(counted.counts.items()))
    if kind.source.reference is not None:  # a user's kind: what to fly the artefact with
        artefact["controller_source"] = {"reference": kind.source.reference, **kind.source.as_dict()}
    return TuneOutcome(artefact, result, tuned)


@dataclass(frozen=True)
class _FlightCostJob:
    objective: FlightObjective

    def __call__(self, job) -> float:
        spec, seeds = job
        return self.objective.cost_of(spec, seeds)


@dataclass(frozen=True)
class _Fit:
    """A fit's search objective, the controller a factor vector stands for, and its RMSEs."""

    search: object
    spec: object
    rmses: object
    facts: dict

    def record(self, spec0, tuned) -> dict:
        """What the artefact records of the fit: its data, split and RMSEs (V) before and after."""
        (u_train, u_test), (t_train, t_test) = self.rmses(spec0), self.rmses(tuned)
        return {**self.facts, "untuned_train_rmse_v": u_train, "untuned_test_rmse_v": u_test,
                "train_rmse_v": t_train, "test_rmse_v": t_test}


def _fit(kind, spec0, data, reading: str) -> _Fit:
    """The appendix's fit of ``spec0`` (of ``kind``) to the teacher's recording ``data``."""
    facts = {"teacher": TEACHER, "teacher_params": data.teacher, "split_seed": data.seed,
             "train_fraction": TRAIN_FRACTION}
    if kind.fit_form == "fis":
        search = FitObjective(spec0.fis, data.train_inputs, data.train_target)
        facts.update(form="fis", reading="the FIS's output on the teacher's output less its integral term",
                     samples=len(data.target), train_samples=len(data.train_target),
                     test_samples=len(data.check_target))
        return _Fit(search, lambda x: replace(spec0, fis=search.params(x)),
                    lambda spec: (rmse(spec.fis, data.train_inputs, data.train_target),
                                  rmse(spec.fis, data.check_inputs, data.check_target)), facts)
    train, test = split_indices(len(data.error_v), data.seed, TRAIN_FRACTION)
    search = ReplayFitObjective(spec0, data.error_v, data.output_v, data.dt_s, train, reading)
    facts.update(form="controller", reading=reading, samples=len(data.error_v),
                 train_samples=len(train), test_samples=len(test), dt_s=data.dt_s)
    return _Fit(search, search.params, lambda spec: (search.rmse(spec), search.rmse(spec, test)), facts)
