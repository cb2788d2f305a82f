"""External pitch controllers: a peer process or server steps the controller, in lockstep.

``exec:COMMAND`` starts COMMAND for each run (its stdin and stdout are one end of a socket
pair, :mod:`.peer`); ``tcp://HOST:PORT`` connects to a peer already running (each run, and each
``compare`` worker's run, opens its own connection). Per controller update pitchlab sends the
measurement bus (:mod:`.bus`) and waits for the drive voltage (:mod:`.wire`); the hello gives
the peer the step and the PID gains pitchlab's own PID would fly (:class:`.pid.PIDGains`,
designed on the plant like ``pid``), so a PID peer needs no configuration. An ``exec:`` peer
that takes the shared page (:mod:`.peer`) gets its frames there instead of on the socket.

Any failure (the peer cannot start or be reached, dies, replies short, malformed, with a wrong
counter or a non-finite value, or not within the timeout) raises a
:class:`.boundary.UserCodeError`: the run ends with status ``error`` and that one line.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

from pitchlab.controllers import wire
from pitchlab.core.identity import file_digest
from pitchlab.controllers.boundary import UserCodeError
from pitchlab.controllers.bus import SIGNALS, MeasurementBus
from pitchlab.controllers.kinds import (
    GROUP_OTHER,
    ControllerKind,
    ControllerSource,
    DesignContext,
    _pid_text,
)
from pitchlab.controllers.peer import (
    REAP_S,
    Connection,
    PeerError,
    connect,
    parse_address,
    start_process,
)
from pitchlab.controllers.pid import PIDGains, PIDKind
from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import NAME_MAX, is_name, slug

_PID = PIDKind("pid", 2)
"""Reads the hello's gains as ``pid`` reads its own."""
DEFAULT_TIMEOUT_S = 5.0
"""The reply deadline when the run gives none (``--controller-timeout-s``)."""
POLL_TRIES = 100
"""Zero-timeout polls of the socket for a reply before a blocking read (about 50 us, 0.5 us a
poll): a peer answers within microseconds, while a blocked process waits for the kernel to wake
it, 25-70 us on this project's virtual machines (bench/external_loop.py, docs/integration.md);
bounded, so a slow peer costs one blocking read. A poll, unlike a non-blocking read, raises no
exception when nothing has arrived (0.5 us a miss instead of 1.3 us). After a reply that needed
the blocking read the next frame polls half as often, down to :data:`MIN_POLL_TRIES`; after one
found by polling, POLL_TRIES times again."""
MIN_POLL_TRIES = 16
"""The fewest polls (about 8 us; a running peer's round trip is 3.5-4.5 us). On a busy machine,
where the peer often waits for a core (pitchlab's, while it polls), polling only delays the reply:
under load 20 the median frame took 48-56 us polling down to this, 109-390 us polling 100 times."""
PAGE_SPIN_TRIES = 400
"""Looks at the shared page for the reply before sleeping on the socket (30-50 us, about 0.1 us
a look); halved after a reply that needed the sleep, down to :data:`MIN_PAGE_SPIN_TRIES`, as the
socket's polls are (a peer that shares pitchlab's core cannot answer while pitchlab spins)."""
MIN_PAGE_SPIN_TRIES = 16
"""The fewest looks (about 2 us) after replies that needed the sleep."""
_PAGE_REPLY_WORD = wire.PAGE_REPLY_WORD


