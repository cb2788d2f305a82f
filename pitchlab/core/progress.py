"""pitchlab's one progress convention, used by every command.

On a terminal (``stream.isatty()``) the progress is one line, rewritten in place with ``\\r``
(at most every :data:`TTY_INTERVAL_S`). In a log (not a terminal) it is plain lines: the first
of each stage, then at most one every :data:`LOG_INTERVAL_S`, and the last; never a ``\\r``.
A line says what is being done, how far (``n of N`` and a percentage when the total is known,
else ``n`` alone), and the time left (``ETA m:ss``) or, with no total, the time spent.

>>> import sys
>>> with ProgressLine(sys.stderr) as progress:
...     for i in range(1, 51):
...         progress.count("tune", i, 50, unit="iteration", detail=f"best cost {1 / i:.3g}")
"""

from __future__ import annotations

import math
import sys
import time
from typing import Callable

LOG_INTERVAL_S = 10.0
"""In a log, at most one progress line of a stage every this many seconds (and the last)."""
TTY_INTERVAL_S = 0.1
"""On a terminal, the line is rewritten at most this often (and at the end of a stage)."""


def format_duration(seconds: float) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour), ``-`` when not known."""
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return "-"
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def eta_s(elapsed_s: float, done: float, total: float) -> float:
    """Time left at the mean rate so far (nan before anything is done)."""
    if done <= 0 or total is None:
        return math.nan
    return elapsed_s / done * max(total - done, 0.0)


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


class ProgressLine:
    """Progress on ``stream`` (default stderr) by pitchlab's convention (see the module).

    :meth:`show` is the primitive (a stage and the text of its current state); :meth:`count`
    and :meth:`fraction` format the text with a total and an ETA; :meth:`note` writes a line
    that is always kept. :meth:`close` (or leaving the ``with`` block) ends the line on a
    terminal and writes the last state of the stage to a log if it was held back.
    """

    def __init__(self, stream=None, *, log_interval_s: float = LOG_INTERVAL_S,
                 tty_interval_s: float = TTY_INTERVAL_S, clock: Callable[[], float] = time.monotonic,
                 width: int = 78):
        self.stream = sys.stderr if stream is None else stream
        self.interactive = _isatty(self.stream)
        self.log_interval_s = log_interval_s
        self.tty_interval_s = tty_interval_s
        self.clock = clock
        self.width = width
        self._stage = None
        self._started = {}
        self._shown_at = -math.inf
        self._pending = None  # a log: the stage's latest text, not yet written
        self._on_line = False  # a terminal: a progress line is showing
        self._first = {}  # stage: (time, count) of its first count, the ETA's reference

    # -- the primitive -------------------------------------------------------------------------
    def show(self, stage: str, text: str, last: bool = False) -> None:
        """``text``: the current state of ``stage``; ``last``: the stage's final state."""
        now = self.clock()
        new_stage = stage != self._stage
        if new_stage:
            self._end_stage()
            self._stage = stage
            self._started.setdefault(stage, now)
        due = now - self._shown_at >= (self.tty_interval_s if self.interactive else self.log_interval_s)
        if not (new_stage or last or due):
            self._pending = text
            return
        self._shown_at = now
        self._pending = None
        if self.interactive:
            self.stream.write("\r" + text.ljust(self.width))
            self._on_line = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """A line that is always written and kept (a terminal's progress line ends first)."""
        self._end_stage()
        self._stage = None
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the current stage: its last state is kept (a terminal's line ends, a log gets it
        if it was held back)."""
        self._end_stage()
        self._stage = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:  # an error or Ctrl-C: its one line follows at once, the held-back state is dropped
            self._pending = None
            self.close()
        return False

    def _end_stage(self) -> None:
        if self._pending is not None and self._stage is not None:
            text, self._pending = self._pending, None
            if self.interactive:
                self.stream.write("\r" + text.ljust(self.width))
                self._on_line = True
            else:
                self.stream.write(text + "\n")
        if self._on_line:
            self.stream.write("\n")
            self._on_line = False
        self.stream.flush()

    # -- formatted -----------------------------------------------------------------------------
    def elapsed_s(self, stage: str) -> float:
        """Seconds since ``stage`` was first shown (0 if it was not)."""
        return self.clock() - self._started.get(stage, self.clock())

    def start(self, stage: str, text: str | None = None) -> None:
        """Begin ``stage`` now (its ETA counts from here), showing ``text`` (default ``stage ...``)."""
        self._started[stage] = self.clock()
        self.show(stage, text if text is not None else f"{stage} ...")

    def count(self, stage: str, done: int, total: int | None = None, unit: str = "", detail: str = "",
              eta: bool = True) -> None:
        """``stage: unit done of total (p %), detail, ETA m:ss``; with no total, ``unit done`` and
        the time spent, no percentage. The ETA is at the mean rate since the stage's first count
        (since its start while there is only one), so set-up before the first step does not
        count; ``eta=False`` for steps too unequal to estimate from (the time spent instead)."""
        now = self.clock()
        self._started.setdefault(stage, now)
        t0, n0 = self._first.setdefault(stage, (now, done))
        elapsed = self.elapsed_s(stage)
        what = f"{unit} {done}" if unit else f"{done}"
        if total and eta:
            head = f"{what} of {total} ({100.0 * done / total:.0f} %)"
            left = (eta_s(now - t0, done - n0, total - n0) if done > n0 else eta_s(elapsed, done, total))
            tail = f"ETA {format_duration(left)}"
        elif total:
            head, tail = f"{what} of {total}", f"{format_duration(elapsed)} elapsed"
        else:
            head, tail = what, f"{format_duration(elapsed)} elapsed"
        parts = [head] + ([detail] if detail else []) + [tail]
        self.show(stage, f"{stage}: {', '.join(parts)}", last=bool(total) and done >= total)

    def fraction(self, stage: str, fraction: float, detail: str = "") -> None:
        """``stage: p %, detail, ETA m:ss`` for a stage ``fraction`` (0 to 1) done."""
        self._started.setdefault(stage, self.clock())
        fraction = min(max(float(fraction), 0.0), 1.0) if math.isfinite(fraction) else 0.0
        eta = eta_s(self.elapsed_s(stage), fraction, 1.0)
        parts = [f"{100.0 * fraction:.0f} %"] + ([detail] if detail else []) + [f"ETA {format_duration(eta)}"]
        self.show(stage, f"{stage}: {', '.join(parts)}", last=fraction >= 1.0)
