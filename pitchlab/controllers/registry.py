"""The controller registry: every kind by name, built in or a user's.

Built-in kinds come from the ``KINDS`` tuple of every module of :mod:`pitchlab.controllers`
(adding one is a new module); each tunable one gets a tuned variant per optimiser of
:data:`pitchlab.optimisers.OPTIMISERS` and per tuning style of :data:`.styles.TUNING_STYLES`,
named ``KIND-OPTIMISER`` (fitted to a teacher's recording, the thesis appendix's method),
``KIND-OPTIMISER-flight`` (tuned by a flight cost) or ``KIND-OPTIMISER-robust`` (over a design set)
and flown from its artefact.
Users' kinds are named by reference (``module:Class``, ``file.py:Class``) or by an entry
point's name (:mod:`.loading`).
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from functools import lru_cache

from pitchlab.core.errors import PitchlabError
from pitchlab.controllers.kinds import GROUP_BASE, GROUP_OPTIMISED, THESIS_OPTIMISERS, ControllerKind, ControllerSource, TunedKind, UserKind
from pitchlab.controllers.styles import TUNING_STYLES
from pitchlab.controllers.loading import entry_point_kind, entry_point_names, is_reference, load_reference, loaded_kind
from pitchlab.optimisers import OPTIMISERS

PACKAGE = __name__.rpartition(".")[0]
PACKAGE_DIR = Path(__file__).resolve().parent
"""The controllers package, whose every module's ``KINDS`` are the built-in kinds."""


@lru_cache(maxsize=1)
def builtin_kinds() -> dict[str, ControllerKind]:
    """Every built-in kind by name, in listing order (the thesis's tables' order)."""
    found: list[ControllerKind] = []
    for info in pkgutil.iter_modules([str(PACKAGE_DIR)]):  # every module of this package, by name
        module = importlib.import_module(f"{PACKAGE}.{info.name}")
        found.extend(getattr(module, "KINDS", ()))
    found.sort(key=lambda k: (k.rank, k.name))
    kinds = {k.name: k for k in found}
    tunable = [k for k in found if k.tunable]
    family_rank = {}
    for k in tunable:
        family_rank.setdefault(k.family, k.rank)
    tuned = []
    for s, style in enumerate(TUNING_STYLES):  # the styles' table: fit, flight, robust
        for i, optimiser in enumerate(OPTIMISERS):
            for base in tunable:  # the thesis's Tables 5.1/5.2 order: by family, optimiser, variant
                key = (s, optimiser not in THESIS_OPTIMISERS, family_rank[base.family], i, base.rank)
                tuned.append((key, TunedKind(base, optimiser, style=style)))
    for n, (_, kind) in enumerate(sorted(tuned, key=lambda t: t[0])):
        kind.rank = 1000 + n
        kinds[kind.name] = kind
    return kinds


@lru_cache(maxsize=1)
def schemes() -> tuple:
    """The reference resolvers of every module's ``SCHEMES`` (``name -> kind or None``; the
    external controllers' ``exec:`` and ``tcp://``, :mod:`.external`)."""
    found = []
    for info in pkgutil.iter_modules([str(PACKAGE_DIR)]):
        found.extend(getattr(importlib.import_module(f"{PACKAGE}.{info.name}"), "SCHEMES", ()))
    return tuple(found)


def names(group: str | None = None) -> tuple[str, ...]:
    """The built-in kinds' names (of one ``group``, if given), in listing order."""
    return tuple(n for n, k in builtin_kinds().items() if group is None or k.group == group)


def controller_kind(name) -> ControllerKind:
    """The kind ``name`` names: a built-in or entry-point name, an external controller
    (``exec:COMMAND``, ``tcp://HOST:PORT``), ``module:Class``, ``file.py:Class``, a kind, or a
    user's controller class. PitchlabError (one line) otherwise."""
    if isinstance(name, ControllerKind):
        return name
    if isinstance(name, type):
        return UserKind(name, ControllerSource(f"module {name.__module__}:{name.__qualname__}", None,
                                               f"{name.__module__}:{name.__qualname__}"))
    if not isinstance(name, str) or not name.strip():
        raise PitchlabError(f"controller {name!r}: give a name ({', '.join(names())}) or module:Class / file.py:Class")
    name = name.strip()
    kinds = builtin_kinds()
    if name in kinds:
        return kinds[name]
    for scheme in schemes():
        kind = scheme(name)
        if kind is not None:
            return kind
    if is_reference(name):
        kind = load_reference(name)
        if kind.name in kinds:
            raise PitchlabError(f"controller {name!r}: its name {kind.name!r} is a built-in controller's; "
                                "give the class another name attribute")
        return kind
    kind = entry_point_kind(name)
    if kind is not None:
        return kind
    extra = entry_point_names()
    raise PitchlabError(f"unknown controller {name!r}; allowed: {', '.join(names() + extra)}, "
                        "a user's controller as package.module:Class or path/to/file.py:Class, "
                        "or an external one as exec:COMMAND or tcp://HOST:PORT")


def kind_of_spec(spec, fallback: str | None = None) -> ControllerKind:
    """The kind whose parameters ``spec`` is: a user's class by its type, a built-in by
    ``fallback`` (the settings' controller) when that kind's parameters are of ``spec``'s type.

    A loaded user's kind is found by its class first, without resolving ``fallback`` again: a
    worker that received a file-loaded controller's parameters (and its source text) needs no
    copy of the file."""
    user = loaded_kind(type(spec))
    if user is not None:
        return user
    if fallback is not None:
        kind = controller_kind(fallback)
        if isinstance(spec, kind.params_type) and kind.matches(spec):
            return kind
    for kind in builtin_kinds().values():
        if type(spec) is kind.params_type and kind.tuned_base() is None and kind.matches(spec):
            return kind
    cls = type(spec)
    return UserKind(cls, ControllerSource(f"module {cls.__module__}:{cls.__qualname__}", None,
                                          f"{cls.__module__}:{cls.__qualname__}"), strict=False)


def styled_variants() -> tuple[str, ...]:
    """The thesis's optimised variants in the other styles that ``--controllers all`` flies
    (:attr:`.styles.TuningStyle.in_all`: the flight-tuned ``KIND-OPTIMISER-flight``), in listing order."""
    return tuple(n for n, k in builtin_kinds().items()
                 if k.tuned_base() is not None and k.group != GROUP_OPTIMISED and k.style.in_all
                 and k.optimiser in THESIS_OPTIMISERS and k.tuned_base().group == GROUP_BASE)


def thesis_groups() -> dict[str, tuple[str, ...]]:
    """The ranking groups of the thesis's tables: base (Table 4.5) and optimised (5.1/5.2)."""
    return {GROUP_BASE: names(GROUP_BASE), GROUP_OPTIMISED: names(GROUP_OPTIMISED)}


def spec_from_dict(data: dict, kind: ControllerKind | None = None):
    """The parameters a JSON ``as_dict()`` came from: ``kind``'s, or the built-in kind whose
    parameter type its ``type`` names (ValueError if unusable)."""
    if kind is not None:
        return kind.from_dict(data)
    if not isinstance(data, dict):
        raise ValueError("controller parameters must be a JSON object")
    for k in builtin_kinds().values():
        if k.tuned_base() is None and k.reads_dict(data):
            return k.from_dict(data)
    raise ValueError(f"unknown controller type {data.get('type')!r}")
