"""The interface every plant offers the run loop.

A plant is engaged once (trimmed, its initial state fixed), then stepped a frame at a time
with the servo's output angle (rad, positive nose up). Between steps the loop reads a
:class:`PlantSample`; scenario events write named properties through :meth:`Plant.node`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol


class TrimError(Exception):
    """The plant could not trim the initial conditions (JSBSim's trim failed)."""


@dataclass(slots=True)
class PlantSample:
    """What the plant shows the loop after a step. SI units.

    ``theta_rad``, ``q_rad_s``: attitude and body pitch rate the gyro and follow-up see.
    ``ambient_K``: air temperature at the plant. ``load_stiffness``: restoring stiffness at
    the servo output, N m/rad. ``raw``: the plant's own time-history values, in the plant's
    units (converted once after the run). ``in_envelope``: False when the envelope monitor
    must look at this frame (a limit approached or reached, or a non-finite value).
    """

    theta_rad: float
    q_rad_s: float
    ambient_K: float
    load_stiffness: float
    raw: tuple = ()
    in_envelope: bool = True


class PropertyNode(Protocol):
    def get(self) -> float: ...
    def set(self, value: float) -> None: ...


class Plant(Protocol):
    name: str
    frame_dt_s: float
    AIR_DATA: tuple
    """Names of the air-data signals :meth:`air_data` gives (may be empty)."""
    EXTRA_COLUMNS: tuple
    """Names of the ``raw`` values of :class:`PlantSample`, in order: the history's columns beyond the
    channel's (its kind's ``extra_columns``; empty for a plant with no raw values)."""
    FAILURES: tuple
    """Exception types of the plant's own that end a run with status ``error`` (JSBSim's)."""
    limits: object
    """The envelope limits (:class:`pitchlab.plants.envelope.EnvelopeLimits`), or None for the defaults."""
    trim: dict
    """The trim found by :meth:`engage` (``theta_deg``, ``qbar_pa``, ...); empty where there is none."""
    stop_hold_limit_s: float
    """How long the servo may hold a travel stop before the run ends, s (``math.inf``: no limit)."""

    def engage(self, seed: int = 0) -> float:
        """Trim and fix the initial state; return the initial attitude, rad (:class:`TrimError` if
        it cannot trim)."""

    def node(self, name: str) -> tuple[Callable[[], float], Callable[[float], None]]:
        """Getter and setter of a named property; PitchlabError if the plant has none such."""

    def servo_travel_deg(self) -> tuple[float, float]:
        """The servo output's travel about the engaged position, deg (nose up positive)."""

    def sample(self) -> PlantSample:
        """The current measurements."""

    def step(self, dt: float, servo_angle_rad: float, servo_rate_rad_s: float) -> None:
        """Advance one frame with the servo at ``servo_angle_rad``."""

    def check(self, envelope) -> None:
        """Feed the current state to the envelope monitor (when ``sample().in_envelope`` is False)."""

    def air_data(self) -> dict:
        """SI air data of the current frame: ``alpha_rad``, ``cas_m_s``, ``qbar_pa``,
        ``altitude_m`` (an aircraft); empty for a plant without air (the bench). A controller's
        measurement bus reads it (:mod:`pitchlab.controllers.bus`); :attr:`AIR_DATA` names them."""

    @staticmethod
    def convert_raw(columns: dict) -> None:
        """Convert the ``raw`` columns to the units their names give, in place."""


class PlantKind(Protocol):
    """What a kind of plant knows of itself (:data:`pitchlab.plants.PLANTS`), so that no caller
    compares plant names."""

    name: str
    needs_models: bool
    """Whether runs want a JSBSim model cache (:class:`pitchlab.plants.jsbsim_model.ModelCache`)."""
    engages_by_trim: bool
    """Optional (default False): whether its plants offer ``hold_trim()`` and are worth trimming once and
    forking each flight from (:mod:`pitchlab.plants.snapshot`)."""
    default_placement: str
    """The gyro placement when the settings give none."""
    extra_columns: tuple
    """Time-history columns beyond the channel's."""
    column_places: dict
    """Decimal places the campaign store keeps of each of ``extra_columns`` (docs/campaigns.md)."""
    plot_panels: tuple
    """(column, label, axis label) of the response plot's three plant panels."""
    has_aircraft: bool
    """Whether its scenarios fly an aircraft profile, so that ``--aircraft`` can move them to another."""

    def build(self, scenario, root=None, models=None, bench=None) -> Plant:
        """The plant for ``scenario``."""

    def servo_and_load(self, plant: Plant, bench=None) -> tuple:
        """(ServoParams, load stiffness N m/rad) of the engaged ``plant``'s servo."""

    def servo_params(self, scenario=None, root=None, bench=None):
        """The servo's ServoParams (an aircraft's: its profile's gearing and limits)."""

    def drive_output_limit_v(self, scenario=None, root=None, bench=None) -> float:
        """The controller output, V, at which the servo drive saturates."""

    def untuned_gains(self, scenario, settings, kind: str, search, root=None, models=None) -> tuple:
        """(PI or PID gains, the Ziegler-Nichols search behind them or None). ``search()`` flies the
        design layer's ultimate-gain search on the scenario (:mod:`pitchlab.design.ultimate_gain`),
        for a kind that designs by flying."""

    def check_scenario(self, scenario, root=None) -> None:
        """PitchlabError for a scenario this plant cannot fly."""

    def model_digest(self, scenario, root=None) -> str | None:
        """Digest of the model files a campaign's identity covers (None: no files)."""

    def on_aircraft(self, scenario, aircraft: str, root=None):
        """``scenario`` flown on the profile ``aircraft`` as a case of its own (only where
        :attr:`has_aircraft`)."""

    def linear_airframe(self, scenario, linearise, root=None, models=None) -> tuple:
        """(airframe, linearisation) for the analysis, or (None, None) where the plant has no
        airframe; ``linearise(scenario, root, models)`` is the analysis layer's JSBSim linearisation."""

    def artefact_folder(self, scenario=None, root=None) -> str:
        """Where this plant's shipped artefacts live, below ``artefacts/``."""

    def artefact_tags(self, scenario) -> dict:
        """What an artefact made on this plant records of it beyond the plant's name."""
