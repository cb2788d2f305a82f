"""The one rule for names that become parts of file names.

A controller's, a plant's, an aircraft profile's or a design-set condition's name ends up in
output folder and file names: ``results/SCENARIO-CONTROLLER-PLANT``, a tuning's
``NAME.json`` and ``NAME_convergence.csv``, a campaign's ``runs/PLANT--CASE--CONTROLLER--...``.
So a name is data, checked where it is registered (:func:`check_name`), before anything flies:
letters, digits and ``_ . = + -`` (:data:`NAME_CHARS`), starting with a letter, digit or ``_``
(never ``.`` or ``-``: no hidden file, no option look-alike), no ``..``, at most
:data:`NAME_MAX` characters. No path separator can pass, so a name cannot lead a file out of its
folder.

Every shipped name follows it (``fuzzy-pid-pso-robust``, ``J3Cub``, ``step_80kcas``).
Free text that goes into a file name (a scenario's case, ``sweep_airspeed[vc=80]``) is slugged
instead (:func:`slug`: every run of other characters becomes ``_``).
"""

from __future__ import annotations

import re

from pitchlab.core.errors import PitchlabError

NAME_CHARS = "A-Za-z0-9_.=+-"
"""The characters of a name (a regular-expression class body)."""
NAME_MAX = 64
"""The longest name, in characters: a run id joins four names, and must stay well under the
255-byte file names of common file systems."""
NAME_PATTERN = rf"[A-Za-z0-9_][{NAME_CHARS}]{{0,{NAME_MAX - 1}}}"
ALLOWED = (f"letters, digits and _ . = + -, starting with a letter, digit or _, no '/', '\\' or '..', "
           f"at most {NAME_MAX} characters")
"""The rule in words, as refusals give it."""
_NAME = re.compile(NAME_PATTERN)


def is_name(name) -> bool:
    """Whether ``name`` is a string following the rule (module docstring)."""
    return isinstance(name, str) and _NAME.fullmatch(name) is not None and ".." not in name


def check_name(name, what: str) -> str:
    """``name``, if it follows the rule; else PitchlabError, one line, naming ``what`` (e.g.
    ``controller file x.py:C: C.name``) and the rule."""
    if not is_name(name):
        shown = repr(name) if not isinstance(name, str) or len(name) <= 80 else repr(name[:77] + "...")
        raise PitchlabError(f"{what} = {shown} is not a usable name (it becomes part of file names): {ALLOWED}")
    return name


def slug(text: str) -> str:
    """``text`` safe in a file name: every run of characters outside :data:`NAME_CHARS` becomes
    ``_``, and ``_`` is stripped from both ends."""
    return re.sub(rf"[^{NAME_CHARS}]+", "_", text).strip("_")


def is_plain_file_name(name) -> bool:
    """Whether ``name`` is one file name inside a folder: a non-empty string without a path
    separator, not ``.`` or ``..``, without a NUL."""
    return (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name and "\\" not in name
            and "\0" not in name)
