"""What a run does beside its numerics: real-time pacing and a FlightGear live view.

:func:`pitchlab.flight.run.simulate` takes one :class:`LiveRun` (``live=``): it calls
:meth:`LiveRun.attach` once the plant is trimmed, :meth:`LiveRun.frame` at the start of every
frame and :meth:`LiveRun.finish` at the end, whose entries go into the run's metadata (and so
into metrics.json). Without one the run is what it always was, frame for frame.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass

from pitchlab.core.errors import PitchlabError
from pitchlab.execution.pacing import Pacer

DEFAULT_FLIGHTGEAR_RATE_HZ = 60.0
"""Packets a second to FlightGear (its native-FDM input runs at up to its frame rate)."""


def parse_address(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` as (host, port), the host resolved (an IPv4 address); PitchlabError naming
    ``what`` and what is allowed."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise PitchlabError(f"{what} {text!r}: give HOST:PORT, a host name or address and a port 1-65535 "
                            "(e.g. 127.0.0.1:5550)")
    try:
        socket.gethostbyname(host)
    except (OSError, UnicodeError) as exc:
        raise PitchlabError(f"{what} {text!r}: cannot resolve {host!r} ({exc})") from None
    return host, int(port)


@dataclass(frozen=True)
class FlightGearTarget:
    """Where the live view's native-FDM packets go, and how often (Hz)."""

    host: str
    port: int
    rate_hz: float = DEFAULT_FLIGHTGEAR_RATE_HZ

    def as_dict(self) -> dict:
        return {"address": f"{self.host}:{self.port}", "rate_hz": self.rate_hz}


class LiveRun:
    """The pacing and the live view of one run (either may be absent).

    Parameters
    ----------
    pacer : Pacer, optional
        Holds each frame to the wall clock; its overruns go into the metadata (``realtime``).
    flightgear : FlightGearTarget, optional
        Streamed by JSBSim's own FLIGHTGEAR output (the plant's ``stream_flightgear``).
    """

    def __init__(self, pacer: Pacer | None = None, flightgear: FlightGearTarget | None = None):
        self.pacer = pacer
        self.flightgear = flightgear
        self.frame = pacer.wait if pacer is not None else _no_frame

    def attach(self, plant) -> None:
        """Start the live view on ``plant`` (before its engagement); PitchlabError if it cannot stream."""
        if self.flightgear is None:
            return
        stream = getattr(plant, "stream_flightgear", None)
        if stream is None:
            raise PitchlabError(f"--flightgear: the {plant.name} plant has no aircraft to show; fly on an "
                                "aircraft plant (--plant aircraft)")
        target = self.flightgear
        stream(target.host, target.port, target.rate_hz)

    def finish(self) -> dict:
        """The metadata entries of the run: ``realtime`` (the pacing's report) and ``flightgear``."""
        out = {}
        if self.pacer is not None:
            out["realtime"] = self.pacer.report().as_dict()
        if self.flightgear is not None:
            out["flightgear"] = self.flightgear.as_dict()
        return out


def _no_frame(sim_time_s: float) -> None:
    return None
