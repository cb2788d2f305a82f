"""The thesis's Chapter 3 study of the gyroscope, as a MEMS engineer would characterise it.

:func:`run_characterisation` (the CLI's ``pitchlab gyro characterise``) studies a design in
two configurations, the "thesis" one (its read-out and fault severity) and the "datasheet"
one (Table 2.1's noise floor, for the Allan deviation), beside the other 3-DoF topology, and
writes, each with a CSV and a PNG:

- ``steps``: full-simulation step responses to -0.5, -0.15, 12.5, 20, 25, 33, 35 deg/s;
- ``faults``: 12.5 and 33 deg/s at the ISA temperature of 3084 m, with noise, with both;
- ``frequency_response``: drive and sense amplitudes by the T-matrix (3.14)-(3.19);
- ``scale_factor``: scale factor and bias against temperature;
- ``allan``: overlapping Allan deviation of static records, ARW and bias instability;
- ``reduced_vs_full``: the in-loop model against the full simulation;
- ``summary``: the figures side by side for both topologies, with Chapter 3's.

Design file: a JSON object of :class:`~.design.GyroDesign` fields (SI units, names as in the
dataclass). ``topology`` picks the base design whose values fill the fields not given
(:data:`~.design.DEFAULT_DESIGN` or :data:`~.design.SENSE_TOPOLOGY_DESIGN`); the flexure length
a topology does not use must be absent or null. Example::

    {"name": "longer-sense-beams", "L2y_m": 3.75e-4, "sense_quality_factor": 25}

Everything is computed before anything is written; each file is written to a temporary
file and moved into place (``os.replace``), so a failed run leaves earlier results intact.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from pitchlab.core.errors import PitchlabError
from pitchlab.flight.metrics import step_metrics
from pitchlab.core.units import DEG, DEG_PER_HOUR, RAD_TO_DEG
from pitchlab.gyro.mems import allan
from pitchlab.gyro.mems.design import DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN, GyroDesign, plate_side_m
from pitchlab.gyro.mems.device import Device, PhysicalParams
from pitchlab.gyro.mems.fullsim import simulate, step_input
from pitchlab.gyro.mems.lumped import flat_region, mode_frequencies_Hz, phasor_response, t_matrix_response, lumped_model
from pitchlab.gyro.mems.presets import (DATASHEET_WHITE_DPH_RTHZ, THESIS_NOISE_BAND, THESIS_TEMPERATURE_K, physical_params)
from pitchlab.gyro.mems.reduced import ReducedGyro

STEP_RATES_DPS = (-0.5, -0.15, 12.5, 20.0, 25.0, 33.0, 35.0)
"""Chapter 3's input rates."""
FAULT_RATES_DPS = (12.5, 33.0)
BOLTZMANN_J_PER_K = 1.380649e-23
BIAS_INSTABILITY_ASSUMED_DPH = 10.0
"""Bias instability switched on for the second Allan record (an assumption: Table 2.1 gives
none); realised as flicker noise over 0.6-60 s (correlation times 0.3, 3 and 30 s)."""
STEP_AT_S = 0.02
STEP_WINDOW_S = 0.15
NOISE_FULL_S = 1.0
NOISE_REDUCED_S = 30.0
NOISE_HOLD_S = 1e-3
ALLAN_RECORD_S = 200.0
ALLAN_DT_S = 1e-3
STEP_PHASES = 8
RESULT_FILES = ("steps.csv", "steps.png", "faults.csv", "faults.png", "frequency_response.csv",
                "frequency_response.png", "scale_factor.csv", "scale_factor.png", "allan.csv", "allan.png",
                "reduced_vs_full.csv", "reduced_vs_full.png", "summary.csv", "design.json")
"""Every file a run writes (a directory holding any of them holds results)."""


# -- design files ---------------------------------------------------------------------------

