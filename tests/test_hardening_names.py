"""Names become paths only checked (issue 21, D5), and an injection too small to identify anything.

A controller's, a plant's, an aircraft profile's and a design-set condition's name end up in file
names; each is checked where it is registered (:func:`pitchlab.core.names.check_name`), before
anything flies, so no file is written outside ``--out``, or outside ``results/`` where ``--out`` is
not given.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import NAME_MAX, check_name, is_name, slug

from user_code import p_only_source

ROOT = Path(__file__).resolve().parent.parent

CONTROLLER = p_only_source(name="NAME")

HOSTILE = ["../../../../escaped", "a/b", "..", ".hidden", "-rf", "x" * (NAME_MAX + 1), "a\\b", "", "tab\tname"]


ROOT_ENV = {"PITCHLAB_ROOT": str(ROOT)}


def run(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, **ROOT_ENV}, timeout=timeout)


def controller_file(folder: Path, name: str, file: str = "ctrl.py") -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / file).write_text(textwrap.dedent(CONTROLLER).replace("NAME", repr(name)))
    return f"{folder / file}:POnly"


def files_under(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*") if p.is_file()}


def assert_refused(p, *phrases: str) -> None:
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    for phrase in phrases:
        assert phrase in lines[0], lines[0]


# -- the rule --------------------------------------------------------------------------------------

def test_every_shipped_name_follows_the_rule():
    from pitchlab.controllers import CONTROLLERS
    from pitchlab.plants import PLANTS
    from pitchlab.plants.profiles import available_profiles, load_profile
    from pitchlab.tuning.design_set import available_design_sets, load_design_set

    names = [*CONTROLLERS, *PLANTS, *available_profiles()]
    names += [a for p in available_profiles() for a in load_profile(p).aliases]
    for ds in available_design_sets():
        d = load_design_set(ds)
        names += [c.name for c in d.conditions + d.heldout]
    assert names and all(is_name(n) for n in names), [n for n in names if not is_name(n)]


@pytest.mark.parametrize("name", HOSTILE + [None, 3], ids=lambda n: repr(n)[:20])
def test_the_rule_refuses_in_one_line(name):
    with pytest.raises(PitchlabError) as info:
        check_name(name, "controller x.py:C: C.name")
    text = str(info.value)
    assert "\n" not in text and text.startswith("controller x.py:C: C.name = ")
    assert "letters, digits and _ . = + -" in text and f"at most {NAME_MAX}" in text


def test_the_rule_takes_names_and_slug_is_unchanged():
    for name in ("pi", "fuzzy-pid-pso-robust", "J3Cub", "step_80kcas", "vc=80", "a+b", "_x", "x" * NAME_MAX):
        assert check_name(name, "x") == name
    # the campaign's slug of a case text, as it always was (run ids and plot names unchanged)
    assert slug("sweep_airspeed[vc=80]") == "sweep_airspeed_vc=80"
    assert slug("thesis_12p5deg_bench") == "thesis_12p5deg_bench"
    assert slug("examples/p.py:K") == "examples_p.py_K"


def test_run_ids_and_default_folders_of_built_ins_are_unchanged():
    from pitchlab.campaign.plan import run_id

    assert run_id("bench", "sweep_airspeed[vc=80]", "pi", "faulted", 0) == \
        "bench--sweep_airspeed_vc=80--pi--faulted--seed0"
    # a user's plant reference (a path) is slugged, never a folder
    assert "/" not in run_id("/tmp/p.py:K", "c", "pi", "faulted", 0)


# -- the three commands with a hostile name, and nested --out ---------------------------------------

@pytest.mark.parametrize("name", HOSTILE[:6], ids=lambda n: repr(n)[:20])
def test_a_hostile_controller_name_is_refused_by_fly_before_anything_is_written(name, tmp_path, cli_here):
    """In this process; tune and compare below run the command."""
    work = tmp_path / "w" / "x" / "y"
    reference = controller_file(tmp_path / "code", name)
    work.mkdir(parents=True)
    before = files_under(tmp_path)
    p = cli_here("fly", "thesis_12p5deg_bench", "--controller", reference, cwd=work, env={"PITCHLAB_ROOT": str(ROOT)})
    assert_refused(p, "POnly.name", "not a usable name")
    assert files_under(tmp_path) == before
    assert sorted(tmp_path.rglob("*")) == sorted([*tmp_path.joinpath("code").rglob("*"), tmp_path / "code",
                                                 tmp_path / "w", tmp_path / "w" / "x", work])


def test_a_hostile_controller_name_is_refused_by_tune_and_compare(tmp_path):
    work = tmp_path / "w"
    work.mkdir()
    reference = controller_file(tmp_path / "code", "../../../../escaped")
    before = files_under(tmp_path)
    p = run("tune", "--controller", reference, "--optimiser", "pso", "--scenario", "thesis_12p5deg_bench",
            "--population", "2", "--iterations", "1", "--out", "nt2/a/b/out", cwd=work)
    assert_refused(p, "POnly.name = '../../../../escaped'")
    p = run("compare", "thesis_12p5deg_bench", "--controllers", f"pi,{reference}", "--seeds", "1",
            "--workers", "1", "--out", "c/d", cwd=work)
    assert_refused(p, "POnly.name = '../../../../escaped'")
    assert files_under(tmp_path) == before
    assert list(work.iterdir()) == []  # no folder made either: refused before anything flew


def test_every_file_lands_inside_nested_out_and_results(tmp_path, cli_here):
    """fly (default --out and a nested one), tune and compare (tiny, bench) with a user's
    controller: the set of files made is exactly inside the expected folders (the commands run
    in this process: the paths they write are main's; test_cli.py, test_tuning.py and test_campaign.py
    run them by interpreter)."""
    work = tmp_path / "w"
    work.mkdir()
    reference = controller_file(tmp_path / "code", "p-only")
    before = files_under(tmp_path)

    p = cli_here("fly", "thesis_12p5deg_bench", "--controller", reference, cwd=work, env=ROOT_ENV)
    assert p.returncode == 0, p.stderr[-2000:]
    p = cli_here("fly", "thesis_12p5deg_bench", "--controller", reference, "--out", "f1/a/b/out", cwd=work,
                 env=ROOT_ENV)
    assert p.returncode == 0, p.stderr[-2000:]
    p = cli_here("tune", "--controller", reference, "--optimiser", "pso", "--scenario", "thesis_12p5deg_bench",
                 "--population", "2", "--iterations", "1", "--out", "nt2/a/b/out", cwd=work, env=ROOT_ENV)
    assert p.returncode == 0, p.stderr[-2000:]
    p = cli_here("compare", "thesis_12p5deg_bench", "--controllers", f"pi,{reference}", "--seeds", "1",
                 "--workers", "1", "--out", "c/d/campaign", cwd=work, env=ROOT_ENV)
    assert p.returncode == 0, p.stderr[-2000:]

    made = files_under(tmp_path) - before
    flight = {"history.csv", "metrics.json", "response.png"}
    folders = [Path("w/results/thesis_12p5deg_bench-p-only-bench"), Path("w/f1/a/b/out"), Path("w/nt2/a/b/out"),
               Path("w/c/d/campaign")]
    outside = [f for f in made if not any(f.is_relative_to(folder) for folder in folders)]
    assert not outside, outside
    assert all(any(f.is_relative_to(folder) for f in made) for folder in folders)
    assert {f.name for f in made if f.parts[1] == "results"} == flight
    assert {f.name for f in made if f.parts[1] == "f1"} == flight
    assert {f.name for f in made if f.parts[1] == "nt2"} == {"p-only-pso-flight.json", "p-only-pso-flight_convergence.csv",
                                                              "p-only-pso-flight_convergence.png"}
    runs = {f.name for f in made if f.parts[1] == "c" and "runs" in f.parts}
    assert "bench--thesis_12p5deg_bench--p-only--faulted--seed0.json" in runs
    # nothing beside the folders: no lock file, no staging folder left
    assert {p.name for p in (work / "nt2" / "a" / "b").iterdir()} == {"out"}
    assert {p.name for p in work.iterdir()} == {"results", "f1", "nt2", "c"}


# -- other registrations --------------------------------------------------------------------------

def test_a_users_plant_name_is_checked(tmp_path):
    from pitchlab.plants.loading import check_kind
    from pitchlab.plants import plant_kind

    kind = plant_kind("bench")

    class Hostile:
        def __getattr__(self, attribute):
            return getattr(kind, attribute)

        name = "../../escaped"

    with pytest.raises(PitchlabError, match=r"Hostile.name = '../../escaped' is not a usable name"):
        check_kind(Hostile(), "x.py:Hostile")


def test_a_users_plant_reference_never_becomes_a_folder():
    """The default folder takes the plant kind's (checked) name, not its reference, which may be a path."""
    from pitchlab import api

    assert api._plant_name("bench") == "bench"
    with pytest.raises(PitchlabError, match="would not be a folder inside results/"):
        api.results_folder("a/b")
    assert api.results_folder("thesis-pi-bench") == Path("results") / "thesis-pi-bench"


