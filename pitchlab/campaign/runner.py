"""Controller comparison campaigns: the Python API behind ``pitchlab compare``.

:func:`compare` resolves the scenarios (sweep files included) and controllers, refusing the
whole campaign before any run if anything is wrong (every problem listed); designs each
controller on its case's design scenario (the shipped artefacts, or Ziegler-Nichols gains as
``fly`` finds them); plans the runs (:mod:`.plan`); skips those already finished in ``out``
(:mod:`.store`); flies the rest on an executor (:mod:`.executors`), saving each as it ends;
and writes the tables (:mod:`.tables`), the overlays and the HTML report (:mod:`.report`).
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd

from pitchlab import __version__
from pitchlab.controllers import controller_kind
from pitchlab.core.errors import PitchlabError
from pitchlab.execution.fork import ForkedCall, ForkFailed, fork_available, start_forked
from pitchlab.execution.isolation import ProcessDied, call_isolated
from pitchlab.core.paths import portable_path, project_root
from pitchlab.plants import DEFAULT_PLANT, plant_kind
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.scenarios import scenario_index
from pitchlab.flight.sweeps import load_scenarios
from pitchlab.flight.metrics import metric_set_named
from pitchlab.campaign import report as campaign_report
from pitchlab.campaign.across import across_html, across_markdown, claims_across_frame, ranking_frame
from pitchlab.campaign.claims import CLAIMS_METRIC_SET
from pitchlab.campaign.executors import make_executor, started
from pitchlab.campaign import figures
from pitchlab.campaign.markdown import results_markdown
from pitchlab.campaign.plan import DEFAULT_CONTROLLERS, DEFAULT_NOISE, file_digest, noise_mode, plan_runs
from pitchlab.campaign.store import CampaignStore
from pitchlab.campaign.tables import metrics_table, runs_of, summary_table, to_csv_text
from pitchlab.core.identity import code_digest, library_versions
from pitchlab.design.artefacts import default_artefact_path
from pitchlab.design.controllers import design_scenario_of, designed_controller, resolve_settings
from pitchlab.campaign.analysis import ANALYSIS_FILE, analysis_html, analysis_markdown, criterion_charts, analysis_table
from pitchlab.controllers.fuzzy_pid import READINGS

THESIS_SCENARIOS = ("thesis_12p5deg_bench", "thesis_33deg_bench", "thesis_12p5deg_aircraft", "thesis_33deg_aircraft")
"""``pitchlab compare`` with no scenario: the thesis's two cases on both plants."""
METRICS_FILE, SUMMARY_FILE, CLAIMS_FILE, REPORT_FILE = "metrics.csv", "summary.csv", "claims.csv", "report.html"
MARKDOWN_FILE = "results.md"
ACROSS_RANKING_FILE, ACROSS_CLAIMS_FILE = "across_aircraft_ranking.csv", "across_aircraft_claims.csv"
"""Written when the campaign compares aircraft (``--aircraft``)."""


@dataclass
class CampaignResult:
    """What a campaign produced: its tables and where its files are. ``metrics`` has a row per
    run and metric set (metrics.csv); :attr:`runs` one per run."""

    out: Path
    metrics: pd.DataFrame
    summary: pd.DataFrame
    claims: pd.DataFrame
    flown: int
    skipped: int
    report: Path
    metric_set: str = CLAIMS_METRIC_SET

    @property
    def runs(self) -> pd.DataFrame:
        """One row per run (status, message, and its first metric set's metrics)."""
        return runs_of(self.metrics)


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
                  gyro_preset: str | None = None, fuzzy_reading: str | None = None,
                  aircraft=None) -> list[tuple[str, object]]:
    """(plant, scenario) of every case; every problem is collected into one refusal.

    ``aircraft`` (profile names): each case of a plant that flies aircraft becomes one case per
    profile, ``CASE@PROFILE`` (:meth:`~pitchlab.plants.base.PlantKind.on_aircraft`)."""
    problems, cases = [], []
    if plant is not None:
        plant_kind(plant)
    for name in scenarios:
        try:
            loaded = load_scenarios(name, root)
        except PitchlabError as exc:
            problems.append(str(exc))
            continue
        for i, sc in enumerate(loaded):
            p = plant or sc.settings.get("plant", DEFAULT_PLANT)
            try:
                try:
                    kind = plant_kind(p)
                except PitchlabError as exc:
                    raise PitchlabError(f"{sc.path}: {exc}") from None
                flown = [kind.on_aircraft(sc, a, root) for a in aircraft] if aircraft and kind.has_aircraft else [sc]
                for variant in flown:  # a user's plant by its kind's name: rows, files and workers
                    resolve_settings(variant, plant=kind.name, gyro_preset=gyro_preset, fuzzy_reading=fuzzy_reading)
                    cases.append((kind.name, variant))
            except PitchlabError as exc:
                problems.append(f"{name}: {exc}" if len(loaded) > 1 else str(exc))
                break  # the points of a sweep share their problem
    try:
        for p in dict.fromkeys(q for q, _ in cases):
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


