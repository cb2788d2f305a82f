"""Bad scenarios, aircraft and initial-conditions files, and JSBSim faults (issue 10, part A).

Every bad input is one line on stderr, exit status 2, no traceback, and no output folder; JSBSim
never sees a file or property name it would abort the process on; a JSBSim error during a run
is status ``error``; a worker JSBSim aborts costs one run and is diagnosed as such.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pitchlab.core.errors import PitchlabError

ROOT = Path(__file__).resolve().parent.parent
BENCH = (ROOT / "scenarios" / "thesis_12p5deg_bench.xml").read_text()
AIRCRAFT = (ROOT / "scenarios" / "thesis_12p5deg_aircraft.xml").read_text()
IC = (ROOT / "aircraft" / "c172x" / "cruise_3084m_100kcas.xml").read_text()
USE = 'initialize="cruise_3084m_100kcas"'
TEMPERATURE_ON = '<set name="pitchlab/fault/temperature-on" value="1"/>'
NOISE_ON = '<set name="pitchlab/fault/noise-on" value="1"/>'

LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
""" + "".join(f' <!ENTITY lol{i} "{("&lol%s;" % (i - 1 if i > 2 else "")) * 10}">\n' for i in range(2, 10)) + """]>
<runscript name="laughs"><description>&lol9;</description></runscript>
"""


def run(*args, env=None, timeout=300):
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, cwd=ROOT,
                          env=full_env, timeout=timeout)


def assert_refused(p, out: Path, *phrases: str) -> None:
    """Exit 2, exactly one stderr line holding ``phrases``, no traceback, nothing written."""
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    assert not out.exists()


@pytest.fixture(scope="module")
def own_root(tmp_path_factory):
    """A project root of our own (a copy of aircraft/), where bad initial-conditions files can lie."""
    root = tmp_path_factory.mktemp("root")
    shutil.copytree(ROOT / "aircraft", root / "aircraft")
    folder = root / "aircraft" / "c172x"
    (folder / "foo_root.xml").write_text("<foo><altitude unit='M'>3084</altitude></foo>")
    (folder / "bad_unit.xml").write_text(IC.replace('<vc unit="KTS">', '<vc unit="FOO">'))
    (folder / "lower_unit.xml").write_text(IC.replace('<psi unit="DEG">', '<psi unit="deg">'))
    (folder / "two_numbers.xml").write_text(IC.replace("100.0  </vc>", "100 200 </vc>"))
    (folder / "nan_value.xml").write_text(IC.replace("100.0  </vc>", "nan </vc>"))
    (folder / "version3.xml").write_text(IC.replace('<initialize name=', '<initialize version="3.0" name='))
    (folder / "reverse.xml").write_text(IC.replace("100.0  </vc>", "-500 </vc>"))
    (folder / "typo.xml").write_text(IC.replace("<altitude unit=\"M\">    3084.0  </altitude>",
                                                "<altitud unit=\"M\">3084.0</altitud>"))
    (folder / "no_altitude.xml").write_text(IC.replace("<altitude unit=\"M\">    3084.0  </altitude>", ""))
    (folder / "laughs.xml").write_text(LAUGHS.replace("runscript", "initialize"))
    return root


