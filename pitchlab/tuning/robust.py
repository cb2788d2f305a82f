"""Robust tuning: a tunable kind optimised over a design set, judged on its held-out set
(``pitchlab tune --design-set FILE``; docs/tuning_robust.md).

:func:`tune_over_set` checks the whole request (design set, controller, optimiser, objective,
executor, sizes) and that the plant can fly every condition, designs the untuned controller
on the set's design scenario, flies it once on every design condition (its costs are the
references the relative costs divide by, :mod:`.set_objective`; a condition it cannot fly
ok refuses the set), then runs the optimiser with a :class:`.generations.GenerationEvaluator`
that flies each generation's (candidate, condition, seed) flights on the chosen executor and
checkpoints it. Last, the tuned and the untuned controller fly every design and held-out
condition, which gives the per-condition tables and the held-out summary.

Nothing is written before every check has passed; the checkpoint is the only file written
while the search runs (``checkpoint_dir``), and the caller writes the result set.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab import __version__
from pitchlab.design.plant import drive_output_limit_v
from pitchlab.design.controllers import resolve_settings
from pitchlab.design.artefacts import FORMAT
from pitchlab.controllers.styles import style_for
from pitchlab.core.errors import PitchlabError
from pitchlab.optimisers import MIN_POPULATION, OPTIMISERS
from pitchlab.core.paths import portable_path, project_root
from pitchlab.execution.checks import check_request
from pitchlab.plants import plant_kind
from pitchlab.tuning.checkpoint import Checkpoint, checkpoint_name
from pitchlab.tuning.design_set import DesignSet, check_flyable, load_design_set
from pitchlab.tuning.flight_executors import make_flight_executor
from pitchlab.tuning.generations import GenerationEvaluator
from pitchlab.tuning.margin_constraint import check_constraints, design_point, shortfalls
from pitchlab.tuning.set_objective import SET_OBJECTIVES, ConditionFlight, DesignSetObjective, combine, fly_task, relative_cost
from pitchlab.core.identity import code_digest, library_versions, file_digest
from pitchlab.design.artefacts import default_artefact_path
from pitchlab.tuning.tune import tunable_kind, base_spec
from pitchlab.plants.jsbsim_model import ModelCache

SIZE_OPTION = {"pso": "n_particles", "fpa": "n_flowers", "ga": "n_individuals"}
"""Each optimiser's population argument (``--population``)."""
UNTUNED, TUNED = "untuned", "tuned"


@dataclass
class RobustOutcome:
    """A robust tuning's artefact (JSON-ready), optimiser result, tuned spec and tables.

    ``design`` and ``heldout``: one row per condition (:func:`condition_table`);
    ``heldout_summary``: the held-out set's weighted mean and worst case; ``flown``: flights
    flown by this call (the search's, not those read back from a checkpoint, and the final
    evaluations'); ``resumed``: generations read back from the checkpoint.
    """

    artefact: dict
    result: object
    spec: object
    design: pd.DataFrame
    heldout: pd.DataFrame
    heldout_summary: pd.DataFrame
    flown: int = 0
    resumed: int = 0


def variant_name(controller, optimiser: str) -> str:
    """The robust variant's name: the kind the registry makes for this tuning."""
    return style_for(design_set=True).variant_name(tunable_kind(controller).name, optimiser)


def optimiser_options(optimiser: str, population: int | None, iterations: int | None) -> dict:
    """The population and iterations the optimiser runs with, defaults filled in."""
    defaults = inspect.signature(OPTIMISERS[optimiser]).parameters
    size = SIZE_OPTION[optimiser]
    return {size: population if population is not None else defaults[size].default,
            "iterations": iterations if iterations is not None else defaults["iterations"].default}


def check_set_request(controller, optimiser: str, objective: str, population=None, iterations=None,
                      executor: str = "local", workers: int | None = 1, scheduler=None, security=None) -> None:
    """PitchlabError naming the option at fault (nothing flown or written)."""
    tunable_kind(controller)
    if optimiser not in OPTIMISERS:
        raise PitchlabError(f"unknown optimiser {optimiser!r}; allowed: {', '.join(OPTIMISERS)}")
    if objective not in SET_OBJECTIVES:
        raise PitchlabError(f"--objective {objective} does not apply to a design set; allowed: "
                            f"{', '.join(SET_OBJECTIVES)}")
    smallest = {"population": MIN_POPULATION[optimiser], "iterations": 1}
    for name, value in (("population", population), ("iterations", iterations)):
        if value is not None and (isinstance(value, bool) or not (isinstance(value, int) and value >= smallest[name])):
            raise PitchlabError(f"--{name} {value}: a whole number of at least {smallest[name]}"
                                + (f" for {optimiser}" if name == "population" else ""))
    check_request(executor, workers, scheduler, security)


