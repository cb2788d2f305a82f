"""Tuned-controller artefacts: JSON files that say which controller, how it was made, and its parameters.

An artefact holds ``controller`` (a CLI name such as ``fuzzy-pid-pso``), ``plant``,
``scenario``, ``optimiser``, ``objective``, ``seed``, the training and held-out seeds, the
controller's ``params`` (its ``as_dict()``), the optimiser ``history``, the costs before and
after tuning, the ``command`` that regenerates it, and ``pitchlab_version``. The shipped ones
live in ``artefacts/bench/CONTROLLER.json`` and ``artefacts/aircraft/PROFILE/CONTROLLER.json``
(one folder per aircraft profile: a controller tuned on one aircraft is not another's);
``pitchlab fly --params FILE`` flies any other.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.paths import project_root
from pitchlab.plants import plant_kind
from pitchlab.controllers.registry import builtin_kinds, controller_kind
from pitchlab.optimisers import OPTIMISERS
from pitchlab.controllers.styles import TUNING_STYLES

FORMAT = "pitchlab-artefact-1"
REQUIRED = ("format", "controller", "plant", "params")


def artefacts_dir(root: Path | None = None) -> Path:
    return (project_root() if root is None else root) / "artefacts"


def default_artefact_path(controller: str, plant: str, root: Path | None = None, scenario=None) -> Path:
    """Where the shipped artefact of ``controller`` on ``plant`` (and ``scenario``'s aircraft:
    ``artefacts/aircraft/PROFILE/``) lives."""
    return artefacts_dir(root) / plant_kind(plant).artefact_folder(scenario, root) / f"{controller}.json"


@dataclass(frozen=True)
class Artefact:
    """A loaded artefact: its JSON and the controller parameters it holds."""

    path: Path
    data: dict
    spec: object

    @property
    def controller(self) -> str:
        return self.data["controller"]


def _check_finite(value, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where} = {value} is not finite")
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}")
    if isinstance(value, list):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")


def load_artefact(path: Path, controller: str | None = None, plant: str | None = None, kind=None) -> Artefact:
    """Read and check an artefact; PitchlabError names the file and what is wrong.

    ``controller`` (and ``plant``, if given) must match the artefact's own: the kind's name, or
    one of its tuned variants' (``NAME-OPTIMISER``). ``kind`` (a
    :class:`~pitchlab.controllers.kinds.ControllerKind`, default the built-in one the artefact
    names) reads its parameters.
    """
    path = Path(path)
    if not path.is_file():
        hint = ""
        if controller is not None:
            hint = "; make it with 'pitchlab tune' (docs/assumptions.md, Controllers and tuning) or pass --params FILE"
        raise PitchlabError(f"artefact not found: {path}{hint}")
    try:
        data = json.loads(path.read_text(), parse_constant=lambda c: float(c))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PitchlabError(f"{path}: not valid JSON ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    if not isinstance(data, dict):
        raise PitchlabError(f"{path}: an artefact is a JSON object")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise PitchlabError(f"{path}: incomplete artefact, missing {', '.join(missing)}")
    if data["format"] != FORMAT:
        raise PitchlabError(f"{path}: format {data['format']!r}; expected {FORMAT!r}")
    user = kind is not None and kind.source.reference is not None
    if kind is None:
        if data["controller"] not in builtin_kinds():
            raise PitchlabError(f"{path}: unknown controller {data['controller']!r}; a user's controller's "
                                "artefact is flown with --controller module:Class or file.py:Class")
        kind = controller_kind(data["controller"])

    variants = {controller} | ({st.variant_name(controller, o) for o in OPTIMISERS for st in TUNING_STYLES}
                               if user else set())
    if controller is not None and data["controller"] not in variants:
        raise PitchlabError(f"{path}: artefact is for controller {data['controller']!r}, not {controller!r}")
    if plant is not None and data["plant"] != plant:
        raise PitchlabError(f"{path}: artefact was tuned on the {data['plant']}, not the {plant}")
    _check_objective(path, data, kind)
    try:
        _check_finite(data["params"], "params")
        _check_shape(data["params"])
        spec = kind.from_dict(data["params"])
    except (ValueError, TypeError, AttributeError, KeyError, IndexError) as exc:
        raise PitchlabError(f"{path}: bad parameters: {exc}") from None
    return Artefact(path, data, spec)


def _check_objective(path: Path, data: dict, kind) -> None:
    """PitchlabError unless a tuned variant's artefact was made under its style's objective: a
    flight-tuned artefact is never loaded as the fit-made variant of the same name, nor the other way.
    A hand-written artefact that records no objective claims none and is not checked."""
    style = getattr(kind, "style", None)
    if kind.tuned_base() is None or style is None or "objective" not in data:
        return
    made = data["objective"]
    if made not in style.objectives:
        other = [s for s in TUNING_STYLES if made in s.objectives]
        hint = (f" (its {other[0].key} style is {other[0].variant_name(kind.tuned_base().name, kind.optimiser)})"
                if other else "")
        raise PitchlabError(f"{path}: made under the {made!r} objective{hint}; {kind.name} is made under "
                            f"{' or '.join(repr(o) for o in style.objectives)}")


OBJECT_FIELDS = ("base", "fis", "reading")
"""Fields of a controller's ``params`` that are JSON objects whenever present."""


def _check_shape(params) -> None:
    """ValueError naming the field when ``params`` or one of :data:`OBJECT_FIELDS` is not a
    JSON object (a list, a number): the controllers' readers expect mappings there."""
    if not isinstance(params, dict):
        raise ValueError(f"params must be a JSON object, not {_json_kind(params)}")
    for name in OBJECT_FIELDS:
        if name in params and not isinstance(params[name], dict):
            raise ValueError(f"params.{name} must be a JSON object, not {_json_kind(params[name])}")


def _json_kind(value) -> str:
    return {list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)
