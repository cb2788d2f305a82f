"""International Standard Atmosphere temperature, for plants that have no atmosphere model.

ISA (ICAO Doc 7488): 288.15 K at sea level, lapse rate 6.5 K/km up to 11 km. At the
thesis's 3084 m this gives 268.10 K, the value JSBSim's standard atmosphere reports.
"""

SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_K_PER_M = 0.0065
TROPOPAUSE_M = 11000.0


def isa_temperature_K(altitude_m: float) -> float:
    """Static air temperature in K at a geopotential altitude in m (0 to 20 km)."""
    h = min(altitude_m, TROPOPAUSE_M)
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_PER_M * h