# (name, scenario text, needs own_root, phrases of the one-line refusal)
CASES = [
    ("initialize-dotdot", AIRCRAFT.replace(USE, 'initialize="../c172x/c172x"'), False,
     ["<use initialize=...>", "must name a file in the aircraft folder"]),
    ("initialize-absolute", AIRCRAFT.replace(USE, 'initialize="/etc/passwd"'), False,
     ["<use initialize=...>", "no path separator"]),
    ("aircraft-dotdot", AIRCRAFT.replace('aircraft="c172x"', 'aircraft="../aircraft/c172x"'), False,
     ["<use aircraft=...>", "must name a file in the aircraft folder"]),
    ("initialize-root-foo", AIRCRAFT.replace(USE, 'initialize="foo_root"'), True,
     ["foo_root.xml", "root element <foo>", "<initialize>"]),
    ("bench-initialize-is-the-aircraft", BENCH.replace(USE, 'initialize="c172x"'), False,
     ["initialize='c172x'", "root element <fdm_config>"]),
    ("ic-unknown-unit", AIRCRAFT.replace(USE, 'initialize="bad_unit"'), True, ["<vc> unit 'FOO'", "allowed: KTS"]),
    ("ic-lower-case-unit", AIRCRAFT.replace(USE, 'initialize="lower_unit"'), True, ["<psi> unit 'deg'", "DEG"]),
    ("ic-two-numbers", AIRCRAFT.replace(USE, 'initialize="two_numbers"'), True, ["<vc> = '100 200' is not a number"]),
    ("ic-nan", AIRCRAFT.replace(USE, 'initialize="nan_value"'), True, ["<vc> = 'nan' is not a number"]),
    ("ic-version-3", AIRCRAFT.replace(USE, 'initialize="version3"'), True, ["version='3.0'", "format 1"]),
    ("ic-reverse-airspeed", AIRCRAFT.replace(USE, 'initialize="reverse"'), True, ["<vc> = -500 kt", "[40, 200]"]),
    ("ic-misspelt-element", BENCH.replace(USE, 'initialize="typo"'), True, ["element <altitud>", "allowed:"]),
    ("ic-no-altitude", BENCH.replace(USE, 'initialize="no_altitude"'), True, ["no altitude"]),
    ("ic-billion-laughs", BENCH.replace(USE, 'initialize="laughs"'), True, ["document type declaration"]),
    ("event-sets-simple-trim", AIRCRAFT.replace(TEMPERATURE_ON, '<set name="simulation/do_simple_trim" value="1"/>'),
     False, ["event 'temperature fault on'", "'simulation/do_simple_trim' must not be set by a scenario"]),
    ("event-sets-reset", AIRCRAFT.replace(TEMPERATURE_ON, '<set name="simulation/reset" value="1"/>'),
     False, ["'simulation/reset' must not be set"]),
    ("initial-linearization", AIRCRAFT.replace('<event name="pitch command">',
                                               '<property value="1">simulation/do_linearization</property>'
                                               '<event name="pitch command">'),
     False, ["<property>", "'simulation/do_linearization' must not be set"]),
    ("event-sets-ic", AIRCRAFT.replace(TEMPERATURE_ON, '<set name="ic/vc-kts" value="60"/>'),
     False, ["'ic/vc-kts' must not be set"]),
    ("unparseable-property", AIRCRAFT.replace(NOISE_ON, '<set name="a b" value="1"/>'), False,
     ["'a b' is not a JSBSim property name"]),
    ("unparseable-property-digit", AIRCRAFT.replace(NOISE_ON, '<set name="fcs/1x" value="1"/>'), False,
     ["'fcs/1x' is not a JSBSim property name"]),
    ("endless-bench-run", BENCH.replace('end="5.0"', 'end="1e12"'), False,
     ["<run> of 1e+12 s", "at most 500000 allowed", "PITCHLAB_MAX_FRAMES"]),
    ("vanishing-dt", BENCH.replace('dt="0.001"', 'dt="1e-300"'), False, ["dt = 1e-300 s", "at most 500000"]),
    ("dt-half-the-run", BENCH.replace('dt="0.001"', 'dt="2.5"'), False,
     ["is 3 frames", "at least 50 needed"]),
    ("temperature-offset-minus-1e6", BENCH.replace(
        TEMPERATURE_ON, TEMPERATURE_ON + '<set name="pitchlab/fault/temperature-offset-K" value="-1e6"/>'), False,
     ["temperature-offset-K", "-1e+06 K", "[-100, 100] K"]),
    ("command-beyond-attitude-limit", BENCH.replace('value="12.5"', 'value="95"'), False,
     ["theta-deg", "95 deg", "[-80, 80] deg"]),
    ("relative-commands-add-up", BENCH.replace('<set name="pitchlab/cmd/theta-deg" value="12.5"/>',
                                               '<set name="pitchlab/cmd/theta-deg" value="50" type="FG_DELTA"/>'
                                               '<set name="pitchlab/cmd/theta-deg" value="50" type="FG_DELTA"/>'),
     False, ["takes it to 100 deg"]),
    ("second-pitchlab-element", BENCH.replace('<pitchlab plant="bench"/>',
                                              '<pitchlab plant="bench"/><pitchlab controller="pi"/>'), False,
     ["2 <pitchlab> elements"]),
    ("unknown-top-level-element", BENCH.replace('<pitchlab plant="bench"/>', '<pitchlab plant="bench"/><output/>'),
     False, ["element <output> in <runscript> not supported"]),
    ("unknown-set-attribute", BENCH.replace(NOISE_ON, '<set name="pitchlab/fault/noise-on" value="1" colour="red"/>'),
     False, ["<set> attribute 'colour' not supported", "allowed: name, value, type, action, tc"]),
    ("unknown-run-attribute", BENCH.replace('<run start="0.0"', '<run stop="9" start="0.0"'), False,
     ["<run> attribute 'stop' not supported"]),
    ("second-run", BENCH.replace("</runscript>", '<run start="0" end="3" dt="0.01"/></runscript>'), False,
     ["2 <run> elements"]),
    ("billion-laughs", LAUGHS, False, ["document type declaration (<!DOCTYPE ...>) is not allowed"]),
]


