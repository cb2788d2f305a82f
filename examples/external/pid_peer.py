"""An external pitch controller for pitchlab: pitchlab's PID, in a process of its own.

Standard library only, no pitchlab import: a model for a peer in another language
(docs/integration.md gives the wire format; pid_peer.c is the same in C).

    pitchlab fly thesis_12p5deg_bench --controller "exec:python examples/external/pid_peer.py"
    python examples/external/pid_peer.py --listen 5760 &
    pitchlab fly thesis_12p5deg_bench --controller tcp://127.0.0.1:5760

Without ``--listen`` it talks on its standard input and output (what ``exec:`` gives it);
with it, it serves each connection in a thread of its own, on 127.0.0.1 unless ``--host``
says otherwise. ``--fault KIND@N`` misbehaves at frame N, for pitchlab's tests: ``die``,
``garbage``, ``short``, ``stall``, ``counter``, ``nan``.
"""

from __future__ import annotations

import argparse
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


def serve(read, write, fault=None):
    """Answer requests until a bye or the end of input; ``fault`` = (kind, frame) misbehaves."""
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
            write(REPLY.pack(MAGIC, VERSION, HELLO, counter, 0.0))
            continue
        _time_s, dt, error_v = values[:3]
        out = pid.step(dt, error_v)
        if fault is not None and counter == fault[1]:
            what = fault[0]
            if what == "die":
                os._exit(3)
            if what == "garbage":
                write(b"\xde\xad\xbe\xef" * (REPLY.size // 4))
                continue
            if what == "short":
                write(REPLY.pack(MAGIC, VERSION, FRAME, counter, out)[:7])
                time.sleep(60)
                return
            if what == "stall":
                time.sleep(60)
                return
            if what == "counter":
                counter += 1
            if what == "nan":
                out = float("nan")
        write(REPLY.pack(MAGIC, VERSION, FRAME, counter, out))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--listen", type=int, metavar="PORT", help="serve TCP connections on PORT")
    parser.add_argument("--host", default="127.0.0.1", help="the address to listen on (default 127.0.0.1)")
    parser.add_argument("--fault", metavar="KIND@N", help="misbehave at frame N (for tests)")
    args = parser.parse_args(argv)
    fault = None
    if args.fault:
        what, _, frame = args.fault.partition("@")
        fault = (what, int(frame))
    if args.listen is None:
        serve(lambda n: os.read(0, n), lambda b: os.write(1, b), fault)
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
