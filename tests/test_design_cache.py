"""Untuned designs cached by content (pitchlab.design.cache): a hit, a miss on any input, a
damaged entry rebuilt, and --no-cache."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

from pitchlab import cli
from pitchlab.controllers.ziegler_nichols import UltimateGain
from pitchlab.design import cache as design_cache
from pitchlab.design import ultimate_gain as zn
from pitchlab.flight.scenarios import load_scenario
from pitchlab.flight.settings import RunSettings

RESULT = UltimateGain(1.6, 0.97, ((1.0, 0.34, 1.92), (2.0, float("inf"), float("nan")), (1.6, 1.0, 0.97)))


@pytest.fixture
def searches(monkeypatch, tmp_path):
    """The Ziegler-Nichols search replaced by one that counts its calls; a cache of the test's own."""
    monkeypatch.setenv("PITCHLAB_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("PITCHLAB_NO_CACHE", raising=False)
    calls = []

    def search(*args, **kwargs):
        calls.append(1)
        return RESULT

    monkeypatch.setattr(zn, "find_ultimate_gain", search)
    return calls


SCENARIO = "thesis_12p5deg_aircraft"
SETTINGS = RunSettings(plant="aircraft", controller="pi")


def entries(tmp_path):
    return sorted((tmp_path / "cache" / "designs").glob("*.json"))


def test_a_rerun_takes_the_search_from_the_cache(searches, tmp_path):
    sc = load_scenario(SCENARIO)
    first = zn.aircraft_ultimate_gain(sc, SETTINGS)
    again = zn.aircraft_ultimate_gain(sc, SETTINGS)
    assert len(searches) == 1 and len(entries(tmp_path)) == 1
    assert (again.ku, again.pu_s) == (first.ku, first.pu_s) == (RESULT.ku, RESULT.pu_s)
    assert json.dumps(again.as_dict()) == json.dumps(RESULT.as_dict())  # inf and nan trials kept


@pytest.mark.parametrize("change", ["condition", "initial", "seed", "placement", "aircraft", "code", "library"])
def test_any_input_changed_is_a_miss(change, searches, tmp_path, monkeypatch):
    sc, settings = load_scenario(SCENARIO), SETTINGS
    zn.aircraft_ultimate_gain(sc, settings)
    if change == "condition":
        sc = replace(sc, ic_overrides=(("ic/vc-kts", 95.0),))
    elif change == "initial":
        sc = replace(sc, initial={**sc.initial, "pitchlab/fault/noise-scale": 0.5})
    elif change == "seed":
        settings = replace(settings, seed=settings.seed + 1)
    elif change == "placement":
        settings = replace(settings, gyro_placement="reference")
    elif change == "aircraft":
        monkeypatch.setattr(zn.plant_kind("aircraft"), "model_digest", lambda scenario, root=None: "0" * 64)
    elif change == "code":
        monkeypatch.setattr(design_cache, "design_code_digest", lambda: "1" * 64)
    else:
        monkeypatch.setattr(design_cache, "library_versions", lambda: {"jsbsim": "0.0"})
    zn.aircraft_ultimate_gain(sc, settings)
    assert len(searches) == 2 and len(entries(tmp_path)) == 2


def test_the_design_code_digest_covers_the_design_layer_and_below():
    assert design_cache.DESIGN_LAYERS[0] == "design" and "flight" in design_cache.DESIGN_LAYERS
    assert not {"campaign", "tuning", "analysis", "outputs", "api.py", "cli.py"} & set(design_cache.DESIGN_LAYERS)


@pytest.mark.parametrize("damage", ["not json", "another key", "digest", "bad value", "not an object"])
def test_a_damaged_entry_is_rebuilt_not_trusted(damage, searches, tmp_path):
    sc = load_scenario(SCENARIO)
    zn.aircraft_ultimate_gain(sc, SETTINGS)
    (path,) = entries(tmp_path)
    entry = json.loads(path.read_text())
    if damage == "not json":
        path.write_text(path.read_text()[:-20])
    elif damage == "not an object":
        path.write_text("[1, 2]")
    else:
        if damage == "another key":
            entry["key"]["drive_limit_v"] = 99.0  # the digest made to match: only the key differs
        elif damage == "bad value":
            entry["value"]["ku"] = -1.0
        else:
            entry["value"]["ku"] = 2.5  # content changed, digest not
        if damage != "digest":
            body = {"key": entry["key"], "value": entry["value"]}
            entry["sha256"] = design_cache.hashlib.sha256(design_cache._canonical(body).encode()).hexdigest()
        path.write_text(json.dumps(entry, allow_nan=True))
    again = zn.aircraft_ultimate_gain(sc, SETTINGS)
    assert len(searches) == 2 and again.ku == RESULT.ku
    rebuilt = json.loads(path.read_text())  # written over, sound again
    assert rebuilt["value"]["ku"] == RESULT.ku and rebuilt["key"]["drive_limit_v"] != 99.0
    zn.aircraft_ultimate_gain(sc, SETTINGS)
    assert len(searches) == 2


def test_no_cache_flies_the_search_and_writes_nothing(searches, tmp_path):
    short = tmp_path / "short.xml"
    source = Path(__file__).parents[1] / "scenarios" / f"{SCENARIO}.xml"
    short.write_text(source.read_text().replace('end="11.0"', 'end="1.0"'))
    out = tmp_path / "out"
    args = ["fly", str(short), "--controller", "pi", "--seed", "1"]
    assert cli.main([*args, "--out", str(out / "a")]) in (0, 1)
    assert len(searches) == 1 and len(entries(tmp_path)) == 1
    (entry,) = entries(tmp_path)
    written = entry.stat().st_mtime_ns
    assert cli.main([*args, "--out", str(out / "b"), "--no-cache"]) in (0, 1)
    assert len(searches) == 2 and entries(tmp_path) == [entry] and entry.stat().st_mtime_ns == written
    assert "PITCHLAB_NO_CACHE" not in os.environ  # for that command only
    assert cli.main([*args, "--out", str(out / "c")]) in (0, 1)
    assert len(searches) == 2
    assert (out / "a" / "metrics.json").read_bytes() == (out / "c" / "metrics.json").read_bytes()


def test_what_only_other_kinds_read_is_no_miss(searches, tmp_path):
    """The probe flies pid on an ideal gyro: the controller kind, the fuzzy reading and the external
    controller's timeout it is designed for do not enter the search, so one search serves them all."""
    sc = load_scenario(SCENARIO)
    zn.aircraft_ultimate_gain(sc, SETTINGS)
    for other in (replace(SETTINGS, controller="fuzzy-pid", fuzzy_reading="zti"),
                  replace(SETTINGS, controller_timeout_s=30.0), replace(SETTINGS, gyro_preset="datasheet")):
        zn.aircraft_ultimate_gain(sc, other)
    assert len(searches) == 1 and len(entries(tmp_path)) == 1
