"""The transport to an external controller: a stream socket, a reply deadline, the process reaped.

Two ways to a peer (docs/integration.md):

- :func:`start_process` (``exec:COMMAND``): pitchlab starts the command (split as a shell would,
  run without a shell) with one end of a Unix socket pair as its standard input *and* standard
  output, and keeps the other end; the child's standard error is pitchlab's;
- :func:`connect` (``tcp://HOST:PORT``): pitchlab connects to a peer already listening.

Every failure is a :class:`PeerError` (one line). A reply must arrive within the timeout; the
kernel enforces it (``SO_RCVTIMEO``) on the blocking read. ``Connection.poll(0)`` polls the
socket without blocking and, unlike a non-blocking read, without raising an exception per miss.
A started peer is reaped by waiting on its pidfd (Linux), which returns the moment it exits.

A started peer is also offered the shared page (:data:`PAGE_AVAILABLE`; docs/integration.md
"The shared page"): a memfd of :data:`.wire.PAGE_SIZE` bytes, inherited by the peer and named in
its environment. A frame through the page costs no system call while both sides are awake:
about 0.5 us a round trip here, against 3.5-4.5 us through the socket
(bench/external_loop.py). :meth:`Connection.wait_page` is the slow half: a sleeping side is
woken by a one-byte doorbell on the socket, which also tells that the peer has gone.
"""

from __future__ import annotations

import math
import mmap
import os
import platform
import select
import shlex
import socket
import struct
import subprocess
import time

from pitchlab.controllers import wire
from pitchlab.core.errors import PitchlabError

REAP_S = 2.0
"""How long a started peer may take to exit once its socket is closed before it is killed."""
PAGE_AVAILABLE = hasattr(os, "memfd_create") and platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
"""Whether ``exec:`` peers are offered the shared page: Linux (a memfd), on x86, whose stores are
seen by another core in the order they were made. The page's protocol relies on that (a counter
written after its message is never seen before it), and Python has no memory barrier to ask
for it elsewhere."""
PAGE_SLEEP_MS = 1
"""A sleeping pitchlab looks at the page at least this often, ms: a doorbell can be lost in the
race between a side going to sleep and the other posting (neither side of Python can fence), and
the look bounds what that costs."""


class PeerError(PitchlabError):
    """The peer could not be reached, broke the connection, or did not answer in time.

    Attributes
    ----------
    reason : str
        A short key for counting (``no reply``, ``peer closed``, ...).
    """

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason

    def __reduce__(self):  # both arguments, so that it survives a pickle (a forked flight's answer)
        return type(self), (str(self), self.reason)


def parse_address(text: str, where: str) -> tuple[str, int]:
    """(host, port) of ``HOST:PORT`` or ``[IPV6]:PORT`` (PitchlabError naming ``where`` otherwise)."""
    host, sep, port_text = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise PitchlabError(f"controller {where}: give tcp://HOST:PORT with a port 1-65535, e.g. tcp://127.0.0.1:5760")
    return host, int(port_text)


