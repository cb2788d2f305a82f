"""The command line: a thin layer over :mod:`pitchlab.api`.

    pitchlab fly [SCENARIO] [--controller pi|pid|exec:COMMAND|tcp://HOST:PORT] [--plant aircraft|bench] [--seed N]
                 [--gyro-preset NAME] [--gyro-placement feedback|reference]
                 [--controller-rate-hz HZ] [--fuzzy-reading NAME] [--metric-set matlab|python-control]
                 [--out DIR] [--force] [--no-cache]
    pitchlab tune --controller fuzzy-pi|fuzzy-pid|anfis --optimiser pso|fpa|ga --scenario S
                  [--plant aircraft|bench] [--objective flight|fit] [--workers N] [--seed N]
                  [--population N] [--iterations N] [--out DIR] [--force]
    pitchlab tune --controller ... --optimiser ... --design-set FILE [--objective mean|worst]
                  [--executor local|dask] [--scheduler ADDRESS] [--scheduler-security FILE] ...
    pitchlab train-anfis [--scenario S] [--plant aircraft|bench] [--seed N] [--out DIR] [--force]
    pitchlab compare [SCENARIO ...] [--controllers all|LIST] [--plant aircraft|bench] [--seeds N]
                     [--seed N] [--noise per-case|shared] [--fuzzy-reading NAME]
                     [--metric-set matlab|python-control] [--executor local|dask] [--analyse] [--svg]
                     [--scheduler ADDRESS] [--scheduler-security FILE] [--workers N] [--out DIR]
    pitchlab analyse [SCENARIO] [--controller NAME] [--plant aircraft|bench] [--band LOW,HIGH]
                     [--injection-deg DEG] [--category A|B|C] [--linear-only] [--out DIR] [--force]
    pitchlab fly ... [--realtime [FACTOR]] [--flightgear HOST:PORT]
    pitchlab sitl [SCENARIO] --ardupilot [--port 9002] [--bind ADDRESS] [--realtime [FACTOR]]
                  [--flightgear HOST:PORT] [--out DIR] [--force]
    pitchlab replay RUN_DIR --flightgear HOST:PORT [--speed X]
    pitchlab list
    pitchlab --version | pitchlab COMMAND --help

The commands that design controllers (fly, tune, train-anfis, compare, analyse) take a
Ziegler-Nichols search from the design cache when it holds it; ``--no-cache`` flies it.

Progress goes to stderr by one convention (:mod:`pitchlab.core.progress`): a line rewritten in place
on a terminal, plain lines in a log (at most one every 10 s, and the last); results to stdout.

Exit status: 0 done; 1 a flight that ends in trouble (its history is written up to the
trouble); 2 bad input or a failed precondition (one line on stderr, nothing written: every
check comes before the output folder is made, and an output folder another run is writing
into is refused); 3 an input/output failure such as a full disk (one line; the result set
is written into a staging folder and swapped in at once, so nothing half-written is kept,
:mod:`pitchlab.outputs.outdir`); 130 interrupted (Ctrl-C: one line, worker processes stay quiet).
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import signal
import sys
import tomllib
from multiprocessing import parent_process
from pathlib import Path



def _interrupted_while_starting(signum, frame) -> None:
    """Ctrl-C while the modules below load (a few seconds on a loaded machine): the same one
    line and status as an interrupt later, with no traceback."""
    print("pitchlab: interrupted", file=sys.stderr)
    os._exit(130)


if parent_process() is None and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    signal.signal(signal.SIGINT, _interrupted_while_starting)  # the command's process only: workers stay quiet

from pitchlab.core.blas import default_single_threaded  # noqa: E402

default_single_threaded()  # before numpy loads (pitchlab.core.blas)

from pitchlab.core.cache import NO_CACHE_ENV, disable_cache, restore_cache  # noqa: E402
from pitchlab.core.errors import PitchlabError  # noqa: E402
from pitchlab.core.paths import PATH_VARIABLE  # noqa: E402
from pitchlab.core.progress import ProgressLine  # noqa: E402
from pitchlab import __version__, api  # noqa: E402
from pitchlab.api import (BOUNDS, CLAIMS_METRIC_SET, CONTROLLERS, DEFAULT_NOISE, FIT_READINGS, HISTORY_FORMATS,  # noqa: E402
                          METRIC_SETS, NOISE_MODES, OBJECTIVES, OPTIMISERS, PLACEMENTS, PLANTS, READINGS,
                          SET_OBJECTIVES, SUMMARY_METRIC_SET)
from pitchlab.api import GYRO_PRESETS as PRESETS  # noqa: E402

if signal.getsignal(signal.SIGINT) is _interrupted_while_starting:
    signal.signal(signal.SIGINT, signal.default_int_handler)  # from here on, KeyboardInterrupt: main() reports it

DEFAULT_SCENARIO = "thesis_12p5deg_aircraft"
EXIT_TROUBLE = 1
EXIT_BAD_INPUT = 2
EXIT_IO = 3
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise PitchlabError(message)


PLANT_METAVAR = "|".join(PLANTS) + "|module:Class|file.py:Class"
"""--plant: a built-in plant, an entry point's name, or a user's plant kind (pitchlab.plants.plant_kind)."""


def _plant(text: str) -> str:
    """--plant: a user's plant reference that does not load is refused with its reason, in one line."""
    try:
        api.plant_kind(text)
    except PitchlabError as exc:
        if ":" in text:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be a positive finite number")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must not be negative")
    return value


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: give a port 0-65535 (0: any free port)")
    return int(text)


