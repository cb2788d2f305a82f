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
- bye: zeros on the socket (on the page: the last frame's values stay); no reply.

An ``exec:`` peer may take the **shared page** instead of the socket for its frames
(:data:`PAGE_SIZE` bytes of shared memory, docs/integration.md "The shared page"): the same
request and reply, at :data:`PAGE_REQUEST` and :data:`PAGE_REPLY`, each with its counter
written last; the socket then only carries one-byte doorbells to a side that sleeps.
"""

from __future__ import annotations

import math
import struct

MAGIC = b"PLXC"
VERSION = 1
HELLO, FRAME, BYE = 1, 2, 3
"""Message types."""
HEADER = "<4sHHI"
KIND_HEADER = struct.Struct(HEADER[:-1])
"""A header without its counter: magic, version, message type."""
REQUEST = struct.Struct(HEADER + "10d")
REPLY = struct.Struct(HEADER + "d")
REQUEST_SIZE, REPLY_SIZE = REQUEST.size, REPLY.size
HELLO_FIELDS = ("dt_s", "kp", "ki", "kd", "derivative_filter_s", "output_limit_v")
FRAME_FIELDS = ("time_s", "dt_s", "error_v", "theta_cmd_rad", "theta_meas_rad", "q_meas_rad_s",
                "alpha_rad", "cas_m_s", "qbar_pa", "altitude_m")
"""A frame's values, in order: the time since the controller's reset and the step (s), then the
measurement bus (:data:`pitchlab.controllers.bus.SIGNALS`, SI units)."""
COUNTER_MAX = 2**32 - 1

PAGE_SIZE = 4096
"""The shared page's size, bytes (one page; zeros when pitchlab creates it)."""
PAGE_FD_ENV = "PITCHLAB_PAGE_FD"
"""The environment variable that gives an ``exec:`` peer the page's file descriptor."""
PAGE_REQUEST = 0
"""Where the page holds a request, laid out as on the socket; its counter (+8) is written last."""
PAGE_REPLY = 128
"""Where the page holds a reply, laid out as on the socket; its counter (+8) is written last."""
PAGE_PEER_WAITING = 192
"""uint8: 1 while the peer sleeps on its socket; a request posted then is followed by a doorbell."""
PAGE_HOST_WAITING = 256
"""uint8: 1 while pitchlab sleeps on its socket; a reply posted then is followed by a doorbell."""
PAGE_TAKEN = 320
"""Four bytes the peer sets to :data:`PAGE_MAGIC`, before its hello reply, to take the page."""
PAGE_MAGIC = b"PLXP"
DOORBELL = b"\x01"
"""What the socket carries once the page is taken: one byte, to wake the other side."""
VALUES = struct.Struct("<10d")
"""A request's ten values (at ``PAGE_REQUEST + 12``)."""
COUNTER = struct.Struct("<I")
"""A message's counter (at ``+ 8``)."""
PAGE_REQUEST_WORD = (PAGE_REQUEST + 8) // 4
"""The request's counter as an index into the page's words (:data:`PAGE_REPLY_WORD`)."""
PAGE_REPLY_WORD = (PAGE_REPLY + 8) // 4
"""The page's two counters as indices into its native uint32 words (``memoryview(page).cast("I")``,
little-endian on x86). Written and read through such a view, a counter moves in one aligned
access; ``struct.pack_into`` zeroes its target before it writes, and the other side could see
the zeros."""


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
