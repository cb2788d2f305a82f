"""The Python API the CLI is a thin layer over: fly a scenario, get a time history and metrics.

>>> import pitchlab                       # or: from pitchlab.api import fly
>>> flight = pitchlab.fly("thesis_12p5deg_bench", controller="pi")
>>> flight.metrics["overshoot_pct"], flight.run.history["theta_deg"].iloc[-1]
>>> fig = pitchlab.plot_flight(flight)    # a matplotlib Figure; plot_flight(flight, "r.png") writes it

``flight.metrics["rmse_fault_free_deg"]`` is the RMSE of the phase before the faults switch on
(the summary's "before the faults"); ``compare``'s "fault-free" is another thing, a condition:
the same flight with its fault switches removed.

Gains: on the bench, Table 4.1's (the thesis's Ziegler-Nichols result on its servo). In the
aircraft, an automated Ziegler-Nichols ultimate-gain search on the scenario's own trimmed
flight condition (:func:`aircraft_ultimate_gain`); its Ku, Pu and trials are kept with the
result.
"""

from __future__ import annotations

import contextlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pitchlab.analysis.analyse import Analysis, analyse
from pitchlab.analysis.characterise import run_characterisation
from pitchlab.analysis.report import ALL_FILES as ANALYSIS_FILES
from pitchlab.analysis.report import summary_text as analysis_summary_text
from pitchlab.analysis.report import write_analysis_files
from pitchlab.campaign import THESIS_SCENARIOS, CampaignResult
from pitchlab.campaign import compare as _compare
from pitchlab.campaign.claims import CLAIMS_METRIC_SET
from pitchlab.campaign.export import export_campaign
from pitchlab.campaign.plan import DEFAULT_NOISE, NOISE_MODES, parse_controllers
from pitchlab.controllers import CONTROLLERS, controller_kind
from pitchlab.controllers.fuzzy_pid import READINGS
from pitchlab.controllers.loading import entry_point_names
from pitchlab.controllers.pid import PIDGains
from pitchlab.controllers.ziegler_nichols import UltimateGain
from pitchlab.core.errors import PitchlabError
from pitchlab.core.files import write_json
from pitchlab.core.paths import portable_path
from pitchlab.design.artefacts import Artefact, default_artefact_path, load_artefact
from pitchlab.design.controllers import (controller_gains, design_scenario_of, designed_controller,
                                         resolve_settings, untuned_spec)
from pitchlab.design.plant import drive_output_limit_v, pid_gains, plant_trim
from pitchlab.design.ultimate_gain import (ZN_PROBE_DURATION_S, ZN_PROBE_SKIP_S, ZN_PROBE_STEP_DEG,
                                           aircraft_ultimate_gain, probe_scenario)
from pitchlab.flight.metrics import METRIC_SETS, run_metrics
from pitchlab.execution.pacing import Pacer, check_factor
from pitchlab.flight.live import FlightGearTarget, LiveRun, parse_address
from pitchlab.flight.run import RunResult, simulate
from pitchlab.flight.sitl import DEFAULT_PORT as SITL_PORT
from pitchlab.flight.sitl import SitlBackend, check_sitl, open_socket, serve
from pitchlab.outputs.flightgear import DEFAULT_RATE_HZ as REPLAY_RATE_HZ
from pitchlab.outputs.flightgear import read_replay_history
from pitchlab.outputs.flightgear import replay as _replay
from pitchlab.flight.scenarios import Scenario, load_scenario
from pitchlab.flight.settings import PLACEMENTS, PLANTS, RunSettings
from pitchlab.flight.sweeps import load_sweep
from pitchlab.gyro.presets import GYRO_PRESETS
from pitchlab.optimisers import OPTIMISERS
from pitchlab.outputs.flight_report import (HISTORY_FILE, SITL_FILES, SITL_SUMMARY_FILE, SUMMARY_METRIC_SET,
                                            every_flight_file, flight_metric_sets, summary_text, write_flight_files,
                                            write_history)
from pitchlab.outputs.history import HISTORY_FORMATS
from pitchlab.outputs.outdir import OutputFolder, check_output_dir, results_folder
from pitchlab.outputs.starter import make_starter_folder
from pitchlab.plants import DEFAULT_PLANT, plant_kind
from pitchlab.plants.conditions import with_aircraft
from pitchlab.plants.profiles import load_profile
from pitchlab.tuning.checkpoint import checkpoint_name
from pitchlab.tuning.design_set import DesignSet, load_design_set
from pitchlab.tuning.margin_constraint import check_constraints
from pitchlab.tuning.report import (convergence_files, set_files, write_convergence, write_set_tables,
                                    write_training_data)
from pitchlab.tuning.robust import RobustOutcome, check_set_request, optimiser_options, variant_name
from pitchlab.tuning.robust import tune_over_set as _tune_over_set
from pitchlab.tuning.set_objective import SET_OBJECTIVES
from pitchlab.tuning.training import EPOCHS, TEACHER, TRAIN_STEPS, train_anfis_artefact
from pitchlab.tuning.fit import FIT_READINGS
from pitchlab.tuning.tune import BOUNDS, OBJECTIVES, TuneOutcome, check_request, tunable_kind, tuned_name
from pitchlab.tuning.tune import tune as _tune
from pitchlab.flight.sweeps import sweep_origins
from pitchlab.core.paths import BUNDLED, data_roots
from pitchlab.flight.scenarios import scenario_origins
from pitchlab.plants.profiles import profile_origins
from pitchlab.tuning.design_set import design_set_origins