def design_specs(cases, controllers, root: Path | None = None, models=None, progress=None,
                 fuzzy_reading: str | None = None) -> dict:
    """The parameters each controller flies on each case, from the case's design scenario
    (``fuzzy_reading``: None, each design scenario's)."""
    models = models if models is not None else ModelCache(root)
    designs: dict = {}
    specs: dict = {}
    announced: set = set()
    problems: list[str] = []
    for plant, sc in cases:
        design = design_scenario_of(sc, root)
        for reference in controllers:
            c = controller_kind(reference).name
            key = (plant, str(design.path), design.aircraft, c)  # a design per aircraft profile
            if key not in designs:
                if progress is not None and key[:3] not in announced:
                    announced.add(key[:3])
                    where = f"{plant}, {design.aircraft}" if plant_kind(plant).has_aircraft else plant
                    progress(f"designing the controllers on {design.name} ({where})")
                try:
                    designs[key] = designed_controller(sc, plant, reference, root, models,
                                                           fuzzy_reading=fuzzy_reading)[0]
                except PitchlabError as exc:
                    designs[key] = None
                    problems.append(str(exc))
            specs[(plant, sc.case, c)] = designs[key]
    if problems:
        raise PitchlabError(_refusal(list(dict.fromkeys(problems))))
    return specs


def campaign_identity(cases, controllers, seeds: int, seed: int, gyro_preset: str | None, root: Path | None,
                      noise: str = DEFAULT_NOISE, fuzzy_reading: str | None = None) -> dict:
    """What makes two campaigns the same one: cases (their scenario and design-scenario files'
    bytes, and a sweep point's values), controllers (and their artefacts' bytes), seeds, the
    noise mode and the fuzzy reading asked for, and the code and aircraft that fly them (digests
    of pitchlab's sources and the aircraft folder): results of another version are never mixed
    into a resumed campaign. The metric set is not in it: every run is measured in every set."""
    root_ = project_root() if root is None else root
    scen = []
    models = {}
    for plant, sc in cases:
        design = Path(sc.design_scenario) if sc.design_scenario != sc.name else sc.path
        scen.append({"plant": plant, "case": sc.case, "file": portable_path(sc.path, root),
                     "sha256": file_digest(sc.path), "design_sha256": file_digest(design),
                     "ic_overrides": {k: v for k, v in sc.ic_overrides},
                     "initial": dict(sorted(sc.initial.items()))})
        kind = plant_kind(plant)
        digest = kind.model_digest(sc, root_)
        if kind.has_aircraft:  # the profile each case flies, and its digest (a bench case flies none)
            scen[-1].update(aircraft=sc.aircraft, aircraft_sha256=digest)
        if digest is not None:
            models[sc.aircraft] = digest
    artefacts = {}
    kinds = [controller_kind(c) for c in controllers]
    for plant, sc in cases:
        for kind in kinds:
            if kind.needs_artefact:
                path = default_artefact_path(kind.name, plant, root_, sc)
                if path.is_file():
                    artefacts[portable_path(path, root)] = file_digest(path)
    artefacts = dict(sorted(artefacts.items()))
    code = code_digest()
    models = dict(sorted(models.items()))
    users = {k.name: k.as_dict() for k in kinds if k.source.reference is not None}
    return {"cases": scen, "controllers": [k.name for k in kinds], **({"controller_sources": users} if users else {}),
            "seeds": seeds, "seed": seed,
            "gyro_preset": gyro_preset, "artefacts": artefacts, "pitchlab_version": __version__,
            "code_sha256": code, "aircraft_sha256": models, "libraries": library_versions(),
            "noise": noise, "fuzzy_reading": fuzzy_reading}


