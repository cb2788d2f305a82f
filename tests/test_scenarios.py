"""Scenario files: JSBSim's own load_script accepts each; pitchlab reads them and refuses bad ones."""

import jsbsim
import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.core.paths import jsbsim_data_dir, project_root
from pitchlab.flight.scenarios import available_scenarios, load_scenario

SCENARIOS = available_scenarios()


def test_bundled_scenarios_exist():
    for name in ("thesis_12p5deg_aircraft", "thesis_33deg_aircraft", "thesis_12p5deg_bench", "thesis_33deg_bench"):
        assert name in SCENARIOS


@pytest.mark.parametrize("name", SCENARIOS)
def test_jsbsim_load_script_accepts(name):
    root = project_root()
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(str(root), None)
    fdm.set_engine_path(str(jsbsim_data_dir() / "engine"))
    fdm.set_systems_path(str(jsbsim_data_dir() / "systems"))
    fdm.set_debug_level(0)
    assert fdm.load_script(str(root / "scenarios" / f"{name}.xml"))
    fdm.disable_output()
    assert fdm.run_ic()


@pytest.mark.parametrize("name", SCENARIOS)
def test_pitchlab_reads(name):
    sc = load_scenario(name)
    assert sc.duration_s > 0 and sc.dt_s > 0
    assert sc.initial_altitude_m == pytest.approx(3084.0)
    names = [e.name for e in sc.events]
    assert "temperature fault on" in names and "noise fault on" in names
    assert names[0] in ("pitch command", "step 1")


def test_thesis_timeline_reading():
    """Bench: step at 0, temperature at 2 s, noise at 3 s, end at 5 s (docs/scenarios.md)."""
    sc = load_scenario("thesis_12p5deg_bench")
    assert [e.time_s for e in sc.events] == [0.0, 2.0, 3.0]
    assert sc.end_s == 5.0


GOOD = """<?xml version="1.0"?>
<runscript name="t">
  <use aircraft="c172x" initialize="cruise_3084m_100kcas"/>
  <run start="0" end="{end}" dt="{dt}">
    <event name="e">
      <condition> {condition} </condition>
      <set name="pitchlab/cmd/theta-deg" value="{value}" {extra}/>
    </event>
  </run>
</runscript>
"""


def _write(tmp_path, **kw):
    fields = {"end": "5", "dt": "0.01", "condition": "simulation/sim-time-sec ge 1", "value": "5", "extra": ""}
    fields.update(kw)
    path = tmp_path / "s.xml"
    path.write_text(GOOD.format(**fields))
    return path


def test_reads_a_ramp(tmp_path):
    sc = load_scenario(str(_write(tmp_path, extra='action="FG_RAMP" tc="2"')))
    (s,) = sc.events[0].sets
    assert (s.action, s.tc_s, s.value) == ("ramp", 2.0, 5.0)


@pytest.mark.parametrize("kw,message", [
    ({"end": "0"}, "duration"),
    ({"end": "-3"}, "duration"),
    ({"dt": "0"}, "dt = 0 must be positive"),
    ({"dt": "-0.01"}, "must be positive"),
    ({"value": "nan"}, "not finite"),
    ({"value": "inf"}, "not finite"),
    ({"end": "abc"}, "not a number"),
    ({"condition": "velocities/vc-kts ge 80"}, "not supported"),
    ({"extra": 'action="FG_WIGGLE"'}, "action"),
])
def test_refuses_bad_values(tmp_path, kw, message):
    path = _write(tmp_path, **kw)
    with pytest.raises(PitchlabError, match=message) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)


def test_refuses_malformed_xml(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text("<runscript><use aircraft=")
    with pytest.raises(PitchlabError, match="malformed XML"):
        load_scenario(str(path))


def test_refuses_a_missing_aircraft(tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(GOOD.format(end=5, dt=0.01, condition="simulation/sim-time-sec ge 1", value=5, extra="")
                    .replace("c172x", "no_such_plane"))
    with pytest.raises(PitchlabError, match="aircraft 'no_such_plane' not found"):
        load_scenario(str(path))


def test_refuses_an_unknown_scenario():
    with pytest.raises(PitchlabError, match="unknown scenario 'nope'.*thesis_12p5deg_aircraft"):
        load_scenario("nope")
