"""Trimmed plants kept in a process, one per flight condition, to fork flights from.

A worker that flies one condition many times (a campaign's seeds and controllers, a
Ziegler-Nichols search's trials, a tuning's candidates) trims the plant once, here, and flies
each flight in a forked child of that trimmed state (:func:`pitchlab.execution.fork.call_forked`),
instead of resetting, ``run_ic`` and trimming before every flight. The first flight of each kind
(:meth:`TrimmedPlants.warm`) is flown in this process, to warm what every later child inherits. The plants kept here are
never flown in this process: their models are their own (a :class:`~.jsbsim_model.ModelCache`
of this cache's), so no flight flown here in the ordinary way moves them off their trim.

Only a plant kind that says a trim is worth keeping (``engages_by_trim``) and whose plants can
hold a trim (``hold_trim``) is kept; any other is flown as before.
"""

from __future__ import annotations

import os
from pathlib import Path

from pitchlab.plants.jsbsim_model import ModelCache


FORK_ENV = "PITCHLAB_FORK_FLIGHTS"
"""Set to ``1`` to fly from held trims (inherited by a campaign's or a tuning's workers). Off by
default: on the reference VM a fork of a worker (about 170 MB resident: numpy, pandas, pyarrow,
scipy, JSBSim) and the child's page faults cost more than the reset and trim it saves
(docs/performance.md, "Flights from a trimmed snapshot")."""


def forking_enabled() -> bool:
    """Whether flights are forked from held trims (:data:`FORK_ENV` is ``1``)."""
    return os.environ.get(FORK_ENV, "") == "1"


class TrimmedPlants:
    """Plants trimmed once and held so (:meth:`AircraftPlant.hold_trim`), by flight condition.

    Parameters
    ----------
    root : Path, optional
        Project root the plants are built from.
    """

    def __init__(self, root: Path | None = None):
        self.root = root
        self._models = ModelCache(root)
        self._plants: dict = {}
        self._warm: set = set()

    def plant(self, kind, scenario, bench):
        """The held plant of ``kind`` for ``scenario``'s condition (aircraft, initial conditions,
        frame step, initial-condition overrides) and ``bench``, built and trimmed on first use;
        None for a kind whose plants are not kept."""
        if not getattr(kind, "engages_by_trim", False):  # optional in a user's kind: it trims every flight
            return None
        key = (kind.name, scenario.aircraft, scenario.initialize, scenario.dt_s, tuple(scenario.ic_overrides),
               scenario.initial_altitude_m, bench)
        plant = self._plants.get(key)
        if plant is None:
            plant = kind.build(scenario, self.root, self._models, bench)
            plant.hold_trim()
            self._plants[key] = plant
        return plant

    def warm(self, signature) -> bool:
        """Whether a flight of ``signature`` (hashable: what it flies, but its seed) was flown in
        this process before; the first is then flown here, in the ordinary way, so that what a
        flight builds once per process (a fuzzy controller's gain surface, the gyro's operating
        points, the interpreter's specialised code) is built here, not in every child."""
        if signature in self._warm:
            return True
        self._warm.add(signature)
        return False

    def __len__(self) -> int:
        return len(self._plants)


def trimmed_plants(models: ModelCache) -> TrimmedPlants:
    """The held plants that go with the model cache ``models`` (one set per cache: a worker's)."""
    if models.held is None:
        models.held = TrimmedPlants(models.root)
    return models.held