def load_design(path: str | os.PathLike) -> GyroDesign:
    """Read a design file (module docstring); PitchlabError names the file and the field."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PitchlabError(f"design {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PitchlabError(f"design {p}: cannot be read ({exc.__class__.__name__})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PitchlabError(f"design {p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    if not isinstance(data, dict):
        raise PitchlabError(f"design {p}: must be a JSON object of GyroDesign fields")
    names = [f.name for f in dataclasses.fields(GyroDesign)]
    for key in data:
        if key not in names:
            raise PitchlabError(f"design {p}: unknown field {key!r}; allowed: {', '.join(names)}")
    topology = data.get("topology", DEFAULT_DESIGN.topology)
    base = {DEFAULT_DESIGN.topology: DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN.topology: SENSE_TOPOLOGY_DESIGN}.get(topology)
    if base is None:
        raise PitchlabError(f"design {p}: topology = {topology!r}; allowed: "
                            f"{DEFAULT_DESIGN.topology}, {SENSE_TOPOLOGY_DESIGN.topology}")
    changes = {}
    for key, value in data.items():
        if key in ("name", "topology"):
            if not isinstance(value, str):
                raise PitchlabError(f"design {p}: {key} = {value!r} must be a string")
        elif value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise PitchlabError(f"design {p}: {key} = {value!r} is not a number")
        changes[key] = float(value) if isinstance(value, int) and not isinstance(value, bool) else value
    if "name" not in changes:
        changes["name"] = p.stem
    design = dataclasses.replace(base, **changes)
    problems = design.problems()
    if problems:
        raise PitchlabError(f"design {p}: {problems[0]}")
    try:
        _check_usable(design)
    except ValueError as exc:
        raise PitchlabError(f"design {p}: {exc}") from None
    return design


def _check_usable(design: GyroDesign) -> None:
    """Reject designs the models cannot treat (one line)."""
    if design.sense_quality_factor <= 0.5 or design.drive_quality_factor <= 0.5:
        raise ValueError("quality factors must exceed 0.5 (underdamped modes)")
    if abs(design.kE_per_K) * 200.0 >= 1.0:
        raise ValueError(f"kE_per_K = {design.kE_per_K} would make E(T) vanish within 200 K")
    model = lumped_model(design)
    try:
        flat_region(model)
    except Exception:
        raise ValueError("the 2-DoF response has no flat region between its modes; "
                         "allowed: designs with two separated 2-DoF modes") from None


# -- configurations -------------------------------------------------------------------------

def configurations(design: GyroDesign | None) -> tuple[PhysicalParams, PhysicalParams]:
    """(thesis, datasheet) configurations of ``design`` (None: the presets themselves)."""
    thesis, datasheet = physical_params("thesis"), physical_params("datasheet")
    if design is None:
        return thesis, datasheet
    return (dataclasses.replace(thesis, name=f"{design.name} (thesis)", design=design),
            dataclasses.replace(datasheet, name=f"{design.name} (datasheet)", design=design))


def second_topology_params(design: GyroDesign) -> PhysicalParams:
    """The other topology's default design in the thesis configuration."""
    other = SENSE_TOPOLOGY_DESIGN if design.topology == DEFAULT_DESIGN.topology else DEFAULT_DESIGN
    thesis = physical_params("thesis")
    if other.topology == DEFAULT_DESIGN.topology:
        return thesis
    return dataclasses.replace(thesis, name=f"{other.name} (thesis)", design=other)


# -- the study ------------------------------------------------------------------------------

def _step_case(device: Device, rate_dps: float, temperature_K: float | None = None, t_step: float = STEP_AT_S,
               window: float = STEP_WINDOW_S, record_every: int = 10):
    res = simulate(device, t_step + window, *step_input(t_step, rate_dps * DEG), temperature_K=temperature_K,
                   record_every=record_every)
    return res


def _metrics(res, rate_dps: float, t_step: float = STEP_AT_S) -> dict:
    t, y = res.time_s, res.output_rad_s * RAD_TO_DEG
    k = t >= t_step - 1e-12
    m = step_metrics(t[k] - t[k][0], y[k], rate_dps, y0=float(y[~k][-1]) if np.any(~k) else 0.0)
    tail = t >= t[-1] - 0.02
    m["final_dps"] = float(np.mean(y[tail]))
    return m