def _condition_flights(conditions, kind, fuzzy_reading, root) -> tuple:
    out = []
    for c in conditions:
        settings = resolve_settings(c.scenario, plant=c.plant, controller=kind.reference, fuzzy_reading=fuzzy_reading)
        limit = drive_output_limit_v(c.plant, scenario=c.scenario, root=root)
        out.append(ConditionFlight(c.name, c.scenario, settings, c.seeds, c.weight, limit))
    return tuple(out)


def tuning_identity(kind, optimiser: str, objective: str, seed: int, options: dict, ds: DesignSet,
                    fuzzy_reading, root: Path | None) -> dict:
    """What makes two robust tunings the same search: the kind (and its untuned artefact's
    bytes), optimiser, objective, seed, sizes, the design set's file and every design
    condition's scenario file, weight and seeds, its constraints (envelope, margins, Level and
    their penalty), the fuzzy reading, and the code and aircraft
    that fly it. The executor and the worker count are not in it: they do not change a number."""
    root_ = project_root() if root is None else root
    conditions = [{"name": c.name, "file": portable_path(c.scenario.path, root), "sha256": file_digest(c.scenario.path),
                   "ic_overrides": {k: v for k, v in c.scenario.ic_overrides}, "aircraft": c.scenario.aircraft,
                   "initial": dict(sorted(c.scenario.initial.items())), "weight": c.weight, "seeds": list(c.seeds)}
                  for c in ds.conditions]
    models = {}
    for sc in [c.scenario for c in ds.conditions] + [ds.design_scenario]:
        digest = plant_kind(ds.plant).model_digest(sc, root_)
        if digest is not None:
            models[sc.aircraft] = digest
    base_artefact = None
    if kind.needs_artefact:
        path = default_artefact_path(kind.name, ds.plant, root_, ds.design_scenario)
        base_artefact = {"file": portable_path(path, root), "sha256": file_digest(path) if path.is_file() else None}
    return {"controller": kind.name, "optimiser": optimiser, "objective": objective, "seed": seed,
            "options": options, "plant": ds.plant,
            "design_set": {"file": portable_path(ds.path, root), "sha256": file_digest(ds.path),
                           "design_scenario": portable_path(ds.design_scenario.path, root),
                           "envelope_penalty": ds.constraints.envelope_penalty,
                           "margin_constraints": ds.constraints.margin_dict(), "conditions": conditions},
            "base_artefact": base_artefact, "fuzzy_reading": fuzzy_reading, "pitchlab_version": __version__,
            "code_sha256": code_digest(),
            "aircraft_sha256": dict(sorted(models.items())), "libraries": library_versions()}


def _first_trouble(objective: DesignSetObjective, outcomes) -> str | None:
    k = 0
    for c in objective.conditions:
        for seed in c.seeds:
            o = outcomes[k]
            k += 1
            if not o["ok"]:
                return f"design condition {c.name!r}: the untuned controller ends {o['status']} on seed {seed}"
    return None


def condition_table(conditions, outcomes: dict, references, constraints) -> pd.DataFrame:
    """One row per condition: weight, seeds, and for the untuned and the tuned controller the
    flights that ended ok, the mean flight cost J, the relative cost R (against ``references``,
    the untuned controller's mean J there), the final-10 % maximum error (mean and worst over
    the seeds, deg) and the RMSE (mean, deg). ``outcomes[who]`` is the flights in task order."""
    rows, k = [], 0
    for c, ref in zip(conditions, references):
        n = len(c.seeds)
        row = {"condition": c.name, "weight": c.weight, "seeds": " ".join(str(s) for s in c.seeds)}
        for who in (UNTUNED, TUNED):
            flights = outcomes[who][k:k + n]
            rel = [relative_cost(o, ref, constraints) for o in flights]
            final = [o["final_10pct_max_error_deg"] for o in flights]
            row[f"{who}_ok_count"] = sum(o["ok"] for o in flights)
            row[f"{who}_flight_cost"] = float(np.mean([o["cost"] for o in flights]))
            row[f"{who}_relative_cost"] = float(np.mean(rel))
            row[f"{who}_final_10pct_max_error_deg"] = float(np.mean(final))
            row[f"{who}_final_10pct_max_error_worst_seed_deg"] = float(np.max(final))
            row[f"{who}_rmse_deg"] = float(np.mean([o["rmse_deg"] for o in flights]))
        rows.append(row)
        k += n
    return pd.DataFrame(rows).set_index("condition")


