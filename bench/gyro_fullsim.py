"""Full mechanical gyroscope model: exact matrix-exponential stepping against solve_ivp.

Both sides simulate 5 s of the thesis preset's 3-DoF mechanics (drive force F0 cos(wd t),
a 12.5 deg/s rate step at 0.1 s, both Coriolis directions), sampled at 40 points per drive
period (500k samples of all six mechanical states), in the same run:

- pitchlab: :class:`pitchlab.gyro.mems.fullsim.MechanicalStepper`, x[k+1] = expm(A(W) dt) x[k]
  with the powers of the step matrix applied in blocks;
- reference: ``scipy.integrate.solve_ivp(method="LSODA", rtol=1e-8)`` on the same equations,
  restarted at the rate step, with an absolute tolerance of 1e-8 of each state's steady
  amplitude, evaluated on the same time grid.

Repeats keep the fastest of each side (the machine is shared). Prints the agreement between
the two, then ``gyro_fullsim_speedup: X`` (solve_ivp time over pitchlab's) last. Target X >= 5.
BLAS runs single-threaded (bench/_common.py). ``--quick`` (CI): 0.25 s simulated (the rate step
at 0.05 s), one repeat each, a few seconds; its ratio is not a figure (the short run is
dominated by set-up).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import _common  # first: single-threaded BLAS before numpy loads
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pitchlab.gyro.mems.device import Device  # noqa: E402
from pitchlab.gyro.mems.fullsim import MechanicalStepper, fine_step, steady_state  # noqa: E402
from pitchlab.gyro.mems.lumped import phasor_response  # noqa: E402
from pitchlab.gyro.mems.presets import physical_params  # noqa: E402
from pitchlab.core.units import DEG  # noqa: E402

DURATION_S = 5.0
STEP_AT_S = 0.1
RATE = 12.5 * DEG
SAMPLES_PER_PERIOD = 40
REPEATS_OURS = 3
REPEATS_IVP = 1
QUICK_DURATION_S, QUICK_STEP_AT_S = 0.25, 0.05


def ours(model, dt, n_step, n_total, x0):
    rows = list(range(2 * model.n))
    t0 = time.perf_counter()
    rec, _ = MechanicalStepper(model, dt).run(x0, [n_step, n_total - n_step], [0.0, RATE], rows)
    return time.perf_counter() - t0, rec


def reference(model, dt, n_step, n_total, x0):
    n = model.n
    Minv = np.linalg.inv(model.M)
    wd = model.drive_frequency_rad_s
    force = np.concatenate([np.zeros(n), Minv @ model.drive_force])

    def rhs_for(rate):
        # x' = A x + b cos(wd t), A = [[0, I], [-M^-1 K, -M^-1 (C + W G)]]: one product a call
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-Minv @ model.K, -Minv @ (model.C + rate * model.G)]])

        def rhs(t, x):
            return A @ x + force * np.cos(wd * t)
        return rhs

    Z = phasor_response(model, wd, RATE)[0]
    scale = np.concatenate([np.abs(Z), wd * np.abs(Z)])
    atol = 1e-8 * scale
    t = np.arange(n_total + 1) * dt
    t0 = time.perf_counter()
    a = solve_ivp(rhs_for(0.0), (0.0, t[n_step]), x0[:2 * n], method="LSODA", rtol=1e-8, atol=atol,
                  t_eval=t[:n_step + 1])
    b = solve_ivp(rhs_for(RATE), (t[n_step], t[-1]), a.y[:, -1], method="LSODA", rtol=1e-8, atol=atol,
                  t_eval=t[n_step:])
    elapsed = time.perf_counter() - t0
    return elapsed, np.vstack([a.y.T, b.y.T[1:]]), scale


def main(argv: list[str] | None = None) -> None:
    quick = _common.quick_flag(__doc__, f"{QUICK_DURATION_S} s simulated, one repeat each", argv)
    duration_s, step_at_s = (QUICK_DURATION_S, QUICK_STEP_AT_S) if quick else (DURATION_S, STEP_AT_S)
    repeats_ours = 1 if quick else REPEATS_OURS
    device = Device(physical_params("thesis"))
    model = device.reference.model
    dt = fine_step(device, SAMPLES_PER_PERIOD)
    n_total = int(round(duration_s / dt))
    n_step = int(round(step_at_s / dt))
    x0 = steady_state(model, 0.0)
    t_ours = min(ours(model, dt, n_step, n_total, x0)[0] for _ in range(repeats_ours))
    _, rec = ours(model, dt, n_step, n_total, x0)
    runs = [reference(model, dt, n_step, n_total, x0) for _ in range(REPEATS_IVP)]
    t_ivp = min(r[0] for r in runs)
    ref, scale = runs[0][1], runs[0][2]
    err = np.max(np.abs(rec - ref) / scale, axis=0)
    print(f"samples:                    {n_total + 1} (dt {dt * 1e6:.3f} us, {SAMPLES_PER_PERIOD} per drive period)")
    print(f"matrix-exponential stepping: {t_ours:.3f} s")
    print(f"solve_ivp LSODA rtol 1e-8:   {t_ivp:.3f} s")
    names = [f"{c}" for c in model.coordinates] + [f"{c}'" for c in model.coordinates]
    print("largest difference / steady amplitude: " + ", ".join(f"{n} {e:.1e}" for n, e in zip(names, err)))
    print(f"gyro_fullsim_speedup: {t_ivp / t_ours:.1f}")


if __name__ == "__main__":
    main()
