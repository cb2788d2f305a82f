"""Controller comparison campaigns: the Python API behind ``pitchlab compare``.

:func:`compare` resolves the scenarios (sweep files included) and controllers, refusing the
whole campaign before any run if anything is wrong (every problem listed); designs each
controller on its case's design scenario (the shipped artefacts, or Ziegler-Nichols gains as
``fly`` finds them); plans the runs (:mod:`.plan`); skips those already finished in ``out``
(:mod:`.store`); flies the rest on an executor (:mod:`.executors`), saving each as it ends;
and writes the tables (:mod:`.tables`), the overlays and the HTML report (:mod:`.report`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd

from .. import __version__
from ..artefacts import default_artefact_path
from ..controllers import split_name
from ..errors import PitchlabError
from ..paths import portable_path, project_root
from ..plants.jsbsim_model import ModelCache
from ..scenarios import scenario_index
from ..settings import PLANTS
from ..sweeps import check_plant, load_scenarios
from . import report as campaign_report
from .executors import make_executor
from .plan import ALL_CONTROLLERS, file_digest, plan_runs, run_id, slug, tree_digest
from .store import CampaignStore
from .tables import metrics_table, summary_table, to_csv_text

THESIS_SCENARIOS = ("thesis_12p5deg_bench", "thesis_33deg_bench", "thesis_12p5deg_aircraft", "thesis_33deg_aircraft")
"""``pitchlab compare`` with no scenario: the thesis's two cases on both plants."""
METRICS_FILE, SUMMARY_FILE, CLAIMS_FILE, REPORT_FILE = "metrics.csv", "summary.csv", "claims.csv", "report.html"


@dataclass
class CampaignResult:
    """What a campaign produced: its tables and where its files are."""

    out: Path
    metrics: pd.DataFrame
    summary: pd.DataFrame
    claims: pd.DataFrame
    flown: int
    skipped: int
    report: Path


@dataclass
class Progress:
    """Counts and an estimate of the time left, for a progress line."""

    done: int
    total: int
    failed: int
    flown: int
    elapsed_s: float

    @property
    def eta_s(self) -> float:
        remaining = self.total - self.done
        return math.nan if self.flown == 0 else self.elapsed_s / self.flown * remaining

    def line(self) -> str:
        eta = "-" if math.isnan(self.eta_s) else f"{int(self.eta_s // 60)}:{int(self.eta_s % 60):02d}"
        rate = self.flown / self.elapsed_s if self.elapsed_s > 0 else 0.0
        return (f"campaign: {self.done}/{self.total} runs, {self.failed} not ok, "
                f"{rate:.1f} runs/s, ETA {eta}")


def resolve_cases(scenarios, plant: str | None, root: Path | None = None,
                  gyro_preset: str | None = None) -> list[tuple[str, object]]:
    """(plant, scenario) of every case; every problem is collected into one refusal."""
    from ..api import resolve_settings

    problems, cases = [], []
    if plant is not None and plant not in PLANTS:
        raise PitchlabError(f"unknown plant {plant!r}; allowed: {', '.join(PLANTS)}")
    for name in scenarios:
        try:
            loaded = load_scenarios(name, root)
        except PitchlabError as exc:
            problems.append(str(exc))
            continue
        for i, sc in enumerate(loaded):
            p = plant or sc.settings.get("plant", "aircraft")
            try:
                if p not in PLANTS:
                    raise PitchlabError(f"{sc.path}: plant {p!r}; allowed: {', '.join(PLANTS)}")
                check_plant(sc, p)
                resolve_settings(sc, plant=p, gyro_preset=gyro_preset)  # the scenario's own settings
                cases.append((p, sc))
            except PitchlabError as exc:
                problems.append(f"{name}: {exc}" if len(loaded) > 1 else str(exc))
                break  # the points of a sweep share their problem
    try:
        for p in PLANTS:
            scenario_index(sc for q, sc in cases if q == p)
    except PitchlabError as exc:
        problems.append(str(exc))
    if not scenarios:
        problems.append("no scenario given")
    if problems:
        raise PitchlabError(_refusal(problems))
    return cases