def steps_study(device: Device) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Full-simulation step responses; (time series, metrics per rate)."""
    series, rows = [], []
    sf = device.params.readout.scale_factor_V_per_dps * 1e3
    for rate in STEP_RATES_DPS:
        res = _step_case(device, rate)
        m = _metrics(res, rate)
        series.append(pd.DataFrame({"input_dps": rate, "time_s": res.time_s,
                                    "rate_in_dps": res.rate_rad_s * RAD_TO_DEG,
                                    "output_dps": res.output_rad_s * RAD_TO_DEG}))
        rows.append({"input_dps": rate, "overshoot_pct": m["overshoot_pct"], "rise_time_ms": 1e3 * m["rise_time_s"],
                     "settling_time_ms": 1e3 * m["settling_time_s"], "final_dps": m["final_dps"],
                     "scale_factor_mV_per_dps": sf * m["final_dps"] / rate})
    return pd.concat(series, ignore_index=True), pd.DataFrame(rows)


def _noise_rates(params: PhysicalParams, rate_dps: float, duration_s: float, seed: int, temperature_K=None):
    """The effective rate the sense mode sees under the noise fault, held every NOISE_HOLD_S."""
    g = ReducedGyro(params, seed=seed)
    g.set_noise(True)
    n = int(round(duration_s / NOISE_HOLD_S))
    w = np.array([g.effective_rate(NOISE_HOLD_S, rate_dps * DEG) for _ in range(n)])
    return np.arange(n) * NOISE_HOLD_S, w


def _reduced_run(params: PhysicalParams, rate_dps: float, duration_s: float, dt: float, seed: int,
                 temperature_K: float | None, noise: bool) -> np.ndarray:
    g = ReducedGyro(params, seed=seed)
    g.reset(rate_dps * DEG)
    if temperature_K is not None:
        g.set_temperature(temperature_K)
    g.set_noise(noise)
    u = rate_dps * DEG
    step = g.step
    return np.array([step(dt, u) for _ in range(int(round(duration_s / dt)))])


def faults_study(device: Device, seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """12.5 and 33 deg/s with the 3084 m temperature, with noise, with both (full simulation),
    plus long reduced-model records for the noise statistics."""
    params = device.params
    series, rows = [], []
    for rate in FAULT_RATES_DPS:
        ref = _step_case(device, rate, window=0.3, record_every=100)
        settled = ref.time_s >= STEP_AT_S + 0.1
        base = float(np.mean(ref.output_rad_s[settled])) * RAD_TO_DEG
        for case, T, noisy in (("temperature", THESIS_TEMPERATURE_K, False), ("noise", None, True),
                               ("both", THESIS_TEMPERATURE_K, True)):
            if noisy:
                times, w = _noise_rates(params, rate, NOISE_FULL_S, seed)
                times = np.concatenate([[0.0], times + STEP_AT_S])
                w = np.concatenate([[0.0], w])
                res = simulate(device, STEP_AT_S + NOISE_FULL_S, times, w, temperature_K=T, record_every=100)
            else:
                res = _step_case(device, rate, temperature_K=T, window=0.3, record_every=100)
            y = res.output_rad_s * RAD_TO_DEG
            after = res.time_s >= STEP_AT_S + (0.05 if noisy else 0.1)
            disc = 100.0 * (y[after] - rate) / rate
            row = {"input_dps": rate, "case": case, "temperature_K": T or params.reference_temperature_K,
                   "mean_change_pct": 100.0 * (np.mean(y[after]) - base) / base,
                   "p95_abs_discrepancy_pct": float(np.percentile(np.abs(disc), 95)),
                   "max_abs_discrepancy_pct": float(np.max(np.abs(disc)))}
            if noisy:
                red = _reduced_run(params, rate, NOISE_REDUCED_S, NOISE_HOLD_S, seed + 1, T, True)
                d = (red * RAD_TO_DEG - rate) / rate
                row["reduced_fraction_within_5pct"] = float(np.mean(np.abs(d) <= THESIS_NOISE_BAND))
                row["reduced_p95_abs_discrepancy_pct"] = float(np.percentile(np.abs(100.0 * d), 95))
            rows.append(row)
            series.append(pd.DataFrame({"input_dps": rate, "case": case, "time_s": res.time_s,
                                        "rate_in_dps": res.rate_rad_s * RAD_TO_DEG, "output_dps": y}))
    return pd.concat(series, ignore_index=True), pd.DataFrame(rows)


def frequency_study(device: Device) -> pd.DataFrame:
    """Drive and sense frequency responses by the T-matrix, with the phasor solve beside it."""
    model = device.reference.model
    f = np.linspace(1000.0, 4000.0, 1501)
    w = 2.0 * math.pi * f
    rate = 12.5 * DEG
    _, _, amp = t_matrix_response(model, w, rate)
    Z = phasor_response(model, w, rate)
    rel = np.max(np.abs(amp - np.abs(Z)) / np.maximum(np.abs(Z), 1e-300), axis=1)
    # the sense suspension alone, per unit force on the Coriolis coordinate
    Fs = np.zeros(model.n)
    Fs[model.coriolis_index] = 1.0
    _, _, amp_s = t_matrix_response(model, w, 0.0, force=Fs)
    names = model.coordinates
    out = {"frequency_Hz": f}
    for i in model.drive_block:
        out[f"drive_{names[i]}_um"] = amp[:, i] * 1e6
    out[f"sense_{names[model.detect_index]}_nm_at_12p5dps"] = amp[:, model.detect_index] * 1e9
    out[f"sense_{names[model.detect_index]}_per_force_m_per_N"] = amp_s[:, model.detect_index]
    out["tmatrix_vs_phasor_rel"] = rel
    return pd.DataFrame(out)


def scale_factor_study(devices: dict[str, Device]) -> pd.DataFrame:
    """Steady-state scale factor and bias from -40 to +85 degC for each configuration."""
    temps = np.arange(233.15, 358.15 + 1e-9, 2.5)
    rows = []
    for label, dev in devices.items():
        sf0 = dev.params.readout.scale_factor_V_per_dps * 1e3
        for T in temps:
            op = dev.at(float(T))
            r = op.scale_factor_ratio
            rows.append({"configuration": label, "temperature_K": float(T), "scale_factor_mV_per_dps": sf0 * r,
                         "scale_factor_change_ppm": 1e6 * (r - 1.0), "bias_dph": op.bias_rad_s / DEG_PER_HOUR})
    return pd.DataFrame(rows)


def measured_sensitivity_ppm_per_K(device: Device, dT: float = 5.0, rate_dps: float = 12.5) -> float:
    """Scale-factor sensitivity from full simulations at T0 -+ dT (settled step responses)."""
    finals = []
    for T in (device.params.reference_temperature_K - dT, device.params.reference_temperature_K + dT):
        res = _step_case(device, rate_dps, temperature_K=T, window=0.2)
        tail = res.time_s >= res.time_s[-1] - 0.04
        bias = device.at(T).bias_rad_s
        # before the output stage (its quantum would hide ppm changes), bias removed
        finals.append(float(np.mean(res.filtered_rad_s[tail])) - bias)
    return 1e6 * (finals[1] / finals[0] - 1.0) / (2.0 * dT)


def allan_study(params: PhysicalParams, seed: int = 0) -> tuple[pd.DataFrame, dict]:
    """Static records of the datasheet configuration: as given, and with bias instability."""
    records = {"datasheet": params,
               "datasheet+bias_instability": dataclasses.replace(
                   params, faults=dataclasses.replace(params.faults, bias_instability_dph=BIAS_INSTABILITY_ASSUMED_DPH,
                                                      bias_instability_correlation_s=30.0))}
    frames, figures = [], {}
    n = int(round(ALLAN_RECORD_S / ALLAN_DT_S))
    for label, p in records.items():
        g = ReducedGyro(p, seed=seed)
        g.set_noise(True)
        step = g.step
        y = np.array([step(ALLAN_DT_S, 0.0) for _ in range(n)])
        tau, sig = allan.overlapping_allan_deviation(y, ALLAN_DT_S)
        sig_dph = sig / DEG_PER_HOUR
        arw = allan.angle_random_walk(tau, sig_dph, tau_range=(0.05, 1.0))
        bi, tau_min, reached = allan.bias_instability(tau, sig_dph)
        slope = allan.fit_slope(tau[(tau >= 0.05) & (tau <= 1.0)], sig[(tau >= 0.05) & (tau <= 1.0)])
        figures[label] = {"arw_dph_rthz": arw, "bias_instability_dph": bi, "tau_min_s": tau_min,
                          "floor_reached": reached, "white_slope": slope}
        frames.append(pd.DataFrame({"record": label, "tau_s": tau, "allan_deviation_dph": sig_dph,
                                    "white_line_dph": arw / np.sqrt(tau)}))
    return pd.concat(frames, ignore_index=True), figures


def reduced_vs_full_study(device: Device, rates=FAULT_RATES_DPS, phases: int = STEP_PHASES,
                          frame_dt: float = 1e-3, window: float = 0.1) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The in-loop model against the full simulation on steps, at ``phases`` drive phases.

    The step falls at a frame boundary of the reduced model, and at that time shifted by
    j/phases of a drive period in the full simulation. Returns (time series of the first
    phase, error table)."""
    params = device.params
    period = 2.0 * math.pi / device.reference.wd
    n_frames = int(round(window / frame_dt))
    k_step = int(round(STEP_AT_S / frame_dt))
    rows, series = [], []
    for rate in rates:
        for T in (None, THESIS_TEMPERATURE_K):
            g = ReducedGyro(params)
            if T is not None:
                g.set_temperature(T)
            u = rate * DEG
            red = np.array([g.output] + [g.step(frame_dt, u if k >= k_step else 0.0) for k in range(n_frames)])
            t_frames = np.arange(n_frames + 1) * frame_dt
            errs = []
            fulls = []
            for j in range(phases):
                shift = j * period / phases
                res = simulate(device, window + shift, *step_input(k_step * frame_dt + shift, u), temperature_K=T)
                full = np.interp(t_frames + shift, res.time_s, res.output_rad_s)
                fulls.append(full)
                errs.append(np.max(np.abs(red - full)) / abs(u) * 100.0)
                if j == 0:
                    series.append(pd.DataFrame({"input_dps": rate, "temperature_K": T or params.reference_temperature_K,
                                                "time_s": t_frames, "reduced_dps": red * RAD_TO_DEG,
                                                "full_dps": full * RAD_TO_DEG}))
            mean_full = np.mean(fulls, axis=0)
            rows.append({"input_dps": rate, "temperature_K": T or params.reference_temperature_K,
                         "max_error_pct_of_rate": float(np.max(errs)),
                         "min_error_pct_of_rate": float(np.min(errs)),
                         "phase_averaged_error_pct_of_rate": float(np.max(np.abs(red - mean_full)) / abs(u) * 100.0)})
    return pd.concat(series, ignore_index=True), pd.DataFrame(rows)


