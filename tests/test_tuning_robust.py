"""Robust tuning over design sets: the set's reading, its refusals, the objective's arithmetic,
determinism on 1 or N workers and either executor, exact resume from a checkpoint (both
executors), and the robust variants in the registry. Flights are the bench's (tenths of a
second each) and the searches tiny."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.tuning.design_set import Constraints, load_design_set
from pitchlab.tuning.robust import tune_over_set
from pitchlab.tuning.set_objective import combine, relative_cost
from pitchlab.core.units import FT
from short_cases import short_case

ROOT = Path(__file__).resolve().parent.parent
DESIGN = """
description = "test: the bench at two noise levels"
seeds = [1]
heldout = "held.toml"

[[condition]]
name = "quiet"
scenario = "short_thesis_12p5deg_bench.xml"
set = { noise_scale = 0.25 }

[[condition]]
name = "loud"
scenario = "short_thesis_12p5deg_bench.xml"
set = { noise_scale = 1.0 }
weight = 2
seeds = [1, 2]
"""
HELD = """
seeds = [7]
[[condition]]
name = "mid"
scenario = "short_thesis_12p5deg_bench.xml"
set = { noise_scale = 0.5 }
"""
SMALL = {"population": 3, "iterations": 2, "plant": "bench"}
"""A tiny search over the bench case cut to 1.2 s (tests/short_cases.py: the step, both faults):
what these tests check (the same search on every executor, an exact resume, the tables) holds
for any length of flight; a quarter of the shipped case's steps."""


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=600)


def write_set(folder: Path) -> Path:
    """The design set, its held-out set and their short bench case, in ``folder``."""
    short_case("thesis_12p5deg_bench", folder)
    (folder / "held.toml").write_text(HELD)
    path = folder / "set.toml"
    path.write_text(DESIGN)
    return path


@pytest.fixture
def bench_set(tmp_path):
    return write_set(tmp_path)


def _search(outcome) -> dict:
    """What must not depend on the executor: the search and every evaluation."""
    a = outcome.artefact
    return {k: a[k] for k in ("params", "factors", "best_search_cost", "history", "flight_cost", "design_costs",
                              "heldout_costs", "heldout_summary", "n_evaluations")}


# -- the design set --------------------------------------------------------------------------

def test_the_shipped_design_set_reads_as_declared():
    ds = load_design_set("design_envelope")
    by = {c.name: c for c in ds.conditions}
    assert dict(by["step_80kcas"].scenario.ic_overrides) == {"ic/vc-kts": 80.0}
    point = dict(by["step_5000m_90kcas"].scenario.ic_overrides)
    assert point["ic/vc-kts"] == 90.0 and point["ic/h-sl-ft"] == pytest.approx(5000 / 0.3048)
    assert FT == pytest.approx(0.3048)
    assert by["turbulence_moderate"].seeds == (1, 2) and by["hold_120s"].scenario.end_s == 120.0
    assert ds.n_design_flights == 9 and ds.design_scenario.name == "thesis_12p5deg_aircraft"
    held = {c.name for c in ds.heldout}
    assert held and not held & set(by)
    assert all(11 in c.seeds for c in ds.heldout)  # seeds tuning never flew


def test_design_sets_are_not_sweeps():
    from pitchlab.flight.sweeps import available_sweeps, load_scenarios

    assert not {"design_envelope", "design_envelope_heldout"} & set(available_sweeps())
    with pytest.raises(PitchlabError, match="a design set"):
        load_scenarios("design_envelope")


