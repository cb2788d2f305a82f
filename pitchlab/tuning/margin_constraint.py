"""Margin and handling-level constraints of a robust tuning: each candidate's linear margins
and Level at the design scenario's trim, and the penalty a shortfall costs.

A design set's ``[constraints]`` may require a minimum gain margin ``g`` (dB), a minimum phase
margin ``p`` (deg) and a worst handling-qualities Level ``l`` (1, 2 or 3; MIL-STD-1797A,
category A, as :func:`pitchlab.analysis.analyse.handling_qualities` gives it). A candidate's
broken loop at the servo input is the linear channel at the design scenario's trim with the
candidate's small-signal controller (:meth:`~pitchlab.controllers.kinds.ControllerKind.small_signal`);
its margins (:func:`pitchlab.analysis.frequency.margins`) and Level (``beyond`` counted as 4)
give the shortfalls::

    dG = min(max(g - GM_dB, 0), 40 dB)       dP = min(max(p - PM_deg, 0), 180 deg)
    dL = min(max(L - l, 0), 3 Levels)
    penalty = margin_penalty * (dG / 1 dB + dP / 1 deg + dL / 1 Level)

added to the candidate's cost (``mean`` or ``worst``, in untuned costs). Only the constraints
named enter; an infinite margin (no crossing) has no shortfall. A quantity that cannot be
obtained (a NaN margin, no Level, a small-signal description that fails, a linear model that
raises) is charged its cap, the largest shortfall there is: an unanalysable candidate costs
``margin_penalty * (40 + 180 + 3)`` at most and never stops the search.

:class:`DesignPoint` holds the channel at the trim; it is built once per tuning
(:func:`design_point`, which runs JSBSim's trim and linearisation) and each candidate only
swaps its controller (:meth:`DesignPoint.margins`, pure numerics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from pitchlab.core.errors import PitchlabError
from pitchlab.controllers import boundary
from pitchlab.analysis.analyse import closed_loop_short_period, handling_qualities, frequency_grid
from pitchlab.analysis.frequency import margins
from pitchlab.analysis.model import linear_channel
from pitchlab.analysis.modes import longitudinal_modes
from pitchlab.plants import plant_kind

LEVEL_BEYOND = 4
"""The Level a candidate beyond Level 3 is counted as."""
SHORTFALL_CAPS = {"gain_margin_db": 40.0, "phase_margin_deg": 180.0, "level": 3.0}
"""The largest shortfall charged per constraint (dB, deg, Levels): an unanalysable quantity's."""


@dataclass(frozen=True)
class CandidateMargins:
    """A candidate's linear margins and Level at the design trim.

    Attributes
    ----------
    gain_margin_db : float
        Gain margin, dB (inf: the phase never crosses -180 deg; NaN: not obtained).
    phase_margin_deg : float
        Phase margin, deg (inf: the gain never crosses 0 dB; NaN: not obtained).
    level : int or None
        Worst category-A Level, 1-3, :data:`LEVEL_BEYOND` beyond Level 3; None when not
        obtained (the bench has none).
    note : str
        Why something was not obtained; empty otherwise.
    """

    gain_margin_db: float = math.nan
    phase_margin_deg: float = math.nan
    level: int | None = None
    note: str = ""

    def as_dict(self) -> dict:
        """JSON-ready (non-finite margins as None, the Level beyond 3 as ``"beyond"``)."""
        def num(v):
            return float(v) if math.isfinite(v) else None
        level = "beyond" if self.level == LEVEL_BEYOND else self.level
        return {"gain_margin_db": num(self.gain_margin_db), "phase_margin_deg": num(self.phase_margin_deg),
                "gain_margin_infinite": self.gain_margin_db == math.inf,
                "phase_margin_infinite": self.phase_margin_deg == math.inf, "level_a": level, "note": self.note}


def shortfalls(m: CandidateMargins, constraints) -> dict:
    """The shortfall of each constraint ``constraints`` names (module docstring), keyed
    ``gain_margin_db``, ``phase_margin_deg``, ``level``; the unnamed are left out."""
    out = {}
    required = {"gain_margin_db": constraints.min_gain_margin_db,
                "phase_margin_deg": constraints.min_phase_margin_deg}
    for key, minimum in required.items():
        if minimum is None:
            continue
        value = getattr(m, key)
        cap = SHORTFALL_CAPS[key]
        out[key] = cap if math.isnan(value) else float(min(max(minimum - value, 0.0), cap))
    if constraints.handling_level is not None:
        cap = SHORTFALL_CAPS["level"]
        out["level"] = cap if m.level is None else float(min(max(m.level - constraints.handling_level, 0), cap))
    return out