def brownian_floor_dph_rthz(device: Device, temperature_K: float | None = None) -> float:
    """Thermomechanical (Brownian) noise floor of the design, as an angle random walk.

    The damping of the Coriolis mass makes a white force noise of one-sided PSD 4 kB T c; its
    in-phase part, referred to the Coriolis force 2 m wd |Xd| W, is a white rate noise of
    Allan density sqrt(4 kB T c) / (2 m wd |Xd|).
    """
    op = device.reference
    T = device.params.reference_temperature_K if temperature_K is None else temperature_K
    model = op.model
    ci = model.coriolis_index
    m, c = model.M[ci, ci], model.C[ci, ci]
    return math.sqrt(4.0 * BOLTZMANN_J_PER_K * T * c) / (2.0 * m * op.wd * abs(op.Xd)) / DEG_PER_HOUR


def design_figures(device: Device) -> dict:
    """Modes, flat region, drive amplitude, sensitivity, noise floor, plate sizes."""
    op = device.reference
    model = op.model
    modes = mode_frequencies_Hz(model)
    low, flat, high = flat_region(model)
    d = device.params.design
    sens = device.temperature_sensitivity_ppm_per_K()
    return {"modes_Hz": modes, "flat": (low, flat, high), "drive_Hz": op.wd / (2 * math.pi),
            "drive_amplitude_um": abs(op.Xd) * 1e6,
            "sense_nm_per_dps": device.calibration.sensitivity_m_per_rad_s * DEG * 1e9,
            "output_gain": device.calibration.output_gain, "sensitivity": sens,
            "brownian_dph_rthz": brownian_floor_dph_rthz(device),
            "plate_um": [plate_side_m(d, m) * 1e6 for m in (d.m1_kg, d.mf_kg, d.m2_kg)]}


