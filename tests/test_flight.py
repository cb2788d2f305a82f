"""Whole flights: the done-when figures of the core issue, measured on the real loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from pitchlab.api import fly
from pitchlab.tuning.calibration import TABLE_4_5, bench_figures, overshoot_cell_target
from pitchlab.plants.bench import BENCH
from pitchlab.flight.scenarios import load_scenario


@pytest.mark.parametrize("controller", ["pid", "pi"])
def test_aircraft_holds_12p5_deg(flight, controller):
    f = flight("thesis_12p5deg_aircraft", controller)
    h = f.run.history
    assert f.run.ok, f.run.message
    tail = h.iloc[int(0.9 * len(h)):]
    assert (tail["theta_deg"] - 12.5).abs().max() < 1.0
    # flown at the thesis's altitude
    assert h["altitude_m"].iloc[0] == pytest.approx(3084.0, abs=1.0)
    assert h["altitude_m"].between(3000, 3400).all()
    # gyro at the 3084 m ambient once the temperature fault is on, at T0 before
    on = h["fault_temperature"] == 1
    assert on.any() and (~on).any()
    assert h.loc[~on, "gyro_temperature_K"].eq(300.0).all()
    assert h.loc[on, "gyro_temperature_K"].between(266.0, 268.2).all()
    # Ziegler-Nichols gains saved with the result
    zn = f.summary()["ziegler_nichols"]
    assert zn["ku"] > 0 and zn["pu_s"] > 0 and len(zn["trials"]) > 3


def test_noise_on_the_measured_rate_only_while_switched_on(flight):
    h = flight("thesis_12p5deg_aircraft", "pid").run.history
    error = h["gyro_output_dps"] - h["gyro_input_dps"]
    jitter = error.diff().abs()  # frame-to-frame change: noise, not the smooth bias or lag
    quiet = jitter[(h["fault_noise"] == 0) & (h.index > 2.0)]
    noisy = jitter[h["fault_noise"] == 1]
    assert quiet.max() < 0.01
    assert noisy.median() > 5 * quiet.median() + 0.01


@pytest.mark.parametrize("controller", ["pid", "pi"])
def test_aircraft_12p5_scenario_on_the_bench(flight, controller):
    f = flight("thesis_12p5deg_aircraft", controller, "bench")
    tail = f.run.history.iloc[int(0.9 * len(f.run.history)):]
    assert f.run.ok
    assert (tail["theta_deg"] - 12.5).abs().max() < 1.0


@pytest.mark.parametrize("controller", ["pi", "pid"])
def test_bench_holds_its_scenarios(flight, controller):
    for name, target in (("thesis_12p5deg_bench", 12.5), ("thesis_33deg_bench", 33.0)):
        f = flight(name, controller)
        tail = f.run.history.iloc[int(0.9 * len(f.run.history)):]
        assert f.run.ok
        assert (tail["theta_deg"] - target).abs().max() < 0.05 * target


@pytest.mark.parametrize("controller", ["pi", "pid"])
@pytest.mark.parametrize("case", ["12p5deg", "33deg"])
def test_shipped_bench_meets_table_4_5_in_matlab_terms(controller, case):
    """The calibration holds (docs/bench_calibration.md): Table 4.1's PI and PID on the shipped
    bench, measured as MATLAB measures on the fault-free step window, land within 5 % of Table
    4.5's rise time and slew rate and within 0.5 points of its overshoot."""
    m = bench_figures(BENCH, controller, case).matlab
    thesis = TABLE_4_5[(controller, case)]
    assert m["rise_time_s"] == pytest.approx(thesis["rise_time_s"], rel=0.05)
    assert m["slew_rate_dps"] == pytest.approx(thesis["slew_rate_dps"], rel=0.05)
    assert m["overshoot_pct"] == pytest.approx(thesis["overshoot_pct"], abs=0.5)


def test_derivative_scan_varies_only_what_it_names():
    """docs/bench_calibration.md's derivative-path scan: at factor 1, the shipped filter and the
    fitted friction it is the shipped fuzzy-PID; a frictionless bench (a linear loop but for the
    drive limit) and a ten-times Kd both move the figures, and a stronger Kd slows the rise."""
    from pitchlab.tuning.calibration import derivative_path_scan

    shipped = bench_figures(BENCH, "fuzzy-pid", "12p5deg").matlab
    rows = derivative_path_scan(factors=(1.0, 10.0), filters_s=(0.01,), friction=(1.0, 0.0))
    by = {(r["kd_factor"], r["friction_factor"]): r for r in rows}
    assert by[(1.0, 1.0)]["12p5deg_rise_time_s"] == shipped["rise_time_s"]
    assert by[(1.0, 1.0)]["12p5deg_overshoot_pct"] == shipped["overshoot_pct"]
    assert by[(10.0, 1.0)]["12p5deg_rise_time_s"] > 1.1 * shipped["rise_time_s"]
    assert by[(1.0, 0.0)]["12p5deg_rise_time_s"] != shipped["rise_time_s"]
    assert all(r["worst"] > 1.0 for r in rows)   # none of these meets the fuzzy-PID row


