"""Loading pitchlab's JSBSim aircraft: a small helper in the spirit of JSBSim's
tests/JSBSim_utils.py FlightModel.

JSBSim reads ``aircraft/NAME/NAME.xml`` below the project root (pitchlab's own model, c172x)
or below the sandbox :mod:`.attach` builds for a stock aircraft, and the engines and systems
shipped in the jsbsim wheel by path. The aircraft is named by its profile
(:mod:`.profiles`), and an initial condition by the profile's condition name. The model's
start-up banner and console chatter are silenced; it writes no output files.

Aircraft and initial-conditions files are checked in Python first
(:mod:`pitchlab.core.jsbsim_files`): JSBSim aborts the process on some faults in them. An error
JSBSim does report (``jsbsim.BaseError``) becomes a PitchlabError with JSBSim's message.
"""

from __future__ import annotations

from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_files import check_aircraft_file, check_initial_conditions
from pitchlab.core.paths import AIRCRAFT_NAME, check_file_name, jsbsim_data_dir
from pitchlab.plants.attach import model_location
from pitchlab.plants.profiles import load_profile


def new_fdm(aircraft: str = AIRCRAFT_NAME, root: Path | None = None, dt_s: float = 1.0 / 120.0):
    """A loaded ``jsbsim.FGFDMExec`` of the aircraft profile ``aircraft``, outputs off, frame
    step ``dt_s``."""
    import jsbsim

    profile = load_profile(aircraft, root)
    jsbsim_root, model = model_location(profile)
    check_aircraft_file(jsbsim_root / "aircraft" / model / f"{model}.xml")
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(str(jsbsim_root), None)
    data = jsbsim_data_dir()
    fdm.set_engine_path(str(data / "engine"))
    fdm.set_systems_path(str(data / "systems"))
    fdm.set_debug_level(0)
    try:
        loaded = fdm.load_model(model)
    except jsbsim.BaseError as exc:
        raise PitchlabError(f"JSBSim could not load aircraft {aircraft!r} from {jsbsim_root / 'aircraft'}: "
                            f"{str(exc).strip()}") from None
    if not loaded:
        raise PitchlabError(f"JSBSim could not load aircraft {aircraft!r} from {jsbsim_root / 'aircraft'}")
    fdm.disable_output()
    fdm.set_dt(dt_s)
    return fdm


def load_initial_conditions(fdm, initialize: str, root: Path | None = None, aircraft: str | None = None) -> None:
    """Load the initial conditions ``initialize`` into ``fdm``: the file the profile of
    ``aircraft`` maps that condition name to (:meth:`AircraftProfile.condition_file`), or
    ``<initialize>.xml`` in the model's folder; checked first
    (:func:`pitchlab.core.jsbsim_files.check_initial_conditions`: JSBSim aborts on a bad one)."""
    import jsbsim

    check_file_name(initialize, "initial conditions")
    if aircraft is not None:
        path = load_profile(aircraft, root).condition_file(initialize)
    else:
        path = Path(fdm.get_full_aircraft_path()) / f"{initialize}.xml"
    if not path.is_file():
        raise PitchlabError(f"initial conditions {initialize!r} not found: {path} does not exist")
    check_initial_conditions(path)
    try:
        loaded = fdm.load_ic(str(path.resolve()), False)
    except jsbsim.BaseError as exc:
        raise PitchlabError(f"JSBSim could not load initial conditions {initialize!r}: {str(exc).strip()}") from None
    if not loaded:
        raise PitchlabError(f"JSBSim could not load initial conditions {initialize!r}")


_PROPERTY_PROBES: dict = {}
"""One loaded model per (root, aircraft), kept to look property names up in."""


def missing_properties(aircraft: str, names, root: Path | None = None) -> list[str]:
    """The ``names`` (checked JSBSim property paths, :data:`pitchlab.core.jsbsim_properties.PROPERTY_NAME_PATTERN`)
    that ``aircraft`` does not have, in the given order."""
    key = (str(load_profile(aircraft, root).path), aircraft)
    if key not in _PROPERTY_PROBES:
        _PROPERTY_PROBES[key] = new_fdm(aircraft, root)  # the model, not only its manager: it owns the nodes
    manager = _PROPERTY_PROBES[key].get_property_manager()
    return [name for name in names if manager.get_node(name, False) is None]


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
        self.held = None
        """The trimmed plants flights are forked from (:func:`pitchlab.plants.snapshot.trimmed_plants`)."""

    def get(self, aircraft: str, initialize: str, dt_s: float, ic_overrides: tuple = ()):
        """The model of ``aircraft`` with ``initialize`` loaded, at frame step ``dt_s``.

        ``ic_overrides`` ((JSBSim ``ic/`` property, value) pairs) are applied once, when the
        model is built, so every reuse resets to the same initial conditions.
        """
        key = (aircraft, initialize, dt_s, tuple(ic_overrides))
        if key not in self._models:
            fdm = new_fdm(aircraft, self.root, dt_s)
            load_initial_conditions(fdm, initialize, self.root, aircraft)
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

    def clear(self) -> None:
        """Forget every loaded model (the next flight loads afresh): after a run JSBSim failed in,
        or whose values went non-finite, no reset is trusted to be exact."""
        self._models.clear()
        self._pristine.clear()

    def __len__(self) -> int:
        return len(self._models)
