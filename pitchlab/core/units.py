"""Unit conversions. pitchlab computes in SI; degrees, knots and feet appear only at the edges."""

import math

DEG = math.pi / 180.0
"""One degree in radians."""
RAD_TO_DEG = 180.0 / math.pi
FT = 0.3048
"""One foot in metres."""
KT = 1852.0 / 3600.0
"""One knot in m/s."""
RANKINE_TO_KELVIN = 5.0 / 9.0
PSF_TO_PA = 47.880258980335996
"""One pound-force per square foot in pascals."""
DEG_PER_HOUR = DEG / 3600.0
"""One deg/h in rad/s (gyro bias figures)."""
