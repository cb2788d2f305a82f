"""How a tuned variant was tuned: the one table the registry makes tuned kinds from.

Every tunable kind gets a tuned variant per optimiser and per :class:`TuningStyle` of
:data:`TUNING_STYLES`, named ``KIND-OPTIMISER`` plus the style's suffix. Adding a style is one
row here; no code anywhere compares a kind's name with a suffix (the kind carries its style).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TuningStyle:
    """One way of tuning a kind.

    Attributes
    ----------
    key : str
        The style's name (``fit``, ``flight``, ``robust``).
    suffix : str
        Appended to ``KIND-OPTIMISER`` to name the variant ("" for the thesis's own).
    design_set : bool
        Whether the variant is tuned over a design set (``pitchlab tune --design-set``) rather
        than on one scenario.
    thesis : bool
        Whether the variant can be one of the thesis's Tables 5.1/5.2 (its optimised group).
    description : str
    objectives : tuple of str
        The objectives an artefact of this style is made under (its ``objective`` field); an
        artefact made under another is refused when it is loaded as this style's.
    in_all : bool
        Whether ``--controllers all`` flies this style's thesis-optimiser variants.
    """

    key: str
    suffix: str
    design_set: bool
    thesis: bool
    description: str
    objectives: tuple = ("flight",)
    in_all: bool = False

    def variant_name(self, base: str, optimiser: str) -> str:
        """``BASE-OPTIMISER`` and the suffix."""
        return f"{base}-{optimiser}{self.suffix}"


FIT = TuningStyle("fit", "", False, True,
                  "fitted to a teacher's recording of the 12.5 deg case, the RMSE of its output on the "
                  "training split (the thesis appendix's objective)", ("fit",), True)
FLIGHT = TuningStyle("flight", "-flight", False, False,
                     "tuned by the cost of its flights of one scenario (the thesis's 11 s 12.5 deg case)",
                     ("flight",), True)
ROBUST = TuningStyle("robust", "-robust", True, False,
                     "tuned over a design set of flight conditions (pitchlab tune --design-set), "
                     "judged on a held-out set it never saw", ("mean", "worst"))
SINGLE_CASE = FIT
"""The style of the thesis's own names."""
TUNING_STYLES = (FIT, FLIGHT, ROBUST)
"""Every tuning style, in listing order."""


def style_for(design_set: bool, objective: str | None = None) -> TuningStyle:
    """The style of a tuning over a design set (True) or on one scenario (False) under ``objective``
    (None: the first such style)."""
    return next(s for s in TUNING_STYLES
                if s.design_set == design_set and (objective is None or objective in s.objectives))
