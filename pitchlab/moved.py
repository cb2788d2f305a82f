"""Old module paths, kept importable: the package was regrouped by layer (docs/architecture.md),
and code written against the flat layout (``from pitchlab.scenarios import load_scenario``) keeps
working. Each old name is an alias of the module it moved to, the same module object; new code
imports the new path.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

MOVED = {
    "pitchlab.errors": "pitchlab.core.errors", "pitchlab.units": "pitchlab.core.units",
    "pitchlab.paths": "pitchlab.core.paths", "pitchlab.progress": "pitchlab.core.progress",
    "pitchlab.isa": "pitchlab.core.isa", "pitchlab.blas": "pitchlab.core.blas",
    "pitchlab.jsbsim_properties": "pitchlab.core.jsbsim_properties",
    "pitchlab.jsbsim_files": "pitchlab.core.jsbsim_files",
    "pitchlab.isolation": "pitchlab.execution.isolation",
    "pitchlab.optimisers.executor": "pitchlab.execution.pool",
    "pitchlab.campaign.dask_security": "pitchlab.execution.dask_security",
    "pitchlab.lti": "pitchlab.blocks.lti", "pitchlab.noise": "pitchlab.blocks.noise",
    "pitchlab.transmitters": "pitchlab.blocks.transmitters", "pitchlab.servo": "pitchlab.blocks.servo",
    "pitchlab.gyro_presets": "pitchlab.gyro.presets", "pitchlab.mems": "pitchlab.gyro.mems",
    "pitchlab.mems.allan": "pitchlab.gyro.mems.allan", "pitchlab.mems.design": "pitchlab.gyro.mems.design",
    "pitchlab.mems.device": "pitchlab.gyro.mems.device", "pitchlab.mems.faults": "pitchlab.gyro.mems.faults",
    "pitchlab.mems.fullsim": "pitchlab.gyro.mems.fullsim", "pitchlab.mems.lumped": "pitchlab.gyro.mems.lumped",
    "pitchlab.mems.presets": "pitchlab.gyro.mems.presets", "pitchlab.mems.readout": "pitchlab.gyro.mems.readout",
    "pitchlab.mems.reduced": "pitchlab.gyro.mems.reduced",
    "pitchlab.mems.characterise": "pitchlab.analysis.characterise",
    "pitchlab.tuning.ziegler_nichols": "pitchlab.controllers.ziegler_nichols",
    "pitchlab.scenarios": "pitchlab.flight.scenarios", "pitchlab.settings": "pitchlab.flight.settings",
    "pitchlab.sweeps": "pitchlab.flight.sweeps", "pitchlab.run": "pitchlab.flight.run",
    "pitchlab.metrics": "pitchlab.flight.metrics", "pitchlab.channel": "pitchlab.flight.channel",
    "pitchlab.envelope": "pitchlab.plants.envelope", "pitchlab.artefacts": "pitchlab.design.artefacts",
    "pitchlab.history_encoding": "pitchlab.outputs.history_encoding", "pitchlab.export": "pitchlab.outputs.history",
    "pitchlab.report": "pitchlab.outputs.flight_report", "pitchlab.outdir": "pitchlab.outputs.outdir",
    "pitchlab.calibration": "pitchlab.tuning.calibration",
}
"""Old module name -> where it lives now. (``pitchlab.gyro`` and ``pitchlab.blocks`` were
modules and are packages now: they re-export what they held.)"""


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        return importlib.import_module(self.target)

    def exec_module(self, module) -> None:
        """The target module is already executed."""


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Finds an old module name (:data:`MOVED`) as the module it moved to."""

    def find_spec(self, fullname, path=None, target=None):
        moved = MOVED.get(fullname)
        if moved is None:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(moved))


def install() -> None:
    """Add the finder once (``import pitchlab`` does)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModuleFinder())  # before the path finder, which would load a second copy
