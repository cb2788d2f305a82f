"""Users' controller files the tests write: one P-only controller, the simplest there is."""

P_ONLY_TEMPLATE = '''
from dataclasses import dataclass
import numpy as np


@dataclass(frozen=True)
class POnly:
    """U = kp V_e, clipped: the simplest controller there is."""
    name = NAME
    bounds = (0.0, 4.0)
    kp: float
    limit_v: float

    @classmethod
    def design(cls, plant):
        g = plant.pid_gains("pi")
        return cls(g.kp, g.output_limit_v)

    def build(self):
        return _Block(self)

    def as_dict(self):
        return {"kp": self.kp, "limit_v": self.limit_v}

    @classmethod
    def from_dict(cls, data):
        return cls(float(data["kp"]), float(data["limit_v"]))

    def to_vector(self):
        return np.array([self.kp])

    def from_vector(self, x):
        return POnly(float(x[0]), self.limit_v)


class _Block:
    def __init__(self, p):
        self.p = p
        self.reset()

    def reset(self):
        self.output = 0.0

    def step(self, dt, u):
        RAISE_AFTER
        self.output = max(-self.p.limit_v, min(self.p.limit_v, self.p.kp * u))
        return self.output
'''
"""A user's controller file; ``NAME`` is its ``name`` (Python source, e.g. ``"p-only"``) and
``RAISE_AFTER`` a statement run first in every ``step``."""


def p_only_source(name: str = '"p-only"', raise_after: str = "pass") -> str:
    """The P-only controller file with its ``name`` and ``step``'s first statement filled in."""
    return P_ONLY_TEMPLATE.replace("NAME", name).replace("RAISE_AFTER", raise_after)
