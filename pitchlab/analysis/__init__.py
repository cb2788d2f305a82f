"""Analysis of the aircraft about its trim: linearisation and longitudinal modes (docs/analysis.md).

Needs python-control for :func:`linearise` (imported when called).
"""

from pitchlab.analysis.linearise import Linearisation, linearise
from pitchlab.analysis.modes import (LONGITUDINAL_STATES, Doublet, Mode, doublet_modes, fly_doublet, identify_modes,
                    longitudinal_modes, longitudinal_states, modes_table)

__all__ = ["Linearisation", "linearise", "LONGITUDINAL_STATES", "Doublet", "Mode", "doublet_modes",
           "fly_doublet", "identify_modes", "longitudinal_modes", "longitudinal_states", "modes_table"]
