"""Aircraft profiles: validation, discovery, the attached stock models, and flights on each aircraft."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from pitchlab.core import jsbsim_properties as P
from pitchlab.core.errors import PitchlabError
from pitchlab.core.paths import jsbsim_data_dir, project_root
from pitchlab.plants.profiles import available_profiles, canonical_name, load_profile
from pitchlab.core.units import DEG, FT

ROOT = project_root()
SIX = ("c172x", "c172p", "pa28", "J3Cub", "c310", "t6texan2")


def test_discovery_lists_the_six_and_the_alias():
    assert set(SIX) <= set(available_profiles(ROOT))
    assert canonical_name("pitchlab_c172x", ROOT) == "c172x"
    with pytest.raises(PitchlabError, match="aircraft 'nope' not found"):
        load_profile("nope", ROOT)


@pytest.mark.parametrize("name", SIX)
def test_profile_numbers_agree_with_the_model(name):
    """Independent checks against the JSBSim model the profile names: the elevator is smaller
    than the horizontal tail, and the stall angle is the peak of the model's lift table."""
    p = load_profile(name, ROOT)
    xml = p.folder / p.model_file if p.stock is None else p.stock_dir() / f"{p.stock}.xml"
    root = ET.parse(xml).getroot()
    metrics = root.find("metrics")
    htail_m2 = float(metrics.find("htailarea").text) * FT ** 2
    assert 0 < p.elevator_area_m2.value < htail_m2
    low, high = p.travel_deg
    assert low < 0 < high
    assert p.alpha_stall_rad.value in _lift_table_alphas(root)
    for field in (p.elevator_area_m2, p.elevator_chord_m, p.alpha_stall_rad):
        assert field.source.strip()


def _lift_table_alphas(root) -> set:
    out = set()
    for fn in root.iter("function"):
        if fn.get("name", "").startswith(("aero/coefficient/CL", "aero/force/Lift_alpha")):
            for table in fn.iter("tableData"):
                rows = [r.split() for r in table.text.strip().splitlines()]
                out |= {float(r[0]) for r in rows if len(r) >= 2}
    return out


# -- validation ---------------------------------------------------------------------------

