"""My first controller (pitchlab init): a PID whose proportional gain is a fraction of the
plant's Ziegler-Nichols PID's, with conditional integration at the drive's limit.

Fly it with ``--controller controllers/my_pid.py:MyPID``. The protocol (``design``, ``build``,
``as_dict``, ``from_dict``) is docs/extending.md's.
"""

from dataclasses import dataclass

KP_FRACTION = 0.8
"""What this PID keeps of the Ziegler-Nichols proportional gain (edit me)."""


@dataclass(frozen=True)
class MyPID:
    """U = kp V_e + ki int V_e + kd dV_e/dt, clipped to the drive's limit, V."""

    name = "my-pid"
    kp: float
    ki: float
    kd: float
    limit_v: float

    @classmethod
    def design(cls, plant):
        g = plant.pid_gains("pid")  # Table 4.1 on the bench, Ziegler-Nichols in the aircraft
        return cls(KP_FRACTION * g.kp, g.ki, g.kd, plant.drive_output_limit_v)

    def build(self):
        return MyPIDBlock(self)

    def as_dict(self):
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "limit_v": self.limit_v}

    @classmethod
    def from_dict(cls, data):
        return cls(float(data["kp"]), float(data["ki"]), float(data["kd"]), float(data["limit_v"]))


class MyPIDBlock:
    """The block the channel steps: ``reset()``, ``step(dt, error_v) -> V``, ``output``."""

    def __init__(self, params: MyPID):
        self.p = params
        self.reset()

    def reset(self):
        self.integral = 0.0
        self.previous = None
        self.output = 0.0

    def step(self, dt, error_v):
        derivative = 0.0 if self.previous is None else (error_v - self.previous) / dt
        self.previous = error_v
        unclipped = self.p.kp * error_v + self.p.ki * (self.integral + error_v * dt) + self.p.kd * derivative
        if abs(unclipped) < self.p.limit_v or unclipped * error_v < 0:  # integrate unless it winds up
            self.integral += error_v * dt
        u = self.p.kp * error_v + self.p.ki * self.integral + self.p.kd * derivative
        self.output = max(-self.p.limit_v, min(self.p.limit_v, u))
        return self.output
