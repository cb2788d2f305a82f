"""The measurement bus: what a controller may read beyond the error voltage V_e.

A controller block that has a ``bind(bus)`` method is given the run's :class:`MeasurementBus`
when the channel resets, and reads its attributes when it steps. The bus holds only measured
or declared signals, never the plant's truth by accident:

- the channel's: the command, the measured attitude (the gyro's integrated rate in the
  ``feedback`` placement, the follow-up transmitter's reading in the ``reference`` one) and the
  gyro's measured pitch rate (``feedback`` placement only);
- the plant's declared air data (an aircraft's angle of attack, CAS, dynamic pressure and
  altitude, as ideal air-data sensors; the bench has none): :meth:`Plant.air_data`.

A controller declares what it reads (``signals``, names of :data:`SIGNALS`); a run refuses a
controller that asks for a signal its plant or placement does not give. Signals not given are
NaN. SI units.
"""

from __future__ import annotations

import math

CHANNEL_SIGNALS = {
    "theta_cmd_rad": "attitude command, rad",
    "theta_meas_rad": "measured attitude, rad (the gyro's integrated rate, or the follow-up transmitter's reading)",
    "q_meas_rad_s": "measured body pitch rate, rad/s (the gyro's; feedback placement only)",
    "error_v": "the error voltage V_e the controller is stepped with, V",
}
AIR_DATA_SIGNALS = {
    "alpha_rad": "angle of attack, rad",
    "cas_m_s": "calibrated airspeed, m/s",
    "qbar_pa": "dynamic pressure, Pa",
    "altitude_m": "altitude above sea level, m",
}
SIGNALS = {**CHANNEL_SIGNALS, **AIR_DATA_SIGNALS}
"""Every signal a controller may declare, with its meaning and unit."""
FEEDBACK_ONLY = ("q_meas_rad_s",)
"""Signals the ``reference`` placement (the gyro measuring the command) does not give."""


class MeasurementBus:
    """The signals of :data:`SIGNALS` as attributes, NaN until given."""

    __slots__ = tuple(SIGNALS)

    def __init__(self):
        for name in SIGNALS:
            setattr(self, name, math.nan)

    def update_air_data(self, values: dict) -> None:
        """Set the air-data signals from ``values`` (a plant's :meth:`air_data`)."""
        for name, value in values.items():
            setattr(self, name, value)

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in SIGNALS}


def unavailable_signals(wanted, air_data: tuple, placement: str) -> list[str]:
    """The names of ``wanted`` this run cannot give: unknown ones, air data the plant lacks
    (``air_data``: the names it gives), and feedback-only signals in the reference placement."""
    out = []
    for name in wanted:
        if name not in SIGNALS:
            out.append(name)
        elif name in AIR_DATA_SIGNALS and name not in air_data:
            out.append(name)
        elif name in FEEDBACK_ONLY and placement != "feedback":
            out.append(name)
    return out
