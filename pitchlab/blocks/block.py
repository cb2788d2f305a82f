"""The interface every block of the pitch channel shares.

A block is a discrete-time element stepped once a frame: ``reset()`` returns it to its
initial state, ``step(dt, u)`` advances it by ``dt`` seconds with the input ``u`` held over
the step and returns the new output, and ``output`` is the latest output. Inputs and
outputs are SI floats (rad, rad/s, V). Operating conditions that change slowly (a gyro's
temperature, a servo's load) are set through the block's own methods, not through ``step``.
"""

from typing import Protocol, runtime_checkable


@runtime_checkable
class Block(Protocol):
    """Discrete-time single-input single-output element."""

    output: float

    def reset(self) -> None:
        """Return to the initial state."""

    def step(self, dt: float, u: float) -> float:
        """Advance by ``dt`` seconds with input ``u``; return the new output."""