def summary_table(table: pd.DataFrame) -> pd.DataFrame:
    """The weighted mean and the worst case over a :func:`condition_table`'s conditions (a
    NaN, from a flight that did not end ok, makes the worst case NaN: the flight failed)."""
    w = table["weight"].to_numpy(float)
    rows = []
    for stat in ("weighted_mean", "worst"):
        row = {"statistic": stat}
        for who in (UNTUNED, TUNED):
            for metric in ("relative_cost", "final_10pct_max_error_deg", "rmse_deg"):
                v = table[f"{who}_{metric}"].to_numpy(float)
                row[f"{who}_{metric}"] = (float(np.sum(w * v) / np.sum(w)) if stat == "weighted_mean"
                                          else float(np.max(v)) if not np.isnan(v).any() else math.nan)
            row[f"{who}_not_ok_count"] = int((table[f"{who}_ok_count"] < table["seeds"].str.split().str.len()).sum())
        rows.append(row)
    return pd.DataFrame(rows).set_index("statistic")


def tune_over_set(controller, optimiser: str, design_set: str | Path | DesignSet, *, objective: str = "mean",
                  seed: int = 1, population: int | None = None, iterations: int | None = None,
                  executor: str = "local", workers: int | None = 1, scheduler: str | None = None,
                  security: Path | None = None, checkpoint_dir: Path | None = None, root: Path | None = None,
                  progress=None, command: str = "", fuzzy_reading: str | None = None, plant: str | None = None,
                  flights=None) -> RobustOutcome:
    """Tune ``controller`` with ``optimiser`` over ``design_set`` (module docstring).

    Parameters
    ----------
    controller : str or kind
        A tunable kind (fuzzy-pi, fuzzy-pid, anfis, or a user's).
    optimiser : {"pso", "fpa", "ga"}
    design_set : str, Path or DesignSet
        A design-set file or name (:mod:`.design_set`).
    objective : {"mean", "worst"}
        Weighted mean or worst case of the conditions' relative costs.
    seed, population, iterations :
        The optimiser's seed and sizes (default: the appendix's sizes).
    executor, workers, scheduler, security :
        ``local`` (``workers`` processes; 1: this one) or ``dask`` (a LocalCluster of ``workers``,
        or ``scheduler``); none of them changes a result.
    checkpoint_dir : Path, optional
        Where ``NAME_checkpoint.json`` is kept (and resumed from); None: no checkpoint.
    progress : callable, optional
        ``progress(iteration, best_cost)`` after each iteration.
    flights : executor, optional
        An executor object with ``map`` instead of ``executor``/``workers`` (tests).
    """
    check_set_request(controller, optimiser, objective, population, iterations, executor, workers, scheduler,
                      security)
    kind = tunable_kind(controller)
    ds = design_set if isinstance(design_set, DesignSet) else load_design_set(design_set, root, plant)
    check_constraints(kind, ds.constraints, ds.plant)
    models = ModelCache(root) if plant_kind(ds.plant).needs_models else None
    check_flyable(ds.conditions + ds.heldout, root, models)
    settings = resolve_settings(ds.design_scenario, plant=ds.plant, controller=kind.reference, seed=seed,
                                fuzzy_reading=fuzzy_reading)
    spec0 = base_spec(ds.design_scenario, settings, kind, root)
    point = (design_point(ds.design_scenario, settings, spec0, kind, root, models)
             if ds.constraints.needs_analysis else None)
    options = optimiser_options(optimiser, population, iterations)
    name = variant_name(kind, optimiser)
    identity = tuning_identity(kind, optimiser, objective, seed, options, ds, fuzzy_reading, root)
    checkpoint = Checkpoint(None if checkpoint_dir is None else Path(checkpoint_dir) / checkpoint_name(name),
                            identity).load()
    design = _condition_flights(ds.conditions, kind, fuzzy_reading, root)
    heldout = _condition_flights(ds.heldout, kind, fuzzy_reading, root)
    objective_ = DesignSetObjective(design, spec0, objective, ds.constraints, root=root, design_point=point)
    own = flights is None
    runner = make_flight_executor(executor, workers, scheduler, root, security) if own else flights
    try:
        untuned = runner.map(fly_task, objective_.tasks(spec0, UNTUNED))
        trouble = _first_trouble(objective_, untuned)
        if trouble is not None:
            raise PitchlabError(f"{ds.path}: {trouble}; a design condition must be one the controller tuning "
                                "starts from can fly (its cost is the reference the others are measured by)")
        objective_ = objective_.with_references(untuned)
        resumed = len(checkpoint.generations)
        evaluator = GenerationEvaluator(objective_, runner, checkpoint)
        result = OPTIMISERS[optimiser](objective_, objective_.dim, kind.bounds, seed, executor=evaluator,
                                       x0=np.ones(objective_.dim), progress=progress, **options)
        tuned = objective_.spec(result.best_x)
        final_tasks = (objective_.tasks(tuned, TUNED) + objective_.tasks(spec0, "heldout-untuned", heldout)
                       + objective_.tasks(tuned, "heldout-tuned", heldout))
        final = runner.map(fly_task, final_tasks)
    finally:
        if own:
            runner.close()
    nd = objective_.flights_per_candidate
    nh = sum(len(c.seeds) for c in heldout)
    design_out = {UNTUNED: untuned, TUNED: final[:nd]}
    held_out = {UNTUNED: final[nd:nd + nh], TUNED: final[nd + nh:]}
    held_refs = DesignSetObjective(heldout, spec0, objective, ds.constraints,
                                   design_point=point).with_references(held_out[UNTUNED]).references
    design_table = condition_table(design, design_out, objective_.references, ds.constraints)
    heldout_table = condition_table(heldout, held_out, held_refs, ds.constraints)
    summary = summary_table(heldout_table)
    margins = {who: objective_.candidate_margins(sp) for who, sp in ((UNTUNED, spec0), (TUNED, tuned))}
    costs = {"untuned_design": objective_.cost([1.0] * len(design), margins[UNTUNED]),
             "tuned_design": objective_.cost(objective_.condition_costs(final[:nd]), margins[TUNED]),
             "untuned_heldout": combine(heldout_table[f"{UNTUNED}_relative_cost"], heldout_table["weight"], objective),
             "tuned_heldout": combine(heldout_table[f"{TUNED}_relative_cost"], heldout_table["weight"], objective)}
    root_ = root
    artefact = {
        "format": FORMAT, "controller": name, "base_controller": kind.name, "plant": ds.plant,
        **plant_kind(ds.plant).artefact_tags(ds.design_scenario),
        "scenario": ds.design_scenario.name, "optimiser": optimiser, "objective": objective, "seed": seed,
        "tuning": "robust",
        "design_set": {"file": portable_path(ds.path, root_), "sha256": file_digest(ds.path),
                       "heldout_file": portable_path(ds.heldout_path, root_),
                       "heldout_sha256": file_digest(ds.heldout_path), "description": ds.description,
                       "envelope_penalty": ds.constraints.envelope_penalty,
                       "conditions": [{"name": c.name, "case": c.scenario.name, "weight": c.weight,
                                       "seeds": list(c.seeds), "reference_flight_cost": r}
                                      for c, r in zip(design, objective_.references)],
                       "heldout": [{"name": c.name, "case": c.scenario.name, "weight": c.weight,
                                    "seeds": list(c.seeds)} for c in heldout]},
        "optimiser_settings": result.settings, "bounds": list(kind.bounds),
        "params": tuned.as_dict(), "untuned_params": spec0.as_dict(),
        "factors": [float(v) for v in result.best_x], "best_search_cost": result.best_cost,
        "flight_cost": costs,
        "design_costs": _records(design_table), "heldout_costs": _records(heldout_table),
        **({"margins": margin_record(objective_, margins)} if ds.constraints.needs_analysis else {}),
        "heldout_summary": _records(summary),
        "history": [{"iteration": int(i), "evaluations": int(n), "best_cost": float(c)} for i, n, c in result.history],
        "n_evaluations": result.n_evaluations, "n_flights": result.n_evaluations * nd,
        "command": command, "pitchlab_version": __version__,
    }
    if evaluator.failures:  # candidates a user's controller failed in: {reason: count} (flown by this call)
        artefact["failed_candidates"] = dict(sorted(evaluator.failures.items()))
    if kind.source.reference is not None:
        artefact["controller_source"] = {"reference": kind.source.reference, **kind.source.as_dict()}
    flown = evaluator.flown + len(final_tasks) + len(untuned)
    return RobustOutcome(artefact, result, tuned, design_table, heldout_table, summary, flown, resumed)


def margin_record(objective: DesignSetObjective, margins: dict) -> dict:
    """The artefact's ``margins``: the constraints, and for the untuned and the tuned controller
    their linear margins and Level at the design trim, each constraint's shortfall and the
    margin penalty added to their design cost (docs/tuning_robust.md)."""
    out = {"at": "the design scenario's trim, linear (small-signal controller)",
           "constraints": objective.constraints.margin_dict()}
    for who, m in margins.items():
        out[who] = {**m.as_dict(), "shortfalls": shortfalls(m, objective.constraints),
                    "margin_penalty": objective.penalty(m)}
    return out


def _records(frame: pd.DataFrame) -> dict:
    return {str(k): {c: (None if isinstance(v, float) and not math.isfinite(v) else v) for c, v in row.items()}
            for k, row in frame.to_dict(orient="index").items()}
