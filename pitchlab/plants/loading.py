"""Users' own plants: a plant kind (:class:`pitchlab.plants.base.PlantKind`) loaded by reference.

Three ways in, as for a user's controller (:mod:`pitchlab.controllers.loading`):

- ``package.module:Class``: an importable module;
- ``path/to/file.py:Class``: a file (relative to the working folder), loaded as a module of its own;
- an entry point of the group ``pitchlab.plants`` (its name is the plant's name).

``Class`` is instantiated without arguments; the instance is the plant kind. The reference string
itself is what a run's settings hold (``RunSettings.plant``): every process (a campaign's spawned
workers too) resolves it again through :func:`pitchlab.plants.plant_kind`, so a file-loaded plant
must be readable where the workers run (the same working folder, on the same disk).

Every failure is a one-line :class:`~pitchlab.core.errors.PitchlabError`: a file or module that does
not import, a missing class, a class that does not instantiate or lacks the protocol.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import check_name
from pitchlab.core.user_code import (class_in, code_digest, describe, import_user_module, is_reference,  # noqa: F401 - is_reference re-exported
                                     module_from_code, read_user_file, split_reference)

ENTRY_POINT_GROUP = "pitchlab.plants"
WHOSE = "the plant's"
"""Whose code a failure names (:func:`pitchlab.core.user_code.describe`)."""
ALLOWED = "a user's plant is named package.module:Class or path/to/file.py:Class, a class implementing " \
          "pitchlab.plants.base.PlantKind"
REQUIRED_ATTRIBUTES = ("name", "needs_models", "default_placement", "extra_columns", "column_places",
                       "plot_panels", "has_aircraft")
REQUIRED_METHODS = ("build", "servo_and_load", "servo_params", "drive_output_limit_v", "untuned_gains",
                    "check_scenario", "model_digest", "linear_airframe", "artefact_folder", "artefact_tags")
"""What :class:`~pitchlab.plants.base.PlantKind` asks of a kind (``on_aircraft`` too where ``has_aircraft``)."""
_loaded: dict = {}
"""Kinds loaded in this process, by (origin, sha256)."""


def canonical_reference(text: str) -> str:
    """``text`` with a file's path made absolute (what another process, in another folder, loads)."""
    target, cls_name, is_file = split_reference(text)
    return f"{Path(target).resolve()}:{cls_name}" if is_file else text.strip()


def load_reference(text: str, reserved=()):
    """The kind ``module:Class`` or ``file.py:Class`` names (PitchlabError, one line, if it cannot).
    ``reserved``: the registry's names, which a user's kind may not take."""
    parts = split_reference(text)
    if parts is None:
        raise PitchlabError(f"plant {text!r}: {ALLOWED}")
    target, cls_name, is_file = parts
    reference = text.strip()
    if is_file:
        path = Path(target)
        if not path.is_file():
            raise PitchlabError(f"plant {reference!r}: file {path} does not exist; {ALLOWED}")
        return _code_kind(read_user_file(path, f"plant {reference!r}"), path, cls_name, reference, reserved)
    return _module_kind(target, cls_name, reference, reserved)


def _code_kind(code: str, path: Path, cls_name: str, reference: str, reserved):
    digest = code_digest(code)
    key = (f"file {path.resolve()}:{cls_name}", digest)
    if key in _loaded:
        return _loaded[key]
    module = module_from_code(code, f"pitchlab_user_plant_{digest[:16]}", str(path.resolve()),
                              f"plant {reference!r}: file {path} does not import", WHOSE)
    _loaded[key] = _instantiate(_attribute(module, cls_name, reference), reference, reserved)
    return _loaded[key]


def _module_kind(module_name: str, cls_name: str, reference: str, reserved):
    module = import_user_module(module_name, f"plant {reference!r}: module {module_name} does not import",
                                "the plant's")
    key = (f"module {module_name}:{cls_name}", None)
    if key not in _loaded:
        _loaded[key] = _instantiate(_attribute(module, cls_name, reference), reference, reserved)
    return _loaded[key]


def _attribute(module, cls_name: str, reference: str) -> type:
    return class_in(module, cls_name, f"plant {reference!r}: {reference.rsplit(':', 1)[0]} has no class {cls_name}",
                    f"plant {reference!r}: {cls_name} is not a class; {ALLOWED}")


def _instantiate(cls: type, reference: str, reserved):
    try:
        kind = cls()
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - the user's class, SystemExit too
        raise PitchlabError(f"plant {reference!r}: {cls.__name__}() fails: {describe(exc, WHOSE)}") from None
    check_kind(kind, reference, reserved)
    return kind


def check_kind(kind, reference: str, reserved=()) -> None:
    """PitchlabError (one line) unless ``kind`` offers :class:`~pitchlab.plants.base.PlantKind`."""
    cls_name = type(kind).__name__
    missing = [a for a in REQUIRED_ATTRIBUTES if not hasattr(kind, a)]
    missing += [m for m in REQUIRED_METHODS if not callable(getattr(kind, m, None))]
    if getattr(kind, "has_aircraft", False) and not callable(getattr(kind, "on_aircraft", None)):
        missing.append("on_aircraft")
    if missing:
        raise PitchlabError(f"plant {reference!r}: {cls_name} lacks {', '.join(missing)} "
                            "(a plant kind implements pitchlab.plants.base.PlantKind)")
    name = check_name(kind.name, f"plant {reference!r}: {cls_name}.name")
    if name in reserved:
        raise PitchlabError(f"plant {reference!r}: {cls_name}.name = {name!r} is taken by a built-in plant; "
                            f"choose another than {', '.join(reserved)}")
    if kind.default_placement not in ("feedback", "reference"):
        raise PitchlabError(f"plant {reference!r}: {cls_name}.default_placement = {kind.default_placement!r}; "
                            "allowed: feedback, reference")


def entry_point_kind(name: str, reserved=()):
    """The kind the entry point ``name`` of :data:`ENTRY_POINT_GROUP` names, or None."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            module_name, _, cls_name = ep.value.partition(":")
            return _module_kind(module_name.strip(), cls_name.strip(), ep.value, reserved)
    return None