@pytest.mark.parametrize("name,text,own,phrases", CASES, ids=[c[0] for c in CASES])
def test_fly_refuses_a_bad_scenario_in_one_line(name, text, own, phrases, tmp_path, own_root, cli_here):
    """In this process (the command's own exit status: the test below)."""
    path = tmp_path / f"{name}.xml"
    path.write_text(text)
    out = tmp_path / "out"
    env = {"PITCHLAB_ROOT": str(own_root)} if own else None
    started = time.monotonic()
    p = cli_here("fly", str(path), "--out", str(out), cwd=ROOT, env=env)
    assert_refused(p, out, path.name, *phrases)
    assert time.monotonic() - started < 60  # refused up front, before any Ziegler-Nichols search


def test_fly_refuses_an_unknown_aircraft_property_before_designing(tmp_path):
    path = tmp_path / "unknown.xml"
    path.write_text(AIRCRAFT.replace(NOISE_ON, '<set name="fcs/no-such-thing" value="1"/>'))
    out = tmp_path / "out"
    p = run("fly", str(path), "--controller", "pid", "--out", str(out))
    assert_refused(p, out, "unknown.xml", "'fcs/no-such-thing'", "does not have")
    assert "Ziegler" not in p.stderr


@pytest.mark.parametrize("change,phrases", [
    ((NOISE_ON, '<set name="fcs/no-such-thing" value="1"/>'), ["campaign refused", "'fcs/no-such-thing'"]),
    ((TEMPERATURE_ON, '<set name="simulation/do_simple_trim" value="1"/>'), ["campaign refused", "do_simple_trim"]),
    ((USE, 'initialize="../c172x/c172x"'), ["campaign refused", "aircraft folder"]),
], ids=["unknown-property", "trim-event", "initialize-dotdot"])
def test_compare_refuses_what_fly_refuses_before_writing(change, phrases, tmp_path, cli_here):
    path = tmp_path / "bad.xml"
    path.write_text(AIRCRAFT.replace(*change))
    out = tmp_path / "campaign"
    p = cli_here("compare", str(path), "--controllers", "pi", "--seeds", "1", "--workers", "1", "--out", str(out),
                 cwd=ROOT)
    assert_refused(p, out, *phrases)


