"""Pitch controllers: each maps the error voltage V_e to the controller output U (both V)."""

from .pid import PIDController, PIDGains, TABLE_4_1_PI, TABLE_4_1_PID

CONTROLLERS = ("pi", "pid")
"""Controller names the CLI accepts."""

__all__ = ["PIDController", "PIDGains", "TABLE_4_1_PI", "TABLE_4_1_PID", "CONTROLLERS"]
