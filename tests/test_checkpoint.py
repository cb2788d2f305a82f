"""A tuning checkpoint is validated whole before it is used: every damaged shape is refused in
one line naming the file (issue 21, D4), and what Checkpoint.add wrote loads back as written."""

import json
import math

import numpy as np
import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.tuning.checkpoint import Checkpoint

IDENTITY = {"controller": "fuzzy-pi", "seed": 1}


def _written(tmp_path):
    path = tmp_path / "t_checkpoint.json"
    cp = Checkpoint(path, IDENTITY)
    positions = np.array([[1.0, 2.0], [3.0, 4.0]])
    cp.add(0, positions, [1.5, math.inf], [[1.0, 2.0], None], margins=[{"gm_db": 3.0}, None])
    cp.add(1, positions * 2, [0.5, 0.25], [[0.5], [0.25]])
    return path, positions


def test_what_add_wrote_loads_back_with_its_costs(tmp_path):
    path, positions = _written(tmp_path)
    again = Checkpoint(path, IDENTITY).load()
    assert again.stored(0, positions) == [1.5, math.inf]
    assert again.stored(1, positions * 2) == [0.5, 0.25]
    assert again.stored(2, positions) is None


@pytest.mark.parametrize("damage, reason", [
    (lambda d: d.update(generations={"0": {}}), "generations is not a list"),
    (lambda d: d["generations"].__setitem__(0, [1, 2]), "generation 0 is not a table"),
    (lambda d: d["generations"][0].update(costs=[]), "costs is not a non-empty list"),
    (lambda d: d["generations"][0].update(costs=["1.5", None]), "costs is not a non-empty list"),
    (lambda d: d["generations"][0].update(costs=[True, 1.0]), "costs is not a non-empty list"),
    (lambda d: d["generations"][1].update(costs=[1.0]), "1 costs where the first generation has 2"),
    (lambda d: d["generations"][0].update(generation=5), "generation 0 is numbered 5"),
    (lambda d: d["generations"][0].update(positions_sha256=7), "positions_sha256 is not a SHA-256"),
    (lambda d: d["generations"][0].update(condition_costs=[[1.0]]), "condition_costs is not one list"),
    (lambda d: d["generations"][0].update(condition_costs=[["x"], None]), "condition_costs is not one list"),
    (lambda d: d["generations"][0].update(margins=[1, 2]), "margins is not one table"),
])
def test_a_damaged_checkpoint_is_refused_in_one_line_naming_the_file(tmp_path, damage, reason):
    path, _ = _written(tmp_path)
    held = json.loads(path.read_text())
    damage(held)
    path.write_text(json.dumps(held))
    with pytest.raises(PitchlabError) as err:
        Checkpoint(path, IDENTITY).load()
    message = str(err.value)
    assert "\n" not in message and str(path) in message and reason in message
