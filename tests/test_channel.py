"""The channel: the static-gain fast path is the blocks' own arithmetic, and other blocks swap in."""

import numpy as np

from pitchlab.flight.channel import PitchChannel
from pitchlab.controllers import PIDGains
from pitchlab.gyro.presets import make_gyro
from pitchlab.plants.bench import BENCH
from pitchlab.blocks.servo import DCServo
from pitchlab.blocks.transmitters import ServoAmplifier, Transmitter
from pitchlab.core.units import DEG


class SteppedTransmitter(Transmitter):
    """The same transmitter, but not of the exact type: the channel steps it."""


class HalfAmplifier(ServoAmplifier):
    def step(self, dt, u):
        self.output = 0.5 * super().step(dt, u)
        return self.output


def _channel(tx_type=Transmitter, amp_type=ServoAmplifier):
    return PitchChannel(make_gyro("thesis", seed=2), tx_type(BENCH.transmitter), tx_type(BENCH.transmitter),
                        PIDGains(kp=0.207, ki=2.067, output_limit_v=1.6).build(), amp_type(BENCH.amplifier),
                        DCServo(BENCH.servo, BENCH.load_stiffness_n_m_per_rad), placement="reference")


def _fly(channel, frames=3000, dt=1e-3):
    channel.reset(0.0, 0.0)
    channel.gyro.set_noise(True)
    angle, out = 0.0, []
    for _ in range(frames):
        angle = channel.step(dt, 12.5 * DEG, angle, channel.servo.rate)
        out.append((angle, channel.error_v, channel.servo.voltage))
    return np.array(out)


def test_fast_path_is_bit_identical_to_stepping_the_blocks():
    fast, stepped = _channel(), _channel(SteppedTransmitter)
    assert fast._static_gains and not stepped._static_gains
    assert np.array_equal(_fly(fast), _fly(stepped))


def test_another_amplifier_block_is_stepped():
    normal, half = _fly(_channel()), _fly(_channel(amp_type=HalfAmplifier))
    assert not np.array_equal(normal, half)
    # a weaker amplifier: the servo lags the reference
    assert abs(half[200, 0]) < abs(normal[200, 0])
