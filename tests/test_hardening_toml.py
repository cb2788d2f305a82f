"""Odd but parseable TOML, one bad profile beside the others, and --aircraft on the bench (issue
21, D3, D6 and D7).

Every TOML number goes through :class:`pitchlab.core.toml_values.TomlValues`: an integer of any
size, a bool, a list where a scalar belongs and a table where a value belongs are each one line
on stderr, exit status 2, no traceback, nothing written. A profile is looked up by its folder
and a broken sibling never breaks another name; an alias claimed twice is refused naming both;
``pitchlab list`` lists a profile that does not load with its reason. ``metrics.json`` and a
campaign's identity record the aircraft profile flown and its digest; ``--aircraft`` on the
bench is refused.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from pitchlab import api
from pitchlab.campaign.runner import campaign_identity
from pitchlab.cli import main
from pitchlab.controllers import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.core.toml_values import TomlValues, read_toml, shown
from pitchlab.outputs.flight_report import flight_summary
from pitchlab.plants import plant_kind
from pitchlab.plants.profiles import canonical_name, load_profile

ROOT = Path(__file__).resolve().parent.parent
HUGE = "1" + "0" * 400
GAINS = PIDGains(kp=1.0, ki=0.5, output_limit_v=0.548)


def cli(capsys, *args):
    """``pitchlab ARGS`` in this process: (exit status, stderr)."""
    capsys.readouterr()
    code = main(list(args))
    return code, capsys.readouterr().err


def assert_refused(code, err, out: Path | None, *phrases: str) -> None:
    """Exit 2, exactly one stderr line holding ``phrases``, no traceback, nothing written."""
    lines = err.strip().splitlines()
    assert code == 2, (code, err[-2000:])
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    if out is not None:
        assert not out.exists()


@pytest.fixture
def root(tmp_path, monkeypatch):
    """A project root of our own: aircraft/ and scenarios/ copied, PITCHLAB_ROOT pointing at it."""
    shutil.copytree(ROOT / "aircraft", tmp_path / "aircraft")
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    monkeypatch.setenv("PITCHLAB_ROOT", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def bad_profile(root: Path, edit, name: str = "bad") -> Path:
    """A copy of c172p as profile ``name``, its pitchlab.toml edited by ``edit``."""
    folder = root / "aircraft" / name
    shutil.copytree(root / "aircraft" / "c172p", folder)
    path = folder / "pitchlab.toml"
    text = path.read_text()
    path.write_text(edit(text))
    assert path.read_text() != text
    return path


def _value(field: str, new: str):
    return lambda t: re.sub(rf"({field} = \{{ value = )[^,]*,", rf"\g<1>{new},", t, count=1)


# -- D3: every number, bool, list and table of a profile ------------------------------------------

PROFILE_CASES = {
    "huge int": (_value("area_m2", HUGE), ["field elevator.area_m2 = 1000...000 (401 digits) is outside"]),
    "huge negative": (_value("ch_delta_per_rad", "-" + HUGE), ["field elevator.ch_delta_per_rad", "401 digits"]),
    "bool": (_value("chord_m", "true"), ["field elevator.chord_m = True must be a finite number"]),
    "list for a scalar": (_value("rate_limit_dps", "[60.0]"), ["field servo.rate_limit_dps = [60.0] must be"]),
    "table for a value": (_value("gearing_cas_kt", "{ a = 1 }"), ["field servo.gearing_cas_kt = {'a': 1} must be"]),
    "inf": (_value("stall_speed_kcas", "inf"), ["field envelope.stall_speed_kcas = inf must be"]),
    "category list": (lambda t: t.replace('category = { value = "normal"', 'category = { value = ["normal"]'),
                      ["field envelope.category = ['normal'] must be one of normal, utility, aerobatic"]),
    "category table": (lambda t: t.replace('category = { value = "normal"', 'category = { value = { a = 1 }'),
                       ["field envelope.category", "must be one of"]),
    "travel huge": (lambda t: re.sub(r"travel_deg = \{ value = \[[^\]]*\]", f"travel_deg = {{ value = [-{HUGE}, 23]", t),
                    ["field elevator.travel_deg", "401 digits"]),
    "travel bool": (lambda t: re.sub(r"travel_deg = \{ value = \[[^\]]*\]", "travel_deg = { value = [true, 23]", t),
                    ["field elevator.travel_deg[1] = True must be a finite number"]),
    "source a list": (lambda t: re.sub(r'(area_m2 = \{ value = [^,]*, source = )"[^"]*"', r"\1[1]", t),
                      ["field elevator.area_m2.source = [1] must be a string"]),
    "description a table": (lambda t: re.sub(r"^description = .*$", "description = { a = 1 }", t, count=1,
                                             flags=re.M), ["field description = {'a': 1} must be a string"]),
    "aliases a string": (lambda t: t.replace("[model]", 'aliases = "x"\n\n[model]', 1),
                         ["field aliases = 'x' must be a list of names"]),
    "int too long": (_value("area_m2", "1" + "0" * 5000), ["malformed TOML", "integer string conversion"]),
    "not UTF-8": (lambda t: t.replace("[model]", "# \udcff\n[model]", 1), ["malformed TOML", "not UTF-8"]),
}


@pytest.mark.parametrize("case", list(PROFILE_CASES))
def test_odd_profile_values_are_one_line_naming_the_file_and_field(capsys, root, case):
    edit, phrases = PROFILE_CASES[case]
    if case == "not UTF-8":
        folder = root / "aircraft" / "bad"
        shutil.copytree(root / "aircraft" / "c172p", folder)
        path = folder / "pitchlab.toml"
        path.write_bytes(path.read_bytes().replace(b"[model]", b"# \xff\n[model]", 1))
    else:
        path = bad_profile(root, edit)
    with pytest.raises(PitchlabError) as info:
        load_profile("bad", root)
    assert "\n" not in str(info.value) and str(info.value).startswith(str(path)), str(info.value)
    out = root / "out"
    code, err = cli(capsys, "fly", "thesis_12p5deg_aircraft", "--aircraft", "bad", "--out", str(out))
    assert_refused(code, err, out, "--aircraft bad", str(path), *phrases)


def test_a_profile_file_that_is_a_folder_is_refused_for_that_name_only(capsys, root):
    (root / "aircraft" / "hollow" / "pitchlab.toml").mkdir(parents=True)
    out = root / "out"
    code, err = cli(capsys, "fly", "thesis_12p5deg_aircraft", "--aircraft", "hollow", "--out", str(out))
    assert_refused(code, err, out, "aircraft 'hollow'", "is a folder")
    # an unknown name, once recursing without end, says the folder did not load
    code, err = cli(capsys, "fly", "thesis_12p5deg_aircraft", "--aircraft", "no_such_profile", "--out", str(out))
    assert_refused(code, err, out, "aircraft 'no_such_profile' not found", "1 profile did not load (hollow")
    assert canonical_name("pitchlab_c172x", root) == "c172x"


def test_list_shows_a_bad_profile_as_not_loading_and_goes_on(root):
    bad_profile(root, _value("area_m2", HUGE))
    bad_profile(root, lambda t: t.replace('category = { value = "normal"', 'category = { value = ["normal"]'),
                "bad2")
    (root / "aircraft" / "hollow" / "pitchlab.toml").mkdir(parents=True)
    p = subprocess.run([sys.executable, "-m", "pitchlab", "list"], capture_output=True, text=True, cwd=root,
                       env={**os.environ, "PITCHLAB_ROOT": str(root), "PYTHONPATH": str(ROOT)}, timeout=120)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    lines = {line.split()[0]: line for line in p.stdout.splitlines() if line.startswith("  ")}
    assert "(does not load:" in lines["bad"] and "401 digits" in lines["bad"]
    assert "(does not load:" in lines["bad2"] and "envelope.category" in lines["bad2"]
    assert "(does not load:" in lines["hollow"] and "is a folder" in lines["hollow"]
    assert "(does not load" not in lines["c172x"] and "(does not load" not in lines["pa28"]


# -- D6: one bad profile beside the six, an alias claimed twice ------------------------------------

def test_a_broken_sibling_breaks_no_other_lookup(capsys, root):
    bad_profile(root, lambda t: t.replace("[model]", "[model", 1))  # malformed TOML
    out = root / "out"
    code, err = cli(capsys, "fly", "thesis_12p5deg_aircraft", "--aircraft", "no_such_profile", "--out", str(out))
    assert_refused(code, err, out, "aircraft 'no_such_profile' not found", "allowed: J3Cub", "1 profile did not load")
    assert "malformed TOML" not in err
    assert canonical_name("pitchlab_c172x", root) == "c172x"
    assert load_profile("pitchlab_c172x", root).name == "c172x"
    assert load_profile("pa28", root).name == "pa28"


def test_an_alias_claimed_twice_is_refused_naming_both(capsys, root):
    shutil.copytree(root / "aircraft" / "c172p", root / "aircraft" / "fake")
    path = root / "aircraft" / "fake" / "pitchlab.toml"
    path.write_text(path.read_text().replace("[model]", 'aliases = ["pitchlab_c172x"]\n\n[model]', 1))
    out = root / "out"
    code, err = cli(capsys, "fly", "thesis_12p5deg_aircraft", "--aircraft", "pitchlab_c172x", "--out", str(out))
    assert_refused(code, err, out, "aircraft 'pitchlab_c172x': an alias claimed by 2 profiles", "'c172x' and 'fake'")
    assert canonical_name("c172x", root) == "c172x"  # each profile's own name still resolves


def test_an_alias_naming_its_own_profile_is_refused(root):
    path = bad_profile(root, lambda t: t.replace("[model]", 'aliases = ["bad"]\n\n[model]', 1))
    with pytest.raises(PitchlabError, match=re.escape(f"{path}: field aliases")):
        load_profile("bad", root)


def _short(name: str):
    sc = api.load_scenario(name)
    return replace(sc, end_s=sc.start_s + 0.5)


def test_metrics_json_records_the_aircraft_and_its_digest_and_the_bench_none():
    sc = _short("thesis_12p5deg_aircraft")
    summary = flight_summary(api.fly(sc, controller="pid", gains=GAINS, aircraft="pitchlab_c172x"))
    assert summary["aircraft"] == "c172x"
    assert summary["aircraft_sha256"] == plant_kind("aircraft").model_digest(sc)
    keys = list(summary)
    assert keys.index("aircraft") == keys.index("plant") + 1
    bench = flight_summary(api.fly(_short("thesis_12p5deg_bench"), controller="pid", gains=GAINS))
    assert "aircraft" not in bench and "aircraft_sha256" not in bench


def test_the_campaign_identity_records_each_case_aircraft_and_digest():
    air, bench = api.load_scenario("thesis_12p5deg_aircraft"), api.load_scenario("thesis_12p5deg_bench")
    pa28 = plant_kind("aircraft").on_aircraft(air, "pa28")
    identity = campaign_identity([("aircraft", air), ("aircraft", pa28), ("bench", bench)], ["pid"], 1, 1, None, None)
    cases = {c["case"]: c for c in identity["cases"]}
    assert cases[air.case]["aircraft"] == "c172x" and cases[pa28.case]["aircraft"] == "pa28"
    assert cases[pa28.case]["aircraft_sha256"] == identity["aircraft_sha256"]["pa28"]
    assert "aircraft" not in cases[bench.case] and "aircraft_sha256" not in cases[bench.case]


# -- D7: --aircraft on the bench ------------------------------------------------------------------

@pytest.mark.parametrize("args", [
    ("fly", "thesis_12p5deg_bench", "--aircraft", "pa28"),
    ("fly", "thesis_12p5deg_aircraft", "--plant", "bench", "--aircraft", "pa28"),
    ("analyse", "thesis_12p5deg_bench", "--aircraft", "pa28"),
    ("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--scenario", "thesis_12p5deg_bench",
     "--aircraft", "pa28", "--population", "3", "--iterations", "1"),
    ("train-anfis", "--scenario", "thesis_12p5deg_bench", "--aircraft", "pa28"),
])
def test_aircraft_on_the_bench_is_refused(capsys, tmp_path, args):
    out = tmp_path / "out"
    code, err = cli(capsys, *args, "--out", str(out))
    assert_refused(code, err, out, "--aircraft pa28: the bench has no aircraft profiles")
    with pytest.raises(PitchlabError, match="has no aircraft profiles"):
        api.fly("thesis_12p5deg_bench", aircraft="pa28", gains=GAINS)


# -- design sets and sweeps -----------------------------------------------------------------------

DESIGN = """description = "hardening"
plant = "bench"
design = "thesis_12p5deg_bench"
seeds = [1]
heldout = "held.toml"

