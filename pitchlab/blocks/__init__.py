"""The channel's blocks (docs/architecture.md): the one interface (:class:`~.block.Block`), exact
zero-order holds (:mod:`.lti`), noise sources (:mod:`.noise`), the pitch and follow-up
transmitters and the servo amplifier (:mod:`.transmitters`), and the DC elevator servo
(:mod:`.servo`). The gyro is :mod:`pitchlab.gyro`. None of them knows a plant, JSBSim or a file.
"""

from pitchlab.blocks.block import Block

__all__ = ["Block"]