class Connection:
    """A connected stream socket to a peer (and the peer's process, when pitchlab started it).

    Parameters
    ----------
    sock : socket.socket
        Connected, blocking.
    where : str
        How messages name the peer (``exec:...``, ``tcp://...``).
    process : subprocess.Popen, optional
        The peer's process, reaped by :meth:`close`.
    page : mmap.mmap, optional
        The shared page offered to the peer (it takes it, or not, in its hello reply); its
        counters are read and written through ``page_words``, its native uint32 words.

    Attributes
    ----------
    send, recv_into, poll
        The socket's ``send`` and ``recv_into``, and ``poll(timeout_ms)`` of it for reading
        (a list of events, empty if a read would still block).
    page, page_words
        The page (None if none was offered) and a view of it as native uint32 words.
    """

    def __init__(self, sock: socket.socket, where: str, process: subprocess.Popen | None = None,
                 page: mmap.mmap | None = None):
        self.sock = sock
        self.where = where
        self.process = process
        self.page = page
        self.page_words = None if page is None else memoryview(page).cast("I")
        self.timeout_s = None
        self.send = sock.send
        self.recv_into = sock.recv_into
        poller = select.poll()
        poller.register(sock, select.POLLIN)
        self.poll = poller.poll

    def set_timeout(self, timeout_s: float) -> None:
        """Every later send and receive fails after ``timeout_s`` without progress."""
        seconds = int(timeout_s)
        micro = max(int((timeout_s - seconds) * 1e6), 0 if seconds else 1)  # 0 s 0 us: no timeout at all
        value = struct.pack("ll", seconds, micro)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, value)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, value)
        self.timeout_s = timeout_s

    def send_all(self, data) -> None:
        """Send ``data`` (PeerError if the peer is gone or stalls)."""
        try:
            sent = self.send(data)
            if sent != len(data):
                self.sock.sendall(memoryview(data)[sent:])
        except (BlockingIOError, TimeoutError):
            raise PeerError(f"controller {self.where}: the peer took no data within {self.timeout_s:g} s",
                            "peer stalled") from None
        except OSError as exc:
            raise PeerError(f"controller {self.where}: sending failed: {self._gone(exc)}", "peer gone") from None

    def receive_rest(self, view: memoryview, got: int, what: str) -> None:
        """Fill ``view`` after its first ``got`` bytes, within the timeout (PeerError otherwise)."""
        size = len(view)
        deadline = time.monotonic() + self.timeout_s
        while got < size:
            try:
                n = self.recv_into(view[got:])
            except (BlockingIOError, TimeoutError):
                n = -1
            except OSError as exc:
                raise self.receiving_failed(exc, what) from None
            if n == 0:
                if not got:
                    raise self.closed_before_reply(what)
                raise PeerError(f"controller {self.where}: {got} of {size} bytes of {what}, then {self._closed()}",
                                "peer closed")
            if n < 0 or time.monotonic() > deadline:
                if not got:
                    raise self.no_reply(what)
                raise PeerError(f"controller {self.where}: a short reply to {what} ({got} of {size} bytes) within "
                                f"{self.timeout_s:g} s", "short reply")
            got += n

    def no_reply(self, what: str) -> PeerError:
        """The error of a reply to ``what`` that did not come within the timeout."""
        return PeerError(f"controller {self.where}: no reply to {what} within {self.timeout_s:g} s", "no reply")

    def closed_before_reply(self, what: str) -> PeerError:
        """The error of a peer that closed the connection (or exited) before replying to ``what``."""
        return PeerError(f"controller {self.where}: no reply to {what}: {self._closed()}", "peer closed")

    def receiving_failed(self, exc: OSError, what: str) -> PeerError:
        """The error of a receive that failed with ``exc``."""
        return PeerError(f"controller {self.where}: receiving {what} failed: {self._gone(exc)}", "peer gone")

    def page_taken(self) -> bool:
        """Whether the peer took the shared page (asked after its hello reply)."""
        return self.page is not None and self.page[wire.PAGE_TAKEN:wire.PAGE_TAKEN + 4] == wire.PAGE_MAGIC

    def ring(self) -> None:
        """Send the peer a doorbell, without waiting: a full socket already holds one, and a peer
        that has gone is found out by :meth:`wait_page`, in the words of a socket's peer."""
        try:
            self.sock.send(wire.DOORBELL, socket.MSG_DONTWAIT)
        except OSError:  # full (BlockingIOError) or gone
            pass

    def wait_page(self, seen: int, what: str) -> None:
        """Wait, asleep, until the page's reply counter is no longer ``seen`` (PeerError if the
        peer closes its socket first or the timeout passes).

        Rings whenever the peer's waiting byte is set: it may have gone to sleep as the request
        was posted, and not seen it. By now (after the look) pitchlab's post is visible to it, and
        its byte to pitchlab; a wake-up missed in between is made up by the look every
        :data:`PAGE_SLEEP_MS`.
        """
        page, words = self.page, self.page_words
        deadline = time.monotonic() + self.timeout_s
        page[wire.PAGE_HOST_WAITING] = 1
        try:
            while words[wire.PAGE_REPLY_WORD] == seen:
                if page[wire.PAGE_PEER_WAITING]:
                    self.ring()
                left_s = deadline - time.monotonic()
                if left_s <= 0:
                    raise self.no_reply(what)
                if self.poll(min(math.ceil(left_s * 1000), PAGE_SLEEP_MS)) and not self._drained(what):
                    if words[wire.PAGE_REPLY_WORD] != seen:  # it answered, then exited
                        return
                    raise self.closed_before_reply(what)
        finally:
            page[wire.PAGE_HOST_WAITING] = 0

    def _drained(self, what: str) -> bool:
        """Read the doorbells that have arrived (nothing else comes on the socket once the page is
        taken); False if the peer has closed the connection."""
        try:
            return self.sock.recv(4096, socket.MSG_DONTWAIT) != b""
        except BlockingIOError:
            return True
        except (ConnectionResetError, BrokenPipeError):  # it died with doorbells unread
            return False
        except OSError as exc:
            raise self.receiving_failed(exc, what) from None

    def _closed(self) -> str:
        status = self._exit_status(0.5)
        return "the peer closed the connection" + ("" if status is None else f" (it exited with status {status})")

    def _gone(self, exc: OSError) -> str:
        status = self._exit_status(0.5)
        return (exc.strerror or type(exc).__name__) + ("" if status is None else f" (the peer exited with status {status})")

    def _exit_status(self, wait_s: float):
        if self.process is None:
            return None
        try:
            return self.process.wait(wait_s)
        except subprocess.TimeoutExpired:
            return None

    def close(self, goodbye: bytes | None = None, grace_s: float = REAP_S) -> None:
        """Send ``goodbye`` (best effort, without waiting), close the socket and the page, and reap
        the process (killed if it has not exited within ``grace_s``; 0: at once)."""
        try:
            if self.sock.fileno() >= 0:
                if goodbye is not None:
                    try:
                        self.sock.send(goodbye, socket.MSG_DONTWAIT)
                    except OSError:
                        pass
                self.sock.close()
            if self.page is not None:
                page, words, self.page, self.page_words = self.page, self.page_words, None, None
                words.release()
                page.close()
        finally:
            process, self.process = self.process, None
            if process is not None:
                if grace_s > 0:
                    _wait_exit(process, grace_s)
                if process.poll() is None:
                    process.kill()
                    process.wait()


