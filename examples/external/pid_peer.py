"""An external pitch controller for pitchlab: pitchlab's PID, in a process of its own.

Standard library only, no pitchlab import: a model for a peer in another language
(docs/integration.md gives the wire format; pid_peer.c is the same in C).

    pitchlab fly thesis_12p5deg_bench --controller "exec:python examples/external/pid_peer.py"
    python examples/external/pid_peer.py --listen 5760 &
    pitchlab fly thesis_12p5deg_bench --controller tcp://127.0.0.1:5760

Without ``--listen`` it talks on its standard input and output (what ``exec:`` gives it), and
takes the shared page pitchlab offers in ``PITCHLAB_PAGE_FD`` for the frames after the hello
(docs/integration.md, "The shared page"; ``--no-page`` declines it); with ``--listen``, it serves
each connection in a thread of its own, on 127.0.0.1 unless ``--host`` says otherwise.
``--fault KIND@N`` misbehaves at frame N, for pitchlab's tests: ``die``, ``garbage``, ``short``
(on the page: half a reply, never posted), ``stall``, ``counter``, ``nan``, ``slow`` (the
right reply, 50 ms late) or ``busy`` (every reply from frame N on 100 us late, computed
without sleeping, and a look of 1 s for the next request: a heavy controller on a core of its
own, which never sleeps and so never reads a doorbell).
"""

from __future__ import annotations

import argparse
import mmap
import os
import socket
import struct
import sys
import threading
import time

MAGIC, VERSION = b"PLXC", 1
HELLO, FRAME, BYE = 1, 2, 3
REQUEST = struct.Struct("<4sHHI10d")
REPLY = struct.Struct("<4sHHId")
# The shared page (pitchlab/controllers/wire.py, PAGE_*): offsets in bytes, counters as words.
PAGE_SIZE, PAGE_REQUEST, PAGE_REPLY = 4096, 0, 128
PAGE_PEER_WAITING, PAGE_HOST_WAITING, PAGE_TAKEN, PAGE_MAGIC = 192, 256, 320, b"PLXP"
REQUEST_WORD, REPLY_WORD = (PAGE_REQUEST + 8) // 4, (PAGE_REPLY + 8) // 4
HEAD, VALUES, DRIVE = struct.Struct("<4sHH"), struct.Struct("<10d"), struct.Struct("<d")
POLL_S = 300e-6
"""How long a wait looks at the page before it sleeps on the socket: longer than pitchlab's
frame between two requests, so the next is taken without waiting for the kernel to wake us."""


class PID:
    """pitchlab's PID (pitchlab/controllers/pid.py), operation for operation."""

    def __init__(self, kp, ki, kd, tf, limit):
        self.kp, self.ki, self.kd, self.tf, self.limit = kp, ki, kd, tf, limit
        self.integral = self.derivative = self.output = 0.0
        self.previous = None

    def step(self, dt, e):
        previous = e if self.previous is None else self.previous
        if self.kd > 0.0:
            self.derivative = (self.tf * self.derivative + self.kd * (e - previous)) / (self.tf + dt)
        self.previous = e
        candidate = self.integral + self.ki * e * dt
        unclipped = self.kp * e + candidate + self.derivative
        if unclipped > self.limit:
            out = self.limit
            self.integral = candidate if e < 0.0 else self.integral
        elif unclipped < -self.limit:
            out = -self.limit
            self.integral = candidate if e > 0.0 else self.integral
        else:
            out = unclipped
            self.integral = candidate
        self.output = out
        return out


def read_exactly(read, size):
    data = b""
    while len(data) < size:
        chunk = read(size - len(data))
        if not chunk:
            return None
        data += chunk
    return data


