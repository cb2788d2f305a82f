"""The interface every plant offers the run loop.

A plant is engaged once (trimmed, its initial state fixed), then stepped a frame at a time
with the servo's output angle (rad, positive nose up). Between steps the loop reads a
:class:`PlantSample`; scenario events write named properties through :meth:`Plant.node`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol


@dataclass(slots=True)
class PlantSample:
    """What the plant shows the loop after a step. SI units.

    ``theta_rad``, ``q_rad_s``: attitude and body pitch rate the gyro and follow-up see.
    ``ambient_K``: air temperature at the plant. ``load_stiffness``: restoring stiffness at
    the servo output, N m/rad. ``raw``: the plant's own time-history values, in the plant's
    units (converted once after the run). ``in_envelope``: False when the envelope monitor
    must look at this frame (a limit approached or reached, or a non-finite value).
    """

    theta_rad: float
    q_rad_s: float
    ambient_K: float
    load_stiffness: float
    raw: tuple = ()
    in_envelope: bool = True


class PropertyNode(Protocol):
    def get(self) -> float: ...
    def set(self, value: float) -> None: ...


class Plant(Protocol):
    name: str
    frame_dt_s: float
    AIR_DATA: tuple
    """Names of the air-data signals :meth:`air_data` gives (may be empty)."""

    def engage(self, seed: int = 0) -> float:
        """Trim and fix the initial state; return the initial attitude, rad."""

    def node(self, name: str) -> tuple[Callable[[], float], Callable[[float], None]]:
        """Getter and setter of a named property; PitchlabError if the plant has none such."""

    def servo_travel_deg(self) -> tuple[float, float]:
        """The servo output's travel about the engaged position, deg (nose up positive)."""

    def sample(self) -> PlantSample:
        """The current measurements."""

    def air_data(self) -> dict:
        """This frame's air data for a controller's measurement bus, SI (names of
        :data:`pitchlab.controllers.bus.AIR_DATA_SIGNALS`; empty where the plant has none)."""

    def step(self, dt: float, servo_angle_rad: float, servo_rate_rad_s: float) -> None:
        """Advance one frame with the servo at ``servo_angle_rad``."""

    def check(self, envelope) -> None:
        """Feed the current state to the envelope monitor (when ``sample().in_envelope`` is False)."""

    @staticmethod
    def convert_raw(columns: dict) -> None:
        """Convert the ``raw`` columns to the units their names give, in place."""