def _count(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number of at least 1")
    return int(text)


def _add_realtime(parser) -> None:
    parser.add_argument("--realtime", nargs="?", const=1.0, type=_finite_float, metavar="FACTOR",
                        help="pace frames to the wall clock, FACTOR times real time (default 1); missed "
                             "deadlines are counted (metrics.json: realtime)")


def _add_flight_options(parser, verb: str, presets, placements) -> None:
    """The options of one flight's condition, shared by ``fly`` and ``analyse``."""
    parser.add_argument("--aircraft", help=f"{verb} on this aircraft profile (aircraft/NAME/pitchlab.toml) at its "
                                           "own equivalent of the scenario's condition (default: the scenario's)")
    parser.add_argument("--seed", type=_seed, help="seed of every random draw (default: the scenario's, else 1)")
    parser.add_argument("--gyro-preset", choices=tuple(presets), help="gyro fault severity (default thesis)")
    parser.add_argument("--gyro-placement", choices=placements, help="feedback (aircraft default) or reference (thesis)")
    parser.add_argument("--controller-rate-hz", type=_finite_float,
                        help="controller update rate, Hz (default: every frame)")
    _add_timeout_option(parser)


def _add_timeout_option(parser) -> None:
    parser.add_argument("--controller-timeout-s", type=_finite_float, metavar="S",
                        help="an external controller's (exec:, tcp://) reply deadline per frame, s (default 5)")


def _no_cache_option(parser) -> None:
    parser.add_argument("--no-cache", action="store_true",
                        help="fly every Ziegler-Nichols search, neither reading nor writing the design cache "
                             "(docs/usage.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pitchlab", description="Aircraft pitch-autopilot testbed (the thesis's channel in JSBSim).")
    parser.add_argument("--version", action="version", version=f"pitchlab {__version__}",
                        help="print pitchlab's version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fly = sub.add_parser("fly", help="fly a scenario and write its time history, metrics and plot")
    fly.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                     help=f"bundled scenario name or path to a script (default {DEFAULT_SCENARIO})")
    fly.add_argument("--controller", metavar="NAME|module:Class|file.py:Class",
                     help=f"pitch controller: {', '.join(CONTROLLERS)}, an entry point's name, or a user's "
                          "controller class (default: the scenario's, else pid)")
    fly.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR, help="aircraft (JSBSim) or bench (the thesis's servo loop)")
    _add_flight_options(fly, "fly", PRESETS, PLACEMENTS)
    fly.add_argument("--fuzzy-reading", choices=tuple(READINGS),
                     help="how the untuned fuzzy controllers read their rule tables (default: the scenario's, "
                          "else the package's; artefacts carry their own)")
    fly.add_argument("--metric-set", choices=tuple(METRIC_SETS), default=SUMMARY_METRIC_SET,
                     help=f"the metric set the printed summary leads with (default {SUMMARY_METRIC_SET}); "
                          "metrics.json holds every set")
    fly.add_argument("--out", type=Path, help="output folder (default results/SCENARIO-CONTROLLER-PLANT)")
    fly.add_argument("--params", type=Path, help="fly this artefact (JSON) instead of the shipped one")
    fly.add_argument("--force", action="store_true", help="overwrite results already in the output folder")
    fly.add_argument("--history-format", type=_history_formats, default=("csv",), metavar="csv,parquet,mat",
                     help="the history's formats, comma-separated: history.csv is always written, history.parquet "
                          "and history.mat as asked (default csv)")
    _add_realtime(fly)
    fly.add_argument("--flightgear", metavar="HOST:PORT",
                     help="stream the flight to FlightGear's native-FDM input (fgfs --native-fdm=socket,in,60,,PORT,udp)")

    sitl = sub.add_parser("sitl", help="be ArduPilot SITL's physics backend (JSON protocol, UDP, lockstep)")
    sitl.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                      help=f"scenario whose aircraft, condition and gyro faults are flown (default {DEFAULT_SCENARIO})")
    sitl.add_argument("--ardupilot", action="store_true", required=True,
                      help="ArduPilot's JSON SITL backend (sim_vehicle.py -v ArduPlane --model JSON:127.0.0.1)")
    sitl.add_argument("--port", type=_port, default=api.SITL_PORT, help=f"UDP port (default {api.SITL_PORT}; 0: any)")
    sitl.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                      help="address to listen on (default 127.0.0.1; another lets that network fly the aircraft)")
    sitl.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR, help="an aircraft plant")
    sitl.add_argument("--aircraft", help="aircraft profile (default: the scenario's)")
    sitl.add_argument("--gyro-preset", choices=tuple(PRESETS), help="gyro fault severity (default thesis)")
    sitl.add_argument("--seed", type=_seed, help="seed of every random draw (default: the scenario's, else 1)")
    sitl.add_argument("--max-frames", type=_count, help="stop after this many frames (default: serve until Ctrl-C)")
    sitl.add_argument("--idle-timeout", type=_finite_float, metavar="S",
                      help="stop when no packet came for S seconds (default: wait)")
    _add_realtime(sitl)
    sitl.add_argument("--flightgear", metavar="HOST:PORT", help="stream the flight to FlightGear's native-FDM input")
    sitl.add_argument("--out", type=Path, help="write the session's history.csv and sitl.json here when serving ends")
    sitl.add_argument("--force", action="store_true", help="overwrite results already in the output folder")

    replay = sub.add_parser("replay", help="replay a stored flight to FlightGear at the wall clock")
    replay.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder pitchlab fly wrote (history.csv)")
    replay.add_argument("--flightgear", required=True, metavar="HOST:PORT", help="FlightGear's native-FDM input")
    replay.add_argument("--speed", type=_finite_float, default=1.0, help="times the wall clock (default 1)")
    replay.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS", help="address to send from (default 127.0.0.1)")

    tune = sub.add_parser("tune", help="tune fuzzy-PI, fuzzy-PID or ANFIS with PSO, FPA or GA")
    tune.add_argument("--controller", required=True, metavar="NAME|module:Class|file.py:Class",
                      help=f"a tunable controller: {', '.join(BOUNDS)}, or a user's with to_vector, from_vector "
                           "and bounds")
    tune.add_argument("--optimiser", required=True, choices=tuple(OPTIMISERS),
                      help="the optimiser: pso (particle swarm), fpa (flower pollination) or ga (genetic)")
    tune.add_argument("--scenario", help="bundled scenario name or path to tune on (or --design-set)")
    tune.add_argument("--design-set", metavar="FILE",
                      help="tune over a design set of flight conditions (a TOML file or bundled name, e.g. "
                           "design_envelope) and judge the result on its held-out set: the robust variant, "
                           "KIND-OPTIMISER-robust (docs/tuning_robust.md)")
    tune.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR,
                      help="aircraft (JSBSim) or bench (the thesis's servo loop) (default: the scenario's)")
    tune.add_argument("--aircraft", help="tune on this aircraft profile, at its own equivalent of the scenario's "
                                          "condition (default: the scenario's)")
    tune.add_argument("--objective", choices=OBJECTIVES + SET_OBJECTIVES,
                      help="fit (default with --scenario for the built-ins): the RMSE of a fit to the fuzzy-PID "
                           "teacher's recording of the scenario (the thesis appendix's), writing KIND-OPTIMISER; "
                           "flight (a user's controller's default): the cost of flights on the training seeds, "
                           "writing KIND-OPTIMISER-flight; with --design-set, mean (default): the weighted mean of "
                           "the conditions' costs relative to the untuned controller, or worst: the largest (minimax)")
    tune.add_argument("--fit-reading", choices=tuple(FIT_READINGS),
                      help="with --objective fit, a fuzzy controller's fitted output: controller (default: the "
                           "whole controller replayed on the recorded errors) or first-output (its first rule "
                           "table's proportional term)")
    tune.add_argument("--workers", type=_seed, default=1, help="worker processes (default 1: serial)")
    tune.add_argument("--executor", choices=("local", "dask"),
                      help="with --design-set: where the flights are flown, local processes (default) or dask "
                           "(a LocalCluster of --workers, or --scheduler); the result does not depend on it")
    tune.add_argument("--scheduler", help="with --executor dask: a scheduler address, e.g. tcp://host:8786")
    tune.add_argument("--scheduler-security", type=Path, metavar="FILE",
                      help="with a tls:// --scheduler: the client's CA, certificate and key (docs/campaigns.md)")
    tune.add_argument("--seed", type=_seed, default=1, help="optimiser seed (default 1)")
    tune.add_argument("--population", type=_seed, help="swarm/flowers/individuals (default: the thesis appendix's)")
    tune.add_argument("--iterations", type=_seed, help="iterations (default: the thesis appendix's)")
    tune.add_argument("--out", type=Path, help="output folder (default results/tune-CONTROLLER-OPTIMISER-PLANT)")
    tune.add_argument("--fuzzy-reading", choices=tuple(READINGS),
                      help="how the fuzzy controllers read their rule tables (default: the scenario's, else normalised)")
    tune.add_argument("--force", action="store_true", help="overwrite results already in the output folder")

    train = sub.add_parser("train-anfis", help="train the ANFIS on a fuzzy-PID teacher's flight (anfis12_5)")
    train.add_argument("--scenario", default="thesis_12p5deg_aircraft",
                       help="bundled scenario name or path the teacher flies (default thesis_12p5deg_aircraft)")
    train.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR,
                       help="aircraft (JSBSim) or bench (the thesis's servo loop) (default: the scenario's)")
    train.add_argument("--aircraft", help="train on this aircraft profile's flight (default: the scenario's)")
    train.add_argument("--seed", type=_seed, default=1,
                       help="seed of the teacher's flight, the 90/10 split and the training (default 1)")
    train.add_argument("--fuzzy-reading", choices=tuple(READINGS),
                       help="the fuzzy-PID teacher's reading of its rule tables (default: the scenario's, else normalised)")
    train.add_argument("--out", type=Path, help="output folder (default results/train-anfis-PLANT)")
    train.add_argument("--force", action="store_true", help="overwrite results already in the output folder")
    compare = sub.add_parser("compare", help="compare controllers over scenarios, sweeps and seeds: tables and an HTML report")
    compare.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                         help="scenario or sweep names or files (default: the thesis's two cases on both plants)")
    compare.add_argument("--controllers", default="thesis",
                         help="thesis (default: the five and the six fit-made variants), all (those and the six "
                              "flight-tuned, KIND-OPTIMISER-flight) or a comma-separated list")
    compare.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR, help="fly every scenario on this plant (default: each scenario's own)")
    compare.add_argument("--aircraft", metavar="A,B,C",
                         help="fly every aircraft case on each of these profiles (aircraft/NAME/pitchlab.toml), "
                              "as cases of their own, CASE@NAME; the report compares them")
    compare.add_argument("--seeds", type=_seed, default=5, help="noise seeds per case (default 5)")
    compare.add_argument("--seed", type=_seed, default=1, help="campaign seed; every run's seed derives from it (default 1)")
    compare.add_argument("--executor", choices=("local", "dask"), default="local",
                         help="local process pool (default) or dask.distributed")
    compare.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://host:8786 (default: a LocalCluster)")
    compare.add_argument("--scheduler-security", type=Path, metavar="FILE",
                         help="for a tls:// scheduler: a TOML file with ca_file, cert and key (PEM paths)")
    compare.add_argument("--workers", type=_seed, help="worker processes (default 2; with --scheduler: ignored)")
    compare.add_argument("--gyro-preset", choices=tuple(PRESETS), help="gyro preset for every run (default thesis)")
    compare.add_argument("--noise", choices=tuple(NOISE_MODES), default=DEFAULT_NOISE,
                         help="per-case: each case of a seed its own noise (default); shared: the cases of a "
                              "plant and seed share one noise realisation")
    compare.add_argument("--fuzzy-reading", choices=tuple(READINGS),
                         help="how the untuned fuzzy controllers read their rule tables (default: each scenario's)")
    compare.add_argument("--metric-set", choices=tuple(METRIC_SETS), default=CLAIMS_METRIC_SET,
                         help=f"the metric set of the report's headline tables and the claims "
                              f"(default {CLAIMS_METRIC_SET}); the tables hold every set")
    _add_timeout_option(compare)
    compare.add_argument("--analyse", action="store_true",
                         help="also the linear margins, bandwidth and Level of every controller on every case "
                              "(analysis.csv, a section of the report)")
    compare.add_argument("--svg", action="store_true",
                         help="also each figure as an SVG in svg/ (the PNGs are always written)")
    compare.add_argument("--out", type=Path, default=Path("results") / "compare",
                         help="campaign folder (default results/compare); rerun the same command to resume")
    for designing in (fly, tune, train, compare):
        _no_cache_option(designing)
    analyse = sub.add_parser("analyse", help="stability margins, bandwidth and handling qualities of a controller "
                                             "at a scenario's trim: linear, and measured in the nonlinear loop")
    analyse.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                         help=f"bundled scenario name or path; its trim is the operating point (default {DEFAULT_SCENARIO})")
    analyse.add_argument("--controller", metavar="NAME|module:Class|file.py:Class",
                         help=f"pitch controller: {', '.join(CONTROLLERS)} (default: the scenario's, else pid)")
    analyse.add_argument("--plant", choices=PLANTS, type=_plant, metavar=PLANT_METAVAR, help="aircraft (JSBSim; margins, modes and Level) or bench "
                                                         "(the servo loop's margins and bandwidth)")
    _add_flight_options(analyse, "analyse", PRESETS, PLACEMENTS)
    analyse.add_argument("--fuzzy-reading", choices=tuple(READINGS), help="how the untuned fuzzy controllers read "
                                                                          "their rule tables")
    analyse.add_argument("--params", type=Path, help="analyse this artefact (JSON) instead of the shipped one")
    analyse.add_argument("--band", type=_band, metavar="LOW,HIGH",
                         help="identification band, rad/s (default: a decade below the crossover to five times it)")
    analyse.add_argument("--injection-deg", type=_finite_float, default=0.2,
                         help="RMS servo deflection the injections aim at, deg (default 0.2)")
    analyse.add_argument("--category", choices=("A", "B", "C"), default="A",
                         help="flight-phase category of the Level (default A, precise tracking)")
    analyse.add_argument("--linear-only", action="store_true", help="skip the identification in the nonlinear loop")
    analyse.add_argument("--out", type=Path, help="output folder (default results/analyse-SCENARIO-CONTROLLER-PLANT)")
    analyse.add_argument("--force", action="store_true", help="overwrite results already in the output folder")
    _no_cache_option(analyse)
    gyro = sub.add_parser("gyro", help="the MEMS gyroscope on its own")
    gyro_sub = gyro.add_subparsers(dest="gyro_command", required=True, parser_class=_Parser)
    characterise = gyro_sub.add_parser("characterise", help="the thesis's Chapter 3 study of the gyroscope")
    characterise.add_argument("--design", type=Path, help="design JSON (GyroDesign fields, SI); default the shipped design")
    characterise.add_argument("--out", type=Path, default=Path("results") / "gyro", help="output folder (default results/gyro)")
    characterise.add_argument("--force", action="store_true", help="overwrite results already in the output folder")
    export = sub.add_parser("export", help="write a campaign's run histories as CSV, Parquet or MATLAB .mat files")
    export.add_argument("campaign", type=Path, metavar="CAMPAIGN_DIR", help="a folder pitchlab compare --out wrote")
    export.add_argument("--format", required=True, metavar="csv|parquet|mat",
                        help="csv: a RUN_ID.csv per run (fly's history.csv columns); parquet: one history.parquet; "
                             "mat: a RUN_ID.mat per run")
    export.add_argument("--runs", metavar="FILTER",
                        help="a glob on the run id (aircraft--*--pi--*) or key=value pairs, comma-separated, of "
                             "plant, case, controller, condition, seed_index, status (default: every run)")
    export.add_argument("--out", type=Path, help="output folder (default CAMPAIGN_DIR/export-FORMAT)")
    export.add_argument("--force", action="store_true", help="overwrite files already in the output folder")
    sub.add_parser("list", help="name the scenarios, controllers, plants and gyro presets, and where each comes from")
    init = sub.add_parser("init", help="make a starting folder: an example scenario, aircraft profile and controller")
    init.add_argument("folder", type=Path, metavar="DIR", help="a new or empty folder (its parent must exist)")
    for command in sub.choices.values():
        command.add_argument("--path", action="append", type=Path, metavar="DIR",
                             help=f"a folder of your own aircraft/ and scenarios/, searched before the bundled ones "
                                  f"(repeatable; also ${PATH_VARIABLE})")
    return parser