def aircraft_variants(cases, aircraft) -> dict[str, tuple[str, str]]:
    """Case name -> (base case, aircraft profile) of the cases ``--aircraft`` made, in its order."""
    if not aircraft:
        return {}
    return {sc.case: (sc.case.rsplit("@", 1)[0], sc.aircraft) for p, sc in cases if plant_kind(p).has_aircraft}


def _reader(store: CampaignStore) -> campaign_report.StoreReader:
    return campaign_report.StoreReader(store)


def write_outputs(store: CampaignStore, tasks, records: dict, request: dict, cases,
                  metric_set: str = CLAIMS_METRIC_SET, analysis=None, svg: bool = False,
                  stream: campaign_report.FigureStream | None = None) -> CampaignResult:
    """Tables, overlays and the HTML report from the finished runs; claims and headline tables
    in ``metric_set``; with ``analysis`` (:func:`.analysis.analysis_table`, ``--analyse``) its
    table, report section and criterion charts too; with ``svg`` the figures as SVG too. The
    figures: ``stream``'s (drawn while the runs flew), or drawn now."""
    metrics = metrics_table(tasks, records)
    summary = stream.summary(metrics) if stream is not None else summary_table(metrics)
    claims = campaign_report.claims_frame(summary, metric_set)
    store.write_text(METRICS_FILE, to_csv_text(metrics))
    store.write_text(SUMMARY_FILE, to_csv_text(summary))
    store.write_text(CLAIMS_FILE, to_csv_text(claims))
    variants = aircraft_variants(cases, request.get("aircraft"))
    ranking, claims_across = ranking_frame(summary, variants, metric_set), claims_across_frame(claims, variants)
    if variants:
        store.write_text(ACROSS_RANKING_FILE, to_csv_text(ranking))
        store.write_text(ACROSS_CLAIMS_FILE, to_csv_text(claims_across))
    markdown = results_markdown(summary, claims, metric_set, request.get("command", ""),
                                across_markdown(ranking, claims_across))
    analysis_section = ""
    if analysis is not None:
        store.write_text(ANALYSIS_FILE, to_csv_text(analysis))
        markdown += "\n" + analysis_markdown(analysis) + "\n"
        analysis_section = analysis_html(analysis, criterion_charts(analysis))
    store.write_text(MARKDOWN_FILE, markdown)
    scenarios = {(p, sc.case): sc for p, sc in cases}
    if stream is not None:
        figs = stream.collect(metrics, summary)
    else:
        figs = campaign_report.campaign_figures(metrics, summary, _reader(store), scenarios, metric_set, svg)
    for name, data in figs.files.items():
        store.write_bytes(name, data)
    descriptions = {sc.case: sc.description for _, sc in cases}
    page = campaign_report.campaign_html(request, metrics, summary, claims, figs.overlays, descriptions, metric_set,
                                         across_html(ranking, claims_across, metric_set), figs.sweeps,
                                         figs.fault_costs, analysis_section, figs.rank_maps)
    path = store.write_text(REPORT_FILE, page)
    return CampaignResult(store.out, metrics, summary, claims, 0, 0, path, metric_set)