def study(params: PhysicalParams, datasheet: PhysicalParams | None, progress=None, label: str = "",
          full: bool = True) -> dict:
    """Every table of one design (``full=False``: the lighter set for the second topology)."""
    def report(stage, frac):
        if progress is not None:
            progress(f"{label}{stage}", frac)

    dev = Device(params)
    out = {"params": params, "device": dev}
    report("design", 0.0)
    out["design"] = design_figures(dev)
    report("steps", 0.1)
    out["steps"], out["step_metrics"] = steps_study(dev)
    report("faults", 0.25)
    out["faults"], out["fault_table"] = faults_study(dev)
    report("frequency response", 0.45)
    out["frequency"] = frequency_study(dev)
    report("scale factor", 0.5)
    devices = {"thesis": dev}
    if datasheet is not None:
        devices["datasheet"] = Device(datasheet)
    out["scale_factor"] = scale_factor_study(devices)
    out["measured_sensitivity"] = {k: measured_sensitivity_ppm_per_K(v) for k, v in devices.items()}
    out["predicted_sensitivity"] = {k: v.temperature_sensitivity_ppm_per_K() for k, v in devices.items()}
    if full and datasheet is not None:
        report("allan deviation", 0.6)
        out["allan"], out["allan_figures"] = allan_study(datasheet)
    report("reduced against full", 0.8)
    out["reduced_vs_full"], out["reduced_table"] = reduced_vs_full_study(dev)
    report("done", 1.0)
    return out