ZN_STAGE = "Ziegler-Nichols search"


def _stage_progress(progress):
    """A ``progress(stage, fraction)`` callback (:func:`pitchlab.api.fly`, the gyro study) shown
    on ``progress`` (a :class:`pitchlab.core.progress.ProgressLine`). The Ziegler-Nichols search,
    whose length is not known in advance, is shown as its trial count and the time spent, with
    no percentage."""

    def report(stage: str, fraction: float) -> None:
        if stage.startswith("Ziegler-Nichols trial "):  # "Ziegler-Nichols trial N, Kc X"
            head, _, detail = stage.partition(", ")
            try:
                trial = int(head.split()[-1])
            except ValueError:
                trial = 0
            progress.count(ZN_STAGE, trial, None, unit="trial", detail=detail)
        else:
            progress.fraction(stage, fraction)

    return report


def cmd_fly(args) -> int:
    with ProgressLine(sys.stderr) as progress:
        written = api.fly_to_folder(args.scenario, out=args.out, force=args.force, plant=args.plant,
                                    aircraft=args.aircraft, controller=args.controller,
                                    gyro_preset=args.gyro_preset, gyro_placement=args.gyro_placement,
                                    seed=args.seed, controller_rate_hz=args.controller_rate_hz,
                                    fuzzy_reading=args.fuzzy_reading, params_file=args.params,
                                    history_formats=args.history_format, metric_set=args.metric_set,
                                    progress=_stage_progress(progress), flown=progress.close,
                                    realtime=args.realtime, flightgear=args.flightgear,
                                    controller_timeout_s=args.controller_timeout_s)
    print(written.summary)
    paced = written.flight.run.meta.get("realtime")
    if paced is not None:
        print(f"  realtime      x{paced['factor']:g}: {paced['overruns']} of {paced['frames']} frames missed their "
              f"deadline (worst {paced['max_late_s'] * 1000:.1f} ms late)")
    print(f"  wrote         {', '.join(str(p) for p in written.paths)}")
    return 0 if written.ok else EXIT_TROUBLE