def test_the_frame_limit_is_overridable(monkeypatch, tmp_path):
    from pitchlab.flight.scenarios import load_scenario

    monkeypatch.setenv("PITCHLAB_MAX_FRAMES", "5000")  # the bench case is 5001 frames
    with pytest.raises(PitchlabError, match="5001 frames; at most 5000 allowed"):
        load_scenario("thesis_12p5deg_bench")
    monkeypatch.setenv("PITCHLAB_MAX_FRAMES", "5001")
    assert load_scenario("thesis_12p5deg_bench").dt_s == 0.001
    out = tmp_path / "out"
    p = run("fly", "thesis_12p5deg_bench", "--out", str(out), env={"PITCHLAB_MAX_FRAMES": "many"})
    assert_refused(p, out, "$PITCHLAB_MAX_FRAMES = 'many' must be a positive whole number")


def test_a_billion_laughs_is_refused_at_once(tmp_path):
    from pitchlab.core.jsbsim_files import parse_xml

    path = tmp_path / "laughs.xml"
    path.write_text(LAUGHS)
    started = time.monotonic()
    with pytest.raises(PitchlabError, match="document type declaration"):
        parse_xml(path, "scenario")
    assert time.monotonic() - started < 1.0
    # without the DTD the same parser reads the file
    path.write_text('<?xml version="1.0"?><runscript name="x"><description>ok</description></runscript>')
    assert parse_xml(path).findtext("description") == "ok"


