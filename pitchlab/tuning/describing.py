"""The describing function of a controller block: the gain and phase of its output's first
harmonic for a sinusoidal error, at one amplitude and frequency.

For a linear controller it is the frequency response; for a fuzzy or ANFIS controller it shows
how the gain moves with the error's size, which is what sends a tuned fuzzy loop into a limit
cycle where a small error meets a high gain (docs/results.md, section 9). The block alone is
stepped (no plant): ``spec.build()`` from rest, ``cycles`` periods of
``e(t) = amplitude_v sin(2 pi f t)``, the first ``settle_cycles`` discarded, and the first
harmonic of the output over the rest, after its mean is removed.
"""

from __future__ import annotations

import math

import numpy as np
from pitchlab.design.controllers import designed_controller
from pitchlab.plants import DEFAULT_PLANT
from pitchlab.plants.bench import BENCH
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.scenarios import load_scenario


def describing_gain(spec, amplitude_v: float, frequency_hz: float, dt_s: float = 1.0 / 120.0, cycles: int = 12,
                    settle_cycles: int = 4) -> complex:
    """Complex gain U1 / E1 (V/V) of ``spec``'s block at one amplitude (V) and frequency (Hz)."""
    if not (amplitude_v > 0 and frequency_hz > 0 and dt_s > 0 and cycles > settle_cycles >= 0):
        raise ValueError("amplitude_v, frequency_hz and dt_s must be positive, cycles > settle_cycles >= 0")
    block = spec.build()
    block.reset()
    n = int(round(cycles / (frequency_hz * dt_s)))
    t = np.arange(1, n + 1) * dt_s
    e = amplitude_v * np.sin(2.0 * math.pi * frequency_hz * t)
    u = np.array([block.step(dt_s, float(v)) for v in e])
    keep = t > settle_cycles / frequency_hz
    tk, uk = t[keep], u[keep] - u[keep].mean()
    phasor = np.exp(-2j * math.pi * frequency_hz * tk)
    u1 = 2.0 * np.mean(uk * phasor)
    e1 = 2.0 * np.mean(amplitude_v * np.sin(2.0 * math.pi * frequency_hz * tk) * phasor)
    return complex(u1 / e1)


def describing_table(controllers, frequencies_hz=(0.3, 0.9, 1.5), amplitude_deg: float = 0.5,
                     scenario: str = "thesis_12p5deg_aircraft", root=None):
    """Gain (V/V) and phase (deg) of each controller, as designed or shipped on ``scenario``'s
    plant, at each frequency, for an attitude error of ``amplitude_deg`` (through the pitch
    transmitter's gain, V/deg). One row per controller."""
    import cmath

    import pandas as pd

    sc = load_scenario(scenario, root)
    plant = sc.settings.get("plant", DEFAULT_PLANT)
    models = ModelCache(root)
    volts = amplitude_deg * BENCH.transmitter.ktr_v_per_deg
    rows = []
    for name in controllers:
        spec = designed_controller(sc, plant, name, root, models)[0]
        row = {"controller": name}
        for f in frequencies_hz:
            g = describing_gain(spec, volts, f)
            row[f"gain_{f:g}hz"] = abs(g)
            row[f"phase_{f:g}hz_deg"] = math.degrees(cmath.phase(g))
        base = getattr(spec, "base", spec)
        row.update({"kp": base.kp, "ki_per_s": base.ki, "kd_s": base.kd})
        rows.append(row)
    return pd.DataFrame(rows).set_index("controller")


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="describing functions of controllers as designed or shipped")
    parser.add_argument("--controllers", required=True, help="comma-separated controller names")
    parser.add_argument("--frequencies-hz", default="0.3,0.9,1.5")
    parser.add_argument("--amplitude-deg", type=float, default=0.5)
    args = parser.parse_args(argv)
    table = describing_table([c.strip() for c in args.controllers.split(",")],
                             tuple(float(f) for f in args.frequencies_hz.split(",")), args.amplitude_deg)
    print(table.to_string(float_format=lambda v: f"{v:.2f}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