__all__ = ["fly", "Flight", "fly_to_folder", "FlightFiles", "analyse_to_folder", "AnalysisFiles", "tune",
           "TuneFiles", "tune_over_set", "TuneSetFiles", "train_anfis", "AnfisFiles", "characterise_gyro",
           "compare", "export", "list_entries", "Listing", "default_iterations", "CHOICES",
           "CONTROLLERS", "READINGS", "GYRO_PRESETS", "METRIC_SETS", "SUMMARY_METRIC_SET", "CLAIMS_METRIC_SET",
           "PLACEMENTS", "PLANTS", "OPTIMISERS", "SET_OBJECTIVES", "BOUNDS", "OBJECTIVES", "HISTORY_FORMATS",
           "NOISE_MODES", "DEFAULT_NOISE", "THESIS_SCENARIOS", "TEACHER", "EPOCHS", "TRAIN_STEPS",
           "resolve_settings", "design_scenario_of", "designed_controller", "controller_gains",
           "untuned_spec", "pid_gains", "plant_trim", "drive_output_limit_v", "aircraft_ultimate_gain",
           "probe_scenario", "ZN_PROBE_STEP_DEG", "ZN_PROBE_DURATION_S", "ZN_PROBE_SKIP_S", "live_run", "sitl",
           "replay", "SITL_PORT"]


@dataclass
class Flight:
    """A flown scenario: the run, its metrics, and how the gains were found."""

    scenario: Scenario
    settings: RunSettings
    gains: PIDGains
    run: RunResult
    metrics: dict
    ultimate_gain: UltimateGain | None = None

    def summary(self) -> dict:
        """Everything but the time history, JSON-ready."""
        meta = dict(self.run.meta)
        if self.ultimate_gain is not None:
            meta["ziegler_nichols"] = self.ultimate_gain.as_dict()
        return {"status": self.run.status, "status_time_s": self.run.status_time_s,
                "message": self.run.message, "excursions": self.run.excursions,
                "metrics": self.metrics, **meta}


def fly(scenario: str | Scenario, *, plant: str | None = None, aircraft: str | None = None,
        controller: str | None = None,
        gyro_preset: str | None = None, gyro_placement: str | None = None, seed: int | None = None,
        controller_rate_hz: float | None = None, fuzzy_reading: str | None = None, gains=None,
        params_file: Path | None = None, root: Path | None = None, models=None,
        progress: Callable[[str, float], None] | None = None, realtime: float | None = None,
        flightgear: str | None = None, controller_timeout_s: float | None = None) -> Flight:
    """Fly a scenario (a name, a path or a :class:`Scenario`).

    Keyword arguments override the scenario's ``<pitchlab>`` settings. The controller is
    designed on the scenario's ``design_scenario``; ``aircraft`` (a profile name) flies it on
    that aircraft, at that aircraft's own equivalent of the scenario's condition (itself unless it names another, as a sweep
    point or a ``<pitchlab design=...>`` scenario does). ``gains`` (any
    controller specification) skips finding the controller; ``params_file`` flies an
    artefact. ``progress`` is called with a stage name and a fraction done: ``"flying"`` with
    the fraction of the run flown, and, while an aircraft's Ziegler-Nichols search runs (its
    length is not known in advance), ``"Ziegler-Nichols trial N, Kc X"`` with 0.0 (the CLI shows
    the trial count and the time spent, :mod:`pitchlab.core.progress`). ``realtime`` (times the
    wall clock) paces the flight and ``flightgear`` (``HOST:PORT``) streams it, as ``fly_to_folder``'s
    (docs/integration.md; a streamed flight takes a fresh model, not ``models``).
    ``controller_timeout_s`` bounds an external controller's reply to each frame.
    """
    sc = _scenario(scenario, aircraft, root)
    settings = resolve_settings(sc, plant=plant, controller=controller, gyro_preset=gyro_preset,
                                gyro_placement=gyro_placement, seed=seed, controller_rate_hz=controller_rate_hz,
                                fuzzy_reading=fuzzy_reading, controller_timeout_s=controller_timeout_s)
    _check_aircraft_plant(settings.plant, aircraft)
    live = live_run(settings, realtime, flightgear)
    return _fly_resolved(sc, settings, gains=gains, params_file=params_file, root=root,
                         models=None if flightgear is not None else models, progress=progress, live=live)


