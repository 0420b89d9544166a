"""Physical constants and unit factors, one name each, used by every module.

The thesis scales counts with g = 9.81 m/s^2 (METHOD.md section 4), so that is
the g here too, not the standard 9.80665: the tests check its worked numbers.
"""

from __future__ import annotations

GRAVITY_MS2 = 9.81  # m/s^2 per g: acceleration = counts * 9.81 / counts_per_g
KMH_PER_MS = 3.6  # km/h per m/s
KMH_PER_KNOT = 1.852  # km/h per knot (RMC reports speed over ground in knots)
KMH_PER_MPH = 1.609344  # km/h per statute mile per hour
EARTH_RADIUS_M = 6_371_008.8  # WGS84 mean radius, for local east/north metres

# a speed unit's name, as users type it -> km/h per one of it
KMH_PER_SPEED_UNIT = {"m/s": KMH_PER_MS, "km/h": 1.0, "knots": KMH_PER_KNOT, "mph": KMH_PER_MPH}

# the standard atmosphere's height for a pressure p: h = SCALE * (1 - (p / p0) ** EXPONENT)
BARO_HEIGHT_SCALE_M = 44_330.8  # m
BARO_EXPONENT = 0.190263
M_PER_FT = 0.3048  # metres per international foot
# a pressure unit's name -> kPa per one of it
KPA_PER_PRESSURE_UNIT = {"kPa": 1.0, "hPa": 0.1, "Pa": 0.001}