def compare(scenarios=THESIS_SCENARIOS, *, controllers=DEFAULT_CONTROLLERS, plant: str | None = None, seeds: int = 5,
            seed: int = 1, executor: str = "local", workers: int | None = None, scheduler: str | None = None,
            out: Path = Path("results") / "compare", gyro_preset: str | None = None, noise: str = DEFAULT_NOISE,
            fuzzy_reading: str | None = None, metric_set: str = CLAIMS_METRIC_SET, root: Path | None = None,
            progress: Callable[[str], None] | None = None, command: str = "", runner=None,
            scheduler_security: Path | None = None, aircraft=None, analyse: bool = False,
            controller_timeout_s: float | None = None, svg: bool = False) -> CampaignResult:
    """Fly a comparison campaign and write its tables and report into ``out``.

    Parameters
    ----------
    scenarios : sequence of str
        Scenario names or files, and sweep names or ``.toml`` files.
    controllers : sequence of str or controller classes
        Controller names or users' controller references (``module:Class``, ``file.py:Class``),
        or users' controller classes (default: the eleven).
    plant : str, optional
        A plant name or a user's plant reference (:func:`pitchlab.plants.plant_kind`).
        Fly every scenario on this plant; default each scenario's own.
    aircraft : sequence of str, optional
        Aircraft profile names: every aircraft case is flown on each, as a case of its own
        (``CASE@PROFILE``), and the report compares the controllers across them.
    seeds : int
        Seeds per case; every run's seed derives from ``seed`` and the run's identity.
    executor, workers, scheduler :
        ``local`` (a process pool of ``workers``) or ``dask`` (a ``LocalCluster`` of
        ``workers``, or the scheduler at ``scheduler``).
    scheduler_security : Path, optional
        For a ``tls://`` scheduler: a TOML file naming the client's CA, certificate and key
        (:mod:`.dask_security`), checked before anything is written.
    out : Path
        The campaign's folder; rerunning the same campaign there resumes it.
    noise : {"per-case", "shared"}
        Whether each case of a plant and seed index has its own run seed, or all share one
        (:data:`.plan.NOISE_MODES`).
    fuzzy_reading : str, optional
        A name of :data:`pitchlab.controllers.fuzzy_pid.READINGS` for the untuned fuzzy
        controllers; default each scenario's.
    metric_set : str
        The metric set of the claims and the report's headline tables (default MATLAB's);
        the tables hold every set.
    progress : callable, optional
        Called with a line of text now and then.
    runner : executor, optional
        An executor object instead of ``executor``/``workers`` (tests).
    analyse : bool
        Also the linear margins, bandwidth and Level of every controller on every case
        (:mod:`.analysis`): ``analysis.csv``, a section of the report and of results.md.
    controller_timeout_s : float, optional
        An external controller's reply deadline per frame, s, in every run's settings.
    svg : bool
        Also each figure as an SVG in ``svg/`` (the PNGs are always written).
    """
    kinds = [controller_kind(c) for c in controllers]
    names = [k.name for k in kinds]
    if len(set(names)) != len(names):
        raise PitchlabError(f"controllers name {sorted(n for n in names if names.count(n) > 1)[0]!r} twice")
    controllers = tuple(k.reference for k in kinds)
    if seeds < 1:
        raise PitchlabError(f"--seeds {seeds}: must be at least 1")
    noise_mode(noise)
    metric_set_named(metric_set)
    if fuzzy_reading is not None and fuzzy_reading not in READINGS:
        raise PitchlabError(f"unknown fuzzy reading {fuzzy_reading!r}; allowed: {', '.join(READINGS)}")
    ex = runner or make_executor(executor, workers, scheduler, root, scheduler_security)
    aircraft = list(dict.fromkeys(aircraft)) if aircraft else None
    cases = resolve_cases(list(scenarios), plant, root, gyro_preset, fuzzy_reading, aircraft)
    ex.check()
    identity = campaign_identity(cases, controllers, seeds, seed, gyro_preset, root, noise, fuzzy_reading)
    request = {"scenarios": list(scenarios), "controllers": names, "plant": plant, "seeds": seeds,
               "seed": seed, "gyro_preset": gyro_preset, "noise": noise, "fuzzy_reading": fuzzy_reading,
               "metric_set": metric_set, "pitchlab_version": __version__, "command": command,
               **({"aircraft": aircraft} if aircraft else {})}
    store = CampaignStore(Path(out), identity)
    store.check()  # a refused campaign writes nothing: the folder is created once all is known good
    design = _start_design(cases, controllers, root, fuzzy_reading)
    try:  # the workers and the render processes start now: their start-up overlaps the design step
        with started(ex), figures.RenderPool() as render:
            return _designed_and_flown(ex, render, store, design, cases, controllers, request, seeds, seed,
                                       gyro_preset, noise, fuzzy_reading, metric_set, root, progress, analyse,
                                       controller_timeout_s, svg)
    finally:
        if design is not None:
            design.cancel()  # nothing if it answered


