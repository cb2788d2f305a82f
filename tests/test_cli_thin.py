"""A thin CLI: each command parses, makes one pitchlab.api call and prints; settings are
resolved once per command."""

import ast
import json
from pathlib import Path

import pitchlab.api
import pitchlab.design.controllers
from pitchlab import api, cli

ROOT = Path(__file__).resolve().parent.parent
ARTEFACT = ROOT / "artefacts" / "bench" / "anfis-fpa.json"


def _counting(monkeypatch, module, name, calls):
    real = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(name)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)


def test_fly_with_params_resolves_the_settings_once_and_loads_the_artefact_once(tmp_path, monkeypatch, capsys):
    """Before: ``fly --params`` resolved the settings three times (the CLI, api.fly, the design
    scenario's) and loaded the artefact twice (the CLI's check, then the design)."""
    resolved, loaded = [], []
    for module in (pitchlab.api, pitchlab.design.controllers):
        _counting(monkeypatch, module, "resolve_settings", resolved)
        _counting(monkeypatch, module, "load_artefact", loaded)
    out = tmp_path / "r"
    rc = cli.main(["fly", "thesis_12p5deg_bench", "--controller", "anfis-fpa", "--params", str(ARTEFACT),
                   "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert len(resolved) == 1 and len(loaded) == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["artefact"] == "artefacts/bench/anfis-fpa.json" and metrics["controller"] == "anfis-fpa"
    assert "(from artefacts/bench/anfis-fpa.json)" in capsys.readouterr().out


def test_a_bad_params_file_is_refused_before_anything_is_flown_or_made(tmp_path, monkeypatch, capsys):
    flown = []
    monkeypatch.setattr(pitchlab.api, "simulate", lambda *a, **k: flown.append(1))
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    out = tmp_path / "r"
    rc = cli.main(["fly", "thesis_12p5deg_bench", "--controller", "pid", "--params", str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("pitchlab: error: ") and len(err.strip().splitlines()) == 1
    assert not flown and not out.exists()


def _pitchlab_imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return {n for n in names if n == "pitchlab" or n.startswith("pitchlab.")}


def test_the_cli_imports_only_the_api_and_core():
    imports = _pitchlab_imports(ROOT / "pitchlab" / "cli.py")
    assert imports and all(n in ("pitchlab", "pitchlab.api") or n.startswith("pitchlab.core.") for n in imports), imports


def test_list_prints_what_the_api_lists(monkeypatch, capsys):
    calls = []

    def listing():
        calls.append(1)
        return api.Listing(scenarios=[("s1", "a scenario")], sweeps=[], design_sets=[("d", "(does not load: x)")],
                           controllers=[("pi", ""), ("anfis", "(needs an artefact: none shipped)")],
                           plants=("aircraft", "bench"), aircraft=[("c172x", "a Cessna")], gyro_presets=("thesis",),
                           search_path=[("/mine", "/mine"), ("/bundled", "bundled")])

    monkeypatch.setattr(cli.api, "list_entries", listing)
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert calls == [1]
    assert out.splitlines() == [
        "search path: /mine, bundled (/bundled)", "scenarios:", f"  {'s1':28s} a scenario", "sweeps:", "design sets (pitchlab tune --design-set):",
        f"  {'d':28s} (does not load: x)", "controllers (or a user's: module:Class, file.py:Class):",
        "  pi", f"  {'anfis':28s} (needs an artefact: none shipped)", "plants:      aircraft, bench",
        "aircraft (--aircraft):", f"  {'c172x':28s} a Cessna", "gyro presets: thesis"]


def test_export_and_gyro_make_one_api_call(monkeypatch, capsys, tmp_path):
    calls = []
    monkeypatch.setattr(cli.api, "export", lambda *a: calls.append(("export", a)) or [tmp_path / "x" / "a.csv"])
    assert cli.main(["export", str(tmp_path), "--format", "csv"]) == 0
    assert calls == [("export", (tmp_path, "csv", None, None, False))]
    assert capsys.readouterr().out == f"exported 1 file (csv) into {tmp_path / 'x'}\n"


def test_compare_validates_in_the_api_in_the_order_it_did(capsys):
    assert cli.main(["compare", "--controllers", "nope", "--workers", "0"]) == 2
    first = capsys.readouterr().err
    assert cli.main(["compare", "--workers", "0", "--aircraft", ","]) == 2
    second = capsys.readouterr().err
    assert "nope" in first and "--workers 0: must be at least 1" in second
    assert cli.main(["compare", "--aircraft", ","]) == 2
    assert "--aircraft is empty" in capsys.readouterr().err


def test_the_api_names_the_choices_the_cli_offers():
    assert api.CHOICES["plants"] == api.PLANTS and "pid" in api.CHOICES["controllers"]
    assert api.default_iterations("pso") == cli._default_iterations("pso")
