"""A robust tuning's checkpoint: every generation's costs, so that a rerun of the same
command resumes the search exactly where it stopped.

``OUT/NAME_checkpoint.json`` holds the tuning's identity (what makes two commands the same
tuning: :func:`pitchlab.tuning.robust.tuning_identity`) and, per generation evaluated, the
SHA-256 of the positions the optimiser proposed, each candidate's relative cost per
condition and its cost, and, when the design set names margin or Level constraints, each
candidate's linear margins and Level (:class:`.margin_constraint.CandidateMargins`). It is rewritten atomically after every generation.

Resuming replays the search: the optimiser starts again from its seed and, for each
generation the checkpoint holds, is given the stored costs instead of flying (after checking
that it proposed the very positions recorded); the optimisers draw every random number from
their seed in a fixed order and depend on nothing else but the costs, so the replayed search
is the interrupted one, bit for bit, and it goes on from the first generation not stored.
A checkpoint of another command (another identity) is refused, naming the first difference.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from pitchlab.core.errors import PitchlabError
from pitchlab.core.files import write_json

FORMAT = "pitchlab-tune-checkpoint-1"


def checkpoint_name(name: str) -> str:
    """The checkpoint file of a tuning called ``name``."""
    return f"{name}_checkpoint.json"


def positions_digest(positions) -> str:
    """SHA-256 of a generation's positions (float64, C order)."""
    return hashlib.sha256(np.ascontiguousarray(np.asarray(positions, dtype=np.float64)).tobytes()).hexdigest()


def _num(value: float):
    return float(value) if math.isfinite(value) else None


def _back(value) -> float:
    return math.inf if value is None else float(value)


def first_difference(held, asked, where: str = "") -> str:
    """The first key (dotted path) at which two JSON values differ, with both values."""
    if isinstance(held, dict) and isinstance(asked, dict):
        for key in sorted(set(held) | set(asked)):
            if held.get(key) != asked.get(key):
                return first_difference(held.get(key), asked.get(key), f"{where}.{key}" if where else key)
    if isinstance(held, list) and isinstance(asked, list) and len(held) == len(asked):
        for i, (a, b) in enumerate(zip(held, asked)):
            if a != b:
                return first_difference(a, b, f"{where}[{i}]")
    return f"{where or 'identity'} differs: checkpoint {_short(held)}, this command {_short(asked)}"


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_cost(value) -> bool:
    """A stored cost: a real number (not a bool) or null (a non-finite cost)."""
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value))


def _shape_problem(generations) -> str | None:
    """What is wrong with a checkpoint's ``generations`` (None: the shape :meth:`Checkpoint.add`
    writes), checked whole before any of it is used."""
    if not isinstance(generations, list):
        return "generations is not a list"
    size = None
    for k, record in enumerate(generations):
        where = f"generation {k}"
        if not isinstance(record, dict):
            return f"{where} is not a table"
        if record.get("generation") != k or isinstance(record.get("generation"), bool):
            return f"{where} is numbered {record.get('generation')!r}"
        digest = record.get("positions_sha256")
        if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
            return f"{where}: positions_sha256 is not a SHA-256"
        costs = record.get("costs")
        if not isinstance(costs, list) or not costs or not all(_is_cost(c) for c in costs):
            return f"{where}: costs is not a non-empty list of numbers"
        if size is not None and len(costs) != size:
            return f"{where}: {len(costs)} costs where the first generation has {size}"
        size = len(costs)
        rows = record.get("condition_costs")
        if not isinstance(rows, list) or len(rows) != len(costs) or not all(
                r is None or (isinstance(r, list) and all(_is_cost(v) for v in r)) for r in rows):
            return f"{where}: condition_costs is not one list of numbers (or null) per candidate"
        margins = record.get("margins")
        if margins is not None and (not isinstance(margins, list) or len(margins) != len(costs)
                                    or not all(m is None or isinstance(m, dict) for m in margins)):
            return f"{where}: margins is not one table (or null) per candidate"
    return None


class Checkpoint:
    """The checkpoint file at ``path`` for a tuning of ``identity`` (module docstring); ``path``
    None keeps it in memory only."""

    def __init__(self, path: Path | None, identity: dict):
        self.path = None if path is None else Path(path)
        self.identity = json.loads(json.dumps(identity))  # as the file will hold it (tuples as lists)
        self.generations: list[dict] = []

    def load(self) -> "Checkpoint":
        """Read the generations of an existing checkpoint of this identity (none if there is no
        file); PitchlabError for a damaged file or another command's checkpoint."""
        if self.path is None or not self.path.exists():
            return self
        try:
            held = json.loads(self.path.read_text())
        except (OSError, ValueError) as exc:
            raise PitchlabError(f"{self.path}: not a tuning checkpoint ({exc}); remove it or choose another "
                                "--out") from None
        if not isinstance(held, dict) or held.get("format") != FORMAT:
            raise PitchlabError(f"{self.path}: not a pitchlab tuning checkpoint; remove it or choose another --out")
        if held.get("identity") != self.identity:
            what = first_difference(held.get("identity"), self.identity)
            raise PitchlabError(f"{self.path} is the checkpoint of a different command ({what}); rerun that "
                                "command to resume it, or choose another --out")
        generations = held.get("generations", [])
        problem = _shape_problem(generations)
        if problem is not None:
            raise PitchlabError(f"{self.path}: a damaged tuning checkpoint ({problem}); remove it to start over, "
                                "or choose another --out")
        self.generations = list(generations)
        return self

    def stored(self, generation: int, positions) -> list[float] | None:
        """The costs of ``generation`` if held (PitchlabError if it held other positions)."""
        if generation >= len(self.generations):
            return None
        record = self.generations[generation]
        if record["positions_sha256"] != positions_digest(positions):
            raise PitchlabError(f"{self.path}: generation {generation} was evaluated at other positions than "
                                "this search proposes; the checkpoint does not belong to this code, remove it")
        return [_back(c) for c in record["costs"]]

    def add(self, generation: int, positions, costs, condition_costs, margins=None) -> None:
        """Record a generation and rewrite the file (atomically). ``margins``: per candidate, a
        JSON-ready dict or None; recorded when any is given."""
        if generation != len(self.generations):
            raise ValueError(f"generation {generation} recorded after {len(self.generations)}")
        record = {"generation": generation, "positions_sha256": positions_digest(positions),
                  "costs": [_num(c) for c in costs],
                  "condition_costs": [None if r is None else [_num(v) for v in r] for r in condition_costs]}
        if margins is not None and any(m is not None for m in margins):
            record["margins"] = list(margins)
        self.generations.append(record)
        self.save()

    def save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_json(self.path, {"format": FORMAT, "identity": self.identity, "generations": self.generations})