def cmd_sitl(args) -> int:
    def log(line: str) -> None:
        print(f"pitchlab sitl: {line}", file=sys.stderr, flush=True)

    def ready(address) -> None:
        log(f"listening on UDP {address[0]}:{address[1]}; start ArduPilot with --model JSON:{address[0]}")

    result = api.sitl(args.scenario, port=args.port, host=args.bind, plant=args.plant, aircraft=args.aircraft,
                      gyro_preset=args.gyro_preset, seed=args.seed, realtime=args.realtime,
                      flightgear=args.flightgear, log=log,
                      max_frames=args.max_frames, idle_timeout_s=args.idle_timeout, ready=ready,
                      out=args.out, force=args.force)
    print(json.dumps(result, sort_keys=True))
    return 0


def cmd_replay(args) -> int:
    result = api.replay(args.run_dir, args.flightgear, speed=args.speed, bind=args.bind)
    paced = result["realtime"]
    print(f"sent {result['packets']} packets ({result['rows']} rows, every {result['every']}) to {args.flightgear}; "
          f"{paced['overruns']} late")
    return 0


def _band(text: str) -> tuple[float, float]:
    """``--band LOW,HIGH``: two positive numbers, rad/s, low below high."""
    parts = [p.strip() for p in text.split(",")]
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give LOW,HIGH in rad/s, e.g. 0.3,20") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise argparse.ArgumentTypeError(f"{text!r}: need 0 < LOW < HIGH (rad/s)")
    return low, high


