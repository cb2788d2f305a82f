"""The pitch channel of the thesis's Fig. 5.5, wired from its blocks.

::

    theta_cmd -> [gyro?] -> theta_ref -> [Ktr] -> V_ref --(+)--> V_e -> [controller] -> U
                                                          (-)
    theta_meas -> [Ktr follow-up] -> V_theta -------------'
    U -> [Ksa] -> Va -> [DC servo] -> servo angle (rad, positive nose up)

Two gyro placements:

- ``feedback`` (a real aircraft): the gyro senses the body pitch rate q, and the gyro
  control unit integrates its output into the measured attitude theta_meas, starting at
  the attitude at engagement. theta_ref is the command.
- ``reference`` (the thesis): the command passes through the gyro, its value in rad read
  as a rate in rad/s, as the thesis feeds 12.5 and 33 "dps" to it; the follow-up
  transmitter reads the true attitude.

The controller may run slower than the frame: it is stepped every ``controller_every``
frames and its output held in between. Every other block steps every frame.
"""

from __future__ import annotations

from .blocks import Block
from .gyro import MemsGyro
from .servo import DCServo
from .transmitters import ServoAmplifier, Transmitter

PLACEMENTS = ("feedback", "reference")


class PitchChannel:
    """Gyro, transmitters, controller, amplifier and servo, stepped together.

    Parameters
    ----------
    gyro : MemsGyro
    pitch_transmitter, followup_transmitter : Transmitter
    controller : Block
        Maps V_e (V) to U (V).
    amplifier : ServoAmplifier
    servo : DCServo
    placement : {"feedback", "reference"}
    controller_every : int
        Frames per controller update (1: every frame).
    """

    def __init__(self, gyro: MemsGyro, pitch_transmitter: Transmitter, followup_transmitter: Transmitter,
                 controller: Block, amplifier: ServoAmplifier, servo: DCServo,
                 placement: str = "feedback", controller_every: int = 1):
        if placement not in PLACEMENTS:
            raise ValueError(f"gyro_placement {placement!r}: allowed {', '.join(PLACEMENTS)}")
        if controller_every < 1:
            raise ValueError("controller_every must be at least 1")
        self.gyro = gyro
        self.pitch_transmitter = pitch_transmitter
        self.followup_transmitter = followup_transmitter
        self.controller = controller
        self.amplifier = amplifier
        self.servo = servo
        self.placement = placement
        self.feedback = placement == "feedback"
        self.controller_every = int(controller_every)
        self.reset()

    def reset(self, theta0_rad: float = 0.0, theta_cmd0_rad: float | None = None) -> None:
        """Reset every block; the attitude integrator starts at ``theta0_rad``."""
        cmd0 = theta0_rad if theta_cmd0_rad is None else theta_cmd0_rad
        self.gyro.reset(0.0 if self.feedback else cmd0)
        for block in (self.pitch_transmitter, self.followup_transmitter, self.controller,
                      self.amplifier, self.servo):
            block.reset()
        self.theta_meas = theta0_rad
        self.theta_ref = cmd0
        self.error_v = 0.0
        self._frame = 0
        self.output = 0.0

    def step(self, dt: float, theta_cmd: float, theta: float, q: float) -> float:
        """Advance one frame of ``dt`` s.

        Parameters
        ----------
        theta_cmd : float
            Pitch command, rad.
        theta, q : float
            True attitude (rad) and body pitch rate (rad/s) of the plant.

        Returns
        -------
        float
            Servo output angle, rad (positive nose up).
        """
        gyro = self.gyro
        if self.feedback:
            self.theta_meas += gyro.step(dt, q) * dt
            self.theta_ref = theta_cmd
        else:
            self.theta_ref = gyro.step(dt, theta_cmd)
            self.theta_meas = theta
        if self._frame % self.controller_every == 0:
            self.error_v = (self.pitch_transmitter.step(dt, self.theta_ref)
                            - self.followup_transmitter.step(dt, self.theta_meas))
            self.controller.step(dt * self.controller_every, self.error_v)
        self._frame += 1
        self.output = self.servo.step(dt, self.amplifier.step(dt, self.controller.output))
        return self.output
