"""The characterisation study: design files, output directory, results, determinism."""

import pandas as pd
import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.analysis.characterise import (RESULT_FILES, _csv_bytes, _write_atomic, frequency_study, load_design,
                                        run_characterisation)
from pitchlab.gyro.mems.design import DEFAULT_DESIGN, SENSE_TOPOLOGY_DESIGN
from pitchlab.gyro.mems.device import Device
from pitchlab.gyro.mems.presets import physical_params


def _file(tmp_path, text, name="d.json"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, message", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "must be a JSON object"),
    ('{"mass": 1}', "unknown field 'mass'"),
    ('{"m1_kg": NaN}', "m1_kg: nan is not finite"),
    ('{"m1_kg": Infinity}', "is not finite"),
    ('{"L2y_m": -3e-4}', "L2y_m: -0.0003 must be positive"),
    ('{"L2y_m": null}', "L2y_m"),
    ('{"L1y_m": 3e-4}', "not used by topology 2dof-drive"),
    ('{"drive_force_N": "2uN"}', "is not a number"),
    ('{"topology": "ring"}', "topology = 'ring'"),
    ('{"sense_quality_factor": 0.3}', "quality factors must exceed 0.5"),
])
def test_bad_design_files_are_refused_in_one_line(tmp_path, text, message):
    p = _file(tmp_path, text)
    with pytest.raises(PitchlabError) as err:
        load_design(p)
    assert message in str(err.value)
    assert str(p) in str(err.value) and "\n" not in str(err.value)


def test_missing_design_file(tmp_path):
    with pytest.raises(PitchlabError, match="no such file"):
        load_design(tmp_path / "absent.json")
    with pytest.raises(PitchlabError, match="no such file"):
        run_characterisation(str(tmp_path / "absent.json"), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_partial_design_fills_from_its_topology(tmp_path):
    d = load_design(_file(tmp_path, '{"name": "x", "L2y_m": 3.75e-4, "sense_quality_factor": 25}'))
    assert d.L2y_m == 3.75e-4 and d.sense_quality_factor == 25.0 and d.L1x_m == DEFAULT_DESIGN.L1x_m
    s = load_design(_file(tmp_path, '{"topology": "2dof-sense", "m2_kg": 2.1e-9}', "s.json"))
    assert s.L1y_m == SENSE_TOPOLOGY_DESIGN.L1y_m and s.L2x_m is None and s.name == "s"


def test_existing_results_refused_without_force(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "summary.csv").write_text("old\n")
    with pytest.raises(PitchlabError, match="already holds results"):
        run_characterisation(None, out)
    assert (out / "summary.csv").read_text() == "old\n"
    (tmp_path / "file").write_text("x")
    with pytest.raises(PitchlabError, match="not a directory"):
        run_characterisation(None, tmp_path / "file")


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    target = tmp_path / "a.csv"
    _write_atomic(target, b"one\n")
    _write_atomic(target, b"two\n")
    assert target.read_bytes() == b"two\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


def test_tables_are_byte_reproducible():
    dev = Device(physical_params("thesis"))
    assert _csv_bytes(frequency_study(dev)) == _csv_bytes(frequency_study(Device(physical_params("thesis"))))


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("char")
    stages = []
    summary = run_characterisation(None, out, progress=lambda s, f: stages.append((s, f)))
    return out, summary, stages


def _value(summary, quantity, column="thesis"):
    row = summary[summary["quantity"] == quantity]
    assert len(row) == 1, quantity
    return float(row[column].iloc[0])


def test_run_writes_every_file_with_units(result):
    out, summary, stages = result
    for name in RESULT_FILES:
        assert (out / name).stat().st_size > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    for name in RESULT_FILES:
        if name.endswith(".csv") and name != "summary.csv":   # summary: a unit column
            cols = pd.read_csv(out / name, nrows=1).columns
            for c in cols:
                assert "_" in c or c in ("case", "record", "configuration", "quantity", "unit", "chapter3"), (name, c)
    fracs = [f for _, f in stages]
    assert fracs == sorted(fracs) and fracs[-1] == 1.0
    assert pd.read_csv(out / "summary.csv").shape == summary.shape


def test_summary_figures(result):
    _, s, _ = result
    for q in [q for q in s["quantity"] if q.startswith("reduced vs full") and "worst" in q]:
        assert _value(s, q) <= 0.5
    assert abs(_value(s, "angle random walk against Table 2.1")) <= 10.0
    assert _value(s, "Allan slope over 0.05-1 s") == pytest.approx(-0.5, abs=0.05)
    ms = _value(s, "SF temperature sensitivity at T0, full simulation")
    ps = _value(s, "SF temperature sensitivity at T0, from kE through the design")
    assert ms == pytest.approx(ps, rel=0.02) and ps < 0.0
    parts = sum(_value(s, f"  of which {k}") for k in ("drive amplitude", "sense gain", "demodulator phase"))
    assert parts == pytest.approx(ps, rel=1e-3)
    assert _value(s, "datasheet configuration: SF sensitivity, full simulation") == pytest.approx(1086.01, rel=0.03)
    for rate in ("12.5", "33"):
        assert _value(s, f"temperature 268.1 K: response change (scale factor and bias) at {rate} deg/s") == pytest.approx(0.05, abs=0.02)
    assert 4.53 <= _value(s, "step overshoot, min over rates") <= _value(s, "step overshoot, max over rates") <= 5.85
    # the second topology ran beside the first
    assert _value(s, "mode 1", "acar-shkel-2dof-sense") == pytest.approx(1581.1, abs=0.5)
    assert _value(s, "SF temperature sensitivity at T0, full simulation", "acar-shkel-2dof-sense") > 0