def test_every_accepted_initial_condition_unit_loads_in_jsbsim(tmp_path):
    """Each (element, unit) pitchlab accepts, loaded by JSBSim itself in a child process: one
    that JSBSim aborts on would end it with signal 6."""
    from pitchlab.core.jsbsim_files import IC_ELEMENTS, check_initial_conditions

    root = tmp_path / "root"
    shutil.copytree(ROOT / "aircraft", root / "aircraft")
    values = {"vc": 100, "vt": 110, "mach": 0.2, "latitude": 0.4, "gamma": 0.2, "altitude": 3000, "altitudeAGL": 3000,
              "altitudeMSL": 3000, "running": -1}
    names = []
    for position in range(3):
        body = ""
        for element, units in IC_ELEMENTS.items():
            unit = list(units)[min(position, len(units) - 1)] if units else None
            attr = f' unit="{unit}"' if unit else ""
            body += f"<{element}{attr}>{values.get(element, 1)}</{element}>"
        path = root / "aircraft" / "c172x" / f"units{position}.xml"
        path.write_text(f'<initialize name="units{position}">{body}</initialize>')
        check_initial_conditions(path)  # pitchlab accepts it
        names.append(path.stem)
    script = ("import sys, jsbsim\n"
              "from pathlib import Path\n"
              "from pitchlab.plants.jsbsim_model import new_fdm\n"
              "for name in sys.argv[2:]:\n"
              "    fdm = new_fdm(root=Path(sys.argv[1]))\n"
              "    fdm.load_ic(name, True)\n"
              "print('loaded', len(sys.argv) - 2)\n")
    p = subprocess.run([sys.executable, "-c", script, str(root), *names], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "loaded 3" in p.stdout


def test_the_aircraft_plant_refuses_an_unparseable_property_without_aborting():
    script = ("from pitchlab.plants.aircraft import AircraftPlant\n"
              "from pitchlab.core.errors import PitchlabError\n"
              "plant = AircraftPlant('c172x', 'cruise_3084m_100kcas', 1 / 120)\n"
              "try:\n"
              "    plant.node('a b')\n"
              "except PitchlabError as exc:\n"
              "    print('refused:', exc)\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "refused: 'a b' is not a JSBSim property name" in p.stdout


def _boom_after(frames: int):
    """An AircraftPlant.step that stands in for JSBSim raising during a frame (FGFDMExec.run),
    after ``frames`` good frames."""
    from pitchlab.plants.aircraft import AircraftPlant

    original, left = AircraftPlant.step, [frames]

    def step(plant, *args):
        import jsbsim

        left[0] -= 1
        if left[0] < 0:
            raise jsbsim.BaseError("FGPropagate: state out of range (simulated)")
        return original(plant, *args)

    return step


def test_a_jsbsim_error_during_a_run_is_status_error_in_fly_and_in_campaigns(monkeypatch):
    from pitchlab import api
    from pitchlab.campaign.plan import RunTask
    from pitchlab.campaign.worker import execute
    from pitchlab.controllers import PIDGains
    from pitchlab.plants.aircraft import AircraftPlant
    from pitchlab.flight.scenarios import load_scenario
    from pitchlab.flight.settings import RunSettings

    gains = PIDGains(kp=1.0, ki=0.5, output_limit_v=0.548)
    sc = load_scenario("thesis_12p5deg_aircraft")
    monkeypatch.setattr(AircraftPlant, "step", _boom_after(240))
    flight = api.fly(sc, controller="pid", gains=gains)
    assert flight.run.status == "error"
    assert flight.run.message == "JSBSim failed at t = 2 s: FGPropagate: state out of range (simulated)"
    assert flight.run.status_time_s == pytest.approx(2.0)
    assert len(flight.run.history) == 241  # the frames flown are kept
    monkeypatch.undo()

    monkeypatch.setattr(AircraftPlant, "step", _boom_after(120))
    task = RunTask("boom", "aircraft", sc.name, "pid", "faulted", 0, sc, RunSettings(controller="pid"), gains)
    record = execute(task)
    assert record["status"] == "error"
    assert record["message"].startswith("JSBSim failed at t = 1 s: FGPropagate")
    assert record["history_parquet"]


class _JSBSimAborts:
    """A task whose worker JSBSim aborts (a C++ exception it does not report), on every attempt."""

    run_id = "jsbsim-aborts"

    @property
    def scenario(self):
        import resource

        from pitchlab.plants.jsbsim_model import new_fdm

        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # no core file
        new_fdm().get_property_manager().get_node("1 bad name", False)  # JSBSim throws, uncaught: SIGABRT
        raise AssertionError("JSBSim did not abort")


class _AlsoAborts(_JSBSimAborts):
    run_id = "also-aborts"


def test_a_worker_jsbsim_aborts_costs_one_run_and_is_diagnosed():
    """Four aborts in a row on first runs no longer stop the campaign as a missing main guard:
    each aborting run is failed with the signal named, and the next run flies."""
    from pitchlab.campaign.executors import LocalExecutor
    from pitchlab.campaign.plan import RunTask
    from pitchlab.controllers import PIDGains
    from pitchlab.flight.scenarios import load_scenario
    from pitchlab.flight.settings import RunSettings

    sc = load_scenario("thesis_12p5deg_bench")
    good = RunTask("good", "bench", sc.name, "pi", "faulted", 0, sc, RunSettings(plant="bench", controller="pi"),
                   PIDGains(kp=1.0, ki=1.0))
    records = []
    LocalExecutor(workers=1).run([_JSBSimAborts(), _AlsoAborts(), good], records.append)
    by_id = {r["run_id"]: r for r in records}
    for run_id in ("jsbsim-aborts", "also-aborts"):
        assert by_id[run_id]["status"] == "failed"
        assert "JSBSim aborted the process (signal 6" in by_id[run_id]["message"]
        assert "__main__" not in by_id[run_id]["message"]
    assert by_id["good"]["status"] == "ok"


def test_sweeps_and_campaign_cases_share_the_checks(tmp_path):
    """A sweep whose base sets a property the aircraft lacks is refused as the base would be."""
    from pitchlab.campaign.runner import resolve_cases

    base = tmp_path / "base.xml"
    base.write_text(AIRCRAFT.replace(NOISE_ON, '<set name="fcs/no-such-thing" value="1"/>'))
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{base}"\nparameter = "altitude_m"\nvalues = [1000, 2000]\n')
    with pytest.raises(PitchlabError, match="campaign refused.*fcs/no-such-thing"):
        resolve_cases([str(sweep)], None)
