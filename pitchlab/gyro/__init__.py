"""The MEMS vibratory gyroscope of the thesis's Chapter 3, as the channel flies it.

- :mod:`.mems`: the physics (3-DoF design, lumped and full models, the reduced in-loop model,
  characterisation);
- :mod:`.model`: the behavioural reference gyro (:class:`~.model.MemsGyro`);
- :mod:`.presets`: the one registry of presets (:data:`~.presets.GYRO_PRESETS`) and
  :func:`~.presets.make_gyro`, where the run loop gets its gyro.
"""

from pitchlab.gyro.model import BEHAVIOURAL, GyroParams, MemsGyro
from pitchlab.gyro.presets import GYRO_PRESETS, gyro_preset, make_gyro

__all__ = ["BEHAVIOURAL", "GYRO_PRESETS", "GyroParams", "MemsGyro", "gyro_preset", "make_gyro"]