def cmd_analyse(args, argv=None) -> int:
    with ProgressLine(sys.stderr) as progress:
        def analysed():
            progress.show("writing", "writing the files and figures")
            progress.close()

        written = api.analyse_to_folder(args.scenario, out=args.out, force=args.force, plant=args.plant,
                                        aircraft=args.aircraft, controller=args.controller,
                                        gyro_preset=args.gyro_preset, gyro_placement=args.gyro_placement,
                                        seed=args.seed, controller_rate_hz=args.controller_rate_hz,
                                        fuzzy_reading=args.fuzzy_reading, params_file=args.params,
                                        band_rad_s=args.band, injection_deg=args.injection_deg,
                                        category=args.category, identify=not args.linear_only,
                                        command=_command_line(argv), progress=_stage_progress(progress),
                                        analysed=analysed, controller_timeout_s=args.controller_timeout_s)
    print(written.summary)
    print(f"  wrote         {', '.join(str(p) for p in written.paths)}")
    return 0


def _command_line(argv) -> str:
    return "pitchlab " + " ".join(argv if argv is not None else sys.argv[1:])


def cmd_tune(args, argv=None) -> int:
    if (args.scenario is None) == (args.design_set is None):
        raise PitchlabError("tune needs --scenario S (tune on one scenario) or --design-set FILE (tune over a "
                            "design set), not " + ("both" if args.scenario else "neither"))
    if args.design_set is not None:
        return cmd_tune_set(args, argv)
    for option, value in (("--executor", args.executor), ("--scheduler", args.scheduler),
                          ("--scheduler-security", args.scheduler_security)):
        if value is not None:
            raise PitchlabError(f"{option} needs --design-set (a single-scenario tuning flies on --workers "
                                "local processes)")

    if args.objective in SET_OBJECTIVES:
        raise PitchlabError(f"--objective {args.objective} needs --design-set (it combines a design set's conditions)")

    with ProgressLine(sys.stderr) as line:
        written = api.tune(args.controller, args.optimiser, args.scenario, plant=args.plant, aircraft=args.aircraft,
                           objective=args.objective, workers=args.workers, seed=args.seed,
                           population=args.population, iterations=args.iterations,
                           fuzzy_reading=args.fuzzy_reading, fit_reading=args.fit_reading, out=args.out, force=args.force,
                           command=_command_line(argv), start=line.start, progress=_iteration_progress(line),
                           tuned=line.close)
    outcome, name, plant, out, files = written.outcome, written.name, written.plant, written.out, written.files
    cost = outcome.artefact["flight_cost"]
    print(f"{name} on the {plant} ({written.scenario.name}, {outcome.artefact['objective']} objective, "
          f"{outcome.result.n_evaluations} evaluations)")
    fit = outcome.artefact.get("fit")
    if fit is not None:
        print(f"  fit RMSE against the {fit['teacher']} teacher (split seed {fit['split_seed']}): training "
              f"{fit['untuned_train_rmse_v']:.4g} -> {fit['train_rmse_v']:.4g} V, test "
              f"{fit['untuned_test_rmse_v']:.4g} -> {fit['test_rmse_v']:.4g} V")
    print(f"  flight cost, training seeds {outcome.artefact['training_seeds']}: "
          f"untuned {cost['untuned_training']:.5g} -> tuned {cost['tuned_training']:.5g}")
    print(f"  flight cost, held-out seeds {outcome.artefact['heldout_seeds']}: "
          f"untuned {cost['untuned_heldout']:.5g} -> tuned {cost['tuned_heldout']:.5g}")
    _print_failed(outcome.artefact)
    print(f"  wrote         {', '.join(str(out / f) for f in files)}")
    return 0


