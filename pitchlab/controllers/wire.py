"""The wire format between pitchlab and an external pitch controller (docs/integration.md).

Little-endian, fixed sizes, no sockets here (the transport is :mod:`.peer`). Every message
starts with the same 12-byte header:

=======  ======  =====================================================
offset   type    field
=======  ======  =====================================================
0        4 char  magic ``PLXC``
4        uint16  version (:data:`VERSION`)
6        uint16  message type (:data:`HELLO`, :data:`FRAME`, :data:`BYE`)
8        uint32  frame counter (0 for the hello, then 1, 2, ...)
=======  ======  =====================================================

A request (pitchlab to the peer, :data:`REQUEST_SIZE` bytes) carries ten float64 after it; a
reply (the peer to pitchlab, :data:`REPLY_SIZE` bytes) carries one float64, the drive voltage,
and echoes the request's type and counter.

- hello: ``dt_s, kp, ki, kd, derivative_filter_s, output_limit_v`` and four zeros (the gains
  pitchlab's PID would fly, :class:`.pid.PIDGains`); the reply's value is the output before
  the first frame;
- frame: :data:`FRAME_FIELDS` (NaN where the run does not give a signal);
- bye: zeros; no reply.
"""

from __future__ import annotations

import math
import struct

MAGIC = b"PLXC"
VERSION = 1
HELLO, FRAME, BYE = 1, 2, 3
"""Message types."""
HEADER = "<4sHHI"
REQUEST = struct.Struct(HEADER + "10d")
REPLY = struct.Struct(HEADER + "d")
REQUEST_SIZE, REPLY_SIZE = REQUEST.size, REPLY.size
HELLO_FIELDS = ("dt_s", "kp", "ki", "kd", "derivative_filter_s", "output_limit_v")
FRAME_FIELDS = ("time_s", "dt_s", "error_v", "theta_cmd_rad", "theta_meas_rad", "q_meas_rad_s",
                "alpha_rad", "cas_m_s", "qbar_pa", "altitude_m")
"""A frame's values, in order: the time since the controller's reset and the step (s), then the
measurement bus (:data:`pitchlab.controllers.bus.SIGNALS`, SI units)."""
COUNTER_MAX = 2**32 - 1


class WireError(ValueError):
    """A reply that does not follow the format: the message says what is wrong."""


def pack_request(buffer, kind: int, counter: int, values) -> None:
    """Write one request into ``buffer`` (a writable buffer of :data:`REQUEST_SIZE` bytes)."""
    REQUEST.pack_into(buffer, 0, MAGIC, VERSION, kind, counter, *values)


def pack_hello(buffer, dt_s: float, gains) -> None:
    """Write the hello carrying ``gains`` (a :class:`.pid.PIDGains`) and ``dt_s``."""
    pack_request(buffer, HELLO, 0, (dt_s, gains.kp, gains.ki, gains.kd, gains.derivative_filter_s,
                                    gains.output_limit_v, 0.0, 0.0, 0.0, 0.0))


def unpack_request(data) -> tuple[int, int, tuple]:
    """(type, counter, the ten values) of a request (WireError if it is not one)."""
    if len(data) != REQUEST_SIZE:
        raise WireError(f"a request is {REQUEST_SIZE} bytes, got {len(data)}")
    magic, version, kind, counter, *values = REQUEST.unpack(data)
    _check_header(magic, version, kind)
    return kind, counter, tuple(values)


def pack_reply(kind: int, counter: int, drive_v: float) -> bytes:
    """One reply (what a peer sends)."""
    return REPLY.pack(MAGIC, VERSION, kind, counter, drive_v)


def unpack_reply(data, kind: int, counter: int) -> float:
    """The drive voltage of the reply ``data`` to the request (``kind``, ``counter``).

    Raises
    ------
    WireError
        Wrong size, magic, version, type or counter, or a value that is not finite.
    """
    if len(data) != REPLY_SIZE:
        raise WireError(f"a reply is {REPLY_SIZE} bytes, got {len(data)}")
    magic, version, got_kind, got_counter, value = REPLY.unpack_from(data)
    _check_header(magic, version, got_kind)
    if got_kind != kind or got_counter != counter:
        raise WireError(f"the reply echoes type {got_kind} counter {got_counter}, expected type {kind} counter {counter}")
    if not math.isfinite(value):
        raise WireError(f"the drive voltage {value!r} is not finite")
    return value


def _check_header(magic: bytes, version: int, kind: int) -> None:
    if magic != MAGIC:
        raise WireError(f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise WireError(f"version {version}, expected {VERSION}")
    if kind not in (HELLO, FRAME, BYE):
        raise WireError(f"message type {kind}, expected {HELLO}, {FRAME} or {BYE}")
