"""Users' own controllers: loaded by reference, recorded by name, source and SHA-256.

Three ways in:

- ``package.module:Class``: an importable module;
- ``path/to/file.py:Class``: a file (relative to the working folder), loaded as a module of its
  own; its text travels with its parameters to worker processes (spawned locally or on a dask
  cluster), which need not share the disk, and is checked against its SHA-256 there;
- an entry point of the group ``pitchlab.controllers`` (its name is the controller's name).

Every failure is a one-line :class:`~pitchlab.core.errors.PitchlabError`: a file or module that does
not import, a missing class, a class without the protocol (:mod:`.kinds`).
"""

from __future__ import annotations

import copyreg
import hashlib
import importlib
import importlib.util
import re
import sys
import types
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.controllers.boundary import describe
from pitchlab.controllers.kinds import ControllerSource, UserKind

ENTRY_POINT_GROUP = "pitchlab.controllers"
_REFERENCE = re.compile(r"(?P<target>[^:]+):(?P<cls>[A-Za-z_][A-Za-z0-9_.]*)")
_loaded: dict = {}
"""Kinds loaded in this process, by (origin, sha256)."""


def is_reference(text: str) -> bool:
    """Whether ``text`` names a user's controller by module or file (``target:Class``)."""
    return isinstance(text, str) and _REFERENCE.fullmatch(text.strip()) is not None


def load_reference(text: str) -> UserKind:
    """The kind ``module:Class`` or ``file.py:Class`` names (PitchlabError, one line, if it cannot)."""
    m = _REFERENCE.fullmatch(text.strip())
    if m is None:
        raise PitchlabError(f"controller {text!r}: a user's controller is named package.module:Class or "
                            "path/to/file.py:Class")
    target, cls_name = m["target"], m["cls"]
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target)
        if not path.is_file():
            raise PitchlabError(f"controller {text!r}: file {path} does not exist")
        try:
            code = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise PitchlabError(f"controller {text!r}: cannot read {path}: {exc}") from None
        return kind_from_code(code, cls_name, f"file {target}:{cls_name}", text.strip())
    return _module_kind(target, cls_name, text.strip())


def _module_kind(module_name: str, cls_name: str, reference: str, origin: str | None = None) -> UserKind:
    try:
        module = importlib.import_module(module_name)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - any import failure is the user's input, SystemExit too
        raise PitchlabError(f"controller {reference!r}: module {module_name} does not import: "
                            f"{describe(exc)}") from None
    cls = _attribute(module, cls_name, reference)
    file = getattr(module, "__file__", None)
    digest = hashlib.sha256(Path(file).read_bytes()).hexdigest() if file and Path(file).is_file() else None
    key = (origin or f"module {module_name}:{cls_name}", digest)
    if key not in _loaded:
        _loaded[key] = UserKind(cls, ControllerSource(key[0], digest, reference))
    return _loaded[key]


def kind_from_code(code: str, cls_name: str, origin: str, reference: str) -> UserKind:
    """The kind class ``cls_name`` of source text ``code`` defines, loaded once per process as a
    module of its own (and made picklable by value of its parameters: :func:`_register_pickling`)."""
    digest = hashlib.sha256(code.encode()).hexdigest()
    key = (origin, digest)
    if key in _loaded:
        return _loaded[key]
    module_name = f"pitchlab_user_controller_{digest[:16]}"
    module = sys.modules.get(module_name)
    if module is None:
        module = types.ModuleType(module_name)
        module.__file__ = origin
        sys.modules[module_name] = module
        try:
            exec(compile(code, origin.split(" ", 1)[-1].rsplit(":", 1)[0], "exec"), module.__dict__)
        except BaseException as exc:  # noqa: BLE001 - any failure while importing is the user's input, SystemExit too
            del sys.modules[module_name]
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise PitchlabError(f"controller {reference!r}: the file does not import: "
                                f"{describe(exc)}") from None
    cls = _attribute(module, cls_name, reference)
    source = ControllerSource(origin, digest, reference, code)
    kind = UserKind(cls, source)
    _register_pickling(cls, source)
    _loaded[key] = kind
    return kind


def loaded_kind(cls: type) -> UserKind | None:
    """The kind this process has loaded whose parameter class is ``cls``, or None."""
    for kind in _loaded.values():
        if kind.params_type is cls:
            return kind
    return None


def _attribute(module, cls_name: str, reference: str) -> type:
    obj = module
    for part in cls_name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise PitchlabError(f"controller {reference!r}: {module.__name__ if hasattr(module, '__name__') else ''} "
                                f"has no {cls_name}")
    if not isinstance(obj, type):
        raise PitchlabError(f"controller {reference!r}: {cls_name} is not a class")
    return obj


def _register_pickling(cls: type, source: ControllerSource) -> None:
    """Instances of a file-loaded class pickle as (source, class name, ``as_dict()``), rebuilt by
    :func:`rebuild_user_spec` in the receiving process (a spawned worker cannot import the file's
    module by name)."""
    cls_name = source.reference.rsplit(":", 1)[1]

    def reduce(spec):
        return rebuild_user_spec, (source.origin, source.code, cls_name, source.reference, spec.as_dict())

    copyreg.pickle(cls, reduce)


def rebuild_user_spec(origin: str, code: str, cls_name: str, reference: str, data: dict):
    """The parameters ``data`` of the file-loaded class (the receiving side of :func:`_register_pickling`)."""
    kind = kind_from_code(code, cls_name, origin, reference)
    return kind.from_dict(data)


def entry_point_kind(name: str) -> UserKind | None:
    """The kind the entry point ``name`` of :data:`ENTRY_POINT_GROUP` names, or None."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            module_name, _, cls_name = ep.value.partition(":")
            return _module_kind(module_name.strip(), cls_name.strip(), ep.value,
                                origin=f"entry point {name} ({ep.value})")
    return None


def entry_point_names() -> tuple[str, ...]:
    """The names of the installed entry points of :data:`ENTRY_POINT_GROUP`."""
    from importlib.metadata import entry_points

    return tuple(sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)))