def _refusal(problems: list[str]) -> str:
    head = "campaign refused, nothing was run"
    if len(problems) == 1:
        return f"{head}: {problems[0]}"
    return f"{head}, {len(problems)} problems: " + "; ".join(f"({i + 1}) {p}" for i, p in enumerate(problems))


def design_specs(cases, controllers, root: Path | None = None, models=None, progress=None) -> dict:
    """The parameters each controller flies on each case, from the case's design scenario."""
    from .. import api

    models = models or ModelCache(root)
    designs: dict = {}
    specs: dict = {}
    announced: set = set()
    problems: list[str] = []
    for plant, sc in cases:
        design = api.design_scenario_of(sc, root)
        for c in controllers:
            key = (plant, str(design.path), c)
            if key not in designs:
                if progress is not None and (plant, str(design.path)) not in announced:
                    announced.add((plant, str(design.path)))
                    progress(f"designing the controllers on {design.name} ({plant})")
                try:
                    designs[key] = api.designed_controller(sc, plant, c, root, models)[0]
                except PitchlabError as exc:
                    designs[key] = None
                    problems.append(str(exc))
            specs[(plant, sc.case, c)] = designs[key]
    if problems:
        raise PitchlabError(_refusal(list(dict.fromkeys(problems))))
    return specs


def campaign_identity(cases, controllers, seeds: int, seed: int, gyro_preset: str | None, root: Path | None) -> dict:
    """What makes two campaigns the same one: cases (their scenario and design-scenario files'
    bytes, and a sweep point's values), controllers (and their artefacts' bytes), seeds, and
    the code and aircraft that fly them (digests of pitchlab's sources and the aircraft
    folder): results of another version are never mixed into a resumed campaign."""
    root_ = project_root() if root is None else root
    scen = []
    aircraft = set()
    for plant, sc in cases:
        design = Path(sc.design_scenario) if sc.design_scenario != sc.name else sc.path
        scen.append({"plant": plant, "case": sc.case, "file": portable_path(sc.path, root),
                     "sha256": file_digest(sc.path), "design_sha256": file_digest(design),
                     "ic_overrides": {k: v for k, v in sc.ic_overrides},
                     "initial": dict(sorted(sc.initial.items()))})
        if plant == "aircraft":
            aircraft.add(sc.aircraft)
    artefacts = {}
    for plant in dict.fromkeys(p for p, _ in cases):
        for c in controllers:
            base, optimiser = split_name(c)
            if optimiser is not None or base == "anfis":
                path = default_artefact_path(c, plant, root_)
                if path.is_file():
                    artefacts[portable_path(path, root)] = file_digest(path)
    code = tree_digest(Path(__file__).resolve().parent.parent, "*.py")
    models = {name: tree_digest(root_ / "aircraft" / name, "*.xml") for name in sorted(aircraft)}
    return {"cases": scen, "controllers": list(controllers), "seeds": seeds, "seed": seed,
            "gyro_preset": gyro_preset, "artefacts": artefacts, "pitchlab_version": __version__,
            "code_sha256": code, "aircraft_sha256": models, "libraries": _library_versions()}