def test_a_design_set_condition_name_is_checked(tmp_path):
    from pitchlab.tuning.design_set import load_design_set

    (tmp_path / "held.toml").write_text('[[condition]]\nname = "held"\nscenario = "thesis_12p5deg_bench"\n')
    (tmp_path / "set.toml").write_text('heldout = "held.toml"\n[[condition]]\nname = "../up"\n'
                                       'scenario = "thesis_12p5deg_bench"\n')
    with pytest.raises(PitchlabError, match=r"condition '../up'.*name = '../up' is not a usable name"):
        load_design_set(tmp_path / "set.toml")


def test_an_aircraft_profile_folder_name_is_checked(tmp_path):
    import shutil

    from pitchlab.plants.profiles import load_profile

    long = "c" * (NAME_MAX + 1)
    shutil.copytree(ROOT / "aircraft", tmp_path / "aircraft")
    (tmp_path / "aircraft" / "c172x").rename(tmp_path / "aircraft" / long)
    with pytest.raises(PitchlabError, match=r"aircraft profile \(its folder's name\) = 'ccc.*at most 64"):
        load_profile(long, tmp_path)


def test_a_result_file_outside_its_folder_is_refused_before_anything_is_made(tmp_path):
    from pitchlab.outputs.outdir import check_output_dir

    for bad in ("../x.json", "a/b.csv", "..", ""):
        with pytest.raises(PitchlabError, match="would land outside it"):
            check_output_dir(tmp_path / "out", False, ("ok.json", bad))
    assert list(tmp_path.iterdir()) == []


# -- analyse: an injection too small to identify anything ------------------------------------------

@pytest.mark.parametrize("value", ["1e-300", "0.005"])
def test_analyse_refuses_an_injection_too_small_to_identify(value, tmp_path):
    from pitchlab.analysis.analyse import MIN_INJECTION_DEG

    out = tmp_path / "out"
    p = run("analyse", "thesis_12p5deg_bench", "--controller", "pi", "--injection-deg", value, "--out", str(out),
            cwd=tmp_path)
    assert_refused(p, "--injection-deg", f"at least {MIN_INJECTION_DEG:g}")
    assert "RuntimeWarning" not in p.stderr
    assert not out.exists()
