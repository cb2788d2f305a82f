"""The command line: a thin layer over :mod:`pitchlab.api`.

    pitchlab fly [SCENARIO] [--controller pi|pid] [--plant aircraft|bench] [--seed N]
                 [--gyro-preset NAME] [--gyro-placement feedback|reference]
                 [--controller-rate-hz HZ] [--out DIR] [--force]
    pitchlab tune --controller fuzzy-pi|fuzzy-pid|anfis --optimiser pso|fpa|ga --scenario S
                  [--plant aircraft|bench] [--objective flight|fit] [--workers N] [--seed N]
                  [--population N] [--iterations N] [--out DIR] [--force]
    pitchlab train-anfis [--scenario S] [--plant aircraft|bench] [--seed N] [--out DIR] [--force]
    pitchlab compare [SCENARIO ...] [--controllers all|LIST] [--plant aircraft|bench] [--seeds N]
                     [--seed N] [--executor local|dask] [--scheduler ADDRESS] [--workers N] [--out DIR]
    pitchlab list

Bad input gives one line on stderr and exit status 2; a flight that ends in trouble
writes its history up to the trouble and exits 1.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import PitchlabError

DEFAULT_SCENARIO = "thesis_12p5deg_aircraft"
EXIT_TROUBLE = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise PitchlabError(message)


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


def build_parser() -> argparse.ArgumentParser:
    from .controllers import CONTROLLERS
    from .gyro import PRESETS
    from .settings import PLACEMENTS, PLANTS

    parser = _Parser(prog="pitchlab", description="Aircraft pitch-autopilot testbed (the thesis's channel in JSBSim).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fly = sub.add_parser("fly", help="fly a scenario and write its time history, metrics and plot")
    fly.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                     help=f"bundled scenario name or path to a script (default {DEFAULT_SCENARIO})")
    fly.add_argument("--controller", choices=CONTROLLERS, help="pitch controller (default: the scenario's, else pid)")
    fly.add_argument("--plant", choices=PLANTS, help="aircraft (JSBSim) or bench (the thesis's servo loop)")
    fly.add_argument("--seed", type=_seed, help="seed of every random draw (default: the scenario's, else 1)")
    fly.add_argument("--gyro-preset", choices=tuple(PRESETS), help="gyro fault severity (default thesis)")
    fly.add_argument("--gyro-placement", choices=PLACEMENTS, help="feedback (aircraft default) or reference (thesis)")
    fly.add_argument("--controller-rate-hz", type=_finite_float, help="controller update rate, Hz (default: every frame)")
    fly.add_argument("--out", type=Path, help="output folder (default results/SCENARIO-CONTROLLER-PLANT)")
    fly.add_argument("--params", type=Path, help="fly this artefact (JSON) instead of the shipped one")
    fly.add_argument("--force", action="store_true", help="overwrite results already in the output folder")

    from .optimisers import OPTIMISERS
    from .tuning.tune import BOUNDS, OBJECTIVES

    tune = sub.add_parser("tune", help="tune fuzzy-PI, fuzzy-PID or ANFIS with PSO, FPA or GA")
    tune.add_argument("--controller", required=True, choices=tuple(BOUNDS))
    tune.add_argument("--optimiser", required=True, choices=tuple(OPTIMISERS))
    tune.add_argument("--scenario", required=True, help="bundled scenario name or path")
    tune.add_argument("--plant", choices=PLANTS)
    tune.add_argument("--objective", choices=OBJECTIVES, default="flight")
    tune.add_argument("--workers", type=_seed, default=1, help="worker processes (default 1: serial)")
    tune.add_argument("--seed", type=_seed, default=1, help="optimiser seed (default 1)")
    tune.add_argument("--population", type=_seed, help="swarm/flowers/individuals (default: the thesis appendix's)")
    tune.add_argument("--iterations", type=_seed, help="iterations (default: the thesis appendix's)")
    tune.add_argument("--out", type=Path, help="output folder (default results/tune-CONTROLLER-OPTIMISER-PLANT)")
    tune.add_argument("--force", action="store_true")

    train = sub.add_parser("train-anfis", help="train the ANFIS on a fuzzy-PID teacher's flight (anfis12_5)")
    train.add_argument("--scenario", default="thesis_12p5deg_aircraft")
    train.add_argument("--plant", choices=PLANTS)
    train.add_argument("--seed", type=_seed, default=1)
    train.add_argument("--out", type=Path, help="output folder (default results/train-anfis-PLANT)")
    train.add_argument("--force", action="store_true")
    compare = sub.add_parser("compare", help="compare controllers over scenarios, sweeps and seeds: tables and an HTML report")
    compare.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                         help="scenario or sweep names or files (default: the thesis's two cases on both plants)")
    compare.add_argument("--controllers", default="all", help="all (the eleven) or a comma-separated list")
    compare.add_argument("--plant", choices=PLANTS, help="fly every scenario on this plant (default: each scenario's own)")
    compare.add_argument("--seeds", type=_seed, default=5, help="noise seeds per case (default 5)")
    compare.add_argument("--seed", type=_seed, default=1, help="campaign seed; every run's seed derives from it (default 1)")
    compare.add_argument("--executor", choices=("local", "dask"), default="local",
                         help="local process pool (default) or dask.distributed")
    compare.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://host:8786 (default: a LocalCluster)")
    compare.add_argument("--workers", type=_seed, help="worker processes (default 2; with --scheduler: ignored)")
    compare.add_argument("--gyro-preset", choices=tuple(PRESETS), help="gyro preset for every run (default thesis)")
    compare.add_argument("--out", type=Path, default=Path("results") / "compare",
                         help="campaign folder (default results/compare); rerun the same command to resume")
    gyro = sub.add_parser("gyro", help="the MEMS gyroscope on its own")
    gyro_sub = gyro.add_subparsers(dest="gyro_command", required=True, parser_class=_Parser)
    characterise = gyro_sub.add_parser("characterise", help="the thesis's Chapter 3 study of the gyroscope")
    characterise.add_argument("--design", type=Path, help="design JSON (GyroDesign fields, SI); default the shipped design")
    characterise.add_argument("--out", type=Path, default=Path("results") / "gyro", help="output folder (default results/gyro)")
    characterise.add_argument("--force", action="store_true")
    sub.add_parser("list", help="name the scenarios, controllers, plants and gyro presets")
    return parser


def _progress(stream):
    interactive = stream.isatty()
    state = {"stage": None}

    def report(stage: str, fraction: float) -> None:
        if interactive:
            stream.write(f"\r{stage:<48s} {fraction * 100:5.1f} %")
            stream.flush()
        elif stage != state["stage"] and not stage.startswith("Ziegler"):
            stream.write(f"{stage} ...\n")
        elif stage.startswith("Ziegler") and state["stage"] is None:
            stream.write("Ziegler-Nichols ultimate-gain search ...\n")
        state["stage"] = stage

    def done() -> None:
        if interactive and state["stage"] is not None:
            stream.write("\r" + " " * 60 + "\r")
            stream.flush()

    return report, done


def cmd_fly(args) -> int:
    from . import api
    from .report import prepare_output_dir, summary_text, write_flight
    from .scenarios import load_scenario

    scenario = load_scenario(args.scenario)
    settings = api.resolve_settings(scenario, plant=args.plant, controller=args.controller,
                                    gyro_preset=args.gyro_preset, gyro_placement=args.gyro_placement,
                                    seed=args.seed, controller_rate_hz=args.controller_rate_hz)
    out = args.out or Path("results") / f"{scenario.name}-{settings.controller}-{settings.plant}"
    prepare_output_dir(out, args.force)
    report, done = _progress(sys.stderr)
    params = None
    if args.params is not None:
        from .artefacts import load_artefact

        params = load_artefact(args.params, controller=settings.controller).path
    flight = api.fly(scenario, plant=settings.plant, controller=settings.controller,
                     gyro_preset=settings.gyro_preset, gyro_placement=settings.gyro_placement,
                     seed=settings.seed, controller_rate_hz=settings.controller_rate_hz, progress=report,
                     params_file=params)
    done()
    paths = write_flight(flight, out, force=True)
    print(summary_text(flight))
    print(f"  wrote         {', '.join(str(p) for p in paths.values())}")
    return 0 if flight.run.ok else EXIT_TROUBLE


def _command_line(argv) -> str:
    return "pitchlab " + " ".join(argv if argv is not None else sys.argv[1:])


def cmd_tune(args, argv=None) -> int:
    from .report import prepare_output_dir, write_json
    from .scenarios import load_scenario
    from .tuning.tune import tune
    from .tuning.report import convergence_files, write_convergence

    if args.workers < 1:
        raise PitchlabError(f"--workers {args.workers}: at least 1")
    scenario = load_scenario(args.scenario)
    plant = args.plant or scenario.settings.get("plant", "aircraft")
    name = f"{args.controller}-{args.optimiser}"
    out = args.out or Path("results") / f"tune-{name}-{plant}"
    files = convergence_files(name)
    prepare_output_dir(out, args.force, files)

    def progress(iteration, best_cost):
        sys.stderr.write(f"\r{name} on the {plant}: iteration {iteration}, best cost {best_cost:.5g}   ")
        sys.stderr.flush()

    outcome = tune(args.controller, args.optimiser, scenario, plant=plant, objective=args.objective,
                   workers=args.workers, seed=args.seed, population=args.population, iterations=args.iterations,
                   progress=progress, command=_command_line(argv))
    sys.stderr.write("\n")
    write_convergence(out, name, outcome)
    write_json(out / files[0], outcome.artefact)
    cost = outcome.artefact["flight_cost"]
    print(f"{name} on the {plant} ({scenario.name}, {args.objective} objective, {outcome.result.n_evaluations} evaluations)")
    print(f"  flight cost, training seeds {outcome.artefact['training_seeds']}: "
          f"untuned {cost['untuned_training']:.5g} -> tuned {cost['tuned_training']:.5g}")
    print(f"  flight cost, held-out seeds {outcome.artefact['heldout_seeds']}: "
          f"untuned {cost['untuned_heldout']:.5g} -> tuned {cost['tuned_heldout']:.5g}")
    print(f"  wrote         {', '.join(str(out / f) for f in files)}")
    return 0


def cmd_train_anfis(args, argv=None) -> int:
    from . import api
    from .artefacts import FORMAT
    from .report import prepare_output_dir, write_json
    from .scenarios import load_scenario
    from .tuning.training import EPOCHS, TEACHER, teacher_data, train_controller
    from .tuning.report import write_training_data

    scenario = load_scenario(args.scenario)
    settings = api.resolve_settings(scenario, plant=args.plant, controller="fuzzy-pid")
    out = args.out or Path("results") / f"train-anfis-{settings.plant}"
    prepare_output_dir(out, args.force, ("anfis.json", "anfis_training_data.csv"))
    teacher = api.untuned_spec(scenario, settings, TEACHER)[0]
    data = teacher_data(scenario, settings, teacher, seed=args.seed)
    spec = train_controller(data, teacher.base, seed=args.seed)
    import numpy as np

    def rmse(x, y):
        return float(np.sqrt(np.mean((spec.fis.evaluate(x) - y) ** 2)))

    artefact = {"format": FORMAT, "controller": "anfis", "base_controller": "anfis", "plant": settings.plant,
                "scenario": scenario.name, "teacher": TEACHER, "teacher_params": data.teacher,
                "seed": args.seed, "epochs": EPOCHS, "samples": int(len(data.target)),
                "train_rmse_v": rmse(data.train_inputs, data.train_target),
                "check_rmse_v": rmse(data.check_inputs, data.check_target),
                "params": spec.as_dict(), "command": _command_line(argv),
                "pitchlab_version": __import__("pitchlab").__version__}
    write_training_data(out / "anfis_training_data.csv", data)
    write_json(out / "anfis.json", artefact)
    print(f"ANFIS on the {settings.plant}: {len(data.target)} samples from {TEACHER} on {scenario.name}, "
          f"RMSE train {artefact['train_rmse_v']:.4g} V, check {artefact['check_rmse_v']:.4g} V")
    print(f"  wrote         {out / 'anfis.json'}, {out / 'anfis_training_data.csv'}")
    return 0


def cmd_gyro(args) -> int:
    from .mems.characterise import run_characterisation

    report, done = _progress(sys.stderr)
    summary = run_characterisation(str(args.design) if args.design else None, args.out, force=args.force,
                                   progress=report)
    done()
    print(summary.to_string(index=False))
    print(f"  wrote         {args.out}")
    return 0


def cmd_compare(args, argv=None) -> int:
    from .campaign import THESIS_SCENARIOS, compare
    from .campaign.plan import parse_controllers

    controllers = parse_controllers(args.controllers)
    if args.workers is not None and args.workers < 1:
        raise PitchlabError(f"--workers {args.workers}: must be at least 1")
    import time

    interactive = sys.stderr.isatty()
    last = {"t": -math.inf}

    def progress(line: str) -> None:
        counting = line.startswith("campaign: ") and "/" in line.split()[1]
        if interactive and counting:
            sys.stderr.write("\r" + line.ljust(70))
            sys.stderr.flush()
            return
        if counting:  # a log, not a terminal: a line every 10 s, and the last
            done, total = line.split()[1].split("/")
            if time.monotonic() - last["t"] < 10.0 and done != total:
                return
            last["t"] = time.monotonic()
        sys.stderr.write(line + "\n")

    command = "pitchlab " + " ".join(sys.argv[1:] if argv is None else argv)
    result = compare(args.scenarios or THESIS_SCENARIOS, controllers=controllers, plant=args.plant,
                     seeds=args.seeds, seed=args.seed, executor=args.executor, workers=args.workers,
                     scheduler=args.scheduler, out=args.out, gyro_preset=args.gyro_preset,
                     progress=progress, command=command)
    if interactive:
        sys.stderr.write("\n")
    m = result.metrics
    bad = int((m["status"] != "ok").sum()) if len(m) else 0
    print(f"{len(m)} runs ({result.flown} flown now, {result.skipped} already finished), {bad} not ok")
    for name in ("metrics.csv", "summary.csv", "claims.csv", "report.html"):
        print(f"  {result.out / name}")
    return 0


def cmd_list(args) -> int:
    from .controllers import CONTROLLERS
    from .gyro import PRESETS
    from .scenarios import available_scenarios, load_scenario
    from .settings import PLANTS

    print("scenarios:")
    for name in available_scenarios():
        try:
            sc = load_scenario(name)
            print(f"  {name:28s} {sc.description}")
        except PitchlabError as exc:
            print(f"  {name:28s} (does not load: {exc})")
    from .sweeps import available_sweeps, load_sweep
    from .paths import scenarios_dir

    print("sweeps:")
    for name in available_sweeps():
        try:
            points = load_sweep(scenarios_dir() / f"{name}.toml")
            print(f"  {name:28s} {len(points)} points: {points[0].description}")
        except PitchlabError as exc:
            print(f"  {name:28s} (does not load: {exc})")
    print("controllers: " + ", ".join(CONTROLLERS))
    print("plants:      " + ", ".join(PLANTS))
    print("gyro presets: " + ", ".join(PRESETS))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if args.command == "tune":
            return cmd_tune(args, argv)
        if args.command == "train-anfis":
            return cmd_train_anfis(args, argv)
        if args.command == "compare":
            return cmd_compare(args, argv)
        handler = {"fly": cmd_fly, "list": cmd_list, "gyro": cmd_gyro}[args.command]
        return handler(args)
    except PitchlabError as exc:
        print(f"pitchlab: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pitchlab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