def test_fuzzy_pid_search_reports_what_it_found():
    """docs/bench_calibration.md's search of the fuzzy-PID's open parameters: on a tiny budget it
    is reproducible from its seed, stays inside its bounds, and the miss it reports is the one a
    fresh flight of what it found gives; with every factor at 1 it flies the shipped fuzzy-PID."""
    from pitchlab.tuning.calibration import (FUZZY_PID_SEARCH_BOUNDS, _searched_spec, bench_spec, fuzzy_pid_row_miss,
                                      fuzzy_pid_search)

    first = fuzzy_pid_search(popsize=2, maxiter=1, seed=3)
    assert first == fuzzy_pid_search(popsize=2, maxiter=1, seed=3)
    for name, (low, high) in FUZZY_PID_SEARCH_BOUNDS.items():
        assert low <= first["x"][name] <= high
    assert first["worst"] == fuzzy_pid_row_miss(BENCH, _searched_spec(bench_spec("fuzzy-pid", BENCH), first["x"]))[0]
    one = fuzzy_pid_search(popsize=2, maxiter=1, seed=3, cases=("33deg",))
    assert one["worst"] == fuzzy_pid_row_miss(BENCH, _searched_spec(bench_spec("fuzzy-pid", BENCH), one["x"]),
                                              ("33deg",))[0]
    base = bench_spec("fuzzy-pid", BENCH)
    unit = {name: 1.0 for name in FUZZY_PID_SEARCH_BOUNDS}
    unit["derivative_filter_s"] = base.base.derivative_filter_s
    unit["rate_time_s"] = base.error_range_v / base.error_rate_range_v_per_s
    worst, figures = fuzzy_pid_row_miss(BENCH, _searched_spec(base, unit))
    assert figures["12p5deg"].matlab["rise_time_s"] == pytest.approx(
        bench_figures(BENCH, "fuzzy-pid", "12p5deg").matlab["rise_time_s"])
    assert worst > 1.0   # the shipped fuzzy-PID misses its overshoot (docs/bench_calibration.md)


def test_a_refit_aims_at_the_overshoot_targets_it_is_given():
    """The least-friction refit's residuals: an overshoot target 2 points higher lowers exactly the
    four overshoot residuals by 1 (they are in units of 2 points); the rest do not move."""
    from pitchlab.tuning.calibration import CASES, residuals

    low = residuals(BENCH, overshoot_targets={case: 5.0 for case in CASES})
    high = residuals(BENCH, overshoot_targets={case: 7.0 for case in CASES})
    overshoot = np.zeros(16, dtype=bool)
    overshoot[1::4] = True
    assert np.allclose(low[overshoot] - high[overshoot], 1.0)
    assert np.array_equal(low[~overshoot], high[~overshoot])


def test_overshoot_cell_targets_by_hand():
    """Bins from 0 to the peak: the final value sits in bin j = floor(100 / (1 + os)); MATLAB reads
    (99.5 - j) / j. 4.479 % is nearest bin 95's 4.737 %, whose cell is os in (100/96 - 1, 100/95 - 1]."""
    assert overshoot_cell_target(4.479) == pytest.approx(100 * ((100 / 96 - 1) + (100 / 95 - 1)) / 2)
    assert overshoot_cell_target(5.85) == pytest.approx(100 * ((100 / 95 - 1) + (100 / 94 - 1)) / 2)


def test_33_deg_aircraft_case_reports_its_status(flight):
    f = flight("thesis_33deg_aircraft", "pid")
    assert f.run.status in ("ok", "stalled", "diverged", "ground contact")
    assert f.summary()["status"] == f.run.status


def test_a_run_into_the_stall_stops_and_keeps_its_history():
    sc = load_scenario("thesis_33deg_aircraft")
    long = replace(sc, end_s=40.0)
    f = fly(long, controller="pid")
    assert f.run.status == "stalled"
    assert not f.run.ok
    assert f.run.status_time_s < 40.0
    assert f.run.history.index[-1] == pytest.approx(f.run.status_time_s)
    last = f.run.history.iloc[-1]
    assert last["cas_kts"] < 48.0 or last["alpha_deg"] > 16.0


