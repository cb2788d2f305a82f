"""Pitch controllers: each maps the error voltage V_e to the controller output U (both V).

Every controller is described by a frozen parameter object with ``build()`` (a fresh
controller block), ``as_dict()`` / ``from_dict()`` (JSON) and, for the tunable ones,
``to_vector()`` / ``from_vector()`` (the flat view the optimisers search). What pitchlab
knows of each kind of controller (how to design it, whether it needs an artefact, its bounds,
its group) is carried by its :class:`~.kinds.ControllerKind`, collected by :mod:`.registry`;
users' own are loaded by reference (:mod:`.loading`, docs/extending.md).
"""

from pitchlab.controllers.anfis import AnfisController, AnfisControllerParams, AnfisParams, train_anfis
from pitchlab.controllers.bus import SIGNALS, MeasurementBus
from pitchlab.controllers.fuzzy_pid import FuzzyPIDController, FuzzyPIDParams
from pitchlab.controllers.kinds import GROUP_BASE, GROUP_OPTIMISED, ControllerKind, DesignContext, UserKind
from pitchlab.controllers.pid import TABLE_4_1_PI, TABLE_4_1_PID, PIDController, PIDGains
from pitchlab.controllers.registry import (builtin_kinds, controller_kind, kind_of_spec, names, spec_from_dict,
                                           styled_variants, thesis_groups)

BASE_CONTROLLERS = names(GROUP_BASE)
"""The thesis's five controllers."""
OPTIMISED = names(GROUP_OPTIMISED)
"""The six optimised variants (Chapter 5): a base controller fitted by PSO or FPA as the appendix fits."""
FLIGHT_TUNED = styled_variants()
"""The same six tuned by a flight cost instead (``KIND-OPTIMISER-flight``), flown in ``--controllers all``."""
CONTROLLERS = names()
"""Built-in controller names the CLI accepts (users' own are named by reference)."""

__all__ = ["PIDController", "PIDGains", "TABLE_4_1_PI", "TABLE_4_1_PID", "FuzzyPIDController", "FuzzyPIDParams",
           "AnfisController", "AnfisControllerParams", "AnfisParams", "train_anfis", "BASE_CONTROLLERS",
           "OPTIMISED", "FLIGHT_TUNED", "CONTROLLERS", "ControllerKind", "DesignContext", "UserKind", "MeasurementBus", "SIGNALS",
           "builtin_kinds", "controller_kind", "kind_of_spec", "names", "spec_from_dict", "styled_variants", "thesis_groups"]
