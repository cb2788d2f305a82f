"""Cost of one tuning flight against bare JSBSim stepping of the same frames.

A tuning evaluation flies the whole scenario from a reused model (its worker's
:class:`~pitchlab.plants.jsbsim_model.ModelCache`): ``pitchlab.flight.run.simulate`` of the 12.5 deg
aircraft case with PID, trim and engage included, to the DataFrame. The floor is
``FGFDMExec.run()`` of the trimmed c172x for the same number of frames
(:func:`loop_overhead.bare`). Both in the same run, alternating, the fastest of nine repeats
each (the machine is shared).

Prints ``tuning_flight_ratio: X`` (the flight over the bare frames) last. Target (issue 24):
X <= 1.8. Also the same flight forked from a held trim (``PITCHLAB_FORK_FLIGHTS=1``,
:mod:`pitchlab.plants.snapshot`), alternating with the others: ``forked_flight_ratio``. BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): two repeats.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads
import loop_overhead

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.plants.jsbsim_model import ModelCache  # noqa: E402
from pitchlab.plants.snapshot import FORK_ENV  # noqa: E402
from pitchlab.flight.run import simulate  # noqa: E402
from pitchlab.flight.scenarios import load_scenario  # noqa: E402

REPEATS, QUICK_REPEATS = 9, 2
SCENARIO = "thesis_12p5deg_aircraft"


def flight(models, scenario) -> tuple[float, int]:
    """(seconds, frames) of one whole simulate(), trim included."""
    start = time.perf_counter()
    result = simulate(scenario, loop_overhead.SETTINGS, loop_overhead.GAINS, models=models)
    elapsed = time.perf_counter() - start
    assert result.ok, result.message
    return elapsed, len(result.history)


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, "two repeats", argv)
    scenario = load_scenario(SCENARIO)
    models = ModelCache()
    flight(models, scenario)  # the model loaded once, as a tuning worker's is
    forked_models = ModelCache()
    os.environ[FORK_ENV] = "1"
    flight(forked_models, scenario)  # the warm flight, flown in this process; the held trim made
    os.environ.pop(FORK_ENV)
    t_flight, t_forked, t_bare, frames = [], [], [], 0
    for _ in range(QUICK_REPEATS if quick else REPEATS):
        seconds, frames = flight(models, scenario)
        t_flight.append(seconds)
        os.environ[FORK_ENV] = "1"
        t_forked.append(flight(forked_models, scenario)[0])
        os.environ.pop(FORK_ENV)
        t_bare.append(loop_overhead.bare(models, scenario, frames))
    f, k, b = min(t_flight), min(t_forked), min(t_bare)
    print(f"frames per flight:              {frames}")
    print(f"tuning flight (trim included):  {f * 1e3:.2f} ms, {f / frames * 1e6:.2f} us a frame")
    print(f"forked from a held trim:        {k * 1e3:.2f} ms, {k / frames * 1e6:.2f} us a frame")
    print(f"bare JSBSim, the same frames:   {b * 1e3:.2f} ms, {b / frames * 1e6:.2f} us a frame")
    print(f"forked_flight_ratio: {k / b:.3f}")
    print(f"tuning_flight_ratio: {f / b:.3f}")


if __name__ == "__main__":
    main()