def _start_design(cases, controllers, root, fuzzy_reading) -> ForkedCall | None:
    """The design step started in a forked child of this process, if it may fork now (one thread:
    before the workers' and render processes' threads start); None otherwise.

    Forked, the child has every module this process imported, where a spawned one spends
    1.5-2 s importing them again before it designs anything (bench/campaign_time.py). Either way
    a JSBSim abort ends only the child, and the campaign is refused in one line.
    """
    if not fork_available():
        return None
    sys.stdout.flush()  # the child inherits unflushed output, which it would print again
    sys.stderr.flush()
    try:
        return start_forked(functools.partial(design_specs, cases, controllers, root, fuzzy_reading=fuzzy_reading),
                            with_progress=True)
    except ForkFailed:
        return None


def _designed_and_flown(ex, render, store: CampaignStore, design: ForkedCall | None, cases, controllers, request: dict,
                        seeds: int, seed: int, gyro_preset, noise: str, fuzzy_reading, metric_set: str, root, progress,
                        analyse: bool, controller_timeout_s, svg: bool) -> CampaignResult:
    """:func:`compare` from its design step on (``design``: that step forked, or None to spawn
    it now), ``ex``'s workers and ``render``'s processes started."""
    try:  # in a child process: a JSBSim abort while designing refuses the campaign, in one line
        if design is not None:
            specs = design.result(progress=progress)
        else:
            specs = call_isolated(design_specs, cases, controllers, root, progress=progress,
                                  fuzzy_reading=fuzzy_reading)
    except ProcessDied as exc:
        raise PitchlabError(f"campaign refused, nothing was run: the process designing the controllers died: "
                            f"{exc}") from None
    analysis = None
    if analyse:
        if progress is not None:
            progress("analysing the controllers: margins, bandwidth and Level (linear)")
        try:
            analysis = call_isolated(analysis_table, cases, controllers, specs, root)
        except ProcessDied as exc:
            raise PitchlabError(f"campaign refused, nothing was run: the process analysing the controllers died: "
                                f"{exc}") from None
    tasks = plan_runs(cases, controllers, seeds, seed, specs, gyro_preset, noise, fuzzy_reading, controller_timeout_s)
    store.open(request)
    records = store.finished()
    stream = campaign_report.FigureStream(render, store, tasks, records, {(p, sc.case): sc for p, sc in cases},
                                          metric_set, svg)
    if store.damaged and progress is not None:
        shown = ", ".join(f"{run} ({why})" for run, why in store.damaged[:3])
        more = f" and {len(store.damaged) - 3} more" if len(store.damaged) > 3 else ""
        progress(f"campaign: {len(store.damaged)} finished runs are flown again, their history missing or "
                 f"damaged: {shown}{more}")
    todo = [t for t in tasks if t.run_id not in records]
    skipped = len(tasks) - len(todo)
    state = {"done": skipped, "flown": 0, "failed": sum(r.get("status") != "ok" for r in records.values()),
             "start": time.perf_counter(), "last": 0.0}

    def on_record(record: dict) -> None:
        saved = store.save(record)
        records[saved["run_id"]] = saved
        stream.recorded(saved["run_id"])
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
    result = write_outputs(store, tasks, records, request, cases, metric_set, analysis, svg, stream)
    result.flown, result.skipped = state["flown"], skipped
    return result