# -- summary --------------------------------------------------------------------------------

def _fault(table: pd.DataFrame, rate: float, case: str, column: str) -> float:
    row = table[(table["input_dps"] == rate) & (table["case"] == case)]
    return float(row[column].iloc[0]) if column in row and len(row) else math.nan


def summary_rows(s: dict) -> list[tuple[str, str, float, str]]:
    """(quantity, unit, value, Chapter 3's figure) rows of one design's study."""
    d = s["design"]
    m = s["step_metrics"]
    pos = m[m["input_dps"] > 0]
    ft = s["fault_table"]
    rt = s["reduced_table"]
    rows = [
        ("topology", "-", s["params"].design.topology, "2dof-drive"),
        ("mode 1", "Hz", d["modes_Hz"][0], ""), ("mode 2", "Hz", d["modes_Hz"][1], ""),
        ("mode 3", "Hz", d["modes_Hz"][2], ""),
        ("flat region low", "Hz", d["flat"][0], ""), ("flat point", "Hz", d["flat"][1], ""),
        ("flat region high", "Hz", d["flat"][2], ""),
        ("drive frequency", "Hz", d["drive_Hz"], ""), ("drive amplitude", "um", d["drive_amplitude_um"], ""),
        ("sense displacement per rate", "nm/(deg/s)", d["sense_nm_per_dps"], ""),
        ("output gain after demodulation", "V/V", d["output_gain"], ""),
        ("scale factor at T0 (12.5 deg/s step)", "mV/(deg/s)",
         float(m.loc[m["input_dps"] == 12.5, "scale_factor_mV_per_dps"].iloc[0]), "15.7 (Table 2.1)"),
        ("step overshoot, min over rates", "%", float(pos["overshoot_pct"].min()), "4.53"),
        ("step overshoot, max over rates", "%", float(pos["overshoot_pct"].max()), "5.85"),
        ("step rise time 10-90 %", "ms", float(pos["rise_time_ms"].mean()), ""),
        ("step settling time 2 %", "ms", float(pos["settling_time_ms"].max()), "no oscillation"),
    ]
    for rate in FAULT_RATES_DPS:
        rows.append((f"temperature 268.1 K: response change (scale factor and bias) at {rate:g} deg/s", "%",
                     _fault(ft, rate, "temperature", "mean_change_pct"), "+0.05"))
    ms, ps = s["measured_sensitivity"]["thesis"], s["predicted_sensitivity"]["thesis"]
    rows += [("SF temperature sensitivity at T0, full simulation", "ppm/K", ms, ""),
             ("SF temperature sensitivity at T0, from kE through the design", "ppm/K", ps["total"], ""),
             ("  of which drive amplitude", "ppm/K", ps["drive"], ""),
             ("  of which sense gain", "ppm/K", ps["sense"], ""),
             ("  of which demodulator phase", "ppm/K", ps["phase"], ""),
             ("kE", "ppm/K", ps["kE_ppm_per_K"], "")]
    if "datasheet" in s["measured_sensitivity"]:
        md, pd_ = s["measured_sensitivity"]["datasheet"], s["predicted_sensitivity"]["datasheet"]
        rows += [("datasheet configuration: SF sensitivity, full simulation", "ppm/K", md, "1086.01 (Table 2.1)"),
                 ("datasheet configuration: SF sensitivity, from the design", "ppm/K", pd_["total"], "1086.01 (Table 2.1)")]
    for rate in FAULT_RATES_DPS:
        rows += [(f"noise: p95 |discrepancy| at {rate:g} deg/s, full simulation 1 s", "%",
                  _fault(ft, rate, "noise", "p95_abs_discrepancy_pct"), "5"),
                 (f"noise: fraction within +-5 % at {rate:g} deg/s, reduced 30 s", "-",
                  _fault(ft, rate, "noise", "reduced_fraction_within_5pct"), "0.95 (read of +-5 %)"),
                 (f"temperature and noise: p95 |discrepancy| at {rate:g} deg/s, full 1 s", "%",
                  _fault(ft, rate, "both", "p95_abs_discrepancy_pct"), "10")]
    if "allan_figures" in s:
        a = s["allan_figures"]["datasheet"]
        b = s["allan_figures"]["datasheet+bias_instability"]
        rows += [("angle random walk (datasheet, Allan)", "deg/h/sqrt(Hz)", a["arw_dph_rthz"], "13.72 (Table 2.1)"),
                 ("angle random walk against Table 2.1", "%", 100.0 * (a["arw_dph_rthz"] / DATASHEET_WHITE_DPH_RTHZ - 1.0), ""),
                 ("Allan slope over 0.05-1 s", "-", a["white_slope"], "-0.5 (white noise)"),
                 ("bias instability bound (datasheet, no floor in record)" if not a["floor_reached"]
                  else "bias instability (datasheet)", "deg/h", a["bias_instability_dph"], ""),
                 ("bias instability read off (fault on)", "deg/h", b["bias_instability_dph"],
                  f"{BIAS_INSTABILITY_ASSUMED_DPH:g} (assumed input)"),
                 ("tau at the Allan minimum (fault on)", "s", b["tau_min_s"], "")]
    rows.append(("Brownian noise floor of the design", "deg/h/sqrt(Hz)", d["brownian_dph_rthz"], ""))
    for _, r in rt.iterrows():
        T = "268.1 K" if abs(r["temperature_K"] - THESIS_TEMPERATURE_K) < 1e-6 else "T0"
        rows.append((f"reduced vs full, {r['input_dps']:g} deg/s step, {T}: worst over step phase",
                     "% of rate", r["max_error_pct_of_rate"], "issue: <= 0.5"))
        rows.append((f"reduced vs full, {r['input_dps']:g} deg/s step, {T}: phase-averaged", "% of rate",
                     r["phase_averaged_error_pct_of_rate"], ""))
    return rows


