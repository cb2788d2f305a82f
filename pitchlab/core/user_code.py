"""Loading a user's class by reference, the one way for every kind that users extend
(controllers: :mod:`pitchlab.controllers.loading`; plants: :mod:`pitchlab.plants.loading`).

A reference is ``package.module:Class`` (an importable module) or ``path/to/file.py:Class`` (a
file, loaded as a module of its own, named by the digest of its text). Whatever the user's code
does while it loads, ``sys.exit()`` included, is a one-line :class:`PitchlabError` naming the
reference; only ``KeyboardInterrupt`` goes through.
"""

from __future__ import annotations

import hashlib
import importlib
import re
import sys
import types
from pathlib import Path

from pitchlab.core.errors import PitchlabError

REFERENCE = re.compile(r"(?P<target>[^:]+):(?P<cls>[A-Za-z_][A-Za-z0-9_.]*)")
"""``target:Class``: a module or a file, and a (dotted) class name in it."""


def is_reference(text) -> bool:
    """Whether ``text`` names a user's class by module or file (``target:Class``)."""
    return isinstance(text, str) and REFERENCE.fullmatch(text.strip()) is not None


def split_reference(text: str) -> tuple[str, str, bool] | None:
    """(target, class name, whether the target is a file) of a reference, or None if it is not one."""
    m = REFERENCE.fullmatch(text.strip()) if isinstance(text, str) else None
    if m is None:
        return None
    target = m["target"].strip()
    return target, m["cls"], target.endswith(".py") or "/" in target or "\\" in target


def describe(exc: BaseException, whose: str = "the user's") -> str:
    """``Type: message`` of ``exc``; a SystemExit says the code called ``sys.exit()``."""
    if isinstance(exc, SystemExit):
        return f"SystemExit({exc.code!r}): {whose} code called sys.exit()"
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def code_digest(code: str) -> str:
    """SHA-256 of a file's text: a file-loaded class's identity."""
    return hashlib.sha256(code.encode()).hexdigest()


def module_from_code(code: str, module_name: str, filename: str, failure: str, whose: str = "the user's"):
    """The module ``module_name`` made by running ``code`` once per process (kept in
    ``sys.modules``); PitchlabError ``failure + ": " + what happened`` if the code fails."""
    module = sys.modules.get(module_name)
    if module is not None:
        return module
    module = types.ModuleType(module_name)
    module.__file__ = filename
    sys.modules[module_name] = module
    try:
        exec(compile(code, filename, "exec"), module.__dict__)
    except KeyboardInterrupt:
        del sys.modules[module_name]
        raise
    except BaseException as exc:  # noqa: BLE001 - whatever the user's file does while it loads, SystemExit too
        del sys.modules[module_name]
        raise PitchlabError(f"{failure}: {describe(exc, whose)}") from None
    return module


def import_user_module(module_name: str, failure: str, whose: str = "the user's"):
    """``importlib.import_module(module_name)``; PitchlabError ``failure: what happened`` if it fails."""
    try:
        return importlib.import_module(module_name)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - any import failure is the user's input, SystemExit too
        raise PitchlabError(f"{failure}: {describe(exc, whose)}") from None


def class_in(module, cls_name: str, missing: str, not_a_class: str) -> type:
    """The (dotted) class ``cls_name`` of ``module``; PitchlabError ``missing`` or ``not_a_class``."""
    obj = module
    for part in cls_name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise PitchlabError(missing)
    if not isinstance(obj, type):
        raise PitchlabError(not_a_class)
    return obj


def read_user_file(path: Path, what: str) -> str:
    """The text of a user's file; PitchlabError ``what: cannot read PATH: why``."""
    try:
        return Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise PitchlabError(f"{what}: cannot read {path}: {exc}") from None