def _library_versions() -> dict:
    """Versions of what else shapes a run's numbers and files (JSBSim ships its engines)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("jsbsim", "numpy", "scipy", "pandas"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _reader(store: CampaignStore):
    def read(row):
        path = store.history_path(run_id(row.plant, row.case, row.controller, row.condition, row.seed_index))
        if not path.is_file():
            return None
        return pd.read_csv(path, index_col="time_s")
    return read


def write_outputs(store: CampaignStore, tasks, records: dict, request: dict, cases) -> CampaignResult:
    """Tables, overlays and the HTML report from the finished runs."""
    metrics = metrics_table(tasks, records)
    summary = summary_table(metrics)
    claims = campaign_report.claims_frame(summary)
    store.write_text(METRICS_FILE, to_csv_text(metrics))
    store.write_text(SUMMARY_FILE, to_csv_text(summary))
    store.write_text(CLAIMS_FILE, to_csv_text(claims))
    scenarios = {(p, sc.case): sc for p, sc in cases}
    overlays = {}
    for (plant, case), histories in campaign_report.first_seed_histories(metrics, _reader(store)).items():
        title = f"{case} on the {plant}: every controller, first seed, with faults"
        png = campaign_report.overlay_png(histories, scenarios[(plant, case)], title)
        store.write_bytes(f"plots/overlay_{plant}--{slug(case)}.png", png)
        overlays[(plant, case)] = png
    descriptions = {sc.case: sc.description for _, sc in cases}
    page = campaign_report.campaign_html(request, metrics, summary, claims, overlays, descriptions)
    path = store.write_text(REPORT_FILE, page)
    return CampaignResult(store.out, metrics, summary, claims, 0, 0, path)


def compare(scenarios=THESIS_SCENARIOS, *, controllers=ALL_CONTROLLERS, plant: str | None = None, seeds: int = 5,
            seed: int = 1, executor: str = "local", workers: int | None = None, scheduler: str | None = None,
            out: Path = Path("results") / "compare", gyro_preset: str | None = None, root: Path | None = None,
            progress: Callable[[str], None] | None = None, command: str = "", runner=None) -> CampaignResult:
    """Fly a comparison campaign and write its tables and report into ``out``.

    Parameters
    ----------
    scenarios : sequence of str
        Scenario names or files, and sweep names or ``.toml`` files.
    controllers : sequence of str
        Controller names (default: the eleven).
    plant : {"aircraft", "bench"}, optional
        Fly every scenario on this plant; default each scenario's own.
    seeds : int
        Seeds per case; every run's seed derives from ``seed`` and the run's identity.
    executor, workers, scheduler :
        ``local`` (a process pool of ``workers``) or ``dask`` (a ``LocalCluster`` of
        ``workers``, or the scheduler at ``scheduler``).
    out : Path
        The campaign's folder; rerunning the same campaign there resumes it.
    progress : callable, optional
        Called with a line of text now and then.
    runner : executor, optional
        An executor object instead of ``executor``/``workers`` (tests).
    """
    controllers = tuple(controllers)
    if seeds < 1:
        raise PitchlabError(f"--seeds {seeds}: must be at least 1")
    ex = runner or make_executor(executor, workers, scheduler, root)
    cases = resolve_cases(list(scenarios), plant, root, gyro_preset)
    ex.check()
    identity = campaign_identity(cases, controllers, seeds, seed, gyro_preset, root)
    request = {"scenarios": list(scenarios), "controllers": list(controllers), "plant": plant, "seeds": seeds,
               "seed": seed, "gyro_preset": gyro_preset, "pitchlab_version": __version__, "command": command}
    store = CampaignStore(Path(out), identity)
    store.check()  # a refused campaign writes nothing: the folder is created once all is known good
    specs = design_specs(cases, controllers, root, progress=progress)
    tasks = plan_runs(cases, controllers, seeds, seed, specs, gyro_preset)
    store.open(request)
    records = store.finished()
    todo = [t for t in tasks if t.run_id not in records]
    skipped = len(tasks) - len(todo)
    state = {"done": skipped, "flown": 0, "failed": sum(r.get("status") != "ok" for r in records.values()),
             "start": time.perf_counter(), "last": 0.0}

    def on_record(record: dict) -> None:
        saved = store.save(record)
        records[saved["run_id"]] = saved
        state["done"] += 1
        state["flown"] += 1
        state["failed"] += saved.get("status") != "ok"
        now = time.perf_counter()
        if progress is not None and (now - state["last"] > 0.5 or state["done"] == len(tasks)):
            state["last"] = now
            progress(Progress(state["done"], len(tasks), state["failed"], state["flown"], now - state["start"]).line())

    if progress is not None:
        progress(f"campaign: {len(tasks)} runs, {skipped} already finished, {len(todo)} to fly on "
                 f"{ex.name} x {ex.workers}")
    ex.run(todo, on_record)
    result = write_outputs(store, tasks, records, request, cases)
    result.flown, result.skipped = state["flown"], skipped
    return result