def _wait_exit(process: subprocess.Popen, timeout_s: float) -> None:
    """Wait up to ``timeout_s`` for ``process`` to exit, and reap it if it has.

    On Linux the wait is a ``poll`` of the process's pidfd, which wakes the moment the process
    exits; ``Popen.wait(timeout)`` sleeps in steps of 0.5 ms and longer (about 1.2 ms for a peer
    that exits at once, bench/external_loop.py). Elsewhere, ``Popen.wait``.
    """
    if process.returncode is not None:  # reaped already: its pid may name another process now
        return
    try:
        pidfd = os.pidfd_open(process.pid)
    except (AttributeError, OSError):  # not Linux (>= 5.3), or the process is already reaped
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            pass
        return
    try:
        poller = select.poll()
        poller.register(pidfd, select.POLLIN)
        poller.poll(math.ceil(timeout_s * 1000))
    finally:
        os.close(pidfd)
    process.poll()


def start_process(command: str, where: str) -> Connection:
    """Start ``command`` with a socket pair's end as its stdin and stdout (module docstring)."""
    try:
        argv = shlex.split(command)
    except ValueError as exc:
        raise PitchlabError(f"controller {where}: the command does not split into words: {exc}") from None
    if not argv:
        raise PitchlabError(f"controller {where}: give a command after exec:")
    env = {k: v for k, v in os.environ.items() if k != wire.PAGE_FD_ENV}
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    page, page_fd = None, -1
    try:
        if PAGE_AVAILABLE:
            page_fd = os.memfd_create("pitchlab-peer-page")
            os.ftruncate(page_fd, wire.PAGE_SIZE)
            page = mmap.mmap(page_fd, wire.PAGE_SIZE)
            env[wire.PAGE_FD_ENV] = str(page_fd)
        process = subprocess.Popen(argv, stdin=theirs.fileno(), stdout=theirs.fileno(), close_fds=True,
                                   pass_fds=() if page is None else (page_fd,), env=env, start_new_session=True)
    except OSError as exc:
        ours.close()
        if page is not None:
            page.close()
        raise PeerError(f"controller {where}: cannot start {argv[0]!r}: {exc.strerror or exc}", "cannot start") from None
    finally:
        theirs.close()
        if page_fd >= 0:
            os.close(page_fd)  # the mapping and the peer's copy of the descriptor keep the page
    return Connection(ours, where, process, page)


def connect(host: str, port: int, where: str, timeout_s: float) -> Connection:
    """Connect to a listening peer within ``timeout_s``."""
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except TimeoutError:
        raise PeerError(f"controller {where}: no connection within {timeout_s:g} s", "cannot connect") from None
    except OSError as exc:
        raise PeerError(f"controller {where}: cannot connect: {exc.strerror or exc}", "cannot connect") from None
    sock.settimeout(None)
    if sock.family in (socket.AF_INET, socket.AF_INET6):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return Connection(sock, where)