BAD = {
    "unknown scenario": ('scenario = "short_thesis_12p5deg_bench.xml"', 'scenario = "no_such_scenario"',
                         "no_such_scenario"),
    "unknown profile": ('set = { noise_scale = 0.25 }', 'aircraft = "no_such_plane"', "no_such_plane"),
    "zero weight": ("weight = 2", "weight = 0", "weight = 0"),
    "negative weight": ("weight = 2", "weight = -1.5", "weight = -1.5"),
    "unflyable": ('set = { noise_scale = 0.25 }', 'set = { airspeed_kcas = 90 }', "cannot fly"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_design_set_is_refused_in_one_line_writing_nothing(tmp_path, bench_set, cli_here, case):
    old, new, said = BAD[case]
    text = DESIGN.replace(old, new, 1)
    assert text != DESIGN
    bench_set.write_text(text)
    with pytest.raises(PitchlabError, match=said.replace("(", r"\(").replace("+", r"\+")):
        load_design_set(bench_set)
    out = tmp_path / "out"
    r = cli_here("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--design-set", str(bench_set),
                 "--plant", "bench", "--population", "3", "--iterations", "1", "--out", str(out), cwd=ROOT)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_an_empty_held_out_set_and_an_untrimmable_condition_are_refused(tmp_path, bench_set):
    (tmp_path / "held.toml").write_text('seeds = [7]\ncondition = []\n')
    with pytest.raises(PitchlabError, match="held-out set is empty"):
        load_design_set(bench_set)
    from pitchlab.tuning.design_set import check_flyable

    (tmp_path / "air.toml").write_text('heldout = "held2.toml"\n[[condition]]\nname = "fast"\n'
                                       'scenario = "thesis_12p5deg_aircraft"\nset = { airspeed_kcas = 200 }\n')
    (tmp_path / "held2.toml").write_text('[[condition]]\nname = "nominal"\nscenario = "thesis_12p5deg_aircraft"\n')
    ds = load_design_set(tmp_path / "air.toml")
    with pytest.raises(PitchlabError, match="'fast': the aircraft cannot fly it"):
        check_flyable(ds.conditions)
    (tmp_path / "air.toml").write_text('heldout = "held2.toml"\n[[condition]]\nname = "other"\n'
                                       'scenario = "thesis_12p5deg_aircraft"\naircraft = "no_such_plane"\n')
    with pytest.raises(PitchlabError, match="unknown aircraft profile 'no_such_plane'; allowed: .*c172x"):
        load_design_set(tmp_path / "air.toml")


def test_existing_results_survive_a_refused_request(tmp_path, bench_set, cli_here):
    out = tmp_path / "out"
    out.mkdir()
    kept = out / "fuzzy-pi-pso-robust.json"
    kept.write_text("{}")
    bench_set.write_text(DESIGN.replace("weight = 2", "weight = 0"))
    r = cli_here("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--design-set", str(bench_set),
                 "--plant", "bench", "--out", str(out), "--force", cwd=ROOT)
    assert r.returncode == 2 and kept.read_text() == "{}" and sorted(p.name for p in out.iterdir()) == [kept.name]


@pytest.mark.parametrize("with_set, args, said", [
    (False, (), "not neither"),
    (True, ("--scenario", "thesis_12p5deg_bench"), "not both"),
    (True, ("--objective", "fit"), "does not apply to a design set"),
    (False, ("--scenario", "thesis_12p5deg_bench", "--objective", "worst"), "needs --design-set"),
    (False, ("--scenario", "thesis_12p5deg_bench", "--executor", "dask"), "needs --design-set"),
])
def test_tune_options_that_do_not_go_together_exit_2(tmp_path, bench_set, cli_here, with_set, args, said):
    design = ("--design-set", str(bench_set)) if with_set else ()
    r = cli_here("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", *design, *args, "--plant", "bench",
                 "--out", str(tmp_path / "out"), cwd=ROOT)
    assert r.returncode == 2 and said in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


# -- the objective -----------------------------------------------------------------------------

def test_mean_and_worst_combine_the_conditions_as_defined():
    r, w = [0.5, 2.0, 1.0], [1.0, 2.0, 1.0]
    assert combine(r, w, "mean") == pytest.approx((0.5 + 4.0 + 1.0) / 4.0)
    assert combine(r, w, "worst") == 2.0
    c = Constraints(envelope_penalty=100.0)
    assert relative_cost({"ok": True, "cost": 3.0, "done": 1.0}, 2.0, c) == 1.5
    assert relative_cost({"ok": False, "cost": 1e3, "done": 0.25}, 2.0, c) == pytest.approx(175.0)


# -- determinism and resume ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = write_set(tmp_path_factory.mktemp("robust"))
    return path, tune_over_set("fuzzy-pi", "pso", path, workers=1, **SMALL)


def test_one_worker_two_workers_and_dask_find_the_same(reference, dask_scheduler):
    path, one = reference
    two = tune_over_set("fuzzy-pi", "pso", path, workers=2, **SMALL)
    dask = tune_over_set("fuzzy-pi", "pso", path, executor="dask", scheduler=dask_scheduler, **SMALL)
    assert _search(two) == _search(one)
    assert _search(dask) == _search(one)
    # what the search found is what the tables say: the design cost is the best cost
    assert one.artefact["flight_cost"]["tuned_design"] == one.result.best_cost
    assert one.result.best_cost <= one.result.history[0][2] <= 1.0 + 1e-12  # the untuned start is 1


def _interrupt_after(n):
    def progress(iteration, best):
        if iteration >= n:
            raise KeyboardInterrupt
    return progress


@pytest.mark.parametrize("first, then", [("local", "dask"), ("dask", "local")])
def test_a_rerun_resumes_exactly_where_it_stopped(request, tmp_path, reference, first, then):
    """Stopped on one executor, resumed on the other; a stopped dask run is on the session's
    cluster, a resumed one starts a cluster of its own; the local one flies in this process
    either way (the checkpoint is the search's, whatever flew it; two local workers find the
    same search in test_one_worker_two_workers_and_dask_find_the_same)."""
    path, whole = reference
    where = ({"scheduler": request.getfixturevalue("dask_scheduler")} if first == "dask" else {"workers": 1})
    with pytest.raises(KeyboardInterrupt):
        tune_over_set("fuzzy-pi", "pso", path, executor=first, checkpoint_dir=tmp_path,
                      progress=_interrupt_after(1), **where, **SMALL)
    held = json.loads((tmp_path / "fuzzy-pi-pso-robust_checkpoint.json").read_text())
    assert [g["generation"] for g in held["generations"]] == [0, 1]
    resumed = tune_over_set("fuzzy-pi", "pso", path, executor=then, workers=2 if then == "dask" else 1,
                            checkpoint_dir=tmp_path, **SMALL)
    assert resumed.resumed == 2
    assert _search(resumed) == _search(whole)
    # what was flown before the interruption was not flown again: 3 flights per valid candidate
    before = sum(3 for g in held["generations"] for r in g["condition_costs"] if r is not None)
    assert before > 0 and resumed.flown == whole.flown - before


def test_a_checkpoint_of_another_command_is_refused_naming_the_difference(tmp_path, reference):
    path, _ = reference
    with pytest.raises(KeyboardInterrupt):  # a checkpoint of the first generation is enough to refuse
        tune_over_set("fuzzy-pi", "pso", path, checkpoint_dir=tmp_path, progress=_interrupt_after(0), **SMALL)
    with pytest.raises(PitchlabError, match=r"different command \(options.n_particles differs: checkpoint 3, "
                                            r"this command 4\)"):
        tune_over_set("fuzzy-pi", "pso", path, checkpoint_dir=tmp_path, **{**SMALL, "population": 4})
    with pytest.raises(PitchlabError, match=r"seed differs: checkpoint 1, this command 2"):
        tune_over_set("fuzzy-pi", "pso", path, checkpoint_dir=tmp_path, seed=2, **SMALL)


def test_the_cli_writes_the_tables_and_resumes(tmp_path, bench_set, reference, cli_here):
    """The tuning in this process, its resume by the command's own interpreter."""
    out = tmp_path / "out"
    args = ("tune", "--controller", "fuzzy-pi", "--optimiser", "pso", "--design-set", str(bench_set), "--plant",
            "bench", "--population", "3", "--iterations", "2", "--out", str(out))
    r = cli_here(*args, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    assert {"fuzzy-pi-pso-robust.json", "fuzzy-pi-pso-robust_design_costs.csv", "fuzzy-pi-pso-robust_heldout.csv",
            "fuzzy-pi-pso-robust_heldout_summary.csv", "fuzzy-pi-pso-robust_checkpoint.json"} <= names
    artefact = json.loads((out / "fuzzy-pi-pso-robust.json").read_text())
    assert artefact["controller"] == "fuzzy-pi-pso-robust" and artefact["command"].startswith("pitchlab tune ")
    assert artefact["factors"] == reference[1].artefact["factors"]
    import pandas as pd

    held = pd.read_csv(out / "fuzzy-pi-pso-robust_heldout.csv", index_col=0)
    assert list(held.index) == ["mid"] and held.loc["mid", "untuned_relative_cost"] == 1.0
    again = cli(*args, "--force")
    assert again.returncode == 0 and "3 generations from the checkpoint" in again.stdout


# -- the registry --------------------------------------------------------------------------------

def test_robust_variants_come_from_the_styles_table(monkeypatch):
    from pitchlab.controllers import registry, styles
    from pitchlab.controllers.kinds import GROUP_OTHER
    from pitchlab.optimisers import OPTIMISERS

    kinds = registry.builtin_kinds()
    bases = [n for n, k in kinds.items() if k.tunable and k.tuned_base() is None]
    for base in bases:
        for optimiser in OPTIMISERS:
            k = kinds[f"{base}-{optimiser}-robust"]
            assert k.tuned_base() is kinds[base] and k.group == GROUP_OTHER and k.needs_artefact
    extra = styles.TuningStyle("test", "-test", True, False, "a style for this test")
    monkeypatch.setattr(registry, "TUNING_STYLES", styles.TUNING_STYLES + (extra,))
    registry.builtin_kinds.cache_clear()
    try:
        assert {f"{b}-{o}-test" for b in bases for o in OPTIMISERS} <= set(registry.builtin_kinds())
    finally:
        registry.builtin_kinds.cache_clear()


SHIPPED = [p.stem for p in (ROOT / "artefacts" / "aircraft" / "c172x").glob("*-robust.json")]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_robust_artefacts_record_their_command_and_fly(flight, name):
    from pitchlab.design.artefacts import default_artefact_path, load_artefact

    a = load_artefact(default_artefact_path(name, "aircraft"), controller=name, plant="aircraft").data
    assert a["command"].startswith("pitchlab tune ") and "--design-set design_envelope" in a["command"]
    assert a["tuning"] == "robust" and a["flight_cost"]["tuned_design"] <= 1.0
    assert set(a["heldout_costs"]) == {c.name for c in load_design_set("design_envelope").heldout}
    f = flight("thesis_12p5deg_aircraft", name)
    assert f.run.ok and math.isfinite(f.metrics["final_10pct_max_error_deg"])


# -- the describing function ----------------------------------------------------------------------

def test_describing_gain_of_a_pid_is_its_discrete_frequency_response():
    import cmath

    from pitchlab.controllers import PIDGains
    from pitchlab.tuning.describing import describing_gain

    g = PIDGains(kp=0.9, ki=2.0, kd=0.1, derivative_filter_s=0.01, output_limit_v=100.0)
    dt = 1.0 / 120.0
    for f in (0.3, 0.9, 2.0):
        z = cmath.exp(1j * 2 * math.pi * f * dt)  # the block's own difference equations, in z
        expected = g.kp + g.ki * dt / (1 - 1 / z) + g.kd * (1 - 1 / z) / (g.derivative_filter_s + dt
                                                                          - g.derivative_filter_s / z)
        assert describing_gain(g, 0.05, f, dt) == pytest.approx(expected, rel=2e-3)


def test_the_generalisation_summary_takes_the_worst_and_the_mean_over_conditions():
    import pandas as pd

    from pitchlab.tuning.generalisation import markdown, summary

    t = pd.DataFrame({"controller": ["a", "a", "b", "b"], "condition": ["x", "y", "x", "y"],
                      "seeds_count": [1, 2, 1, 2], "ok_count": [1, 2, 1, 1],
                      "final_10pct_max_error_deg": [0.5, 2.0, 0.1, math.nan], "rmse_deg": [1.0, 3.0, 2.0, math.nan],
                      "status": ["ok", "ok", "ok", "stalled"]})
    s = summary(t)
    assert s.loc["a", "worst_final_10pct_max_error_deg"] == 2.0 and s.loc["a", "mean_rmse_deg"] == 2.0
    assert math.isnan(s.loc["b", "worst_final_10pct_max_error_deg"]) and s.loc["b", "not_ok_conditions_count"] == 1
    text = markdown(t)
    assert "| a | 0.50 / 1.00 | 2.00 / 3.00 | **2.00** | **2.00** |" in text and "stalled" in text