def margin_penalty(m: CandidateMargins, constraints) -> float:
    """``margin_penalty`` times the sum of the shortfalls (0 when no constraint is named)."""
    total = sum(shortfalls(m, constraints).values())
    return float(constraints.margin_penalty * total) if total else 0.0


def _level(value) -> int | None:
    if value == "beyond":
        return LEVEL_BEYOND
    return int(value) if value in (1, 2, 3) else None


@dataclass(frozen=True)
class DesignPoint:
    """The linear channel at the design trim, ready to take each candidate's controller.

    Attributes
    ----------
    model : ChannelModel
        :func:`pitchlab.analysis.model.linear_channel` of the untuned controller.
    kind : ControllerKind
        Gives each candidate's small-signal description.
    omega : numpy.ndarray
        The frequencies the margins are read at, rad/s (:func:`.analyse.frequency_grid`).
    airframe_modes : tuple
        The airframe's modes from the linearisation (empty on the bench).
    """

    model: object
    kind: object
    omega: np.ndarray = field(repr=False)
    airframe_modes: tuple = ()

    @property
    def has_level(self) -> bool:
        """Whether a Level can be given (an airframe linearisation: not the bench)."""
        return self.model.linearisation is not None

    def margins(self, spec) -> CandidateMargins:
        """The margins and Level of ``spec`` at this trim; never raises for a candidate that
        cannot be analysed (its fields are then NaN/None and ``note`` says why)."""
        try:
            small = boundary.small_signal(self.kind, spec)
            channel = replace(self.model.channel, controller=small)
            with np.errstate(all="ignore"):
                m = margins(self.omega, channel.broken_loop(self.omega))
                level = None
                if self.has_level:
                    model = replace(self.model, channel=channel, small_signal=small)
                    modes = list(self.airframe_modes)
                    sp = closed_loop_short_period(model, modes[0])
                    if sp is not None:
                        modes.append(sp)
                    level = _level(handling_qualities(model, self.omega, channel.attitude_response(self.omega),
                                                      modes).get("level"))
        except (PitchlabError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            return CandidateMargins(note=" ".join(str(exc).split()) or type(exc).__name__)
        note = "" if level is not None or not self.has_level else "no Level (no closed-loop short period)"
        return CandidateMargins(float(m.gain_margin_db), float(m.phase_margin_deg), level, note)


def design_point(scenario, settings, spec0, kind, root=None, models=None) -> DesignPoint:
    """The :class:`DesignPoint` of ``scenario``'s trim (runs JSBSim's trim and linearisation
    once); PitchlabError (one line) when ``kind`` has no small-signal description."""
    boundary.small_signal(kind, spec0)  # refused here, before any flight, for a kind without one (or failing)
    model = linear_channel(scenario, settings, spec0, root, models)
    modes = tuple(longitudinal_modes(model.linearisation)) if model.linearisation is not None else ()
    return DesignPoint(model, kind, frequency_grid(model.channel.dt), modes)


def check_constraints(kind, constraints, plant: str) -> None:
    """PitchlabError (one line, nothing flown or written) when ``constraints`` names a margin
    or Level that ``kind`` on ``plant`` cannot give: a kind whose parameters have no
    ``small_signal()``, or a Level on a plant without an airframe (the bench)."""
    if not constraints.needs_analysis:
        return
    named = [k for k, v in constraints.margin_dict().items() if v is not None and k != "margin_penalty"]
    if not callable(getattr(kind.params_type, "small_signal", None)):
        raise PitchlabError(f"[constraints] {named[0]}: controller {kind.name} has no small-signal description "
                            "(its parameters give no small_signal()), so its margins cannot be computed; remove the "
                            "margin and Level constraints or tune another kind")
    if constraints.handling_level is not None and not plant_kind(plant).has_aircraft:
        raise PitchlabError(f"[constraints] handling_level: the {plant} has no airframe, so no handling-qualities "
                            "Level; remove handling_level (the margins can still be constrained)")
