"""Sweep files and the campaign scenarios: entry-condition overrides, turbulence seeding, no leaks."""

from __future__ import annotations

import pytest

from pitchlab import api
from pitchlab.core import jsbsim_properties as props
from pitchlab.controllers import PIDGains
from pitchlab.core.errors import PitchlabError
from pitchlab.plants.jsbsim_model import ModelCache
from pitchlab.flight.sweeps import available_sweeps, load_scenarios
from pitchlab.core.units import FT

GAINS = PIDGains(kp=1.0, ki=0.5, output_limit_v=0.548)


def test_bundled_sweeps_load_and_keep_the_base_design():
    assert {"sweep_altitude", "sweep_airspeed", "sweep_noise"} <= set(available_sweeps())
    points = load_scenarios("sweep_altitude")
    assert [p.case for p in points][:2] == ["sweep_altitude[altitude_m=50]", "sweep_altitude[altitude_m=1000]"]
    assert all(p.design_scenario.endswith("thesis_12p5deg_aircraft.xml") for p in points)
    assert dict(points[-1].ic_overrides) == pytest.approx({props.IC_ALTITUDE_FT: 5000 / FT, props.IC_CAS_KTS: 90.0})
    assert points[-1].initial_altitude_m == 5000.0
    noise = load_scenarios("sweep_noise")
    assert [p.initial[props.FAULT_NOISE_SCALE] for p in noise] == [0.12, 0.25, 0.5, 0.75, 1.0]


@pytest.mark.parametrize("altitude_m", [50.0, 5000.0])
def test_altitude_override_trims_there_in_the_standard_atmosphere(altitude_m):
    sc = next(p for p in load_scenarios("sweep_altitude") if p.initial_altitude_m == altitude_m)
    f = api.fly(sc, controller="pid", gains=GAINS)
    trim = f.run.meta["trim"]
    assert trim["altitude_m"] == pytest.approx(altitude_m, abs=0.5)
    assert trim["cas_kts"] == pytest.approx(90.0, abs=0.05)
    # ISA troposphere, independent of JSBSim: 288.15 K - 6.5 K/km
    assert trim["ambient_K"] == pytest.approx(288.15 - 0.0065 * altitude_m, abs=0.3)
    assert f.run.status == "ok"


def test_airspeed_override():
    sc = next(p for p in load_scenarios("sweep_airspeed") if dict(p.ic_overrides)[props.IC_CAS_KTS] == 75.0)
    f = api.fly(sc, controller="pid", gains=GAINS)
    assert f.run.meta["trim"]["cas_kts"] == pytest.approx(75.0, abs=0.05)
    assert f.run.meta["trim"]["altitude_m"] == pytest.approx(3084.0, abs=0.5)


def test_turbulence_is_seeded_and_does_not_leak_into_the_next_run():
    models = ModelCache()
    turbulent = load_scenarios("turbulence_12p5deg_aircraft")[0]
    calm = api.load_scenario("thesis_12p5deg_aircraft")
    fresh = api.fly(calm, controller="pid", gains=GAINS, seed=4).run.history
    a = api.fly(turbulent, controller="pid", gains=GAINS, seed=4, models=models).run.history
    b = api.fly(turbulent, controller="pid", gains=GAINS, seed=4, models=models).run.history
    c = api.fly(turbulent, controller="pid", gains=GAINS, seed=5, models=models).run.history
    assert a.equals(b)
    assert not a.equals(c)
    # the gusts move the aircraft before anything else happens: pitch rate before the step
    assert a.loc[:0.95, "q_dps"].abs().max() > 10 * fresh.loc[:0.95, "q_dps"].abs().max()
    after = api.fly(calm, controller="pid", gains=GAINS, seed=4, models=models).run.history
    assert after.equals(fresh)


@pytest.mark.parametrize("text, message", [
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"\nvalues = [1000, 1e9]', "outside"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "wind"\nvalues = [1]', "parameter = 'wind'"),
    ('base = "nosuch"\nparameter = "altitude_m"\nvalues = [1]', "base"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"\nvalues = []', "non-empty"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"\nvalues = [1, 1]', "distinct"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"', "values is missing"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"\nvalue = [1]', "unknown key 'value'"),
    ("base = [", "malformed TOML"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = ["altitude_m"]\nvalues = [1]', "parameter = ['altitude_m']"),
    ('base = "thesis_12p5deg_aircraft"\nparameter = "altitude_m"\nvalues = [1000, "x"]', "values[2] = 'x' must be a finite number"),
])
def test_bad_sweep_files_name_the_file_and_the_problem(tmp_path, text, message):
    path = tmp_path / "my_sweep.toml"
    path.write_text(text)
    with pytest.raises(PitchlabError, match="my_sweep.toml") as err:
        load_scenarios(str(path))
    assert message in str(err.value)


def test_design_scenario_gives_the_gains(tmp_path):
    """``<pitchlab design=...>``: the controller is designed on the named scenario, as a sweep
    point is on its base (the same Ziegler-Nichols gains as flying the design itself)."""
    from pitchlab.flight.scenarios import load_scenario

    hold = load_scenario("multistep_aircraft")
    assert hold.design_scenario.endswith("thesis_12p5deg_aircraft.xml")
    assert api.fly(hold, controller="pi").gains == api.fly("thesis_12p5deg_aircraft", controller="pi").gains
    text = (tmp_path / "x.xml")
    text.write_text(hold.path.read_text().replace('design="thesis_12p5deg_aircraft"', 'design="nosuch"'))
    with pytest.raises(PitchlabError, match="design='nosuch'"):
        load_scenario(str(text))
