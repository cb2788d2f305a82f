"""Cost of pitchlab's closed loop against bare JSBSim stepping of the same aircraft.

Both sides fly pitchlab_c172x from the same trimmed state for the same number of frames at
1/120 s: the bare side only calls ``FGFDMExec.run()``; the closed side is pitchlab's whole run
loop (scenario events, gyro, transmitters, PID, amplifier, DC servo, property reads and
writes, envelope checks, recording, the DataFrame). The trim is timed on neither side.
Repeats alternate the two and keep the fastest of each, since this machine is shared.

Prints ``loop_overhead_ratio: X`` (closed over bare) last. Target X <= 1.5.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab import jsbsim_properties as P  # noqa: E402
from pitchlab.controllers import PIDGains  # noqa: E402
from pitchlab.plants.aircraft import AircraftPlant  # noqa: E402
from pitchlab.plants.jsbsim_model import ModelCache  # noqa: E402
from pitchlab.run import simulate  # noqa: E402
from pitchlab.scenarios import Event, SetAction, load_scenario  # noqa: E402
from pitchlab.settings import RunSettings  # noqa: E402

DURATION_S = 60.0
REPEATS = 5
GAINS = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)


def bare(models, scenario) -> float:
    plant = AircraftPlant(scenario.aircraft, scenario.initialize, scenario.dt_s, models=models)
    plant.engage()
    run = plant.fdm.run
    n = int(round(scenario.duration_s / scenario.dt_s)) + 1
    t0 = time.perf_counter()
    for _ in range(n):
        run()
    return time.perf_counter() - t0


def closed(models, scenario, settings) -> float:
    timings = {}
    original = AircraftPlant.engage

    def timed_engage(self):
        out = original(self)
        timings["start"] = time.perf_counter()
        return out

    AircraftPlant.engage = timed_engage
    try:
        result = simulate(scenario, settings, GAINS, models=models)
    finally:
        AircraftPlant.engage = original
    assert result.ok, result.message
    return time.perf_counter() - timings["start"]


def main() -> None:
    base = load_scenario("thesis_12p5deg_aircraft")
    # a long hold the aircraft can keep up: +3 deg, with both faults on part of the time
    events = (Event("step", 1.0, (SetAction(P.CMD_THETA_DEG, 3.0, delta=True),)),
              Event("temperature", 10.0, (SetAction(P.FAULT_TEMPERATURE_ON, 1.0),)),
              Event("noise", 20.0, (SetAction(P.FAULT_NOISE_ON, 1.0),)))
    scenario = replace(base, events=events, end_s=base.start_s + DURATION_S)
    settings = RunSettings(plant="aircraft", controller="pid", gyro_preset="thesis")
    models = ModelCache()
    frames = int(round(scenario.duration_s / scenario.dt_s)) + 1
    bare_times, closed_times = [], []
    for _ in range(REPEATS):
        bare_times.append(bare(models, scenario))
        closed_times.append(closed(models, scenario, settings))
    t_bare, t_closed = min(bare_times), min(closed_times)
    print(f"frames per run:            {frames}")
    print(f"bare JSBSim, per frame:    {t_bare / frames * 1e6:.2f} us")
    print(f"closed loop, per frame:    {t_closed / frames * 1e6:.2f} us")
    print(f"channel + I/O, per frame:  {(t_closed - t_bare) / frames * 1e6:.2f} us")
    print(f"loop_overhead_ratio: {t_closed / t_bare:.3f}")


if __name__ == "__main__":
    main()
