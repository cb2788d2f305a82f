"""Run a callable in a forked child of this process and bring its result back.

A fork copies the whole process: a JSBSim model trimmed here is trimmed in the child, with no
reset, ``run_ic`` or trim (findings.md, "A trimmed model can be copied by forking the process":
a forked c172x flies bit-identically to a fresh reset and trim). The child runs the callable,
pickles its result (or the exception it raised) down a pipe and ends with ``os._exit``: no
``atexit`` handlers, no pytest hooks, no flushing of the parent's buffered output. The parent
reads the pipe to its end, then reaps the child; a child that dies without an answer is
:class:`~pitchlab.execution.isolation.ProcessDied`, naming the cause, never a hang.

A fork is only safe in a process with no other thread running (another thread's locks are
copied held): :func:`fork_available` says whether this process may fork now. Without fork
(Windows, or threads running, as in a dask worker) callers do the work in this process instead.
"""

from __future__ import annotations

import gc
import os
import pickle
import select
import signal
import struct
import threading
import time

from pitchlab.execution.isolation import ProcessDied, describe_exit


class ForkFailed(OSError):
    """The operating system refused the fork (no child ran): the caller may do the work itself."""


def fork_available() -> bool:
    """Whether :func:`call_forked` may run now: the platform forks and this process runs one
    thread only."""
    return hasattr(os, "fork") and threading.active_count() == 1


_LENGTH = struct.Struct("<Q")
"""Each message down the pipe: its length, then its pickle (("progress", text) lines, then one
("result", value) or ("error", exception))."""


def _send(write_fd: int, message) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_LENGTH.pack(len(data)) + data)
    while view:
        view = view[os.write(write_fd, view):]


def _child(write_fd: int, func, with_progress: bool) -> None:
    """In the child: answer down ``write_fd`` and end, whatever happens."""
    status = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent reports Ctrl-C and ends the child
        gc.disable()  # a collection would touch, so copy, every page of the parent's objects
        try:
            if with_progress:
                answer = ("result", func(progress=lambda text: _send(write_fd, ("progress", str(text)))))
            else:
                answer = ("result", func())
        except BaseException as exc:  # noqa: BLE001 - the parent re-raises it (SystemExit too)
            answer = ("error", exc)
        try:
            _send(write_fd, answer)
        except Exception:  # noqa: BLE001 - a result or an exception that does not pickle
            _send(write_fd, ("error", RuntimeError(f"{type(answer[1]).__name__}: {answer[1]}")))
        status = 0
    finally:
        os._exit(status)


class ForkedCall:
    """A callable running in a forked child (:func:`start_forked`): :meth:`result` waits for its
    answer, :meth:`cancel` ends it. The child is reaped by whichever comes first."""

    def __init__(self, pid: int, read_fd: int):
        self.pid = pid
        self._read_fd = read_fd

    def result(self, timeout_s: float | None = None, progress=None):
        """The call's return value (its exception raised here; :class:`ProcessDied` if the child
        died without answering, or ran longer than ``timeout_s`` and was killed). The child's
        progress lines go to ``progress``, as they come."""
        if self._read_fd is None:
            raise RuntimeError("this forked call has been answered or cancelled")
        read_fd, self._read_fd = self._read_fd, None
        buffer = bytearray()
        answer = None
        timed_out = False
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            while answer is None:
                if deadline is not None:
                    left = deadline - time.monotonic()
                    if left <= 0 or not select.select([read_fd], [], [], left)[0]:
                        timed_out = True
                        break
                chunk = os.read(read_fd, 1 << 20)
                if not chunk:
                    break
                buffer += chunk
                while answer is None and len(buffer) >= _LENGTH.size:
                    size = _LENGTH.unpack_from(buffer)[0]
                    if len(buffer) < _LENGTH.size + size:
                        break
                    message = bytes(buffer[_LENGTH.size:_LENGTH.size + size])
                    del buffer[:_LENGTH.size + size]
                    try:
                        kind, payload = pickle.loads(message)
                    except Exception as exc:  # noqa: BLE001 - an answer (an exception) that does not unpickle here
                        raise ProcessDied(f"the child's answer could not be read: {type(exc).__name__}: {exc}") \
                            from None
                    if kind == "progress":
                        if progress is not None:
                            progress(payload)
                    else:
                        answer = (kind, payload)
        finally:
            os.close(read_fd)
            if timed_out or answer is None:
                _kill(self.pid)
            _, status = os.waitpid(self.pid, 0)  # reaped on every path, Ctrl-C included
        if timed_out:
            raise ProcessDied(f"the child process ran longer than {timeout_s:g} s and was killed")
        exitcode = os.waitstatus_to_exitcode(status)
        if exitcode != 0 or answer is None:
            raise ProcessDied(describe_exit(exitcode))
        kind, payload = answer
        if kind == "error":
            raise payload
        return payload

    def cancel(self) -> None:
        """End the child if it has not answered yet (its answer is dropped), and reap it."""
        if self._read_fd is None:
            return
        os.close(self._read_fd)
        self._read_fd = None
        _kill(self.pid)
        os.waitpid(self.pid, 0)


def start_forked(func, with_progress: bool = False) -> ForkedCall:
    """``func()`` started in a forked child; :meth:`ForkedCall.result` brings back its answer.

    With ``with_progress``, ``func`` is called with ``progress=``, a callable whose lines reach
    the ``progress`` of :meth:`ForkedCall.result`. Check :func:`fork_available` first; raises
    :class:`ForkFailed` if the system refuses the fork.
    """
    read_fd, write_fd = os.pipe()
    try:
        pid = os.fork()
    except OSError as exc:  # EAGAIN, ENOMEM: no child, so no pipe either
        os.close(read_fd)
        os.close(write_fd)
        raise ForkFailed(f"cannot fork: {exc.strerror or exc}") from None
    if pid == 0:  # pragma: no cover - the child (coverage does not follow it)
        os.close(read_fd)
        _child(write_fd, func, with_progress)
    os.close(write_fd)
    return ForkedCall(pid, read_fd)


def call_forked(func, timeout_s: float | None = None):
    """``func()`` run in a forked child; its return value (which must pickle).

    An exception ``func`` raises is raised here. A child that dies without answering raises
    :class:`~pitchlab.execution.isolation.ProcessDied` (:func:`describe_exit`); one still running
    after ``timeout_s`` is killed, and ProcessDied says so. Check :func:`fork_available` first.

    Examples
    --------
    >>> call_forked(lambda: 6 * 7)
    42
    """
    return start_forked(func).result(timeout_s)


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
