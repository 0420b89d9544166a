"""Every entity path of a recording, declared once: the recorder, the blueprint and the
tests use these names, and a test keeps the README's table of views true to them.

The paths are an interface (users' scripts and viewer layouts name them): rename
none. `<method>` stands for a method's name (`vd9`, `kf`), `<marker>` for one of its
markers (`corrections`, `predicted`, `gated`), `<series>` for an internal series and
`<window>` for an outage sweep's window, numbered from 1 (as `--sweep-window` takes it).
"""

from __future__ import annotations

SPEED = "speed"
SPEED_GPS = "speed/gps"
SPEED_GPS_WITHHELD = "speed/gps_withheld"
SPEED_GPS_REPORTED = "speed/gps_reported"
SPEED_REFERENCE = "speed/reference"
OUTAGE = "outage"
OUTAGE_SWEEP = "outage/sweep"
ACCEL = "accel"
ACCEL_RAW = "accel/raw"
ACCEL_FORWARD = "accel/forward"
AD = "ad"
AD_COUNT = "ad/count"
LS = "ls"
LS_SLOPE = "ls/slope"
LS_SLOPE_DIFF = "ls/slope_diff"
LS_DEPARTURE = "ls/departure"
LS_THRESHOLD = "ls/threshold"
LS_PREDICTED = "ls/predicted"
MAP = "map"
MAP_GPS = "map/gps"
MAP_GPS_TRACK = "map/gps/track"
MAP_DEAD_RECKONING = "map/dead_reckoning"
EVENTS = "events"
METRICS = "metrics"
POSITION_ERROR = "position_error"
CALIBRATION = "calibration"
CALIBRATION_LAG = "calibration/lag"
CALIBRATION_LAG_CHOSEN = "calibration/lag/chosen"
CALIBRATION_FORWARD = "calibration/forward"
CALIBRATION_GRADE = "calibration/grade"
CALIBRATION_BIAS = "calibration/bias"
CALIBRATION_STANDSTILL = "calibration/standstill"
CALIBRATION_VIBRATION = "calibration/vibration"
CALIBRATION_LAG_APPLIED = "calibration/lag/applied"
DIAGNOSTICS = "diagnostics"
HEADER = "header"
VD_MARGIN = "vd_margin"
LS_EVENTS = "events/ls"
TRACK = "track"
TRACK_GPS = "track/gps"
TRACK_GPS_POSITION = "track/gps/position"
TRACK_DEAD_RECKONING = "track/dead_reckoning"
TRACK_SCALE = "track/scale"


def speed(method: str) -> str:
    return f"{SPEED}/{method}"


def marker(method: str, entity: str) -> str:
    """A method's decisions drawn on the speed view (`/speed/vd9/corrections`)."""
    return f"{SPEED}/{method}/{entity}"


def events(method: str) -> str:
    return f"{EVENTS}/{method}"


def series(method: str, entity: str) -> str:
    """A method's internal series (`/kf/bias`)."""
    return f"{method}/{entity}"


def sweep_window(number: int | str) -> str:
    """One window of an outage sweep, numbered from 1 (`/outage/sweep/2`)."""
    return f"{OUTAGE_SWEEP}/{number}"


def dead_reckoning(method: str) -> str:
    return f"{MAP_DEAD_RECKONING}/{method}"


def position_error(method: str) -> str:
    return f"{POSITION_ERROR}/{method}"


def vd_margin(method: str) -> str:
    """A VD method's |v - gps| before its decision, beside its threshold (`/vd_margin/vd9`)."""
    return f"{VD_MARGIN}/{method}"


def track_dead_reckoning(method: str) -> str:
    """A method's dead-reckoned position in local metres (`/track/dead_reckoning/vd9`)."""
    return f"{TRACK_DEAD_RECKONING}/{method}"


# every path a recording may hold, as the README's table of views writes them
DOCUMENTED = (
    f"/{SPEED_GPS}",
    f"/{SPEED_GPS_WITHHELD}",
    f"/{SPEED_GPS_REPORTED}",
    f"/{SPEED_REFERENCE}",
    "/" + speed("<method>"),
    "/" + marker("<method>", "<marker>"),
    f"/{ACCEL_RAW}",
    f"/{ACCEL_FORWARD}",
    f"/{AD_COUNT}",
    f"/{LS_SLOPE}",
    f"/{LS_SLOPE_DIFF}",
    f"/{LS_DEPARTURE}",
    f"/{LS_THRESHOLD}",
    f"/{LS_PREDICTED}",
    f"/{OUTAGE}",
    "/" + sweep_window("<window>"),
    f"/{MAP_GPS}",
    f"/{MAP_GPS_TRACK}",
    "/" + dead_reckoning("<method>"),
    "/" + events("<method>"),
    f"/{LS_EVENTS}",
    f"/{METRICS}",
    "/" + position_error("<method>"),
    "/" + series("<method>", "<series>"),
    f"/{CALIBRATION_GRADE}",
    f"/{CALIBRATION_LAG}",
    f"/{CALIBRATION_LAG_CHOSEN}",
    f"/{CALIBRATION_LAG_APPLIED}",
    f"/{CALIBRATION_FORWARD}",
    f"/{CALIBRATION_BIAS}",
    f"/{CALIBRATION_STANDSTILL}",
    f"/{CALIBRATION_VIBRATION}",
    f"/{DIAGNOSTICS}",
    f"/{HEADER}",
    "/" + vd_margin("<method>"),
    f"/{TRACK_GPS}",
    f"/{TRACK_GPS_POSITION}",
    "/" + track_dead_reckoning("<method>"),
    f"/{TRACK_SCALE}",
)
