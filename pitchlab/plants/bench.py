"""The thesis's own plant (Fig. 5.5): the servo output angle *is* "the pitch angle".

The bench closes the loop around the DC servo alone, with a constant restoring stiffness
at its output standing in for the elevator's hinge moment (findings.md: without it the
thesis's PI cannot give Table 4.5's 4.5 % overshoot). Its ambient temperature is the ISA
at the scenario's initial altitude.

Calibration (the thesis gives no servo, transmitter or amplifier values): the motor is the
Michigan Control Tutorials lab motor with a 100:1 gear (:class:`pitchlab.blocks.servo.ServoParams`),
Ktr = 0.1 V/deg and k1 = 10 are fixed, and the two remaining unknowns, the magnetic
amplifier gain k2 and the load stiffness, are fitted so that PI with Table 4.1's gains
gives Table 4.5's PI rise time (177.56 ms) and overshoot (4.479 %) on the 12.5 deg step;
see :mod:`pitchlab.tuning.calibration` and docs/bench_calibration.md. Nothing else is fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

from pitchlab.core.errors import PitchlabError
from pitchlab.core.isa import isa_temperature_K
from pitchlab.core.jsbsim_properties import SCENARIO_PROPERTIES
from pitchlab.blocks.servo import ServoParams
from pitchlab.blocks.transmitters import AmplifierParams, TransmitterParams
from pitchlab.plants.base import PlantSample

EXTRA_COLUMNS: tuple[str, ...] = ()


@dataclass(frozen=True)
class BenchParams:
    """The bench loop's fitted values (see the module docstring).

    Attributes
    ----------
    load_stiffness_n_m_per_rad : float
        Restoring stiffness at the servo output, N m/rad (fitted).
    magnetic_amplifier_gain : float
        k2, V/V (fitted).
    coulomb_friction_n_m : float
        Dry friction of the gear train at the motor shaft, N m (fitted).
    """

    load_stiffness_n_m_per_rad: float = 10.7088
    magnetic_amplifier_gain: float = 1.55367
    coulomb_friction_n_m: float = 0.003937

    @property
    def servo(self) -> ServoParams:
        return ServoParams(coulomb_friction_n_m=self.coulomb_friction_n_m)

    @property
    def transmitter(self) -> TransmitterParams:
        return TransmitterParams()

    @property
    def amplifier(self) -> AmplifierParams:
        return AmplifierParams(k2=self.magnetic_amplifier_gain)


BENCH = BenchParams()


class _Value:
    __slots__ = ("value",)

    def __init__(self, value: float):
        self.value = value

    def get(self) -> float:
        return self.value

    def set(self, value: float) -> None:
        self.value = value


STOP_HOLD_LIMIT_S = 0.5
"""How long the bench's servo may hold a travel stop before the run ends ``diverged``, s: its angle
is the attitude, and a loop that pins it to a stop for half a second (three times the thesis's
rise time) has lost control (chosen)."""


class BenchPlant:
    """The servo output taken as the pitch attitude."""

    name = "bench"
    EXTRA_COLUMNS = EXTRA_COLUMNS
    AIR_DATA = ()
    """The bench has no air data."""
    stop_hold_limit_s = STOP_HOLD_LIMIT_S
    FAILURES: tuple = ()
    """No error of the bench's own ends a run (its numerics are checked by the envelope monitor)."""
    limits = None
    """The run's default envelope limits (the bench has no airframe)."""
    trim: dict = {}
    """The bench has no trim beyond its initial attitude."""

    def __init__(self, params: BenchParams, altitude_m: float, dt_s: float):
        self.params = params
        self.frame_dt_s = dt_s
        self.ambient_K = isa_temperature_K(altitude_m)
        self._properties = {name: _Value(0.0 if default is None else default)
                            for name, default in SCENARIO_PROPERTIES.items()}
        self._sample = PlantSample(0.0, 0.0, self.ambient_K, params.load_stiffness_n_m_per_rad)

    def engage(self, seed: int = 0) -> float:
        """Level and at rest; the bench draws no random numbers, so ``seed`` is unused."""
        self._sample.theta_rad = 0.0
        self._sample.q_rad_s = 0.0
        return 0.0

    def hold_trim(self) -> None:
        """Nothing to hold: the bench engages level and at rest (:mod:`pitchlab.plants.snapshot`)."""

    def node(self, name: str):
        try:
            value = self._properties[name]
        except KeyError:
            raise PitchlabError(f"the bench has no property {name!r}; it has: "
                                f"{', '.join(self._properties)}") from None
        return value.get, value.set

    def servo_travel_deg(self) -> tuple[float, float]:
        p = self.params.servo
        return p.travel_min_deg, p.travel_max_deg

    def sample(self) -> PlantSample:
        return self._sample

    def step(self, dt: float, servo_angle_rad: float, servo_rate_rad_s: float) -> None:
        s = self._sample
        s.theta_rad = servo_angle_rad
        s.q_rad_s = servo_rate_rad_s
        s.in_envelope = -1e3 < servo_angle_rad < 1e3 and -1e6 < servo_rate_rad_s < 1e6

    @staticmethod
    def convert_raw(columns: dict) -> None:
        pass

    def check(self, envelope) -> None:
        s = self._sample
        envelope.check_bench(s.theta_rad, s.q_rad_s)

    def air_data(self) -> dict:
        """The bench has no air."""
        return {}

    def close(self) -> None:
        pass