[constraints]
envelope_penalty = 100.0

[[condition]]
name = "nominal"
scenario = "thesis_12p5deg_bench"
weight = 2
"""
HELD = '[[condition]]\nname = "other"\nscenario = "thesis_12p5deg_bench"\nset = { noise_scale = 0.5 }\n'

SET_CASES = {
    "weight huge": ("weight = 2", f"weight = {HUGE}", "field weight = 1000...000 (401 digits) must be a positive"),
    "weight bool": ("weight = 2", "weight = true", "field weight = True must be a positive finite number"),
    "weight list": ("weight = 2", "weight = [2]", "field weight = [2] must be a positive finite number"),
    "seeds bool": ("seeds = [1]", "seeds = [true]", "field seeds[1] = True must be a whole number >= 0"),
    "seeds float": ("seeds = [1]", "seeds = [1.5]", "field seeds[1] = 1.5 must be a whole number"),
    "penalty huge": ("envelope_penalty = 100.0", f"envelope_penalty = {HUGE}",
                     "field constraints.envelope_penalty = 1000...000 (401 digits) must be a finite number >= 0 (it is "
                     "too large"),
    "level bool": ("envelope_penalty = 100.0", "handling_level = true", "field constraints.handling_level = True "
                   "must be 1, 2 or 3"),
    "set huge": ("weight = 2", f"set = {{ noise_scale = {HUGE} }}", "field set.noise_scale = 1000...000 (401 digits) "
                 "is outside [0, 100]"),
    "set a list": ("weight = 2", "set = [1]", "field set = [1] must be a table"),
    "description table": ('description = "hardening"', "description = { a = 1 }", "field description = {'a': 1}"),
    "design a list": ('design = "thesis_12p5deg_bench"', 'design = ["x"]', "field design = ['x'] must be"),
}


@pytest.mark.parametrize("case", list(SET_CASES))
def test_odd_design_set_values_are_one_line(capsys, tmp_path, case):
    old, new, said = SET_CASES[case]
    (tmp_path / "held.toml").write_text(HELD)
    path = tmp_path / "set.toml"
    text = DESIGN.replace(old, new, 1)
    assert text != DESIGN
    path.write_text(text)
    out = tmp_path / "out"
    code, err = cli(capsys, "tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--design-set", str(path),
                    "--population", "3", "--iterations", "1", "--out", str(out))
    assert_refused(code, err, out, str(path), said)


SWEEP = 'base = "thesis_12p5deg_bench"\nparameter = "noise_scale"\nvalues = [0.5, 1]\n'
SWEEP_CASES = {
    "value huge": ("values = [0.5, 1]", f"values = [0.5, {HUGE}]", "field values[2] = 1000...000 (401 digits) is outside"),
    "value bool": ("values = [0.5, 1]", "values = [0.5, true]", "field values[2] = True must be a finite number"),
    "values a table": ("values = [0.5, 1]", "values = { a = 1 }", "field values = {'a': 1} must be a non-empty list"),
    "fixed huge": ("values = [0.5, 1]", f"values = [0.5, 1]\n[fixed]\naltitude_m = -{HUGE}",
                   "field fixed.altitude_m = -1000...000 (401 digits) is outside [0, 20000]"),
    "fixed a list": ("values = [0.5, 1]", "values = [0.5, 1]\nfixed = [1]", "field fixed = [1] must be a table"),
    "parameter a list": ('parameter = "noise_scale"', 'parameter = ["noise_scale"]',
                         "field parameter = ['noise_scale'] must be one of altitude_m"),
}


@pytest.mark.parametrize("case", list(SWEEP_CASES))
def test_odd_sweep_values_are_one_line(capsys, tmp_path, case):
    old, new, said = SWEEP_CASES[case]
    path = tmp_path / "my_sweep.toml"
    path.write_text(SWEEP.replace(old, new, 1))
    out = tmp_path / "out"
    code, err = cli(capsys, "compare", str(path), "--controllers", "pid", "--seeds", "1", "--out", str(out))
    assert_refused(code, err, out, str(path), said)


# -- the checker itself, and the CLI's last line of defence ---------------------------------------

def test_the_checker_compares_huge_ints_exactly_and_never_hashes_a_list():
    c = TomlValues("f.toml")
    assert c.number(10, "x", low=0, high=10) == 10.0 and c.number(10**20, "x") == 1e20
    assert c.integer(10**400, "seed", low=0) == 10**400  # a whole number of any size, never a float
    with pytest.raises(PitchlabError, match=r"^f.toml: field x = 1000\.\.\.000 \(401 digits\) must be a finite "
                                            r"number \(it is too large for a float\)$"):
        c.number(10**400, "x")
    with pytest.raises(PitchlabError, match=r"field x = 1 must be one of a, b"):
        c.choice(1, "x", ("a", "b"))
    with pytest.raises(PitchlabError, match=r"field x = True must be one of 1, 2"):
        c.choice(True, "x", (1, 2))
    assert shown(-10**20000).startswith("-...") and "digits" in shown(-10**20000)
    assert len(shown(list(range(1000)))) <= 60


def test_read_toml_refuses_deep_nesting_and_a_folder_in_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(PitchlabError, match="malformed TOML"):
        read_toml(deep)
    with pytest.raises(PitchlabError, match="is a folder"):
        read_toml(tmp_path)


def test_an_input_shaped_exception_that_escapes_is_one_line_with_its_type(capsys, monkeypatch):
    def overflow(*args, **kwargs):
        raise OverflowError("int too large to convert to float")

    monkeypatch.setattr(api, "list_entries", overflow)
    code, err = cli(capsys, "list")
    assert_refused(code, err, None, "pitchlab: error: OverflowError: int too large to convert to float")

    def bug(*args, **kwargs):
        raise KeyError("a bug")

    monkeypatch.setattr(api, "list_entries", bug)
    with pytest.raises(KeyError):  # a programming error keeps its traceback
        main(["list"])


def test_dotted_fields_name_the_profile_file(root):
    """A refusal names the file and the dotted field; json output of a refused value stays short."""
    path = bad_profile(root, _value("area_m2", HUGE))
    with pytest.raises(PitchlabError) as info:
        load_profile("bad", root)
    assert len(str(info.value)) < 300 and json.dumps(str(info.value))
    assert str(info.value).startswith(f"{path}: field elevator.area_m2 = ")
