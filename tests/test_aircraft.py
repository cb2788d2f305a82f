"""pitchlab's JSBSim aircraft: loading, trim at 3084 m, ISA temperature, the elevator path."""

import pytest

from pitchlab.core import jsbsim_properties as P
from pitchlab.core.isa import isa_temperature_K
from pitchlab.core.paths import project_root
from pitchlab.plants.aircraft import AircraftPlant, HINGE, REFERENCE_QBAR_PA, aircraft_servo_params
from pitchlab.plants.bench import BENCH
from pitchlab.plants.jsbsim_model import new_fdm
from pitchlab.core.units import DEG, FT, RANKINE_TO_KELVIN


@pytest.fixture(scope="module")
def plant():
    p = AircraftPlant("c172x", "cruise_3084m_100kcas", 1.0 / 120.0)
    p.engage()
    return p


def test_isa_temperature_at_3084_m():
    assert isa_temperature_K(3084.0) == pytest.approx(268.104, abs=1e-3)


def test_trim_at_3084_m(plant):
    fdm = plant.fdm
    assert fdm[P.H_SL_FT] * FT == pytest.approx(3084.0, abs=0.5)
    assert fdm[P.VC_KTS] == pytest.approx(100.0, abs=0.1)
    assert fdm[P.AMBIENT_T_R] * RANKINE_TO_KELVIN == pytest.approx(isa_temperature_K(3084.0), abs=0.05)
    assert abs(fdm["accelerations/udot-ft_sec2"]) < 0.01
    assert abs(fdm["accelerations/qdot-rad_sec2"]) < 1e-3
    assert plant.trim["theta_deg"] == pytest.approx(0.80, abs=0.1)  # findings.md: 0.80 deg
    assert 0.0 < plant.trim["pitch_trim_cmd_norm"] < 0.5
    assert abs(fdm[P.PHI_RAD]) < 0.01


def test_trimmed_flight_holds_with_the_servo_at_rest(plant):
    """With zero servo deflection the trimmed aircraft stays level; the wing leveler holds phi."""
    for _ in range(600):
        plant.step(1 / 120, 0.0, 0.0)
    fdm = plant.fdm
    assert abs(fdm[P.THETA_RAD] / DEG - plant.trim["theta_deg"]) < 0.5
    assert abs(fdm[P.PHI_RAD] / DEG) < 1.0


def test_servo_deflection_adds_to_trim_and_is_clipped():
    p = AircraftPlant("c172x", "cruise_3084m_100kcas", 1.0 / 120.0)
    p.engage()
    trim = p.fdm[P.ELEVATOR_POS_RAD]
    p.step(1 / 120, 3.0 * DEG, 0.0)  # servo nose up = trailing edge up = JSBSim negative
    assert p.fdm[P.ELEVATOR_POS_RAD] == pytest.approx(trim - 3.0 * DEG, abs=1e-9)
    p.step(1 / 120, -60.0 * DEG, 0.0)
    assert p.fdm[P.ELEVATOR_POS_RAD] == pytest.approx(23.0 * DEG, abs=1e-4)


def test_aircraft_servo_feels_the_bench_load_at_cruise():
    """The gear is chosen so the hinge stiffness at 100 KCAS, reflected to the motor, is the bench's."""
    servo = aircraft_servo_params()
    at_motor = HINGE.stiffness(REFERENCE_QBAR_PA) / servo.gear_ratio ** 2
    bench_at_motor = BENCH.load_stiffness_n_m_per_rad / BENCH.servo.gear_ratio ** 2
    assert at_motor == pytest.approx(bench_at_motor, rel=1e-12)


def test_the_aircraft_writes_no_output_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fdm = new_fdm()
    fdm.load_ic("cruise_3084m_100kcas", True)
    fdm.run_ic()
    for _ in range(10):
        fdm.run()
    assert list(tmp_path.iterdir()) == []
    assert (project_root() / "aircraft" / "c172x" / "c172x.xml").is_file()
