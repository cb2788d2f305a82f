"""Seeded population optimisers (PSO, FPA, GA) with the thesis appendix's settings, the
executors that evaluate their generations, and the appendix's "fit" objective."""

from .executor import ProcessExecutor, SerialExecutor, make_executor, worker_context
from .fpa import fpa
from .ga import ga
from .objectives import FACTOR_FLOOR, FitObjective, apply_factors
from .pso import pso
from .result import OptimResult

OPTIMISERS = {"pso": pso, "fpa": fpa, "ga": ga}
"""Optimiser names and functions."""

__all__ = ["pso", "fpa", "ga", "OPTIMISERS", "OptimResult", "SerialExecutor", "ProcessExecutor",
           "make_executor", "worker_context", "FitObjective", "apply_factors", "FACTOR_FLOOR"]