def _print_failed(artefact: dict) -> None:
    """The candidates a user's controller failed in, by reason (costed as failed flights)."""
    failed = artefact.get("failed_candidates")
    if failed:
        print(f"  failed        {sum(failed.values())} candidates, costed as failed flights: "
              + ", ".join(f"{reason} x{n}" for reason, n in failed.items()))


def _iteration_progress(line):
    """An optimiser's ``progress(stage, iteration, total, best_cost)`` shown on ``line`` (a ProgressLine)."""
    def progress(stage, iteration, total, best_cost):
        line.count(stage, iteration, total, unit="iteration", detail=f"best cost {best_cost:.5g}")

    return progress


def cmd_tune_set(args, argv=None) -> int:
    """``pitchlab tune --design-set``: a robust variant (pitchlab.tuning.robust)."""
    objective = args.objective or "mean"
    if args.fit_reading is not None:
        raise PitchlabError("--fit-reading applies to --objective fit on one --scenario, not to a design set")
    if args.aircraft is not None:
        raise PitchlabError("--aircraft does not apply with --design-set: each condition names its aircraft "
                            "profile (aircraft = NAME in the design set)")
    with ProgressLine(sys.stderr) as line:
        written = api.tune_over_set(args.controller, args.optimiser, args.design_set, objective=objective,
                                    plant=args.plant, seed=args.seed, population=args.population,
                                    iterations=args.iterations, executor=args.executor or "local",
                                    workers=args.workers, scheduler=args.scheduler,
                                    scheduler_security=args.scheduler_security, fuzzy_reading=args.fuzzy_reading,
                                    out=args.out, force=args.force, command=_command_line(argv), start=line.start,
                                    progress=_iteration_progress(line), tuned=line.close)
    outcome, design_set, out, files = written.outcome, written.design_set, written.out, written.files
    name = written.name
    cost = outcome.artefact["flight_cost"]
    summary = outcome.heldout_summary
    print(f"{name} on the {design_set.plant} ({design_set.path.name}, {objective} objective, "
          f"{outcome.result.n_evaluations} evaluations, {outcome.artefact['n_flights']} flights"
          + (f", {outcome.resumed} generations from the checkpoint" if outcome.resumed else "") + ")")
    print(f"  cost over the design set ({len(design_set.conditions)} conditions, relative to untuned): "
          f"untuned {cost['untuned_design']:.5g} -> tuned {cost['tuned_design']:.5g}")
    print(f"  held-out set ({len(design_set.heldout)} conditions): relative cost {objective} "
          f"{cost['tuned_heldout']:.5g}; final-10 % error mean {summary.loc['weighted_mean', 'tuned_final_10pct_max_error_deg']:.3g} "
          f"deg, worst {summary.loc['worst', 'tuned_final_10pct_max_error_deg']:.3g} deg (untuned "
          f"{summary.loc['worst', 'untuned_final_10pct_max_error_deg']:.3g}); RMSE mean "
          f"{summary.loc['weighted_mean', 'tuned_rmse_deg']:.3g} deg")
    if "margins" in outcome.artefact:
        print(f"  margins       {_margin_text(outcome.artefact['margins'])}")
    _print_failed(outcome.artefact)
    print(f"  wrote         {', '.join(str(Path(out) / f) for f in files)}")
    print(f"  checkpoint    {written.checkpoint}")
    return 0


