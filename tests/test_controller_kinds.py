"""Controller kinds: the registry, users' own controllers (by file, module and entry point), the
measurement bus, and the examples flown end to end in fly and compare on both executors."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pitchlab.api import fly
from pitchlab.campaign import compare
from pitchlab.controllers import (BASE_CONTROLLERS, CONTROLLERS, OPTIMISED, PIDController, PIDGains, builtin_kinds,
                                  controller_kind)
from pitchlab.controllers.bus import MeasurementBus
from pitchlab.core.errors import PitchlabError

from user_code import p_only_source

ROOT = Path(__file__).resolve().parent.parent
SCHEDULED = "examples/gain_scheduled_pid.py:QbarScheduledPID"
DAMPER = "examples/pitch_damper.py:PitchDamperAttitudeHold"

P_ONLY = p_only_source()


def _write(tmp_path: Path, name: str, raise_after: str = "pass") -> Path:
    path = tmp_path / name
    path.write_text(p_only_source(raise_after=raise_after))
    return path


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


# -- the registry ------------------------------------------------------------------------------

def test_registry_holds_the_thesis_kinds_in_its_tables_order():
    assert BASE_CONTROLLERS == ("pi", "pid", "fuzzy-pi", "fuzzy-pid", "anfis")  # Table 4.5
    assert OPTIMISED == ("fuzzy-pi-pso", "fuzzy-pid-pso", "fuzzy-pi-fpa", "fuzzy-pid-fpa", "anfis-pso",
                         "anfis-fpa")  # Tables 5.1/5.2
    fit = tuple(n for n in CONTROLLERS if not n.endswith(("-robust", "-flight")))  # the other styles come after
    assert CONTROLLERS[:len(fit)] == fit
    assert fit[-3:] == ("fuzzy-pi-ga", "fuzzy-pid-ga", "anfis-ga")
    kinds = builtin_kinds()
    assert [n for n, k in kinds.items() if k.needs_artefact][:10] == ["anfis", *OPTIMISED[:], "fuzzy-pi-ga",
                                                                       "fuzzy-pid-ga", "anfis-ga"]
    assert CONTROLLERS[len(fit):] == tuple(f"{n}-{style}" for style in ("flight", "robust") for n in OPTIMISED + fit[-3:])
    assert {n: k.bounds for n, k in kinds.items() if k.tunable and k.tuned_base() is None} == {
        "fuzzy-pi": (0.0, 4.0), "fuzzy-pid": (0.0, 4.0), "anfis": (-40.0, 40.0)}  # the appendix's, and [0, 4]
    assert kinds["anfis-pso"].tuned_base() is kinds["anfis"]


@pytest.mark.parametrize("name", ("pi", "pid", "fuzzy-pi", "fuzzy-pid"))
def test_builtin_designs_round_trip_through_their_dicts(name):
    from pitchlab.tuning.calibration import bench_spec

    spec = bench_spec(name)
    kind = controller_kind(name)
    assert kind.from_dict(spec.as_dict()) == spec
    assert controller_kind(name).matches(spec)


def test_unknown_controller_is_refused_naming_the_allowed():
    with pytest.raises(PitchlabError, match="unknown controller 'nope'; allowed: pi, pid"):
        controller_kind("nope")


# -- a user's controller: one new file -------------------------------------------------------------

def test_a_file_controller_flies_like_the_builtin_it_equals(tmp_path):
    path = _write(tmp_path, "p_only.py")
    flight = fly("thesis_12p5deg_bench", controller=f"{path}:POnly")
    # the same law as pitchlab's PID with ki = kd = 0: the same flight, sample for sample
    reference = fly("thesis_12p5deg_bench", controller="pi",
                    gains=PIDGains(kp=flight.gains.kp, ki=0.0, output_limit_v=flight.gains.limit_v))
    pd.testing.assert_series_equal(flight.run.history["theta_deg"], reference.run.history["theta_deg"])
    assert flight.run.meta["controller"] == "p-only"
    source = flight.run.meta["controller_source"]
    assert source["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert source["origin"] == f"file {path}:POnly"


def test_a_python_object_is_named_by_its_class_and_summarised(tmp_path):
    from pitchlab.outputs.flight_report import summary_text

    kind = controller_kind(f"{_write(tmp_path, 'p_obj.py')}:POnly")
    spec = kind.params_type(0.2, 1.0)
    flight = fly("thesis_12p5deg_bench", gains=spec)
    assert flight.run.meta["controller"] == "p-only"  # not the default "pid"
    assert "p-only on the bench" in summary_text(flight)


@pytest.mark.parametrize("body, message", [
    (None, "does not exist"),
    ("def broken(:\n", "the file does not import: SyntaxError"),
    ("import no_such_module_here\n", "does not import: ModuleNotFoundError"),
    ("class Other: pass\n", "has no POnly"),
    ("class POnly:\n    def build(self): pass\n", "lacks design, as_dict, from_dict"),
])
def test_bad_controller_files_are_one_line_exit_2(tmp_path, body, message, cli_here):
    """In this process, but for the missing file: the real command's exit status."""
    path = tmp_path / "bad.py"
    if body is not None:
        path.write_text(body)
    args = ("fly", "thesis_12p5deg_bench", "--controller", f"{path}:POnly", "--out", str(tmp_path / "out"))
    r = run_cli(*args) if body is None else cli_here(*args, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_bad_parameter_file_for_a_user_controller_is_one_line(tmp_path):
    path = _write(tmp_path, "p_params.py")
    params = tmp_path / "params.json"
    params.write_text(json.dumps({"format": "pitchlab-artefact-1", "controller": "p-only", "plant": "bench",
                                  "params": {"kp": "fast"}}))
    r = run_cli("fly", "thesis_12p5deg_bench", "--controller", f"{path}:POnly", "--params", str(params),
                "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "bad parameters" in r.stderr and "Traceback" not in r.stderr


def test_a_module_controller_and_an_entry_point(tmp_path, monkeypatch):
    package = tmp_path / "site"
    package.mkdir()
    (package / "my_controllers.py").write_text(textwrap.dedent(P_ONLY).replace("RAISE_AFTER", "pass"))
    dist = package / "my_controllers-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-controllers\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[pitchlab.controllers]\np-only-ep = my_controllers:POnly\n")
    monkeypatch.syspath_prepend(str(package))
    by_module = controller_kind("my_controllers:POnly")
    by_entry_point = controller_kind("p-only-ep")
    assert by_module.params_type is by_entry_point.params_type
    assert by_entry_point.source.origin == "entry point p-only-ep (my_controllers:POnly)"
    flight = fly("thesis_12p5deg_bench", controller="p-only-ep")
    assert flight.run.ok and flight.run.meta["controller"] == "p-only"


def test_a_controller_that_raises_is_an_error_run_and_the_campaign_goes_on(tmp_path):
    path = _write(tmp_path, "p_raise.py", raise_after="if u > 0.5: raise RuntimeError('gain too high')")
    result = compare(["thesis_12p5deg_bench"], controllers=["pi", f"{path}:POnly"], seeds=1, workers=1,
                     out=tmp_path / "campaign")
    runs = result.runs.set_index(["controller", "condition"])
    assert (runs.loc["pi", "status"] == "ok").all()
    assert (runs.loc["p-only", "status"] == "error").all()
    assert runs.loc["p-only", "message"].str.contains("RuntimeError: gain too high").all()


def test_a_user_controller_tunes_and_its_artefact_flies(tmp_path):
    from pitchlab.tuning.tune import tune

    path = _write(tmp_path, "p_tune.py")
    reference = f"{path}:POnly"
    outcome = tune(reference, "pso", "thesis_12p5deg_bench", population=3, iterations=2, seed=3)
    art = outcome.artefact
    assert art["controller"] == "p-only-pso-flight" and art["objective"] == "flight" and art["bounds"] == [0.0, 4.0]
    assert art["controller_source"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    # the optimiser starts at the untuned controller: the tuned one is no worse on its training seeds
    assert art["flight_cost"]["tuned_training"] <= art["flight_cost"]["untuned_training"] + 1e-12
    file = tmp_path / "p-only-pso-flight.json"
    file.write_text(json.dumps(art))
    flight = fly("thesis_12p5deg_bench", controller=reference, params_file=file)
    assert flight.gains == outcome.spec


# -- the measurement bus ---------------------------------------------------------------------------

def _steps(block, errors, dt, bus=None, qbar=None):
    if bus is not None:
        block.bind(bus)
    out = []
    for e in errors:
        if qbar is not None:
            bus.qbar_pa = qbar
        out.append(block.step(dt, e))
    return np.array(out)


def test_scheduled_pid_is_the_pid_at_its_design_point_and_scales_with_qbar():
    kind = controller_kind(SCHEDULED)
    gains = PIDGains(kp=0.9, ki=2.0, kd=0.1, output_limit_v=50.0)
    spec = kind.params_type(gains, 1600.0)
    errors = np.sin(np.linspace(0, 6, 400)) * 0.8
    dt = 1 / 120
    pid = _steps(PIDController(gains), errors, dt)
    at_design = _steps(spec.build(), errors, dt, MeasurementBus(), qbar=1600.0)
    np.testing.assert_allclose(at_design, pid, rtol=0, atol=1e-12)
    # at twice the design dynamic pressure the schedule halves every gain: a linear PID's output halves
    halved = _steps(PIDController(replace(gains, kp=0.45, ki=1.0, kd=0.05)), errors, dt)
    np.testing.assert_allclose(_steps(spec.build(), errors, dt, MeasurementBus(), qbar=3200.0), halved,
                               rtol=0, atol=1e-12)
    # and it clips at schedule_max (x2) far below
    doubled = _steps(PIDController(replace(gains, kp=1.8, ki=4.0, kd=0.2)), errors, dt)
    np.testing.assert_allclose(_steps(spec.build(), errors, dt, MeasurementBus(), qbar=100.0), doubled,
                               rtol=0, atol=1e-12)


def test_the_damper_refuses_a_plant_without_its_signal(tmp_path):
    r = run_cli("fly", "thesis_12p5deg_bench", "--controller", DAMPER, "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    assert "reads 'q_meas_rad_s', which the bench (reference placement) does not give" in r.stderr
    r = run_cli("fly", "thesis_12p5deg_bench", "--controller", SCHEDULED, "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "dynamic pressure, which the bench does not have" in r.stderr


def test_the_bus_carries_only_measured_signals():
    """The damper's rate is the gyro's measured one, not JSBSim's true q: with the thesis's gyro
    (bias, noise) the two differ, and the controller's output matches the measured rate."""
    flight = fly("thesis_12p5deg_aircraft", controller=DAMPER, seed=2)
    h = flight.run.history
    assert flight.run.ok
    p = flight.gains
    kq = p.kq_s * p.transmitter_gain_v_per_rad
    # U = kp e + I - kq q_meas: the increments of U - kp e + kq q must be ki e dt (unsaturated frames)
    u, e = h["controller_output_v"].to_numpy(), h["error_v"].to_numpy()
    q_meas, q_true = np.radians(h["q_meas_dps"].to_numpy()), np.radians(h["q_dps"].to_numpy())
    free = np.abs(u) < p.output_limit_v * (1 - 1e-9)
    dt = flight.scenario.dt_s
    integral = u - p.kp * e + kq * q_meas
    both = free[1:] & free[:-1]
    np.testing.assert_allclose(np.diff(integral)[both], (p.ki * e[1:] * dt)[both], atol=1e-9)
    assert np.max(np.abs(q_meas - q_true)) > 1e-4  # the gyro is not the truth


# -- the examples end to end ----------------------------------------------------------------------

def test_examples_fly_from_the_cli(tmp_path):
    for reference in (SCHEDULED, DAMPER):
        r = run_cli("fly", "thesis_12p5deg_aircraft", "--controller", reference, "--out", str(tmp_path / "o"),
                    "--force")
        assert r.returncode == 0, r.stderr
        metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
        assert metrics["status"] == "ok"
        assert metrics["controller"] == controller_kind(reference).name
        file = ROOT / reference.split(":")[0]
        assert metrics["controller_source"]["sha256"] == hashlib.sha256(file.read_bytes()).hexdigest()
        m = metrics["metric_sets"]["matlab"]
        assert math.isfinite(m["rise_time_s"]) and abs(m["state_high_deg"] - 12.5) < 0.5


def test_examples_compare_across_aircraft_identically_on_both_executors(tmp_path, monkeypatch, dask_scheduler):
    """The issue's command on two of its three aircraft: pitchlab compare thesis_12p5deg_aircraft
    --aircraft c172x,J3Cub --controllers pi,pid,<the two examples>, on the local and the dask
    executor (two aircraft make the comparison across aircraft as three do, with a third fewer
    designs, runs and figures; c310 has its own design in test_each_aircraft_gets_its_own_design)."""
    monkeypatch.chdir(ROOT)
    controllers = ["pi", "pid", SCHEDULED, DAMPER]
    aircraft = ["c172x", "J3Cub"]
    local = compare(["thesis_12p5deg_aircraft"], controllers=controllers, seeds=1, workers=2, out=tmp_path / "l",
                    aircraft=aircraft)
    compare(["thesis_12p5deg_aircraft"], controllers=controllers, seeds=1, executor="dask", scheduler=dask_scheduler,
            out=tmp_path / "d", aircraft=aircraft)
    for name in ("metrics.csv", "summary.csv", "claims.csv"):
        assert (tmp_path / "l" / name).read_bytes() == (tmp_path / "d" / name).read_bytes()
    runs = local.runs
    assert set(runs["controller"]) == {"pi", "pid", "qbar-scheduled-pid", "pitch-damper"}
    assert set(runs["case"]) == {f"thesis_12p5deg_aircraft@{a}" for a in aircraft}
    assert (runs["status"] == "ok").all()
    # the campaign's identity records each user's controller by name, source and SHA-256
    sources = json.loads((tmp_path / "l" / "campaign.json").read_text())["identity"]["controller_sources"]
    file = ROOT / SCHEDULED.split(":")[0]
    assert sources["qbar-scheduled-pid"]["sha256"] == hashlib.sha256(file.read_bytes()).hexdigest()


def test_each_aircraft_gets_its_own_design(monkeypatch, flight):
    """A campaign designs the controllers on each aircraft's own trim (its own Ziegler-Nichols
    search), not once per scenario file."""
    from pitchlab.campaign.runner import design_specs, resolve_cases
    from pitchlab.controllers.ziegler_nichols import ziegler_nichols_gains

    monkeypatch.chdir(ROOT)
    cases = resolve_cases(["thesis_12p5deg_aircraft"], None, aircraft=["c172x", "c310"])
    specs = design_specs(cases, ["pi"])
    a, b = (specs[("aircraft", f"thesis_12p5deg_aircraft@{n}", "pi")] for n in ("c172x", "c310"))
    assert a.kp != b.kp
    # each is the Ziegler-Nichols PI of that aircraft's own search (fly finds the same)
    for name, spec in (("c172x", a), ("c310", b)):
        flown = flight("thesis_12p5deg_aircraft", "pi", aircraft=name)
        assert spec == flown.gains
        assert spec.kp == ziegler_nichols_gains(flown.ultimate_gain, "pi").kp


def test_a_worker_flies_a_file_controller_without_the_file(tmp_path):
    """What a spawned or dask worker receives: the parameters pickled with the file's source text.
    It flies them after the file is gone, as a worker on another machine would."""
    import pickle

    from pitchlab.controllers import loading
    from pitchlab.flight.run import simulate
    from pitchlab.api import resolve_settings
    from pitchlab.flight.scenarios import load_scenario

    path = _write(tmp_path, "p_gone.py")
    reference = f"{path}:POnly"
    sc = load_scenario("thesis_12p5deg_bench")
    settings = resolve_settings(sc, controller=reference)
    spec = controller_kind(reference).params_type(0.2, 1.0)
    sent = pickle.dumps((settings, spec))
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    path.unlink()
    loading._loaded.clear()  # a fresh worker process has loaded nothing
    for name in [n for n in sys.modules if n.startswith("pitchlab_user_controller_")]:
        del sys.modules[name]
    settings2, spec2 = pickle.loads(sent)
    result = simulate(sc, settings2, spec2)
    assert result.ok and result.meta["controller"] == "p-only"
    assert result.meta["controller_source"]["sha256"] == digest