def _scenario(scenario: str | Scenario, aircraft: str | None = None, root: Path | None = None) -> Scenario:
    """``scenario`` (a name, a path or a :class:`Scenario`) loaded, on the profile ``aircraft`` if given."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, root)
    return sc if aircraft is None else with_aircraft(sc, aircraft, root)


def _check_aircraft_plant(plant: str, aircraft: str | None) -> None:
    """Refuse ``--aircraft`` on a plant without aircraft profiles (its kind's ``has_aircraft``),
    as design sets do: the bench would take the profile's altitude and record it nowhere."""
    if aircraft is not None and not plant_kind(plant).has_aircraft:
        raise PitchlabError(f"--aircraft {aircraft}: the {plant} has no aircraft profiles; leave --aircraft out, "
                            "or fly on an aircraft plant (--plant aircraft)")


def _aircraft_meta(meta: dict, sc: Scenario, plant: str, root: Path | None) -> dict:
    """``meta`` with the aircraft profile flown and its model digest right after ``plant``
    (a plant without aircraft profiles records none)."""
    kind = plant_kind(plant)
    if not kind.has_aircraft:
        return meta
    out = {}
    for key, value in meta.items():
        out[key] = value
        if key == "plant":
            out["aircraft"] = sc.aircraft
            out["aircraft_sha256"] = kind.model_digest(sc, root)
    return out


def _zn_stage_progress(progress):
    """A Ziegler-Nichols ``(trial, kc)`` callback reported as ``progress(stage, 0.0)``, or None."""
    if progress is None:
        return None
    return lambda n, kc: progress(f"Ziegler-Nichols trial {n}, Kc {kc:.3g}", 0.0)


def _fly_resolved(sc: Scenario, settings: RunSettings, *, gains=None, artefact: Artefact | None = None,
                  params_file: Path | None = None, root: Path | None = None, models=None,
                  progress: Callable[[str, float], None] | None = None, live: LiveRun | None = None) -> Flight:
    """:func:`fly` with the scenario and its settings already resolved; ``gains`` and
    ``artefact`` (an artefact already loaded, whose spec ``gains`` is) skip finding the controller;
    ``live`` paces the flight or streams it (:func:`live_run`)."""
    ultimate = None
    if gains is None:
        gains, ultimate, artefact = designed_controller(sc, settings.plant, settings.controller, root, models,
                                                        _zn_stage_progress(progress), params_file,
                                                        settings.fuzzy_reading)
    run_progress = None if progress is None else (lambda f: progress("flying", f))
    result = simulate(sc, settings, gains, root=root, models=models, progress=run_progress, live=live)
    result.meta = _aircraft_meta(result.meta, sc, settings.plant, root)
    if artefact is not None:
        result.meta["artefact"] = portable_path(artefact.path, root)
    return Flight(sc, settings, gains, result, run_metrics(result.history), ultimate)


# -- what the command line asks for: one call per command ---------------------------------------

CHOICES = {"controllers": CONTROLLERS, "readings": tuple(READINGS), "gyro_presets": tuple(GYRO_PRESETS),
           "metric_sets": tuple(METRIC_SETS), "placements": PLACEMENTS, "plants": PLANTS,
           "optimisers": tuple(OPTIMISERS), "objectives": OBJECTIVES, "set_objectives": SET_OBJECTIVES,
           "fit_readings": tuple(FIT_READINGS),
           "tunable": tuple(BOUNDS), "history_formats": HISTORY_FORMATS, "noise_modes": tuple(NOISE_MODES)}
"""The names each option accepts, by what they name (the CLI's ``choices``); each is also
re-exported under its own name (``CONTROLLERS``, ``PLANTS``, ``GYRO_PRESETS``...)."""


def _plant_name(plant: str) -> str:
    """A plant's name in a default output folder: the kind's checked name (a user's plant is given
    by a reference, which may be a path)."""
    return plant_kind(plant).name


def _aircraft_suffix(scenario: Scenario, aircraft: str | None) -> str:
    return f"-{scenario.aircraft}" if aircraft is not None else ""


def _checked_artefact(params_file: Path | None, kind) -> Artefact | None:
    """The artefact ``params_file`` for the controller kind ``kind``, loaded once (None: none given)."""
    return None if params_file is None else load_artefact(params_file, controller=kind.name, kind=kind)


def _call(callback) -> None:
    if callback is not None:
        callback()


@dataclass
class FlightFiles:
    """A flight written into its folder (:func:`fly_to_folder`)."""

    flight: Flight
    out: Path
    paths: list[Path]
    metric_sets: dict
    summary: str
    """The one-screen summary, led by the metric set asked for."""

    @property
    def ok(self) -> bool:
        """True unless the flight ended in trouble (its history is written up to the trouble)."""
        return self.flight.run.ok


def _request(scenario, aircraft, **overrides):
    """(scenario, settings resolved once, controller kind) of a fly or analyse command; the
    ``--aircraft`` on a plant without profiles refused."""
    sc = _scenario(scenario, aircraft)
    settings = resolve_settings(sc, **overrides)
    _check_aircraft_plant(settings.plant, aircraft)
    return sc, settings, controller_kind(settings.controller)


def _default_out(prefix: str, sc, kind, settings, aircraft) -> Path:
    """``results/PREFIXSCENARIO-CONTROLLER-PLANT[-AIRCRAFT]``, the folder a command writes by default."""
    return results_folder(f"{prefix}{sc.name}-{kind.name}-{_plant_name(settings.plant)}{_aircraft_suffix(sc, aircraft)}")


def fly_to_folder(scenario: str | Scenario, *, out: Path | None = None, force: bool = False,
                  plant: str | None = None, aircraft: str | None = None, controller: str | None = None,
                  gyro_preset: str | None = None, gyro_placement: str | None = None, seed: int | None = None,
                  controller_rate_hz: float | None = None, fuzzy_reading: str | None = None,
                  params_file: Path | None = None, history_formats=("csv",),
                  metric_set: str = SUMMARY_METRIC_SET,
                  progress: Callable[[str, float], None] | None = None,
                  flown: Callable[[], None] | None = None, realtime: float | None = None,
                  flightgear: str | None = None,
                  controller_timeout_s: float | None = None) -> FlightFiles:
    """Fly a scenario and write its history, metrics and plot into a folder (``pitchlab fly``).

    The settings are resolved once and an artefact loaded once; every check (the folder, the
    artefact, the design scenario) comes before the folder is made.

    Parameters
    ----------
    scenario : str or Scenario
        A bundled scenario's name, a path or a :class:`Scenario`.
    out : Path, optional
        The output folder (default ``results/SCENARIO-CONTROLLER-PLANT[-AIRCRAFT]``).
    force : bool
        Overwrite results already in ``out``.
    plant, aircraft, controller, gyro_preset, gyro_placement, seed, fuzzy_reading :
        As for :func:`fly` (None: the scenario's, else the defaults).
    controller_rate_hz : float, optional
        The controller's update rate, Hz (default: every frame).
    params_file : Path, optional
        An artefact (JSON) to fly instead of the shipped one.
    history_formats : sequence of str
        The history's formats (:data:`HISTORY_FORMATS`); history.csv is always written.
    metric_set : str
        The metric set the summary leads with (:data:`METRIC_SETS`).
    progress : callable, optional
        ``progress(stage, fraction)``, as :func:`fly`'s.
    flown : callable, optional
        Called once the flight is flown, before the files are written (the CLI ends its progress line).
    realtime : float, optional
        Pace the flight at this many times the wall clock; its overruns go into metrics.json
        (``realtime``).
    flightgear : str, optional
        ``HOST:PORT``: stream the flight to FlightGear (JSBSim's FLIGHTGEAR output; an aircraft plant).
    controller_timeout_s : float, optional
        How long an external controller may take to answer a frame, s (docs/integration.md).

    Returns
    -------
    FlightFiles

    Raises
    ------
    PitchlabError
        Bad input or a refused folder (nothing written). OSError: an input/output failure (no
        half-written set kept).
    """
    sc, settings, kind = _request(scenario, aircraft, plant=plant, controller=controller, gyro_preset=gyro_preset,
                                  gyro_placement=gyro_placement, seed=seed, controller_rate_hz=controller_rate_hz,
                                  fuzzy_reading=fuzzy_reading, controller_timeout_s=controller_timeout_s)
    out = out or _default_out("", sc, kind, settings, aircraft)
    files = every_flight_file()  # none left stale
    check_output_dir(out, force, files)  # every check before anything is made
    artefact = _checked_artefact(params_file, kind)
    design_scenario_of(sc)  # a design scenario that cannot load is refused now
    live = live_run(settings, realtime, flightgear)

    with OutputFolder(out, force, files) as folder:
        flight = _fly_resolved(sc, settings, gains=None if artefact is None else artefact.spec, artefact=artefact,
                               progress=progress, live=live)
        _call(flown)
        metric_sets = flight_metric_sets(flight)
        paths = folder.commit(lambda stage: write_flight_files(flight, stage, metric_sets, history_formats))
    return FlightFiles(flight, Path(out), paths, metric_sets, summary_text(flight, metric_set, metric_sets))


def live_run(settings: RunSettings, realtime: float | None = None, flightgear: str | None = None) -> LiveRun | None:
    """The pacing (``realtime``, times the wall clock) and FlightGear live view (``HOST:PORT``) of a
    flight, checked (an address, a plant with an aircraft); None when neither is asked for."""
    if realtime is None and flightgear is None:
        return None
    pacer = None if realtime is None else Pacer(check_factor(realtime))
    target = None
    if flightgear is not None:
        host, port = parse_address(flightgear, "--flightgear")
        if not plant_kind(settings.plant).has_aircraft:
            raise PitchlabError(f"--flightgear: the {settings.plant} plant has no aircraft to show; fly on an "
                                "aircraft plant (--plant aircraft)")
        target = FlightGearTarget(host, port)
    return LiveRun(pacer, target)


def sitl(scenario: str | Scenario, *, port: int = SITL_PORT, host: str = "127.0.0.1", plant: str | None = None,
         aircraft: str | None = None, gyro_preset: str | None = None, seed: int | None = None,
         realtime: float | None = None, flightgear: str | None = None, log: Callable[[str], None] | None = None,
         stop: Callable[[], bool] | None = None, max_frames: int | None = None,
         idle_timeout_s: float | None = None, ready: Callable[[tuple], None] | None = None,
         out: Path | None = None, force: bool = False) -> dict:
    """Be ArduPilot SITL's JSON physics backend (``pitchlab sitl --ardupilot``): fly ``scenario``'s
    aircraft, condition and gyro faults for the servo packets that come to UDP ``host:port``.

    ``host`` is 127.0.0.1 unless given (another address lets any host that reaches it fly the
    aircraft: docs/integration.md). ``realtime`` paces the frames to the wall clock; ``flightgear``
    (``HOST:PORT``) streams the flight to FlightGear. Serves until
    ``stop()`` is true, ``max_frames`` frames are flown, ``idle_timeout_s`` passes with no packet,
    or Ctrl-C; ``ready`` is given the bound (host, port) before the first packet is read. Returns
    the counts (:class:`pitchlab.flight.sitl.SitlStats`) and, if paced or streamed, the
    pacing's report and the FlightGear target.

    ``out`` (a folder, checked before the port is opened; ``force`` replaces results there):
    the session's history (``history.csv``, a row per frame replied to,
    :data:`pitchlab.flight.sitl.SITL_COLUMNS`) and the summary returned (``sitl.json``), written
    as one set when serving ends, by Ctrl-C too; the summary then lists them under ``wrote``.
    """
    sc = _scenario(scenario, aircraft)
    settings = resolve_settings(sc, plant=plant, gyro_preset=gyro_preset, seed=seed)
    _check_aircraft_plant(settings.plant, aircraft)
    check_sitl(sc, settings)
    live = live_run(settings, realtime, flightgear)
    with contextlib.ExitStack() as stack:
        # held throughout the session; a flight's files there are replaced with it (--force), none left stale
        folder = None if out is None else stack.enter_context(OutputFolder(out, force, every_flight_file()))
        sock = open_socket(host, port)
        stack.callback(sock.close)
        bound = sock.getsockname()
        backend = SitlBackend(sc, settings, log=log, live=live, record=out is not None)
        if ready is not None:
            ready(bound)
        summary = {"scenario": sc.name, "aircraft": sc.aircraft, "address": f"{bound[0]}:{bound[1]}"}
        try:
            serve(backend, sock, stop=stop, max_frames=max_frames, idle_timeout_s=idle_timeout_s)
        except KeyboardInterrupt:
            if log is not None:
                log(f"interrupted after {backend.stats.frames} frames")
            raise
        finally:  # the session is written however serving ended
            summary.update(backend.stats.as_dict())
            if live is not None:
                summary.update(live.finish())
            if folder is not None:
                summary["wrote"] = [str(Path(out) / name) for name in SITL_FILES]
                folder.commit(lambda stage: _write_sitl_files(backend, summary, stage))
                if log is not None:
                    log(f"wrote {', '.join(summary['wrote'])} ({backend.stats.frames} frames)")
    return summary


def _write_sitl_files(backend: SitlBackend, summary: dict, folder: Path) -> None:
    write_history(folder / HISTORY_FILE, backend.history())
    write_json(folder / SITL_SUMMARY_FILE, summary)


def replay(run_dir: Path, flightgear: str, *, speed: float = 1.0, rate_hz: float = REPLAY_RATE_HZ,
           latitude_deg: float = 0.0, longitude_deg: float = 0.0, bind: str = "127.0.0.1",
           progress: Callable[[float], None] | None = None) -> dict:
    """Replay a stored run (``pitchlab fly``'s folder) to FlightGear at ``HOST:PORT``, ``speed``
    times the wall clock, as native-FDM packets pitchlab writes (:mod:`pitchlab.outputs.flightgear`)."""
    host, port = parse_address(flightgear, "--flightgear")
    check_factor(speed)
    history = read_replay_history(Path(run_dir))
    return _replay(history, host, port, speed=speed, rate_hz=rate_hz, latitude_deg=latitude_deg,
                   longitude_deg=longitude_deg, bind=bind, progress=progress)


@dataclass
class AnalysisFiles:
    """An analysis written into its folder (:func:`analyse_to_folder`)."""

    analysis: Analysis
    out: Path
    paths: list[Path]
    summary: str


def analyse_to_folder(scenario: str | Scenario, *, out: Path | None = None, force: bool = False,
                      plant: str | None = None, aircraft: str | None = None, controller: str | None = None,
                      gyro_preset: str | None = None, gyro_placement: str | None = None, seed: int | None = None,
                      controller_rate_hz: float | None = None, fuzzy_reading: str | None = None,
                      params_file: Path | None = None, band_rad_s=None, injection_deg: float = 0.2,
                      category: str = "A", identify: bool = True, command: str = "",
                      progress: Callable[[str, float], None] | None = None,
                      analysed: Callable[[], None] | None = None,
                      controller_timeout_s: float | None = None) -> AnalysisFiles:
    """Analyse a controller at a scenario's trim and write the tables and figures (``pitchlab analyse``).

    Parameters
    ----------
    scenario, plant, aircraft, controller, gyro_preset, gyro_placement, seed, controller_rate_hz, fuzzy_reading, params_file :
        As for :func:`fly_to_folder`.
    out : Path, optional
        The output folder (default ``results/analyse-SCENARIO-CONTROLLER-PLANT[-AIRCRAFT]``).
    force : bool
        Overwrite results already in ``out``.
    band_rad_s : (float, float), optional
        The identification band, rad/s (default: a decade below the crossover to five times it).
    injection_deg : float
        RMS servo deflection the injections aim at, deg.
    category : {"A", "B", "C"}
        The flight-phase category of the Level.
    identify : bool
        Also identify the loop in the nonlinear model (False: linear only).
    command : str
        The command line recorded with the files.
    progress : callable, optional
        ``progress(stage, fraction)``, as :func:`pitchlab.analysis.analyse.analyse`'s.
    analysed : callable, optional
        Called once the analysis is done, before the files are written.
    controller_timeout_s : float, optional
        As for :func:`fly_to_folder`.

    Returns
    -------
    AnalysisFiles
    """
    sc, settings, kind = _request(scenario, aircraft, plant=plant, controller=controller, gyro_preset=gyro_preset,
                                  gyro_placement=gyro_placement, seed=seed, controller_rate_hz=controller_rate_hz,
                                  fuzzy_reading=fuzzy_reading, controller_timeout_s=controller_timeout_s)
    out = out or _default_out("analyse-", sc, kind, settings, aircraft)
    check_output_dir(out, force, ANALYSIS_FILES)  # every check before anything is made
    artefact = _checked_artefact(params_file, kind)
    design_scenario_of(sc)

    with OutputFolder(out, force, ANALYSIS_FILES) as folder:
        result = analyse(sc, band_rad_s=band_rad_s, injection_deg=injection_deg, identify=identify,
                         category=category, settings=settings,
                         gains=None if artefact is None else artefact.spec, progress=progress)
        _call(analysed)
        paths = folder.commit(lambda stage: write_analysis_files(result, stage, command))
    return AnalysisFiles(result, Path(out), paths, analysis_summary_text(result))


def default_iterations(optimiser: str) -> int | None:
    """The iterations ``optimiser`` (a name of :data:`OPTIMISERS`) runs by default, or None."""
    default = inspect.signature(OPTIMISERS[optimiser]).parameters.get("iterations")
    return default.default if default is not None and isinstance(default.default, int) else None


@dataclass
class TuneFiles:
    """A tuning on one scenario written into its folder (:func:`tune`)."""

    outcome: TuneOutcome
    name: str
    """KIND-OPTIMISER."""
    plant: str
    scenario: Scenario
    out: Path
    files: tuple


def tune(controller: str, optimiser: str, scenario: str | Scenario, *, plant: str | None = None,
         aircraft: str | None = None, objective: str | None = None, workers: int = 1, seed: int = 1,
         population: int | None = None, iterations: int | None = None, fuzzy_reading: str | None = None,
         fit_reading: str | None = None, out: Path | None = None, force: bool = False, command: str = "",
         start: Callable[[str, str], None] | None = None,
         progress: Callable[[str, int, int | None, float], None] | None = None,
         tuned: Callable[[], None] | None = None) -> TuneFiles:
    """Tune a controller on one scenario and write its artefact and convergence (``pitchlab tune --scenario``).

    Parameters
    ----------
    controller : str
        A tunable controller (:data:`BOUNDS`, or a user's with ``to_vector``, ``from_vector`` and ``bounds``).
    optimiser : str
        A name of :data:`OPTIMISERS`.
    scenario : str or Scenario
        The scenario tuned on.
    plant, aircraft, fuzzy_reading : str, optional
        As for :func:`fly` (None: the scenario's).
    objective : str, optional
        A name of :data:`OBJECTIVES`: ``fit`` (the appendix's RMSE against the teacher's recording:
        ``KIND-OPTIMISER``, the default for the built-ins) or ``flight`` (flight cost on the training
        seeds: ``KIND-OPTIMISER-flight``, the default for a user's kind).
    fit_reading : str, optional
        A fuzzy controller's fit reading (:data:`pitchlab.tuning.fit.FIT_READINGS`; default ``controller``).
    workers : int
        Worker processes (1: serial).
    seed : int
        The optimiser's seed.
    population, iterations : int, optional
        The optimiser's size and iterations (default: the thesis appendix's).
    out : Path, optional
        The output folder (default ``results/tune-KIND-OPTIMISER-PLANT[-AIRCRAFT]``).
    force : bool
        Overwrite results already in ``out``.
    command : str
        The command line recorded in the artefact.
    start : callable, optional
        ``start(stage, text)`` once every check has passed, before the design and the iterations.
    progress : callable, optional
        ``progress(stage, iteration, total, best_cost)`` after each iteration (total None: not known).
    tuned : callable, optional
        Called once the tuning is done, before the files are written.

    Returns
    -------
    TuneFiles
    """
    check_request(controller, optimiser, objective, workers, population, iterations, fit_reading)
    sc = _scenario(scenario, aircraft)
    plant = plant or sc.settings.get("plant", DEFAULT_PLANT)
    resolve_settings(sc, plant=plant, controller=controller, fuzzy_reading=fuzzy_reading)
    _check_aircraft_plant(plant, aircraft)
    name = tuned_name(controller, optimiser, objective)
    out = out or results_folder(f"tune-{name}-{_plant_name(plant)}{_aircraft_suffix(sc, aircraft)}")
    files = convergence_files(name)
    check_output_dir(out, force, files)  # every check before anything is made

    total = iterations or default_iterations(optimiser)
    stage = f"{name} on the {plant}"

    def write(folder):
        write_convergence(folder, name, outcome)
        write_json(folder / files[0], outcome.artefact)

    with OutputFolder(out, force, files) as folder:
        if start is not None:
            start(stage, f"{stage}: designing the untuned controller, then {total} iterations")
        report = None if progress is None else (lambda i, cost: progress(stage, i, total, cost))
        outcome = _tune(controller, optimiser, sc, plant=plant, objective=objective, workers=workers, seed=seed,
                        population=population, iterations=iterations, progress=report, command=command,
                        fuzzy_reading=fuzzy_reading, fit_reading=fit_reading)
        _call(tuned)
        folder.commit(write)
    return TuneFiles(outcome, name, plant, sc, Path(out), files)


@dataclass
class TuneSetFiles:
    """A tuning over a design set written into its folder (:func:`tune_over_set`)."""

    outcome: RobustOutcome
    name: str
    """The robust variant's name, KIND-OPTIMISER-robust."""
    design_set: DesignSet
    objective: str
    out: Path
    files: tuple
    checkpoint: Path


def tune_over_set(controller: str, optimiser: str, design_set: str | Path, *, objective: str = "mean",
                  plant: str | None = None, seed: int = 1, population: int | None = None,
                  iterations: int | None = None, executor: str = "local", workers: int = 1,
                  scheduler: str | None = None, scheduler_security: Path | None = None,
                  fuzzy_reading: str | None = None, out: Path | None = None, force: bool = False,
                  command: str = "", start: Callable[[str, str], None] | None = None,
                  progress: Callable[[str, int, int | None, float], None] | None = None,
                  tuned: Callable[[], None] | None = None) -> TuneSetFiles:
    """Tune a controller over a design set of flight conditions and judge it on the held-out set
    (``pitchlab tune --design-set``; :func:`pitchlab.tuning.robust.tune_over_set`).

    Parameters
    ----------
    controller, optimiser, seed, population, iterations, fuzzy_reading, force, command, start, progress, tuned :
        As for :func:`tune`.
    design_set : str or Path
        A design set's TOML file or bundled name.
    objective : str
        A name of :data:`SET_OBJECTIVES`: ``mean`` (the weighted mean of the conditions' costs
        relative to the untuned controller) or ``worst`` (the largest).
    plant : str, optional
        The design set's plant (None: its own).
    executor : {"local", "dask"}
        Where the flights are flown (the result does not depend on it).
    workers : int
        Local processes, or a dask LocalCluster's workers.
    scheduler, scheduler_security :
        A dask scheduler's address and, for ``tls://``, the client's security TOML.
    out : Path, optional
        The output folder (default ``results/tune-KIND-OPTIMISER-robust-PLANT``); its checkpoint
        is kept there and resumed from.

    Returns
    -------
    TuneSetFiles
    """
    check_set_request(controller, optimiser, objective, population, iterations, executor, workers, scheduler,
                      scheduler_security)
    ds = load_design_set(design_set, plant=plant)
    check_constraints(tunable_kind(controller), ds.constraints, ds.plant)
    name = variant_name(controller, optimiser)
    out = out or results_folder(f"tune-{name}-{_plant_name(ds.plant)}")
    files = set_files(name)
    check_output_dir(out, force, files)  # every check before anything is made
    total = optimiser_options(optimiser, population, iterations)["iterations"]
    stage = f"{name} on the {ds.plant}"
    held = Path(out) / checkpoint_name(name)

    def write(folder):
        write_convergence(folder, name, outcome)
        write_set_tables(folder, name, outcome)
        write_json(folder / files[0], outcome.artefact)

    with OutputFolder(out, force, files) as folder:
        if start is not None:
            resumed = " (resuming from its checkpoint)" if held.is_file() else ""
            start(stage, f"{stage}: {len(ds.conditions)} design conditions, "
                         f"{ds.n_design_flights} flights per candidate, {total} iterations{resumed}")
        report = None if progress is None else (lambda i, cost: progress(stage, i, total, cost))
        outcome = _tune_over_set(controller, optimiser, ds, objective=objective, seed=seed,
                                 population=population, iterations=iterations, executor=executor,
                                 workers=workers, scheduler=scheduler, security=scheduler_security,
                                 checkpoint_dir=out, progress=report, command=command,
                                 fuzzy_reading=fuzzy_reading, plant=plant)
        _call(tuned)
        folder.commit(write)
    return TuneSetFiles(outcome, name, ds, objective, Path(out), files, held)


ANFIS_FILES = ("anfis.json", "anfis_training_data.csv")
"""What ``pitchlab train-anfis`` writes."""


@dataclass
class AnfisFiles:
    """A trained ANFIS written into its folder (:func:`train_anfis`)."""

    artefact: dict
    data: object
    """The teacher's :class:`pitchlab.tuning.training.TrainingData`."""
    plant: str
    scenario: Scenario
    out: Path
    paths: list[Path] = field(default_factory=list)


def train_anfis(scenario: str | Scenario = "thesis_12p5deg_aircraft", *, plant: str | None = None,
                aircraft: str | None = None, seed: int = 1, fuzzy_reading: str | None = None,
                out: Path | None = None, force: bool = False, command: str = "",
                step: Callable[[int, int, str], None] | None = None,
                progress: Callable[[str, float], None] | None = None,
                trained: Callable[[], None] | None = None) -> AnfisFiles:
    """Train the ANFIS on a fuzzy-PID teacher's flight and write anfis.json and its training data
    (``pitchlab train-anfis``).

    Parameters
    ----------
    scenario : str or Scenario
        The scenario the teacher flies.
    plant, aircraft, fuzzy_reading : str, optional
        As for :func:`fly` (None: the scenario's); ``fuzzy_reading`` is the teacher's.
    seed : int
        Seed of the teacher's flight, the 90/10 split and the training.
    out : Path, optional
        The output folder (default ``results/train-anfis-PLANT[-AIRCRAFT]``).
    force : bool
        Overwrite results already in ``out``.
    command : str
        The command line recorded in the artefact.
    step : callable, optional
        ``step(n, total, detail)`` at each of :data:`TRAIN_STEPS`.
    progress : callable, optional
        ``progress(stage, fraction)`` while the teacher's Ziegler-Nichols search runs, as :func:`fly`'s.
    trained : callable, optional
        Called once the training is done, before the files are written.

    Returns
    -------
    AnfisFiles
        The artefact (RMSEs in V), the training data, and where they were written.
    """
    sc = _scenario(scenario, aircraft)
    settings = resolve_settings(sc, plant=plant, controller="fuzzy-pid", fuzzy_reading=fuzzy_reading)
    _check_aircraft_plant(settings.plant, aircraft)
    out = Path(out or results_folder(f"train-anfis-{_plant_name(settings.plant)}{_aircraft_suffix(sc, aircraft)}"))
    check_output_dir(out, force, ANFIS_FILES)  # every check before anything is made

    with OutputFolder(out, force, ANFIS_FILES) as folder:
        artefact, data = train_anfis_artefact(sc, settings, seed=seed, command=command, step=step,
                                              zn_progress=_zn_stage_progress(progress))
        _call(trained)

        def write(stage):
            write_training_data(stage / "anfis_training_data.csv", data)
            write_json(stage / "anfis.json", artefact)

        folder.commit(write)
    return AnfisFiles(artefact, data, settings.plant, sc, out, [out / name for name in ANFIS_FILES])


def characterise_gyro(design: Path | None, out: Path, *, force: bool = False,
                      progress: Callable[[str, float], None] | None = None):
    """The thesis's Chapter 3 study of the MEMS gyroscope, written into ``out`` (``pitchlab gyro characterise``).

    Parameters
    ----------
    design : Path, optional
        A design JSON (GyroDesign fields, SI units); None: the shipped design.
    out : Path
        The output folder.
    force : bool
        Overwrite results already in ``out``.
    progress : callable, optional
        ``progress(stage, fraction)``.

    Returns
    -------
    pandas.DataFrame
        The summary table (also written as summary.csv).
    """
    return run_characterisation(str(design) if design else None, out, force=force, progress=progress)


def compare(scenarios=(), *, controllers="thesis", aircraft=None, workers: int | None = None,
            **options) -> CampaignResult:
    """Fly a comparison campaign and write its tables and report (``pitchlab compare``;
    :func:`pitchlab.campaign.compare`, whose keyword options ``options`` are).

    Parameters
    ----------
    scenarios : sequence of str
        Scenario or sweep names or files (empty: the thesis's two cases on both plants).
    controllers : str or sequence of str
        ``"thesis"`` (the eleven: the five and the six fit-made variants), ``"all"`` (those and the six
        flight-tuned, ``KIND-OPTIMISER-flight``), a comma-separated list, or a list of names.
    aircraft : str or sequence of str, optional
        Aircraft profiles every aircraft case is also flown on (``"a,b,c"`` or a list).
    workers : int, optional
        Worker processes (at least 1; default 2; with a scheduler: ignored).
    **options :
        ``plant``, ``seeds``, ``seed``, ``executor``, ``scheduler``, ``scheduler_security``,
        ``out``, ``gyro_preset``, ``noise``, ``fuzzy_reading``, ``metric_set``, ``progress``
        (``progress(line)``), ``command``, ``analyse``, ``controller_timeout_s``, ``svg``.

    Returns
    -------
    CampaignResult
    """
    if isinstance(controllers, str):
        controllers = parse_controllers(controllers)
    if workers is not None and workers < 1:
        raise PitchlabError(f"--workers {workers}: must be at least 1")
    if isinstance(aircraft, str):
        names = [n.strip() for n in aircraft.split(",") if n.strip()]
        if not names:
            raise PitchlabError("--aircraft is empty; give profile names, e.g. c172x,c310,J3Cub")
        aircraft = names
    return _compare(list(scenarios) or THESIS_SCENARIOS, controllers=controllers, workers=workers,
                    aircraft=aircraft, **options)


def export(campaign: Path, fmt: str, runs: str | None = None, out: Path | None = None,
           force: bool = False) -> list[Path]:
    """Write a campaign's run histories as csv, parquet or mat files (``pitchlab export``).

    Parameters
    ----------
    campaign : Path
        A folder ``pitchlab compare --out`` wrote.
    fmt : {"csv", "parquet", "mat"}
        The format.
    runs : str, optional
        A glob on the run id or comma-separated key=value pairs (default: every run).
    out : Path, optional
        The output folder (default ``CAMPAIGN/export-FORMAT``).
    force : bool
        Overwrite files already in ``out``.

    Returns
    -------
    list of Path
        The files written.
    """
    return export_campaign(campaign, fmt, runs, out, force)


@dataclass
class Listing:
    """What ``pitchlab list`` names: (name, description) pairs, and name lists.

    A description of something that does not load is ``(does not load: REASON)``.
    """

    scenarios: list[tuple[str, str]]
    sweeps: list[tuple[str, str]]
    design_sets: list[tuple[str, str]]
    controllers: list[tuple[str, str]]
    """(name, a note on the artefact it needs, or "")."""
    plants: tuple
    aircraft: list[tuple[str, str]]
    gyro_presets: tuple
    search_path: list[tuple[str, str]] = field(default_factory=list)
    """(folder, origin) of the data roots in the order names are looked up; an entry found in a
    user's folder has ``[from FOLDER]`` at the end of its description."""


def _described(origins: dict, describe) -> list[tuple[str, str]]:
    """(name, its description) or (name, ``(does not load: REASON)``), sorted by name, for each
    ``name -> (path, origin)``; an entry of a user's folder says which. One entry that does not
    load never stops the listing; a reason that is not a PitchlabError is shown with its type."""
    out = []
    for name in sorted(origins):
        try:
            text = describe(name)
        except PitchlabError as exc:
            text = f"(does not load: {' '.join(str(exc).split())})"
        except Exception as exc:  # shown, with its type, not swallowed: the listing goes on
            text = f"(does not load: {type(exc).__name__}: {' '.join(str(exc).split())[:300]})"
        origin = origins[name][1]
        out.append((name, text if origin == BUNDLED else f"{text} [from {origin}]"))
    return out


def init_folder(folder: Path) -> list[Path]:
    """``pitchlab init DIR``: a starting folder of an example scenario, aircraft profile and
    controller with a README (:func:`pitchlab.outputs.starter.make_starter_folder`); returns the
    files written. PitchlabError, before anything is written, for a folder that is not new or empty."""
    return make_starter_folder(folder)


def list_entries() -> Listing:
    """The scenarios, sweeps and design sets, the controllers, plants, aircraft profiles and gyro
    presets, with a line on each and the user's folder each came from (``pitchlab list``).

    Returns
    -------
    Listing
    """
    def sweep_line(name):
        points = load_sweep(sweep_origins()[name][0])
        return f"{len(points)} points: {points[0].description}"

    def design_set_line(name):
        ds = load_design_set(name)
        return f"{len(ds.conditions)} conditions, {len(ds.heldout)} held out: {ds.description}"

    return Listing(scenarios=_described(scenario_origins(), lambda n: load_scenario(n).description),
                   sweeps=_described(sweep_origins(), sweep_line),
                   design_sets=_described(design_set_origins(), design_set_line),
                   controllers=[(name, _artefact_note(name)) for name in CONTROLLERS + entry_point_names()],
                   plants=tuple(PLANTS),
                   aircraft=_described(profile_origins(), lambda n: load_profile(n).description),
                   gyro_presets=tuple(GYRO_PRESETS),
                   search_path=[(str(folder), origin) for folder, origin in data_roots()])


def _artefact_note(name: str) -> str:
    """Whether controller ``name`` flies from an artefact, and whether one is shipped for the
    bench and for the default aircraft ("" when it needs none)."""
    try:
        kind = controller_kind(name)
    except PitchlabError as exc:
        return f"(does not load: {exc})"
    if not kind.needs_artefact:
        return ""
    shipped, missing = [], []
    for plant in PLANTS:
        try:
            (shipped if default_artefact_path(kind.name, plant, None, None).is_file() else missing).append(plant)
        except (PitchlabError, OSError):
            missing.append(plant)
    def label(p):  # an aircraft plant's artefacts are the default profile's
        return f"default {p}" if plant_kind(p).has_aircraft else p

    shipped, missing = [label(p) for p in shipped], [label(p) for p in missing]
    if not missing:
        return f"(needs an artefact: shipped for the {' and the '.join(shipped)})"
    if not shipped:
        return "(needs an artefact: none shipped)"
    return f"(needs an artefact: shipped for the {' and the '.join(shipped)}, none for the {' and the '.join(missing)})"
