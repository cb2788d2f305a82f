"""The one boundary between pitchlab and a user's controller code.

Everything pitchlab calls of a user's controller goes through here: loading its file or module
(:mod:`.loading`), ``design`` and ``from_dict`` (:class:`.kinds.UserKind`), ``build``, the block's
``reset``, ``bind`` and ``step`` (:func:`build_block`), and ``small_signal`` (:func:`small_signal`).
A failure of the user's code, whatever it raises (``SystemExit`` included: a user's
``sys.exit()`` is an error of that call, never pitchlab's exit), becomes one
:class:`UserCodeError`, a one-line :class:`~pitchlab.core.errors.PitchlabError` naming the
controller, the call and the exception. Only ``KeyboardInterrupt`` passes (Ctrl-C and SIGTERM
still stop pitchlab), and a :class:`~pitchlab.core.errors.PitchlabError` the user's code lets
through (pitchlab's own, e.g. from ``plant.pid_gains``) stays what it is.

What a caller does with it:

- loading and designing: refused in one line, exit 2, before anything is written;
- flying (:func:`pitchlab.flight.run.simulate`): the run ends with status ``error`` and the
  message (its history up to there kept); a block's output that is not a finite number is such
  a failure too;
- tuning: a candidate whose flight so ends costs what a failed flight costs, and the
  :attr:`UserCodeError.reason` is counted in the tuning's ``failed_candidates``;
- ``small_signal``: ``analyse`` refuses in one line; a margin-constrained tuning charges the
  candidate its cap.

Built-in kinds (``kind.source.origin == "pitchlab"``) are not wrapped: their blocks fly as they
are, so the loop pays nothing for them.
"""

from __future__ import annotations

import math

from pitchlab.core import user_code
from pitchlab.core.errors import PitchlabError

BUILTIN_ORIGIN = "pitchlab"


class UserCodeError(PitchlabError):
    """A user's controller code failed (module docstring).

    Attributes
    ----------
    reason : str
        A short key for counting (``step() raised RuntimeError``, ``step() gave a non-number``).
    """

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason

    def __reduce__(self):  # both arguments, so that it survives a pickle (a forked flight's answer)
        return type(self), (str(self), self.reason)


def is_user(kind) -> bool:
    """Whether ``kind`` is a user's (its code is called through this boundary)."""
    return getattr(getattr(kind, "source", None), "origin", BUILTIN_ORIGIN) != BUILTIN_ORIGIN


def _one_line(text: str, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 5] + " ..."


def failure(where: str, what: str, exc: BaseException) -> UserCodeError:
    """The :class:`UserCodeError` of ``exc`` raised by the user's ``what`` of controller ``where``."""
    return UserCodeError(_one_line(f"controller {where}: {what} failed: {describe(exc)}"),
                         f"{what} raised {type(exc).__name__}")


def describe(exc: BaseException) -> str:
    """``Type: message`` of ``exc``; a SystemExit says the controller's code called ``sys.exit()``."""
    return user_code.describe(exc, "the controller's")


def call(where: str, what: str, fn, *args):
    """``fn(*args)``, a user's ``what`` of controller ``where``, behind the boundary."""
    try:
        return fn(*args)
    except KeyboardInterrupt:
        raise
    except PitchlabError:
        raise
    except BaseException as exc:  # noqa: BLE001 - the user's code failed, SystemExit included
        raise failure(where, what, exc) from None


def where_of(kind) -> str:
    """How a message names ``kind``: its reference (the file or module and class), else its name."""
    return getattr(kind.source, "reference", None) or kind.name


def build_block(kind, spec):
    """``spec.build()``: as it is for a built-in kind; behind the boundary for a user's
    (:class:`CheckedBlock`)."""
    if not is_user(kind):
        return spec.build()
    where = where_of(kind)
    return CheckedBlock(call(where, "build()", spec.build), where)


class CheckedBlock:
    """A user's controller block behind the boundary: ``reset``, ``bind`` and ``step`` guarded,
    and ``step``'s output checked to be a finite number (UserCodeError otherwise)."""

    def __init__(self, block, where: str):
        self.block = block
        self.where = where
        self.output = 0.0
        if callable(getattr(block, "bind", None)):
            self.bind = self._bind
        self._step = call(where, "build()", getattr, block, "step")

    def reset(self) -> None:
        call(self.where, "reset()", self.block.reset)
        self.output = self._number(getattr(self.block, "output", 0.0), "reset()")

    def _bind(self, bus) -> None:
        call(self.where, "bind()", self.block.bind, bus)

    def _number(self, value, what: str) -> float:
        try:
            if math.isfinite(value):
                return float(value)
        except (TypeError, ValueError, OverflowError):
            pass
        raise UserCodeError(_one_line(f"controller {self.where}: {what} gave {value!r} (type "
                                      f"{type(value).__name__}), not a finite number of volts"),
                            f"{what} gave a non-number" if not isinstance(value, (int, float)) else
                            f"{what} gave a non-finite number")

    def step(self, dt: float, u: float) -> float:
        try:
            returned = self._step(dt, u)
            value = self.block.output
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - the user's code failed, SystemExit included
            raise failure(self.where, "step()", exc) from None
        # what it returns and its output (what the channel flies) must be finite numbers; for
        # finite floats, the common case, two comparisons
        if returned.__class__ is not float or returned - returned != 0.0:
            self._number(returned, "step()")
        if value.__class__ is not float or value - value != 0.0:
            value = self._number(value, "step() output")
        self.output = value
        return value


SMALL_SIGNAL_FIELDS = ("kp", "ki", "kd", "derivative_filter_s")


def small_signal(kind, spec):
    """``kind.small_signal(spec)``, behind the boundary for a user's kind: a raise, or a
    description whose gains are not finite numbers, is a UserCodeError naming the controller."""
    if not is_user(kind):
        return kind.small_signal(spec)
    where = where_of(kind)
    small = call(where, "small_signal()", kind.small_signal, spec)
    for name in SMALL_SIGNAL_FIELDS:
        value = getattr(small, name, None)
        try:
            finite = value is not None and not isinstance(value, bool) and math.isfinite(value)
        except (TypeError, ValueError, OverflowError):
            finite = False
        if not finite:
            raise UserCodeError(_one_line(f"controller {where}: small_signal() gave {name} = {value!r}, not a "
                                          "finite number"), "small_signal() gave a non-finite number")
    return small