@dataclass(frozen=True)
class ExternalSpec:
    """An external controller's parameters: where it is, and the PID gains its hello carries.

    Attributes
    ----------
    target : str
        ``exec:COMMAND`` or ``tcp://HOST:PORT``.
    gains : PIDGains
        Sent in the hello (the peer may ignore them).
    """

    target: str
    gains: PIDGains

    def build(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> ExternalController:
        """A fresh controller block (the peer is reached at its first reset)."""
        return ExternalController(self, timeout_s)

    def as_dict(self) -> dict:
        return {"type": "external", "target": self.target, "pid": self.gains.as_dict()}


class ExternalController:
    """The controller block that forwards each update to the peer (module docstring).

    Parameters
    ----------
    spec : ExternalSpec
    timeout_s : float
        The reply deadline, s.
    """

    def __init__(self, spec: ExternalSpec, timeout_s: float):
        self.spec = spec
        self.timeout_s = timeout_s
        self.kind = kind_of_target(spec.target)
        self.output = 0.0
        self.connection: Connection | None = None
        self._request = bytearray(wire.REQUEST_SIZE)
        self._reply = bytearray(wire.REPLY_SIZE)
        self._reply_view = memoryview(self._reply)
        self._bus = MeasurementBus()
        self._counter = 0
        self._time_s = 0.0
        self._hello_pending = True
        self._page = None

    def bind(self, bus) -> None:
        self._bus = bus

    def reset(self) -> None:
        """(Re)connect, or start the peer afresh; the hello goes with the first update (whose
        step it gives).

        A peer that has been sent nothing since the last reset is as fresh as a new one and is
        kept: the channel resets its blocks when it is built and again at the engagement, which
        would otherwise start (or connect to) a peer twice a run and wait for the first to exit.
        """
        keep = self.connection is not None and self._hello_pending
        if not keep:
            self.close()  # before the counter restarts: the bye follows the last frame's counter
        self._counter = 0
        self._time_s = 0.0
        self.output = 0.0
        if keep:
            return
        try:
            self.connection = self.kind.open(self.spec.target, self.timeout_s)
        except PeerError as exc:
            raise UserCodeError(str(exc), exc.reason) from None
        self.connection.set_timeout(self.timeout_s)
        self._send = self.connection.send
        self._recv_into = self.connection.recv_into
        self._poll = self.connection.poll
        self._poll_tries = POLL_TRIES
        self._spin_tries = PAGE_SPIN_TRIES
        self._hello_pending = True

    def _hello(self, dt_s: float) -> None:
        if self.connection is None:
            raise UserCodeError(f"controller {self.spec.target}: stepped before its reset (or after its close)",
                                "stepped unconnected")
        wire.pack_hello(self._request, dt_s, self.spec.gains)
        self.output = self._exchange(wire.HELLO, 0, "the hello")
        self._hello_pending = False
        if self.connection.page_taken():
            self._frames = self._page = self.connection.page
            self._page_words = self.connection.page_words
            self._exchange_frame = self._exchange_page
            # posting is one store of the counter into the page's words: words[PAGE_REQUEST_WORD] = counter
            self._post = functools.partial(self.connection.page_words.__setitem__, wire.PAGE_REQUEST_WORD)
            self._seen = 0
        else:
            self._frames, self._page = self._request, None
            self._exchange_frame = self._exchange_socket
            self._post = functools.partial(wire.COUNTER.pack_into, self._request, 8)
        wire.KIND_HEADER.pack_into(self._frames, 0, wire.MAGIC, wire.VERSION, wire.FRAME)

    def step(self, dt: float, u: float) -> float:
        """Send the frame (the bus, ``dt`` s, the error voltage ``u`` V); return the drive voltage."""
        if self._hello_pending:  # the step is known only now
            self._hello(dt)
        bus, frames = self._bus, self._frames
        counter = self._counter = (self._counter + 1) & wire.COUNTER_MAX
        wire.VALUES.pack_into(frames, 12, self._time_s, dt, u, bus.theta_cmd_rad, bus.theta_meas_rad,
                              bus.q_meas_rad_s, bus.alpha_rad, bus.cas_m_s, bus.qbar_pa, bus.altitude_m)
        self._post(counter)  # last: on the page, this posts the request
        self.output = out = self._exchange_frame(counter)
        self._time_s += dt
        return out

    def _exchange_socket(self, counter: int) -> float:
        """The frame in the request buffer, over the socket; its drive voltage."""
        return self._exchange(wire.FRAME, counter, "frame")

    def _exchange(self, kind: int, counter: int, what: str) -> float:
        """Send the request buffer over the socket and return the reply's drive voltage."""
        try:
            try:
                sent = self._send(self._request)
            except OSError:
                sent = 0
            if sent != wire.REQUEST_SIZE:
                self.connection.send_all(memoryview(self._request)[sent:])
            poll, tries = self._poll, self._poll_tries
            for _ in range(tries):  # poll first: the peer answers in microseconds (POLL_TRIES)
                if poll(0):
                    self._poll_tries = POLL_TRIES
                    break
            else:
                self._poll_tries = max(tries >> 1, MIN_POLL_TRIES)
            try:
                got = self._recv_into(self._reply)  # at once if polled ready; else blocks, to the timeout
            except (BlockingIOError, TimeoutError):
                raise self.connection.no_reply(_label(what, kind, counter)) from None
            except OSError:
                got = -1
            if got != wire.REPLY_SIZE:
                self.connection.receive_rest(self._reply_view, max(got, 0), _label(what, kind, counter))
            return self._checked(self._reply, 0, kind, counter, what)
        except PeerError as exc:
            self._fail(exc)

    def _exchange_page(self, counter: int) -> float:
        """The frame posted on the shared page: wake the peer if it sleeps, spin for its reply
        (PAGE_SPIN_TRIES), else sleep on the socket for it; return the drive voltage."""
        page = self._page
        try:
            if page[wire.PAGE_PEER_WAITING]:
                self.connection.ring()
            words, seen, tries = self._page_words, self._seen, self._spin_tries
            for _ in range(tries):
                if words[_PAGE_REPLY_WORD] != seen:
                    self._spin_tries = PAGE_SPIN_TRIES
                    break
            else:
                self._spin_tries = max(tries >> 1, MIN_PAGE_SPIN_TRIES)
                self.connection.wait_page(seen, f"frame {counter}")
            value = self._checked(page, wire.PAGE_REPLY, wire.FRAME, counter, "frame")
            self._seen = counter
            return value
        except PeerError as exc:
            self._fail(exc)

    def _checked(self, buffer, offset: int, kind: int, counter: int, what: str) -> float:
        """The drive voltage of the reply at ``buffer[offset:]`` (PeerError unless it answers
        (``kind``, ``counter``) with a finite value)."""
        magic, version, got_kind, got_counter, value = wire.REPLY.unpack_from(buffer, offset)
        if (got_counter != counter or got_kind != kind or magic != wire.MAGIC or version != wire.VERSION
                or value - value != 0.0):
            try:
                wire.unpack_reply(bytes(buffer[offset:offset + wire.REPLY_SIZE]), kind, counter)
            except wire.WireError as exc:
                raise PeerError(f"controller {self.spec.target}: a malformed reply to "
                                f"{_label(what, kind, counter)}: {exc}", "malformed reply") from None
        return value

    def _fail(self, exc: PeerError) -> NoReturn:
        """End the conversation with a peer that failed, and end the run with ``exc``'s line."""
        self.close(grace_s=0.0)  # a peer that broke the protocol is not waited for
        raise UserCodeError(f"{exc} (t = {self._time_s:g} s since the controller's reset)", exc.reason) from None

    def close(self, grace_s: float = REAP_S) -> None:
        """End the conversation: a bye, the socket closed, a started peer reaped (killed if it
        has not exited within ``grace_s``)."""
        connection, self.connection = self.connection, None
        page, self._page = self._page, None
        self._hello_pending = True
        if connection is None:
            return
        counter = self._counter + 1 & wire.COUNTER_MAX
        if page is not None and not page.closed:  # the bye on the page, and a doorbell in case it sleeps
            wire.KIND_HEADER.pack_into(page, wire.PAGE_REQUEST, wire.MAGIC, wire.VERSION, wire.BYE)
            connection.page_words[wire.PAGE_REQUEST_WORD] = counter
            connection.close(wire.DOORBELL, grace_s)
        else:
            goodbye = bytearray(wire.REQUEST_SIZE)
            wire.pack_request(goodbye, wire.BYE, counter, (0.0,) * 10)
            connection.close(bytes(goodbye), grace_s)

    def __del__(self):
        try:
            self.close(grace_s=0.0)
        except Exception:  # noqa: BLE001, S110 - at interpreter exit anything may be gone
            pass


class ExternalKind(ControllerKind):
    """An external controller kind: ``exec:COMMAND`` or ``tcp://HOST:PORT`` (:func:`scheme_kind`).

    Its untuned design is the plant's PID gains (``pid``'s), sent to the peer in the hello.
    """

    params_type = ExternalSpec
    group = GROUP_OTHER
    optional_signals = tuple(SIGNALS)
    rank = 900
    has_linear_model = False
    talks_to_peer = True

    def __init__(self, target: str, name: str, opener, origin: str, sha256: str | None = None):
        self.target = target
        self.name = self.family = name
        self._open = opener
        self.source = ControllerSource(origin, sha256, target)
        self.runs_command = target.startswith(EXEC)

    def open(self, target: str, timeout_s: float) -> Connection:
        """A connection to the peer ``target`` names."""
        return self._open(target, timeout_s)

    def design(self, ctx: DesignContext) -> ExternalSpec:
        return ExternalSpec(self.target, ctx.pid_gains("pid"))

    def block(self, spec: ExternalSpec, settings) -> ExternalController:
        timeout = getattr(settings, "controller_timeout_s", None)
        return spec.build(DEFAULT_TIMEOUT_S if timeout is None else timeout)

    def from_dict(self, data: dict) -> ExternalSpec:
        if not isinstance(data, dict) or data.get("type") != "external" or not isinstance(data.get("pid"), dict):
            raise ValueError(f"{self.name}: parameters are {{'type': 'external', 'target': ..., 'pid': {{...}}}}")
        try:
            pid = _PID.from_dict(data["pid"])
        except ValueError as exc:
            raise ValueError(f"{self.name}: {exc}") from None
        return ExternalSpec(self.target, pid)

    def matches(self, spec) -> bool:
        return spec.target == self.target

    def small_signal(self, spec):
        raise PitchlabError(f"controller {self.target}: an external controller has no linear model; pitchlab "
                            "cannot linearise the loop with it (analyse identifies it in the nonlinear loop)")

    def linear_stand_in(self, spec: ExternalSpec):
        """The in-process PID with the gains the hello carries (``analyse`` plans the excitation from it)."""
        return _PID.name, spec.gains

    def describe(self, spec) -> str:
        return f"{spec.target}, hello gains {_pid_text(spec.gains)}"


def _label(what: str, kind: int, counter: int) -> str:
    """How messages name the request (``the hello``, ``frame 40``); built only for a message."""
    return what if kind == wire.HELLO else f"frame {counter}"


def _exec_open(target: str, timeout_s: float) -> Connection:
    return start_process(target[len(EXEC):], target)


def _tcp_open(target: str, timeout_s: float) -> Connection:
    host, port = parse_address(target[len(TCP):], target)
    return connect(host, port, target, timeout_s)


EXEC, TCP = "exec:", "tcp://"


def _name(prefix: str, text: str) -> str:
    """``prefix`` and ``text`` as a kind's name (it becomes part of file names)."""
    name = (prefix + slug(text).replace("..", "_"))[:NAME_MAX].rstrip("_.-=+")
    return name if is_name(name) else prefix + "peer"


def command_digest(command: str) -> str | None:
    """SHA-256 over the files ``command`` runs: its program (as the shell's PATH finds it) and each
    argument that names an existing file (``python peer.py``: the interpreter and the script), so a
    campaign's identity changes when the peer is rebuilt or edited; None if the program is not found."""
    words = shlex.split(command)
    program = shutil.which(words[0])
    if program is None:
        return None
    h = hashlib.sha256()
    for path in [program] + [w for w in words[1:] if os.path.isfile(w)]:
        stat = os.stat(path)
        h.update(os.path.abspath(path).encode() + b"\0" + _digest(os.path.realpath(path), stat.st_mtime_ns,
                                                                    stat.st_size).encode() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=64)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    """A file's SHA-256, kept while its time and size stay (an interpreter is megabytes)."""
    return file_digest(Path(path))


def scheme_kind(name: str) -> ExternalKind | None:
    """The external kind ``name`` names (``exec:COMMAND``, ``tcp://HOST:PORT``), or None."""
    if name.startswith(EXEC):
        command = name[len(EXEC):].strip()
        if not command:
            raise PitchlabError(f"controller {name!r}: give a command after exec:, e.g. exec:./pid_peer")
        try:
            first = shlex.split(command)[0]
        except (ValueError, IndexError) as exc:
            raise PitchlabError(f"controller {name!r}: the command does not split into words: {exc}") from None
        program = os.path.basename(first)
        if command != first:  # arguments: two commands of one program (python a.py, python b.py) differ
            program += "-" + hashlib.sha256(command.encode()).hexdigest()[:6]
        return ExternalKind(name, _name("exec-", program), _exec_open, f"external {name}", command_digest(command))
    if name.startswith(TCP):
        host, port = parse_address(name[len(TCP):], name)
        return ExternalKind(name, _name("tcp-", f"{host}-{port}"), _tcp_open, f"external {name}")
    return None


def kind_of_target(target: str) -> ExternalKind:
    """The kind of ``target`` (PitchlabError if it is neither scheme)."""
    kind = scheme_kind(target)
    if kind is None:
        raise PitchlabError(f"controller {target!r}: an external controller is exec:COMMAND or tcp://HOST:PORT")
    return kind


SCHEMES = (scheme_kind,)
"""Resolvers of controller references this module knows (:func:`.registry.controller_kind`)."""
