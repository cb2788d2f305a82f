"""One step run in a child process, so that a library's abort costs that step, not its caller.

JSBSim ends its process on a C++ exception it does not report (SIGABRT). pitchlab refuses every
way in it knows before JSBSim sees a file (docs/reliability.md); what is left is isolated: a
campaign's runs fly in worker processes, and its design step (the Ziegler-Nichols searches and
the controllers built from them) in one child process through :func:`call_isolated`. A child
that dies is reported as what killed it (:func:`describe_exit`).
"""

from __future__ import annotations

import multiprocessing
import signal

from pitchlab.core.blas import restore_environment, single_threaded_blas
from pitchlab.execution.context import quiet_signals


class ProcessDied(RuntimeError):
    """The child process ended without an answer; the message says how (:func:`describe_exit`)."""


def describe_exit(exitcode) -> str:
    """What a dead child's exit code (``multiprocessing``'s: minus the signal number when a
    signal ended it) says: SIGABRT is JSBSim aborting on a C++ exception it does not report."""
    if exitcode is None:
        return "no exit code"
    if exitcode == -signal.SIGABRT:
        return "JSBSim aborted the process (signal 6, SIGABRT: a C++ exception JSBSim does not report)"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown"
        return f"killed by signal {-exitcode} ({name})"
    return f"exit code {exitcode}"


def _child(conn, func, args, kwargs, forward_progress: bool) -> None:
    quiet_signals()  # the caller handles Ctrl-C and ends the child
    if forward_progress:
        kwargs = dict(kwargs, progress=lambda message: conn.send(("progress", message)))
    try:
        answer = ("result", func(*args, **kwargs))
    except Exception as exc:  # noqa: BLE001 - the caller re-raises it
        answer = ("error", exc)
    try:
        conn.send(answer)
    except Exception:  # noqa: BLE001 - an exception or result that does not pickle
        conn.send(("error", RuntimeError(f"{type(answer[1]).__name__}: {answer[1]}")))
    conn.close()


def call_isolated(func, *args, progress=None, **kwargs):
    """``func(*args, **kwargs)`` in a fresh (spawned) process, single-threaded BLAS; its return value.

    ``func`` must be importable by name (a module-level function) and its arguments and result
    picklable. ``progress``, if given, is passed to ``func`` as a keyword and its calls are
    forwarded to this process. An exception ``func`` raises is raised here; a child that dies
    raises :class:`ProcessDied` naming the cause.

    Examples
    --------
    >>> import math
    >>> call_isolated(math.hypot, 3.0, 4.0)
    5.0
    """
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(send, func, args, kwargs, progress is not None), daemon=True)
    saved = single_threaded_blas()
    try:
        process.start()
    finally:
        restore_environment(saved)
    send.close()
    answer = None
    try:
        while answer is None:
            try:
                kind, payload = receive.recv()
            except EOFError:
                break
            if kind == "progress":
                progress(payload)
            else:
                answer = (kind, payload)
        process.join()
    finally:
        if process.is_alive():
            process.terminate()
            process.join()
        receive.close()
    if answer is None:
        raise ProcessDied(describe_exit(process.exitcode))
    kind, payload = answer
    if kind == "error":
        raise payload
    return payload
