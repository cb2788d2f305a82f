"""The Ziegler-Nichols ultimate gain of a plant, found by flying it: steps i-iii of the
thesis's method, in the aircraft (the bench takes Table 4.1's result instead).

The search over proportional gains is :func:`pitchlab.controllers.ziegler_nichols.find_ultimate_gain`;
this module gives it the flight: a P-only pitch loop stepped 1 deg from the scenario's trim.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
from pitchlab.controllers.pid import PIDGains
from pitchlab.controllers.ziegler_nichols import UltimateGain, find_ultimate_gain, held_by_limit
from pitchlab.design.cache import cached_ultimate_gain, ultimate_gain_key
from pitchlab.flight.run import simulate
from pitchlab.flight.scenarios import Event, Scenario, SetAction
from pitchlab.flight.settings import RunSettings
from pitchlab.core import jsbsim_properties as P
from pitchlab.plants import plant_kind


ZN_PROBE_STEP_DEG = 1.0
"""Attitude step of each Ziegler-Nichols trial, deg above trim: small, so the probe stays linear."""


ZN_PROBE_DURATION_S = 15.0


ZN_PROBE_SKIP_S = 2.0
"""Transient ignored before the oscillation is measured, s."""


def probe_scenario(scenario: Scenario, step_deg: float = ZN_PROBE_STEP_DEG,
                   duration_s: float = ZN_PROBE_DURATION_S) -> Scenario:
    """The scenario's flight condition with a small attitude step and no faults."""
    step = Event(name="probe step", time_s=scenario.start_s + 0.5,
                 sets=(SetAction(prop=P.CMD_THETA_DEG, value=step_deg, delta=True),))
    return replace(scenario, name=f"{scenario.name} (Ziegler-Nichols probe)", events=(step,),
                   end_s=scenario.start_s + duration_s)


def aircraft_ultimate_gain(scenario: Scenario, settings: RunSettings, root: Path | None = None, models=None,
                           progress: Callable[[int, float], None] | None = None,
                           use_cache: bool = True) -> UltimateGain:
    """Ziegler-Nichols steps i-iii in the aircraft: Ku and Pu of the P-only pitch loop; taken from
    the design cache when it holds this search (:mod:`pitchlab.design.cache`; ``use_cache``
    False, or ``--no-cache``: flown)."""
    probe = probe_scenario(scenario)
    # the probe flies pid on an ideal gyro: the settings only other kinds read are at their defaults,
    # so they neither change the flights nor the design cache's key
    defaults = RunSettings()
    probe_settings = replace(settings, gyro_preset="ideal", controller="pid", fuzzy_reading=defaults.fuzzy_reading,
                             controller_timeout_s=defaults.controller_timeout_s)
    limit = plant_kind(settings.plant).drive_output_limit_v(scenario, root)

    def error_response(kc):
        result = simulate(probe, probe_settings, PIDGains(kp=kc, ki=0.0, output_limit_v=limit), root=root,
                          models=models)
        h = result.history
        time_s = h.index.to_numpy()
        error = held_by_limit(time_s, (h["theta_cmd_deg"] - h["theta_deg"]).to_numpy(),
                              h["controller_output_v"].to_numpy(), limit, ZN_PROBE_SKIP_S)
        if not result.ok:
            error = np.append(error, math.inf)
        return time_s, error

    def search():
        return find_ultimate_gain(error_response, kc_start=1.0, skip_s=ZN_PROBE_SKIP_S, progress=progress)

    probe_values = {"step_deg": ZN_PROBE_STEP_DEG, "duration_s": ZN_PROBE_DURATION_S, "skip_s": ZN_PROBE_SKIP_S,
                    "kc_start": 1.0}
    key = ultimate_gain_key(scenario, probe_settings, limit, probe_values, root) if use_cache else None
    return cached_ultimate_gain(key, search)