def _copy(tmp_path, name="c172p"):
    dest = tmp_path / "aircraft" / name
    shutil.copytree(ROOT / "aircraft" / name, dest)
    return dest / "pitchlab.toml"


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace('area_m2 = { value = 0.9156', 'area_m2 = { value = -0.9156'), "elevator.area_m2"),
    (lambda t: t.replace("travel_deg = { value = [-28.0, 23.0]", "travel_deg = { value = [23.0, -28.0]"),
     "elevator.travel_deg"),
    (lambda t: t.replace("alpha_stall_rad = { value = 0.28", "alpha_stall_rad = { value = 16.0"),
     "envelope.alpha_stall_rad"),
    (lambda t: re.sub(r"\nrate_limit_dps = .*\n", "\n", t), "servo.rate_limit_dps"),
    (lambda t: t.replace('stock = "c172p"', 'stock = "no_such_plane"'), "model.stock"),
    (lambda t: t.replace("[servo]", "[servo]\ntorque_nm = { value = 1, source = \"x\" }"), "servo.torque_nm"),
    (lambda t: t.replace("current_limit_a = { value = 2.0", "current_limit_a = { value = \"2\""),
     "servo.current_limit_a"),
    (lambda t: t.replace('category = { value = "normal"', 'category = { value = "sporty"'), "envelope.category"),
    (lambda t: t.replace('file = "cruise_3084m_100kcas"', 'file = "missing_ic"'), "conditions.cruise_3084m_100kcas.file"),
    (lambda t: re.sub(r'(gearing_cas_kt = \{ value = 100.0), source = "[^"]*"', r"\1", t), "servo.gearing_cas_kt.source"),
])
def test_bad_profile_is_one_line_naming_file_and_field(tmp_path, edit, field):
    path = _copy(tmp_path)
    path.write_text(edit(path.read_text()))
    with pytest.raises(PitchlabError) as info:
        load_profile("c172p", tmp_path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: field {field} ")
    assert "allowed" in message or "must" in message or "missing" in message or "outside" in message


# -- the attached stock model ---------------------------------------------------------------

@pytest.mark.parametrize("name", ("c172p", "J3Cub"))
def test_attached_model_sums_the_servo_delta_clipped_at_the_travel(name):
    """J3Cub's elevator is written from an included system file; c172p's from the aircraft file."""
    from pitchlab.plants.aircraft import AircraftPlant
    from pitchlab.plants.attach import STOCK_ELEVATOR

    plant = AircraftPlant(name, "cruise_3084m_100kcas", 1 / 120)
    plant.engage()
    fdm = plant.fdm
    low, high = (v * DEG for v in plant.profile.travel_deg)
    for delta in (0.01, -0.02, 0.05):
        fdm[P.SERVO_ELEVATOR_DELTA_RAD] = delta
        fdm.run()
        stock = fdm[STOCK_ELEVATOR]
        assert fdm[P.ELEVATOR_POS_RAD] == pytest.approx(stock + delta, abs=1e-12)
    for delta, stop in ((1.0, high), (-1.0, low)):
        fdm[P.SERVO_ELEVATOR_DELTA_RAD] = delta
        fdm.run()
        assert fdm[P.ELEVATOR_POS_RAD] == pytest.approx(stop, abs=1e-9)
    sandbox = fdm.get_full_aircraft_path()
    text = open(f"{sandbox}/{name}.xml").read()
    assert "<output name=" not in text and 'type="SOCKET"' not in text
    for node in P.SCENARIO_PROPERTIES:
        assert fdm.get_property_manager().get_node(node, False) is not None


def test_wing_leveler_engages_after_the_trim_and_adds_to_it():
    from pitchlab.plants.aircraft import AircraftPlant

    plant = AircraftPlant("c172p", "cruise_3084m_100kcas", 1 / 120)
    plant.engage()
    fdm = plant.fdm
    aileron_trim = fdm["fcs/aileron-cmd-norm"]
    fdm["ic/phi-deg"]  # the node exists
    for _ in range(120):
        fdm.run()
    assert fdm["fcs/aileron-cmd-norm"] == aileron_trim  # the trim's aileron stays
    assert abs(fdm[P.PHI_RAD]) < 0.5 * DEG


def test_air_data_is_si_and_the_bench_has_none():
    from pitchlab.plants.aircraft import AircraftPlant
    from pitchlab.plants.bench import BENCH, BenchPlant

    plant = AircraftPlant("c172x", "cruise_3084m_100kcas", 1 / 120)
    plant.engage()
    air = plant.air_data()
    assert air["cas_m_s"] == pytest.approx(100 * 1852 / 3600, rel=1e-6)
    assert air["altitude_m"] == pytest.approx(3084.0, abs=0.1)
    rho = 2 * air["qbar_pa"] / (plant.fdm["velocities/vt-fps"] * FT) ** 2  # qbar = rho V^2 / 2
    assert rho == pytest.approx(1.225 * (1 - 2.25577e-5 * 3084.0) ** 4.25588, rel=1e-3)  # ISA troposphere
    assert air["alpha_rad"] == pytest.approx(plant.trim["alpha_deg"] * DEG)
    assert BenchPlant(BENCH, 0.0, 0.001).air_data() == {}


# -- flights ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SIX)
def test_each_aircraft_trims_and_flies_12p5_deg_pi_ok(name, flight):
    flight = flight("thesis_12p5deg_aircraft", "pi", aircraft=name)
    assert flight.run.status == "ok", flight.run.message
    profile = load_profile(name, ROOT)
    ic = ET.parse(profile.condition_file("cruise_3084m_100kcas")).getroot()
    assert flight.run.meta["trim"]["cas_kts"] == pytest.approx(float(ic.find("vc").text), abs=0.05)
    assert flight.ultimate_gain.ku > 0 and flight.ultimate_gain.pu_s > 0


def test_a_condition_the_aircraft_cannot_trim_is_refused_in_one_line():
    from pitchlab.api import fly

    with pytest.raises(PitchlabError) as info:
        fly("thesis_33deg_aircraft", aircraft="c310", controller="pi")
    message = str(info.value)
    assert "aircraft c310 cannot trim at condition descent_3084m_130kcas" in message
    assert "Ziegler-Nichols" not in message and "\n" not in message


def test_cli_fly_aircraft_override(tmp_path):
    run = subprocess.run([sys.executable, "-m", "pitchlab", "fly", "thesis_12p5deg_aircraft", "--aircraft", "nope",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert run.returncode == 2
    assert "aircraft 'nope' not found" in run.stderr and "Traceback" not in run.stderr
    run = subprocess.run([sys.executable, "-m", "pitchlab", "fly", "thesis_12p5deg_aircraft", "--aircraft", "J3Cub",
                          "--controller", "pi", "--out", str(tmp_path / "j")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "status        ok" in run.stdout


def test_stock_models_are_not_copied_into_the_project():
    for name in SIX[1:]:
        profile = load_profile(name, ROOT)
        assert profile.stock == name and (jsbsim_data_dir() / "aircraft" / name).is_dir()
        assert not list(profile.folder.glob(f"{name}.xml"))


def test_model_digest_covers_the_profile_its_ic_files_and_the_stock_model(tmp_path):
    from types import SimpleNamespace

    from pitchlab.plants import PLANTS
    from pitchlab.plants.profiles import _load_cached

    path = _copy(tmp_path, "J3Cub")
    kind = PLANTS["aircraft"]
    scenario = SimpleNamespace(aircraft="J3Cub")
    first = kind.model_digest(scenario, tmp_path)
    assert first == kind.model_digest(scenario, ROOT)  # the same files, wherever the project is
    ic = next(path.parent.glob("cruise_*.xml"))
    ic.write_text(ic.read_text().replace("<phi unit=\"DEG\">          0.0", "<phi unit=\"DEG\">          0.5"))
    second = kind.model_digest(scenario, tmp_path)
    path.write_text(path.read_text().replace("description = ", "description = \"x\"\n# ", 1))
    _load_cached.cache_clear()
    third = kind.model_digest(scenario, tmp_path)
    assert len({first, second, third}) == 3
    assert PLANTS["bench"].model_digest(scenario, tmp_path) is None