def misbehave(fault, counter, out, post):
    """Act out ``fault`` at its frame: returns (counter, out) to reply with, or None to send
    nothing more (``post(data)`` writes a raw reply; the socket's or the page's)."""
    if fault is None or counter < fault[1]:
        return counter, out
    what = fault[0]
    if what == "busy":  # every frame from N on
        until = time.perf_counter() + 100e-6
        while time.perf_counter() < until:
            pass
        return counter, out
    if counter != fault[1]:
        return counter, out
    if what == "die":
        os._exit(3)
    if what == "garbage":
        post(b"\xde\xad\xbe\xef" * (REPLY.size // 4))
        return None
    if what == "short":
        post(REPLY.pack(MAGIC, VERSION, FRAME, counter, out)[:7])
        time.sleep(60)
        sys.exit(0)
    if what == "stall":
        time.sleep(60)
        sys.exit(0)
    if what == "counter":
        return counter + 1, out
    if what == "nan":
        return counter, float("nan")
    if what == "slow":
        time.sleep(0.05)
    return counter, out


def page_offered():
    """The page pitchlab offers (``PITCHLAB_PAGE_FD``), or None."""
    fd = os.environ.get("PITCHLAB_PAGE_FD")
    try:
        return mmap.mmap(int(fd), PAGE_SIZE) if fd else None
    except (OSError, ValueError):
        return None


def wait_posted(page, words, last, read, look_s=POLL_S):
    """The counter of the next request posted after ``last``, or None at the end of input: look
    for it for ``look_s``, then sleep on the socket until pitchlab rings."""
    start = time.perf_counter()
    while True:
        counter = words[REQUEST_WORD]
        if counter != last:
            return counter
        if time.perf_counter() - start < look_s:
            continue
        page[PAGE_PEER_WAITING] = 1
        if words[REQUEST_WORD] == last and not read(4096):  # doorbells (all that have come), or the end
            return None
        page[PAGE_PEER_WAITING] = 0
        start = time.perf_counter()


def serve_page(page, pid, read, write, fault):
    """Answer the frames posted on the page until a bye or the end of input."""
    words = memoryview(page).cast("I")

    def post(data):  # a raw reply: all but the counter, then the counter (if whole), which posts it
        head, counter, rest = data[:8], data[8:12], data[12:]
        page[PAGE_REPLY:PAGE_REPLY + len(head)] = head
        page[PAGE_REPLY + 12:PAGE_REPLY + 12 + len(rest)] = rest
        if len(counter) == 4:
            words[REPLY_WORD] = int.from_bytes(counter, "little")

    last, look_s = 0, (1.0 if fault is not None and fault[0] == "busy" else POLL_S)
    while True:
        counter = wait_posted(page, words, last, read, look_s)
        if counter is None:
            return
        last = counter
        magic, version, kind = HEAD.unpack_from(page, PAGE_REQUEST)
        if magic != MAGIC or version != VERSION:
            sys.stderr.write(f"pid_peer: not a pitchlab request on the page (magic {magic!r}, version {version})\n")
            return
        if kind == BYE:
            return
        _time_s, dt, error_v = VALUES.unpack_from(page, PAGE_REQUEST + 12)[:3]
        answer = misbehave(fault, counter, pid.step(dt, error_v), post)
        if answer is not None:
            post(REPLY.pack(MAGIC, VERSION, FRAME, *answer))
        if page[PAGE_HOST_WAITING]:
            write(b"\x01")


def serve(read, write, fault=None, page=None):
    """Answer requests until a bye or the end of input; ``fault`` = (kind, frame) misbehaves.
    With ``page``, the frames after the hello come on it."""
    pid = None
    while True:
        data = read_exactly(read, REQUEST.size)
        if data is None:
            return
        magic, version, kind, counter, *values = REQUEST.unpack(data)
        if magic != MAGIC or version != VERSION:
            sys.stderr.write(f"pid_peer: not a pitchlab request (magic {magic!r}, version {version})\n")
            return
        if kind == BYE:
            return
        if kind == HELLO:
            dt, kp, ki, kd, tf, limit = values[:6]
            pid = PID(kp, ki, kd, tf, limit)
            if page is not None:
                page[PAGE_TAKEN:PAGE_TAKEN + 4] = PAGE_MAGIC  # before the reply: pitchlab looks after it
            write(REPLY.pack(MAGIC, VERSION, HELLO, counter, 0.0))
            if page is not None:
                serve_page(page, pid, read, write, fault)
                return
            continue
        _time_s, dt, error_v = values[:3]
        answer = misbehave(fault, counter, pid.step(dt, error_v), write)
        if answer is not None:
            write(REPLY.pack(MAGIC, VERSION, FRAME, *answer))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--listen", type=int, metavar="PORT", help="serve TCP connections on PORT")
    parser.add_argument("--host", default="127.0.0.1", help="the address to listen on (default 127.0.0.1)")
    parser.add_argument("--fault", metavar="KIND@N", help="misbehave at frame N (for tests)")
    parser.add_argument("--no-page", action="store_true", help="answer on the socket, not on the shared page")
    args = parser.parse_args(argv)
    fault = None
    if args.fault:
        what, _, frame = args.fault.partition("@")
        fault = (what, int(frame))
    if args.listen is None:
        serve(lambda n: os.read(0, n), lambda b: os.write(1, b), fault, None if args.no_page else page_offered())
        return 0
    server = socket.socket(socket.AF_INET6 if ":" in args.host else socket.AF_INET, socket.SOCK_STREAM)
    try:
        server.bind((args.host, args.listen))
    except OSError as exc:
        sys.stderr.write(f"pid_peer: cannot listen on {args.host}:{args.listen}: {exc.strerror}\n")
        return 2
    server.listen()
    print(f"pid_peer: listening on {args.host}:{server.getsockname()[1]}", flush=True)
    while True:
        conn, _ = server.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        threading.Thread(target=_connection, args=(conn, fault), daemon=True).start()


def _connection(conn, fault):
    with conn:
        serve(conn.recv, conn.sendall, fault)


if __name__ == "__main__":
    sys.exit(main())
