"""What a controller kind designs its untuned parameters from: the plant a scenario flies
(:class:`pitchlab.controllers.kinds.DesignContext` is the interface; this is the one
implementation, which flies when it must)."""

from __future__ import annotations

from pathlib import Path

from pitchlab.core.units import DEG
from pitchlab.design.plant import drive_output_limit_v, pid_gains, plant_trim
from pitchlab.plants.bench import BENCH


class DesignContext:
    """What a kind designs its untuned parameters from: the plant a scenario flies.

    Parameters
    ----------
    scenario : Scenario
        The design scenario.
    settings : RunSettings
        Its settings (plant, fuzzy reading, ...).
    root, models, progress :
        Project root, JSBSim model cache, Ziegler-Nichols progress callback.

    Attributes
    ----------
    ultimate_gain : UltimateGain or None
        The Ziegler-Nichols search behind :meth:`pid_gains`, once called on an aircraft.
    """

    def __init__(self, scenario, settings, root: Path | None = None, models=None, progress=None):
        self.scenario = scenario
        self.settings = settings
        self.root = root
        self.models = models
        self.progress = progress
        self.ultimate_gain = None
        self._gains: dict = {}
        self._trim = None

    @property
    def plant(self) -> str:
        """The plant's name."""
        return self.settings.plant

    @property
    def fuzzy_reading(self) -> str:
        return self.settings.fuzzy_reading

    @property
    def drive_output_limit_v(self) -> float:
        """The controller output (V) at which the servo drive saturates."""
        return drive_output_limit_v(self.settings.plant, scenario=self.scenario, root=self.root)

    @property
    def transmitter_gain_v_per_rad(self) -> float:
        """The pitch and follow-up transmitters' gain, V/rad: V_e = this x (theta_ref - theta_meas)."""
        return BENCH.transmitter.ktr_v_per_deg / DEG

    def pid_gains(self, variant: str = "pid"):
        """The plant's untuned PI (``"pi"``) or PID (``"pid"``) gains (:class:`.pid.PIDGains`):
        Table 4.1 on the bench, Ziegler-Nichols in the aircraft (searched once per context)."""
        if variant not in ("pi", "pid"):
            raise ValueError(f"pid_gains variant {variant!r}: allowed pi, pid")
        if variant not in self._gains:
            gains, ultimate = pid_gains(self.scenario, self.settings, variant, self.root, self.models, self.progress)
            self._gains[variant] = gains
            if ultimate is not None:
                self.ultimate_gain = ultimate
        return self._gains[variant]

    def trim(self) -> dict:
        """The plant's trim at the scenario's initial conditions (``theta_deg`` and, in an
        aircraft, ``qbar_pa``, ``cas_kts``, ``alpha_deg``, ``altitude_m`` ...)."""
        if self._trim is None:
            self._trim = plant_trim(self.scenario, self.settings, self.root, self.models)
        return dict(self._trim)