def _margin_text(record: dict) -> str:
    """One line: the untuned and the tuned controller's margins, Level and margin penalty."""
    def one(m):
        gm = "inf" if m["gain_margin_infinite"] else "-" if m["gain_margin_db"] is None else f"{m['gain_margin_db']:.3g}"
        pm = "inf" if m["phase_margin_infinite"] else "-" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.3g}"
        return f"GM {gm} dB, PM {pm} deg, Level {m['level_a'] or '-'}, penalty {m['margin_penalty']:.4g}"
    return f"untuned {one(record['untuned'])} -> tuned {one(record['tuned'])} (linear, design trim)"


_default_iterations = api.default_iterations
"""The iterations an optimiser runs when ``--iterations`` is not given (:func:`pitchlab.api.default_iterations`)."""


def cmd_train_anfis(args, argv=None) -> int:
    with ProgressLine(sys.stderr) as progress:
        def step(n, total, detail):
            progress.count("train-anfis", n, total, unit="step", detail=detail, eta=False)

        written = api.train_anfis(args.scenario, plant=args.plant, aircraft=args.aircraft, seed=args.seed,
                                  fuzzy_reading=args.fuzzy_reading, out=args.out, force=args.force,
                                  command=_command_line(argv), step=step, progress=_stage_progress(progress),
                                  trained=progress.close)
    artefact, out = written.artefact, written.out
    print(f"ANFIS on the {written.plant}: {len(written.data.target)} samples from {api.TEACHER} on "
          f"{written.scenario.name}, RMSE train {artefact['train_rmse_v']:.4g} V, check {artefact['check_rmse_v']:.4g} V")
    print(f"  wrote         {out / 'anfis.json'}, {out / 'anfis_training_data.csv'}")
    return 0


def cmd_gyro(args) -> int:
    with ProgressLine(sys.stderr) as progress:
        summary = api.characterise_gyro(args.design, args.out, force=args.force,
                                        progress=lambda stage, f: progress.fraction("gyro characterise", f,
                                                                                    detail=stage))
    print(summary.to_string(index=False))
    print(f"  wrote         {args.out}")
    return 0


def cmd_compare(args, argv=None) -> int:
    command = "pitchlab " + " ".join(sys.argv[1:] if argv is None else argv)
    with ProgressLine(sys.stderr) as line:
        result = api.compare(args.scenarios, controllers=args.controllers, plant=args.plant,
                             seeds=args.seeds, seed=args.seed, executor=args.executor, workers=args.workers,
                             scheduler=args.scheduler, scheduler_security=args.scheduler_security,
                             out=args.out, gyro_preset=args.gyro_preset,
                             noise=args.noise, fuzzy_reading=args.fuzzy_reading, metric_set=args.metric_set,
                             progress=_campaign_progress(line), command=command,
                             aircraft=args.aircraft, analyse=args.analyse,
                             controller_timeout_s=args.controller_timeout_s, svg=args.svg)
    m = result.runs
    bad = int((m["status"] != "ok").sum()) if len(m) else 0
    print(f"{len(m)} runs ({result.flown} flown now, {result.skipped} already finished), {bad} not ok")
    for name in ("metrics.csv", "summary.csv", "claims.csv", "results.md", "report.html") + (
            ("analysis.csv",) if args.analyse else ()):
        print(f"  {result.out / name}")
    return 0


def _campaign_progress(line):
    """:func:`pitchlab.campaign.compare`'s progress lines on ``line`` (a ProgressLine): its
    counting lines (``campaign: d/t runs, ..., ETA m:ss``) as the campaign's progress, the
    others kept as they are."""

    def progress(text: str) -> None:
        words = text.split()
        if text.startswith("campaign: ") and len(words) > 1 and "/" in words[1]:
            done, _, total = words[1].partition("/")
            line.show("campaign", text, last=done == total)
        else:
            line.note(text)

    return progress


