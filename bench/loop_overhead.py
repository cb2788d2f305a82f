"""Cost of pitchlab's closed loop against bare JSBSim stepping of the same aircraft.

Both sides fly pitchlab_c172x from the same trimmed state for the same number of frames at
1/120 s, in the same run, alternating, the fastest of nine repeats each (the machine is shared).

- bare: ``FGFDMExec.run()`` only;
- closed loop (the issue's definition): the channel pitchlab builds for the run (gyro with its
  temperature and noise faults on, transmitters, PID, amplifier, DC servo) and its property
  I/O (attitude, pitch rate, dynamic pressure for the hinge load and air temperature read,
  elevator written), every frame;
- whole run loop (for information): ``pitchlab.flight.run.simulate`` itself, which adds the scenario
  events, the envelope monitors, the nine further property reads they and the time history
  need, the recording and the DataFrame.

Prints ``run_loop_ratio`` and ``loop_overhead_ratio: X`` (closed loop over bare) last. Targets
(issue 24): X <= 1.3, and the whole run loop within 1.6 times the bare frames.
BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): 5 s flights, two repeats, a
few seconds in all; the ratio it prints is noisier than the full run's and is not a figure.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.core import jsbsim_properties as P  # noqa: E402
from pitchlab.controllers import PIDGains  # noqa: E402
from pitchlab.plants.jsbsim_model import ModelCache  # noqa: E402
from pitchlab.flight.run import make_channel, make_plant  # noqa: E402
from pitchlab.flight.scenarios import Event, SetAction, load_scenario  # noqa: E402
from pitchlab.flight.settings import RunSettings  # noqa: E402
from pitchlab.core.units import DEG, PSF_TO_PA, RANKINE_TO_KELVIN  # noqa: E402

DURATION_S = 60.0
REPEATS = 9
QUICK_DURATION_S, QUICK_REPEATS = 5.0, 2
GAINS = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)
SETTINGS = RunSettings(plant="aircraft", controller="pid", gyro_preset="thesis")


def bare(models, scenario, frames: int) -> float:
    plant = make_plant(scenario, SETTINGS, models=models)
    plant.engage()
    run = plant.fdm.run
    start = time.perf_counter()
    for _ in range(frames):
        run()
    return time.perf_counter() - start


def closed_loop(models, scenario, frames: int) -> float:
    plant = make_plant(scenario, SETTINGS, models=models)
    theta0 = plant.engage()
    channel = make_channel(plant, SETTINGS, GAINS, scenario.dt_s)
    channel.reset(theta0)
    channel.gyro.set_noise(True)
    manager = plant.fdm.get_property_manager()
    theta = manager.get_node(P.THETA_RAD, False).get_double_value
    q = manager.get_node(P.Q_RAD_S, False).get_double_value
    qbar_psf = manager.get_node(P.QBAR_PSF, False).get_double_value
    ambient_r = manager.get_node(P.AMBIENT_T_R, False).get_double_value
    write_elevator = manager.get_node(P.SERVO_ELEVATOR_DELTA_RAD, False).set_double_value
    run, step, gyro, servo = plant.fdm.run, channel.step, channel.gyro, channel.servo
    stiffness_per_psf = plant.hinge.stiffness(PSF_TO_PA)  # N m/rad per psf, as the plant
    command, dt = theta0 + 3.0 * DEG, scenario.dt_s
    start = time.perf_counter()
    for _ in range(frames):
        gyro.set_temperature(ambient_r() * RANKINE_TO_KELVIN)
        servo.load_stiffness = qbar_psf() * stiffness_per_psf
        write_elevator(-step(dt, command, theta(), q()))
        run()
    return time.perf_counter() - start


def whole_run(models, scenario) -> float:
    """simulate() from the end of the trim to the DataFrame (the trim is timed on neither side)."""
    return _common.simulate_from_engage(scenario, SETTINGS, GAINS, models)[0]


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, "5 s flights, two repeats", argv)
    duration_s, repeats = (QUICK_DURATION_S, QUICK_REPEATS) if quick else (DURATION_S, REPEATS)
    base = load_scenario("thesis_12p5deg_aircraft")
    # a long hold the aircraft can keep up: +3 deg, with both faults on part of the time
    events = (Event("step", 1.0, (SetAction(P.CMD_THETA_DEG, 3.0, delta=True),)),
              Event("temperature", 10.0, (SetAction(P.FAULT_TEMPERATURE_ON, 1.0),)),
              Event("noise", 20.0, (SetAction(P.FAULT_NOISE_ON, 1.0),)))
    scenario = replace(base, events=events, end_s=base.start_s + duration_s)
    frames = int(round(scenario.duration_s / scenario.dt_s)) + 1
    models = ModelCache()
    t_bare, t_closed, t_run = [], [], []
    for _ in range(repeats):
        t_bare.append(bare(models, scenario, frames))
        t_closed.append(closed_loop(models, scenario, frames))
        t_run.append(whole_run(models, scenario))
    b, c, r = min(t_bare), min(t_closed), min(t_run)
    print(f"frames per run:                 {frames}")
    print(f"bare JSBSim, per frame:         {b / frames * 1e6:.2f} us")
    print(f"closed loop, per frame:         {c / frames * 1e6:.2f} us "
          f"(channel + property I/O {(c - b) / frames * 1e6:.2f} us)")
    print(f"whole run loop, per frame:      {r / frames * 1e6:.2f} us")
    print(f"run_loop_ratio: {r / b:.3f}")
    print(f"loop_overhead_ratio: {c / b:.3f}")


if __name__ == "__main__":
    main()
