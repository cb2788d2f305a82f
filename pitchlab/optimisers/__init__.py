"""Seeded population optimisers (PSO, FPA, GA) with the thesis appendix's settings, the
executors that evaluate their generations, and the appendix's "fit" objective."""

from pitchlab.execution.pool import ProcessExecutor, SerialExecutor, make_executor, worker_context
from pitchlab.optimisers.fpa import MIN_FLOWERS, fpa
from pitchlab.optimisers.ga import ga
from pitchlab.optimisers.objectives import FACTOR_FLOOR, FitObjective, apply_factors
from pitchlab.optimisers.pso import pso
from pitchlab.optimisers.result import OptimResult

OPTIMISERS = {"pso": pso, "fpa": fpa, "ga": ga}
"""Optimiser names and functions."""
MIN_POPULATION = {"pso": 1, "fpa": MIN_FLOWERS, "ga": 1}
"""The smallest population each optimiser runs with (``pitchlab tune --population``)."""

__all__ = ["pso", "fpa", "ga", "OPTIMISERS", "MIN_POPULATION", "OptimResult", "SerialExecutor", "ProcessExecutor",
           "make_executor", "worker_context", "FitObjective", "apply_factors", "FACTOR_FLOOR"]
