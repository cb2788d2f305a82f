"""Strict, total reading of TOML values: one checker for every number, string, list and table
pitchlab reads from a TOML file (aircraft profiles, sweeps, design sets).

TOML gives Python values of several types where a field means one: an integer of any size (a
400-digit one overflows ``float()`` and ``math.isfinite``), a bool (an int to Python, never a
number here), a list where a scalar belongs, a table where a value belongs, ``inf`` and
``nan``. :class:`TomlValues` accepts exactly what a field allows and refuses anything else with
a :class:`~pitchlab.core.errors.PitchlabError` of one line naming the file, the dotted field,
the value (shortened) and what is allowed::

    FILE: field elevator.area_m2 = 1000...000 (401 digits) is outside [0.05, 10] m^2
    FILE: condition 'a': field weight = True must be a positive finite number

:func:`read_toml` parses a file the same way: a missing file, a folder, bytes that are not
UTF-8, malformed TOML, an integer too long to convert and nesting too deep are each one line.
Standard library only (the core layer).
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import NoReturn

from pitchlab.core.errors import PitchlabError

_SHOWN_CHARS = 60
"""A refused value is shown in at most about this many characters."""


def shown(value) -> str:
    """``value`` for a one-line refusal: its repr, shortened (an integer of many digits by its
    digit count, never converted whole: Python refuses str() past 4300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        digits = int(value.bit_length() * math.log10(2)) + 1
        if value.bit_length() < 10000:
            text = str(abs(value))
            digits = len(text)
            head, tail = text[:4], text[-3:]
        else:
            head, tail = "", ""
        sign = "-" if value < 0 else ""
        return f"{sign}{head}...{tail} ({'about ' if not head else ''}{digits} digits)"
    text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= _SHOWN_CHARS else text[:_SHOWN_CHARS - 4] + " ..."


def _interval(low, high, unit: str, open_low: bool) -> str:
    unit = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"{'(' if open_low else '['}{low:g}, {high:g}]{unit}"
    if low is not None:
        return f"{'> ' if open_low else '>= '}{low:g}{unit}"
    return f"<= {high:g}{unit}"


def read_toml(path: Path, what: str = "TOML file") -> dict:
    """The parsed TOML file ``path`` (``what`` names it in a refusal), or PitchlabError (one
    line): not found, a folder, not UTF-8, malformed, an integer too long, nested too deep."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PitchlabError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise PitchlabError(f"{what} {path} is a folder, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise PitchlabError(f"{path}: malformed TOML: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:  # unreadable (permissions, a device): the input, not the output, is at fault
        raise PitchlabError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PitchlabError(f"{path}: malformed TOML: {' '.join(str(exc).split())}") from None
    except ValueError as exc:  # an integer of more than sys.get_int_max_str_digits() digits
        raise PitchlabError(f"{path}: malformed TOML: {' '.join(str(exc).split())[:200]}") from None
    except RecursionError:
        raise PitchlabError(f"{path}: malformed TOML: arrays or tables nested too deeply") from None


class TomlValues:
    """Checks of the values of one TOML file; ``where`` (the file, and any context such as a
    condition's name) leads every refusal: ``WHERE: field DOTTED ...``.

    Every method takes the value as read (None when the key is absent) and its dotted field
    name, and returns it as the field means it (a float, an int, a str...) or raises."""

    def __init__(self, where):
        self.where = str(where)

    def at(self, context: str) -> "TomlValues":
        """A checker whose refusals read ``WHERE: CONTEXT: field ...``."""
        return TomlValues(f"{self.where}: {context}")

    def refuse(self, field: str, text: str) -> NoReturn:
        """PitchlabError ``WHERE: field FIELD TEXT``."""
        raise PitchlabError(f"{self.where}: field {field} {text}")

    def _must(self, field: str, value, allowed: str) -> NoReturn:
        self.refuse(field, f"= {shown(value)} must be {allowed}")

    # -- numbers ------------------------------------------------------------------------------

    def number(self, value, field: str, *, low: float | None = None, high: float | None = None, unit: str = "",
               open_low: bool = False, allowed: str | None = None) -> float:
        """A finite number (an int of any size or a float; not a bool, a string, a list or a
        table) in [low, high] (``open_low``: above low), as a float.

        ``allowed`` words what is allowed for every refusal; without it the range is given."""
        bounded = low is not None or high is not None
        what = allowed or ("a finite number" + (f" in {_interval(low, high, unit, open_low)}" if bounded else ""))
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self._must(field, value, what)
        if isinstance(value, float) and not math.isfinite(value):
            self._must(field, value, what)
        # exact comparisons: an int of any size against the float bounds, never converted first
        if (low is not None and (value < low or (open_low and value == low))) or (high is not None and value > high):
            if allowed is not None:
                self._must(field, value, allowed)
            self.refuse(field, f"= {shown(value)} is outside {_interval(low, high, unit, open_low)}")
        try:
            return float(value)
        except OverflowError:
            self._must(field, value, f"{what} (it is too large for a float)")

    def integer(self, value, field: str, *, low: int | None = None, high: int | None = None,
                allowed: str | None = None) -> int:
        """A whole number (an int, not a bool or a float) in [low, high]."""
        what = allowed or ("a whole number" + (f" {_interval(low, high, '', False)}" if low is not None
                                               or high is not None else ""))
        if isinstance(value, bool) or not isinstance(value, int):
            self._must(field, value, what)
        if (low is not None and value < low) or (high is not None and value > high):
            self._must(field, value, what)
        return int(value)

    def choice(self, value, field: str, choices, allowed: str | None = None):
        """One of ``choices`` (compared only once the value is of a choice's type: a list or a
        table is never hashed, ``True`` never equals ``1``)."""
        choices = tuple(choices)
        types = {type(c) for c in choices}
        if type(value) not in types or value not in choices:
            self._must(field, value, allowed or "one of " + ", ".join(str(c) for c in choices))
        return value

    # -- strings, lists, tables ---------------------------------------------------------------

    def string(self, value, field: str, *, pattern: str | None = None, allowed: str = "a string",
               blank: bool = False) -> str:
        """A string (not blank, unless ``blank``) matching ``pattern`` if given."""
        if not isinstance(value, str) or (not blank and not value.strip()):
            self._must(field, value, allowed)
        if pattern is not None and not re.fullmatch(pattern, value):
            self._must(field, value, allowed)
        return value

    def strings(self, value, field: str, *, pattern: str | None = None,
                allowed: str = "a list of strings") -> tuple:
        """A list of strings (each matching ``pattern`` if given)."""
        if not isinstance(value, list):
            self._must(field, value, allowed)
        for item in value:
            if not isinstance(item, str) or (pattern is not None and not re.fullmatch(pattern, item)):
                self._must(field, value, allowed)
        return tuple(value)

    def numbers(self, value, field: str, *, length: int | None = None, non_empty: bool = True,
                allowed: str | None = None, **bounds) -> tuple:
        """A list of finite numbers (each as :meth:`number` checks it with ``bounds``, named
        ``field[i]``, 1-based, in a refusal), as floats; ``length``: exactly that many;
        ``allowed`` words the list."""
        what = allowed or ("a list of " + (f"{length} " if length else "") + "finite numbers")
        if not isinstance(value, list) or (non_empty and not value) or (length is not None and len(value) != length):
            self._must(field, value, what)
        return tuple(self.number(v, f"{field}[{i + 1}]", **bounds) for i, v in enumerate(value))

    def table(self, value, field: str, *, allowed: str = "a table") -> dict:
        """A table (a dict), not a value or a list."""
        if not isinstance(value, dict):
            self._must(field, value, allowed)
        return value

    def keys(self, table: dict, allowed, field: str = "") -> None:
        """Refuse the first key of ``table`` not in ``allowed`` (naming what is)."""
        unknown = sorted(set(table) - set(allowed))
        if unknown:
            name = f"{field}.{unknown[0]}" if field else unknown[0]
            where = f" in [{field}]" if field else ""
            self.refuse(name, f"is not known; allowed{where}: {', '.join(sorted(allowed))}")
