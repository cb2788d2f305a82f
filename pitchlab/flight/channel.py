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

A controller with a ``bind(bus)`` method reads the measurement bus
(:mod:`pitchlab.controllers.bus`): the channel writes the command, the measured attitude and
rate and the error voltage there before each controller update.
"""

from __future__ import annotations

from pitchlab.blocks.block import Block
from pitchlab.gyro.model import MemsGyro
from pitchlab.blocks.servo import DCServo
from pitchlab.blocks.transmitters import ServoAmplifier, Transmitter
from pitchlab.controllers.bus import MeasurementBus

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
    bus : MeasurementBus, optional
        Given to a controller that has ``bind(bus)``; None: a bus of its own when it has.
    """

    def __init__(self, gyro: MemsGyro, pitch_transmitter: Transmitter, followup_transmitter: Transmitter,
                 controller: Block, amplifier: ServoAmplifier, servo: DCServo,
                 placement: str = "feedback", controller_every: int = 1, bus=None):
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
        binds = callable(getattr(controller, "bind", None))
        if binds and bus is None:
            bus = MeasurementBus()
        self.bus = bus if binds else None
        self.reset()

    def reset(self, theta0_rad: float = 0.0, theta_cmd0_rad: float | None = None) -> None:
        """Reset every block; the attitude integrator starts at ``theta0_rad``."""
        cmd0 = theta0_rad if theta_cmd0_rad is None else theta_cmd0_rad
        self.gyro.reset(0.0 if self.feedback else cmd0)
        for block in (self.pitch_transmitter, self.followup_transmitter, self.controller,
                      self.amplifier, self.servo):
            block.reset()
        if self.bus is not None:
            self.controller.bind(self.bus)
        self.theta_meas = theta0_rad
        self.theta_ref = cmd0
        self.error_v = 0.0
        self._countdown = 1
        self.output = 0.0
        # bound once: a frame's budget is a few microseconds (not the gyro's: it may pick a
        # faster step method of its own after the first step)
        self._pitch_tx_step = self.pitch_transmitter.step
        self._followup_tx_step = self.followup_transmitter.step
        self._controller_step = self.controller.step
        self._amplifier_step = self.amplifier.step
        self._servo_step = self.servo.step
        # pitchlab's transmitters and amplifier are static gains (with the supply's clip): the
        # channel applies them as such, the same arithmetic as their step(), three calls a frame
        # cheaper; other blocks in their place are stepped
        self._static_gains = (type(self.pitch_transmitter) is Transmitter
                              and type(self.followup_transmitter) is Transmitter
                              and type(self.amplifier) is ServoAmplifier)
        self._k_pitch = getattr(self.pitch_transmitter, "gain_v_per_rad", None)
        self._k_followup = getattr(self.followup_transmitter, "gain_v_per_rad", None)
        self._ksa = getattr(self.amplifier, "gain", None)
        self._supply_v = getattr(self.amplifier, "limit_v", None)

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
        # the channel's state in locals, each attribute read once: a frame's budget is microseconds
        if self.feedback:
            theta_meas = self.theta_meas + self.gyro.step(dt, q) * dt
            theta_ref = theta_cmd
        else:
            theta_ref = self.gyro.step(dt, theta_cmd)
            theta_meas = theta
        self.theta_meas = theta_meas
        self.theta_ref = theta_ref
        static = self._static_gains
        countdown = self._countdown - 1
        if countdown <= 0:
            countdown = self.controller_every
            if static:
                error_v = self._k_pitch * theta_ref - self._k_followup * theta_meas
            else:
                error_v = self._pitch_tx_step(dt, theta_ref) - self._followup_tx_step(dt, theta_meas)
            self.error_v = error_v
            bus = self.bus
            if bus is not None:
                bus.theta_cmd_rad = theta_cmd
                bus.theta_meas_rad = theta_meas
                if self.feedback:
                    bus.q_meas_rad_s = self.gyro.output
                bus.error_v = error_v
            self._controller_step(dt * countdown, error_v)
        self._countdown = countdown
        if static:
            v = self._ksa * self.controller.output
            supply = self._supply_v
            if v > supply:
                v = supply
            elif v < -supply:
                v = -supply
        else:
            v = self._amplifier_step(dt, self.controller.output)
        output = self._servo_step(dt, v)
        self.output = output
        return output
