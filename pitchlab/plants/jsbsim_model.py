"""Loading pitchlab's JSBSim aircraft: a small helper in the spirit of JSBSim's
tests/JSBSim_utils.py FlightModel.

JSBSim reads ``aircraft/NAME/NAME.xml`` below the project root, and the engines and
systems shipped in the jsbsim wheel by path, so nothing is copied anywhere. The model's
start-up banner and console chatter are silenced; it writes no output files.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import PitchlabError
from ..paths import AIRCRAFT_NAME, aircraft_dir, jsbsim_data_dir, project_root


def new_fdm(aircraft: str = AIRCRAFT_NAME, root: Path | None = None, dt_s: float = 1.0 / 120.0):
    """A loaded ``jsbsim.FGFDMExec`` of ``aircraft``, outputs off, frame step ``dt_s``."""
    import jsbsim

    root = project_root() if root is None else root
    aircraft_dir(root, aircraft)
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(str(root), None)
    data = jsbsim_data_dir()
    fdm.set_engine_path(str(data / "engine"))
    fdm.set_systems_path(str(data / "systems"))
    fdm.set_debug_level(0)
    if not fdm.load_model(aircraft):
        raise PitchlabError(f"JSBSim could not load aircraft {aircraft!r} from {root / 'aircraft'}")
    fdm.disable_output()
    fdm.set_dt(dt_s)
    return fdm


def load_initial_conditions(fdm, initialize: str, root: Path | None = None) -> None:
    """Load ``aircraft/NAME/<initialize>.xml`` into ``fdm``."""
    if not fdm.load_ic(initialize, True):
        raise PitchlabError(f"JSBSim could not load initial conditions {initialize!r}")


class ModelCache:
    """Loaded models kept for reuse, one per (aircraft, initial conditions, frame step).

    JSBSim solves an initial-conditions file from the model's current position, so a model
    that loads a file again after a flight starts a few 1e-9 ft away from a fresh one. A
    model reset to the initial conditions it already holds starts exactly where a fresh one
    does: keeping one model per initial-conditions file makes reuse bit-identical to a fresh
    model, run after run (a worker process keeps one cache).
    """

    def __init__(self, root: Path | None = None):
        self.root = root
        self._models: dict = {}

        self._pristine: dict = {}

    def get(self, aircraft: str, initialize: str, dt_s: float, ic_overrides: tuple = ()):
        """The model of ``aircraft`` with ``initialize`` loaded, at frame step ``dt_s``.

        ``ic_overrides`` ((JSBSim ``ic/`` property, value) pairs) are applied once, when the
        model is built, so every reuse resets to the same initial conditions.
        """
        key = (aircraft, initialize, dt_s, tuple(ic_overrides))
        if key not in self._models:
            fdm = new_fdm(aircraft, self.root, dt_s)
            load_initial_conditions(fdm, initialize, self.root)
            for name, value in ic_overrides:
                fdm[name] = value
            self._models[key] = fdm
            self._pristine[id(fdm)] = {}
        return self._models[key]

    def pristine_values(self, fdm) -> dict:
        """Values, as the fresh model had them, of the properties runs of ``fdm`` have set
        (filled in by the plant): a reused model restores them before its next run, so a
        scenario's turbulence, say, does not leak into the next scenario."""
        return self._pristine.setdefault(id(fdm), {})

    def __len__(self) -> int:
        return len(self._models)