def summary_table(first: dict, second: dict) -> pd.DataFrame:
    """Both designs side by side, with Chapter 3's figures."""
    a, b = summary_rows(first), summary_rows(second)
    bmap = {q: v for q, _, v, _ in b}
    name_a = first["params"].design.name
    name_b = second["params"].design.name
    if name_b == name_a:
        name_b += " (2)"
    rows = [{"quantity": q, "unit": u, name_a: v, name_b: bmap.get(q, math.nan), "chapter3": c} for q, u, v, c in a]
    return pd.DataFrame(rows)


# -- plots ------------------------------------------------------------------------------------

def _figures(first: dict) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = {}
    # steps
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    steps = first["steps"]
    for rate, g in steps.groupby("input_dps", sort=True):
        a = ax[0] if abs(rate) >= 1 else ax[1]
        a.plot(1e3 * (g["time_s"] - STEP_AT_S), g["output_dps"], label=f"{rate:g} deg/s")
    for a in ax:
        a.set_xlabel("time from step, ms")
        a.set_ylabel("output, deg/s")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Step responses, full simulation")
    figs["steps.png"] = fig
    # faults
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for a, rate in zip(ax, FAULT_RATES_DPS):
        g = first["faults"][first["faults"]["input_dps"] == rate]
        for case, h in g.groupby("case", sort=False):
            a.plot(h["time_s"], h["output_dps"], label=case, lw=0.8)
        a.axhspan(rate * 0.95, rate * 1.05, color="0.9", zorder=0, label="+-5 %")
        a.set_title(f"{rate:g} deg/s")
        a.set_xlabel("time, s")
        a.set_ylabel("output, deg/s")
        a.legend(fontsize=8)
    figs["faults.png"] = fig
    # frequency response
    fr = first["frequency"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for col in fr.columns:
        if col.startswith("drive_"):
            ax[0].semilogy(fr["frequency_Hz"], fr[col], label=col)
        elif col.endswith("_nm_at_12p5dps"):
            ax[1].semilogy(fr["frequency_Hz"], fr[col], label=col)
    low, flat, high = first["design"]["flat"]
    for a in ax:
        a.axvspan(low, high, color="0.9", zorder=0, label="flat region +-5 %")
        a.axvline(first["design"]["drive_Hz"], color="k", ls=":", label="drive")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_ylabel("drive amplitude, um")
    ax[1].set_ylabel("sense amplitude, nm")
    ax[1].set_xlabel("drive frequency, Hz")
    figs["frequency_response.png"] = fig
    # scale factor
    sf = first["scale_factor"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for label, g in sf.groupby("configuration", sort=False):
        ax[0].plot(g["temperature_K"], g["scale_factor_change_ppm"], label=label)
        ax[1].plot(g["temperature_K"], g["bias_dph"], label=label)
    for a in ax:
        a.axvline(THESIS_TEMPERATURE_K, color="k", ls=":", label="3084 m ISA")
        a.set_xlabel("temperature, K")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_ylabel("scale-factor change, ppm")
    ax[1].set_ylabel("bias, deg/h")
    figs["scale_factor.png"] = fig
    # allan
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, g in first["allan"].groupby("record", sort=False):
        ax.loglog(g["tau_s"], g["allan_deviation_dph"], label=label)
    g = first["allan"][first["allan"]["record"] == "datasheet"]
    ax.loglog(g["tau_s"], g["white_line_dph"], "k:", label="ARW line")
    ax.set_xlabel("tau, s")
    ax.set_ylabel("Allan deviation, deg/h")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    figs["allan.png"] = fig
    # reduced vs full
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (rate, T), g in first["reduced_vs_full"].groupby(["input_dps", "temperature_K"], sort=False):
        ax.plot(g["time_s"], g["full_dps"], lw=2, alpha=0.5, label=f"full {rate:g} deg/s, {T:.1f} K")
        ax.plot(g["time_s"], g["reduced_dps"], "--", label=f"reduced {rate:g} deg/s, {T:.1f} K")
    ax.set_xlabel("time, s")
    ax.set_ylabel("output, deg/s")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    figs["reduced_vs_full.png"] = fig
    return figs


# -- writing --------------------------------------------------------------------------------

def _csv_bytes(df: pd.DataFrame) -> bytes:
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.9g", lineterminator="\n")
    return buf.getvalue().encode("utf-8")


def _png_bytes(fig) -> bytes:
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _check_out_dir(out_dir: Path, force: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise PitchlabError(f"output {out_dir}: is a file, not a directory")
    if out_dir.is_dir() and not force:
        present = [name for name in RESULT_FILES if (out_dir / name).exists()]
        if present:
            raise PitchlabError(f"output {out_dir}: already holds results ({present[0]}, ...); "
                                f"use --force to overwrite, or another --out")


def run_characterisation(design_path: str | None, out_dir: Path, force: bool = False, progress=None) -> pd.DataFrame:
    """Reproduce Chapter 3's study for a design file (None: the default design) into ``out_dir``.

    Returns the summary table (also written as ``summary.csv``). Prints nothing; reports
    ``progress(stage, fraction)`` when given. Raises PitchlabError for a bad design file or
    an output directory that already holds results (unless ``force``).
    """
    out_dir = Path(out_dir)
    _check_out_dir(out_dir, force)
    design = None if design_path is None else load_design(design_path)

    def sub(offset, span, prefix):
        if progress is None:
            return None
        return lambda stage, frac: progress(f"{prefix}{stage}", offset + span * frac)

    thesis, datasheet = configurations(design)
    try:
        first = study(thesis, datasheet, sub(0.0, 0.7, ""), full=True)
        other = second_topology_params(thesis.design)
        second = study(other, None, sub(0.7, 0.25, f"{other.design.topology}: "), full=False)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
        raise PitchlabError(f"characterisation failed for design "
                            f"{design_path or thesis.design.name}: {exc}") from None
    summary = summary_table(first, second)
    if progress is not None:
        progress("writing", 0.95)
    files = {
        "steps.csv": _csv_bytes(first["steps"]),
        "faults.csv": _csv_bytes(first["faults"].merge(first["fault_table"], on=["input_dps", "case"], how="left")),
        "frequency_response.csv": _csv_bytes(first["frequency"]),
        "scale_factor.csv": _csv_bytes(first["scale_factor"]),
        "allan.csv": _csv_bytes(first["allan"]),
        "reduced_vs_full.csv": _csv_bytes(first["reduced_vs_full"].merge(
            first["reduced_table"], on=["input_dps", "temperature_K"], how="left")),
        "summary.csv": _csv_bytes(summary),
        "design.json": (json.dumps({"thesis_configuration": _jsonable(thesis),
                                    "datasheet_configuration": _jsonable(datasheet),
                                    "second_topology": _jsonable(other)}, indent=2, sort_keys=True) + "\n").encode(),
    }
    for name, fig in _figures(first).items():
        files[name] = _png_bytes(fig)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in RESULT_FILES:
        _write_atomic(out_dir / name, files[name])
    if progress is not None:
        progress("done", 1.0)
    return summary


def _jsonable(params: PhysicalParams) -> dict:
    return {"name": params.name, "design": dataclasses.asdict(params.design),
            "readout": dataclasses.asdict(params.readout), "faults": dataclasses.asdict(params.faults)}