def test_same_seed_same_history_different_seed_different():
    a = fly("thesis_12p5deg_bench", controller="pi", seed=5).run.history
    b = fly("thesis_12p5deg_bench", controller="pi", seed=5).run.history
    c = fly("thesis_12p5deg_bench", controller="pi", seed=6).run.history
    assert a.to_csv() == b.to_csv()
    assert not np.array_equal(a["gyro_output_dps"].to_numpy(), c["gyro_output_dps"].to_numpy())


def test_reference_placement_in_the_aircraft():
    f = fly("thesis_12p5deg_aircraft", controller="pid", gyro_placement="reference")
    h = f.run.history
    assert f.run.ok
    assert h["theta_meas_deg"].equals(h["theta_deg"])  # follow-up reads the true attitude
    assert math.isnan(h["q_meas_dps"].iloc[-1])
    assert h["gyro_input_dps"].equals(h["theta_cmd_deg"])


def test_controller_rate_holds_the_output_between_updates():
    f = fly("thesis_12p5deg_bench", controller="pi", controller_rate_hz=100.0)
    u = f.run.history["controller_output_v"].to_numpy()
    blocks = u[: 1000].reshape(-1, 10)
    assert np.all(blocks == blocks[:, :1])
    assert f.run.ok


def test_a_servo_held_at_its_stop_ends_a_bench_run_diverged():
    """The bench's servo angle is the attitude: pinned to its 60 deg stop for 0.5 s (a 75 deg
    command it cannot reach), the loop has lost control, and the run says so."""
    from pitchlab.plants.bench import STOP_HOLD_LIMIT_S
    from pitchlab.flight.scenarios import Event, SetAction
    from pitchlab.core import jsbsim_properties as P

    sc = load_scenario("thesis_12p5deg_bench")
    step = Event(name="beyond the travel", time_s=0.0, sets=(SetAction(prop=P.CMD_THETA_DEG, value=75.0),))
    f = fly(replace(sc, events=(step,)), controller="pi")
    assert f.run.status == "diverged" and "travel stop (+60 deg)" in f.run.message
    h = f.run.history
    first = h.index[h["servo_angle_deg"] >= 59.999][0]
    assert f.run.status_time_s == pytest.approx(first + STOP_HOLD_LIMIT_S, abs=2.5e-3)


def test_the_stop_hold_counts_only_an_unbroken_hold():
    from pitchlab.plants.envelope import EnvelopeMonitor

    monitor = EnvelopeMonitor(dt_s=0.01)
    for k in range(100):                      # 0.3 s at the stop, a frame off, 0.3 s again
        monitor.time_s = k * 0.01
        monitor.check_servo(k < 30 or k > 30 and k < 61, 60.0, hold_limit_s=0.5)
    assert monitor.status == "ok"
    for k in range(100, 160):
        monitor.time_s = k * 0.01
        monitor.check_servo(True, -60.0, hold_limit_s=0.5)
    assert monitor.status == "diverged" and monitor.status_time_s == pytest.approx(1.5)


def test_a_non_finite_recorded_value_ends_the_run_diverged():
    """A value of the history that no envelope watches (the servo voltage, overwritten by the
    next step) going non-finite for one frame makes the run diverged, with its history kept;
    the reference placement's all-NaN q_meas_dps never does."""
    from pitchlab.controllers import PIDGains
    from pitchlab.flight.run import simulate
    from pitchlab.flight.settings import RunSettings

    frame = 40

    def nan_voltage_once(channel):
        step, calls = channel.step, [0]

        def stepped(*args):
            out = step(*args)
            calls[0] += 1
            if calls[0] == frame:
                channel.servo.voltage = math.nan
            return out

        channel.step = stepped
        return channel

    sc = load_scenario("thesis_12p5deg_bench")
    settings = RunSettings(plant="bench", controller="pid", gyro_preset="thesis")
    gains = PIDGains(kp=1.06, ki=2.25, kd=0.125, output_limit_v=0.548)
    clean = simulate(sc, settings, gains)
    assert clean.ok and clean.history["q_meas_dps"].isna().all()
    run = simulate(sc, settings, gains, channel_wrapper=nan_voltage_once)
    assert run.status == "diverged" and run.message == "non-finite values in the channel"
    h = run.history
    assert len(h) == len(clean.history) and np.isnan(h["servo_voltage_v"].iloc[frame - 1])
    assert np.isfinite(h["servo_voltage_v"].drop(h.index[frame - 1])).all()
