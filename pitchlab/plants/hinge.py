"""The elevator's hinge moment: the aerodynamic load on the servo that drives it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HingeParams:
    """Elevator hinge moment, H = qbar * area * chord * Ch_delta * delta.

    Attributes
    ----------
    area_m2 : float
        Elevator area: 45 % of c172x's 21.9 ft^2 horizontal tail (an assumption; the
        model states only the tail's area).
    chord_m : float
        Elevator chord: 45 % of the tail's mean chord (21.9 ft^2 over an 11.3 ft span,
        0.59 m).
    ch_delta_per_rad : float
        Hinge-moment derivative, 1/rad: -0.3, typical of a horn-balanced plain elevator
        (Roskam, Airplane Design Part VI, sec. 10.4: -0.2 to -0.6 for plain flaps).
    """

    area_m2: float = 0.916
    chord_m: float = 0.27
    ch_delta_per_rad: float = -0.3

    def stiffness(self, qbar_pa: float) -> float:
        """Restoring stiffness at the elevator, N m/rad."""
        return qbar_pa * self.area_m2 * self.chord_m * abs(self.ch_delta_per_rad)
