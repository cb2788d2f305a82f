"""Pitch and follow-up transmitters (Ktr) and the servo amplifier (Ksa = k1 k2), thesis Eq. (4.1), (4.3).

All three are static gains. The transmitters turn an angle (rad) into a voltage; the
amplifier turns the controller's output voltage into the servo motor's armature voltage,
limited to the supply.
"""

from __future__ import annotations

from dataclasses import dataclass

from pitchlab.core.units import DEG


@dataclass(frozen=True)
class TransmitterParams:
    """A synchro-style angle transmitter.

    Attributes
    ----------
    ktr_v_per_deg : float
        Ktr, V/deg (thesis gap; pitchlab chooses 0.1 V/deg, a round figure for a
        synchro/potentiometer pick-off: +-33 deg maps to +-3.3 V).
    """

    ktr_v_per_deg: float = 0.1


@dataclass(frozen=True)
class AmplifierParams:
    """Servo amplifier: pre-amplifier k1 and magnetic amplifier k2 in series (Eq. 4.3).

    Attributes
    ----------
    k1 : float
        Pre-amplifier gain, V/V (thesis gap; chosen 10).
    k2 : float
        Magnetic amplifier gain, V/V (thesis gap; fitted with the bench, see
        :mod:`pitchlab.plants.bench`).
    supply_v : float
        Output limit, V: the armature voltage cannot exceed the supply (assumed a 28 V
        aircraft bus, 24 V available to the motor).
    """

    k1: float = 10.0
    k2: float = 1.0
    supply_v: float = 24.0

    @property
    def ksa(self) -> float:
        """Ksa = k1 k2, V/V."""
        return self.k1 * self.k2


class Transmitter:
    """Angle (rad) to voltage (V): V = Ktr theta (Eq. 4.1)."""

    def __init__(self, params: TransmitterParams):
        self.params = params
        self.gain_v_per_rad = params.ktr_v_per_deg / DEG
        self.reset()

    def reset(self) -> None:
        self.output = 0.0

    def step(self, dt: float, u: float) -> float:
        self.output = self.gain_v_per_rad * u
        return self.output


class ServoAmplifier:
    """Controller output (V) to armature voltage (V): Va = k1 k2 U, clipped to the supply."""

    def __init__(self, params: AmplifierParams):
        self.params = params
        self.gain = params.ksa
        self.limit_v = params.supply_v
        self.reset()

    def reset(self) -> None:
        self.output = 0.0

    def step(self, dt: float, u: float) -> float:
        v = self.gain * u
        if v > self.limit_v:
            v = self.limit_v
        elif v < -self.limit_v:
            v = -self.limit_v
        self.output = v
        return v
