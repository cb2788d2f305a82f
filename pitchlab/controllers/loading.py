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
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.user_code import (class_in, code_digest, import_user_module, is_reference,  # noqa: F401 - is_reference re-exported
                                     module_from_code, read_user_file, split_reference)
from pitchlab.controllers.kinds import ControllerSource, UserKind

ENTRY_POINT_GROUP = "pitchlab.controllers"
WHOSE = "the controller's"
"""Whose code a failure names (:func:`pitchlab.core.user_code.describe`)."""
_loaded: dict = {}
"""Kinds loaded in this process, by (origin, sha256)."""


def load_reference(text: str) -> UserKind:
    """The kind ``module:Class`` or ``file.py:Class`` names (PitchlabError, one line, if it cannot)."""
    parts = split_reference(text)
    if parts is None:
        raise PitchlabError(f"controller {text!r}: a user's controller is named package.module:Class or "
                            "path/to/file.py:Class")
    target, cls_name, is_file = parts
    if is_file:
        path = Path(target)
        if not path.is_file():
            raise PitchlabError(f"controller {text!r}: file {path} does not exist")
        code = read_user_file(path, f"controller {text!r}")
        return kind_from_code(code, cls_name, f"file {target}:{cls_name}", text.strip())
    return _module_kind(target, cls_name, text.strip())


def _module_kind(module_name: str, cls_name: str, reference: str, origin: str | None = None) -> UserKind:
    module = import_user_module(module_name, f"controller {reference!r}: module {module_name} does not import",
                                WHOSE)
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
    digest = code_digest(code)
    key = (origin, digest)
    if key in _loaded:
        return _loaded[key]
    # a module (so a class) per file and text: two files of the same text are two kinds, each with its origin
    module_name = f"pitchlab_user_controller_{code_digest(origin + chr(0) + code)[:16]}"
    module = module_from_code(code, module_name, origin.split(" ", 1)[-1].rsplit(":", 1)[0],
                              f"controller {reference!r}: the file does not import", WHOSE)
    module.__file__ = origin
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
    return class_in(module, cls_name, f"controller {reference!r}: {getattr(module, '__name__', '')} has no {cls_name}",
                    f"controller {reference!r}: {cls_name} is not a class")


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
