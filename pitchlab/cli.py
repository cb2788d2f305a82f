"""The command line: a thin layer over :mod:`pitchlab.api`.

    pitchlab fly [SCENARIO] [--controller pi|pid] [--plant aircraft|bench] [--seed N]
                 [--gyro-preset NAME] [--gyro-placement feedback|reference]
                 [--controller-rate-hz HZ] [--out DIR] [--force]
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
    fly.add_argument("--force", action="store_true", help="overwrite results already in the output folder")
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
    flight = api.fly(scenario, plant=settings.plant, controller=settings.controller,
                     gyro_preset=settings.gyro_preset, gyro_placement=settings.gyro_placement,
                     seed=settings.seed, controller_rate_hz=settings.controller_rate_hz, progress=report)
    done()
    paths = write_flight(flight, out, force=True)
    print(summary_text(flight))
    print(f"  wrote         {', '.join(str(p) for p in paths.values())}")
    return 0 if flight.run.ok else EXIT_TROUBLE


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
    print("controllers: " + ", ".join(CONTROLLERS))
    print("plants:      " + ", ".join(PLANTS))
    print("gyro presets: " + ", ".join(PRESETS))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        handler = {"fly": cmd_fly, "list": cmd_list}[args.command]
        return handler(args)
    except PitchlabError as exc:
        print(f"pitchlab: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pitchlab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
