"""Untuned designs cached by content: a Ziegler-Nichols search is flown once per input.

The search (:func:`pitchlab.design.ultimate_gain.aircraft_ultimate_gain`) is the costly part of
an untuned design: a hundred or more probe flights. Its result, the ultimate gain and period
and every trial, is kept in the user's cache folder (:func:`pitchlab.core.cache.cache_dir`),
``designs/ultimate-gain-KEY.json``, under a key that covers every input the search reads:

- the plant, the aircraft profile and the digest of its files (the plant kind's
  ``model_digest``), the condition (initial conditions, their overrides, the scenario's initial
  property values, frame step, start, initial altitude);
- the probe's settings and the drive's output limit;
- the digest of the code the search can run (``pitchlab/design`` and every layer below it:
  the layers contract lets a design import nothing else), the library versions and pitchlab's
  version.

An entry is trusted only if it is a JSON object of this format, holds exactly the key asked
for, and its SHA-256 matches its content; anything else (bad JSON, another key, a digest
mismatch, a value that is not a result) is rebuilt and written over. Writes are atomic
(:func:`pitchlab.core.files.atomic_write`); a cache folder that cannot be written is skipped.
Only built-in plant kinds are cached (a user's plant's code is not in the digest).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from functools import lru_cache

from pitchlab import __version__
from pitchlab.controllers.ziegler_nichols import UltimateGain
from pitchlab.core.cache import cache_dir
from pitchlab.core.files import atomic_write
from pitchlab.core.identity import PACKAGE_DIR, library_versions, tree_digest
from pitchlab.plants import PLANTS, plant_kind

FORMAT = "pitchlab-design-cache-1"
DESIGN_LAYERS = ("design", "flight", "plants", "controllers", "gyro", "optimisers", "blocks", "execution", "core")
"""The package folders a design's result can depend on: the design layer and those below it."""


@lru_cache(maxsize=1)
def design_code_digest() -> str:
    """SHA-256 over the ``*.py`` files of :data:`DESIGN_LAYERS` (names and bytes)."""
    h = hashlib.sha256()
    for folder in DESIGN_LAYERS:
        h.update(folder.encode() + b"\0" + tree_digest(PACKAGE_DIR / folder, "*.py").encode() + b"\0")
    return h.hexdigest()


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)


def ultimate_gain_key(scenario, settings, drive_limit_v: float, probe: dict, root=None) -> dict | None:
    """Everything :func:`~pitchlab.design.ultimate_gain.aircraft_ultimate_gain` reads, JSON-ready;
    None where the design is not cached (a user's plant kind)."""
    if settings.plant not in PLANTS:
        return None
    kind = plant_kind(settings.plant)
    condition = {"aircraft": scenario.aircraft, "initialize": scenario.initialize,
                 "ic_overrides": [[k, v] for k, v in scenario.ic_overrides],
                 "initial": dict(sorted(scenario.initial.items())), "dt_s": scenario.dt_s,
                 "start_s": scenario.start_s, "initial_altitude_m": scenario.initial_altitude_m}
    return {"search": "ziegler-nichols ultimate gain", "plant": settings.plant,
            "model_sha256": kind.model_digest(scenario, root), "condition": condition,
            "settings": asdict(settings), "drive_limit_v": drive_limit_v, "probe": probe,
            "code_sha256": design_code_digest(), "libraries": library_versions(), "pitchlab_version": __version__}


def _encode(result: UltimateGain) -> dict:
    return {"ku": result.ku, "pu_s": result.pu_s, "trials": [list(t) for t in result.trials]}


def _decode(value) -> UltimateGain | None:
    """The result an entry's value holds, or None if it is not one."""
    try:
        ku, pu_s, trials = float(value["ku"]), float(value["pu_s"]), value["trials"]
        trials = tuple((float(k), float(g), float(p)) for k, g, p in trials)
    except (KeyError, TypeError, ValueError):
        return None
    if not (math.isfinite(ku) and ku > 0 and math.isfinite(pu_s) and pu_s > 0):
        return None
    return UltimateGain(ku, pu_s, trials)


def _read(path, key: dict) -> UltimateGain | None:
    try:
        entry = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("format") != FORMAT:
        return None
    body = {"key": entry.get("key"), "value": entry.get("value")}
    if body["key"] != json.loads(_canonical(key)) or entry.get("sha256") != hashlib.sha256(
            _canonical(body).encode()).hexdigest():
        return None
    return _decode(body["value"])


def cached_ultimate_gain(key: dict | None, search) -> UltimateGain:
    """``search()``'s result for ``key``: the cache's entry if it is sound, else ``search()`` run
    and its result written (no cache folder, or ``key`` None: ``search()`` only)."""
    folder = cache_dir()
    if folder is None or key is None:
        return search()
    digest = hashlib.sha256(_canonical(key).encode()).hexdigest()
    path = folder / "designs" / f"ultimate-gain-{digest[:40]}.json"
    found = _read(path, key)
    if found is not None:
        return found
    result = search()
    body = {"key": json.loads(_canonical(key)), "value": _encode(result)}
    entry = {"format": FORMAT, **body, "sha256": hashlib.sha256(_canonical(body).encode()).hexdigest()}
    text = json.dumps(entry, indent=1, allow_nan=True) + "\n"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda tmp: tmp.write_text(text))
    except OSError:  # a read-only or full cache folder: the design stands, uncached
        pass
    return result
