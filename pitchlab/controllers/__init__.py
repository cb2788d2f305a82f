"""Pitch controllers: each maps the error voltage V_e to the controller output U (both V).

Every controller is described by a frozen parameter object with ``build()`` (a fresh
controller block), ``as_dict()`` / ``from_dict()`` (JSON) and, for the tunable ones,
``to_vector()`` / ``from_vector()`` (the flat view the optimisers search).
"""

from .anfis import AnfisController, AnfisControllerParams, AnfisParams, train_anfis
from .fuzzy_pid import FuzzyPIDController, FuzzyPIDParams
from .pid import TABLE_4_1_PI, TABLE_4_1_PID, PIDController, PIDGains

BASE_CONTROLLERS = ("pi", "pid", "fuzzy-pi", "fuzzy-pid", "anfis")
"""The thesis's five controllers."""
OPTIMISED = ("fuzzy-pi-pso", "fuzzy-pid-pso", "fuzzy-pi-fpa", "fuzzy-pid-fpa", "anfis-pso", "anfis-fpa")
"""The six optimised variants (Chapter 5): a base controller tuned by PSO or FPA."""
GA_VARIANTS = ("fuzzy-pi-ga", "fuzzy-pid-ga", "anfis-ga")
"""Tuned by the appendix's optional GA: flown from an artefact (``--params``), none shipped."""
CONTROLLERS = BASE_CONTROLLERS + OPTIMISED + GA_VARIANTS
"""Controller names the CLI accepts."""
TUNABLE = ("fuzzy-pi", "fuzzy-pid", "anfis")


def split_name(name: str) -> tuple[str, str | None]:
    """``"fuzzy-pid-pso"`` -> ``("fuzzy-pid", "pso")``; a base name -> ``(name, None)``."""
    for optimiser in ("pso", "fpa", "ga"):
        if name.endswith("-" + optimiser) and name[: -len(optimiser) - 1] in TUNABLE:
            return name[: -len(optimiser) - 1], optimiser
    return name, None


def spec_from_dict(data: dict):
    """The parameter object a JSON ``as_dict()`` came from (ValueError if unusable)."""
    if not isinstance(data, dict):
        raise ValueError("controller parameters must be a JSON object")
    kind = data.get("type")
    if kind in ("fuzzy_pi", "fuzzy_pid"):
        return FuzzyPIDParams.from_dict(data)
    if kind == "anfis":
        return AnfisControllerParams.from_dict(data)
    if kind == "pid" or kind is None and {"kp", "ki"} <= set(data):
        fields = {k: v for k, v in data.items() if k != "type"}
        for key, value in fields.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"pid {key} = {value!r} is not a number")
        gains = PIDGains(**fields)
        gains.validate()
        return gains
    raise ValueError(f"unknown controller type {kind!r}")


__all__ = ["PIDController", "PIDGains", "TABLE_4_1_PI", "TABLE_4_1_PID", "FuzzyPIDController", "FuzzyPIDParams",
           "AnfisController", "AnfisControllerParams", "AnfisParams", "train_anfis", "BASE_CONTROLLERS",
           "OPTIMISED", "GA_VARIANTS", "CONTROLLERS", "TUNABLE", "split_name", "spec_from_dict"]