def cmd_export(args) -> int:
    paths = api.export(args.campaign, args.format, args.runs, args.out, args.force)
    where = paths[0].parent if paths else args.out
    print(f"exported {len(paths)} file{'s' if len(paths) != 1 else ''} ({args.format}) into {where}")
    return 0


def _history_formats(text: str) -> tuple[str, ...]:
    """``fly --history-format``: a comma-separated list of :data:`pitchlab.outputs.history.HISTORY_FORMATS`."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in HISTORY_FORMATS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"{(unknown or [text])[0]!r} is not a history format; allowed: "
                                         f"{', '.join(HISTORY_FORMATS)} (comma-separated)")
    return tuple(dict.fromkeys(names))


def cmd_list(args) -> int:
    listing = api.list_entries()
    print("search path: " + ", ".join(folder if origin == folder else f"{origin} ({folder})"
                                     for folder, origin in listing.search_path))
    for title, entries in (("scenarios:", listing.scenarios), ("sweeps:", listing.sweeps),
                           ("design sets (pitchlab tune --design-set):", listing.design_sets)):
        print(title)
        for name, text in entries:
            print(f"  {name:28s} {text}")

    print("controllers (or a user's: module:Class, file.py:Class):")
    for name, note in listing.controllers:
        print(f"  {name:28s} {note}".rstrip())
    print("plants:      " + ", ".join(listing.plants))

    print("aircraft (--aircraft):")
    for name, text in listing.aircraft:
        print(f"  {name:28s} {text}")
    print("gyro presets: " + ", ".join(listing.gyro_presets))
    return 0


def cmd_init(args) -> int:
    written = api.init_folder(args.folder)
    print(f"made {args.folder}: {len(written)} files; see {args.folder / 'README.md'}")
    print(f"  fly its example:  pitchlab fly my_step_aircraft --path {args.folder} "
          f"--controller {args.folder / 'controllers' / 'my_pid.py'}:MyPID")
    return 0


def _search_path(folders) -> None:
    """``--path DIR``: the folders go first on the search path, in the order given, for this
    process and the workers it starts (which inherit the environment)."""
    if not folders:
        return
    for folder in folders:
        if not folder.is_dir():
            raise PitchlabError(f"--path {folder}: not a folder")
    given = [str(f.resolve()) for f in folders]
    rest = [p for p in os.environ.get(PATH_VARIABLE, "").split(os.pathsep) if p]
    os.environ[PATH_VARIABLE] = os.pathsep.join(given + rest)


def _terminated(signum, frame) -> None:
    """SIGTERM: unwind like Ctrl-C (workers stopped, staging folders removed), in one line."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    try:
        previous_term = signal.signal(signal.SIGTERM, _terminated)
    except ValueError:  # not the main thread
        previous_term = None
    cache_setting = os.environ.get(NO_CACHE_ENV)
    try:
        return _main(argv)
    finally:
        restore_cache(cache_setting)  # --no-cache holds for this command only (main may be called in-process)
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        _search_path(args.path)
        if args.command in DESIGNING and args.no_cache:
            disable_cache()
        if args.command == "tune":
            return cmd_tune(args, argv)
        if args.command == "train-anfis":
            return cmd_train_anfis(args, argv)
        if args.command == "compare":
            return cmd_compare(args, argv)
        if args.command == "analyse":
            return cmd_analyse(args, argv)
        handler = {"fly": cmd_fly, "sitl": cmd_sitl, "replay": cmd_replay, "list": cmd_list, "gyro": cmd_gyro, "export": cmd_export, "init": cmd_init}[args.command]
        return handler(args)
    except PitchlabError as exc:
        print(f"pitchlab: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pitchlab: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # a full disk, a name too long, a folder gone: one line, no traceback
        return _os_error(exc)
    except INPUT_SHAPED as exc:  # should no longer escape the input checks; one line if one does
        text = " ".join(str(exc).split())
        print(f"pitchlab: error: {type(exc).__name__}: {text[:300]}", file=sys.stderr)
        return EXIT_BAD_INPUT


DESIGNING = ("fly", "tune", "train-anfis", "compare", "analyse")
"""The commands that design controllers (and take ``--no-cache``)."""

INPUT_SHAPED = (tomllib.TOMLDecodeError, UnicodeDecodeError, OverflowError, RecursionError)
"""Exceptions an odd input (a file not UTF-8, malformed TOML, a number too large, nesting too
deep) can raise, which the input checks turn into PitchlabError: if one escapes them, exit 2
with its type and message. Any other exception is a bug and keeps its traceback."""


def _os_error(exc: OSError) -> int:
    """One line for an OSError; exit 2 for a path the system cannot take as given (too long,
    a file where a folder must be), else :data:`EXIT_IO`."""
    where = exc.filename if exc.filename is not None else ""
    text = f"{where}: {exc.strerror or exc}" if where else f"{exc.strerror or exc}"
    text = " ".join(text.split())
    if len(text) > 300:
        text = text[:140] + " ... " + text[-140:]
    if exc.errno in (errno.ENAMETOOLONG, errno.ENOTDIR, errno.ELOOP):
        print(f"pitchlab: error: {text}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"pitchlab: error: input/output failure: {text}; no half-written result was kept", file=sys.stderr)
    return EXIT_IO


if __name__ == "__main__":
    sys.exit(main())
