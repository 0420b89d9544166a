"""Seeded synthetic drives (`drive`), their writers into a device log (`native_writer`, and
`phone_writer` for a phone's CSV export) and the device classes that recipe both
(`devices`: `gpsg-viz simulate --device NAME`).

The simulator owns its writers: the readers in `gpsg_viz.logs` know nothing of them,
and a simulated log feeds them like any device's would.
"""

from gpsg_viz.simulate.drive import (
    DRIVE_CYCLES,
    GRADE_PROFILES,
    DriveCycle,
    DriveParams,
    GradeProfile,
    GradeProfileError,
    Mount,
    SimulatedDrive,
    grade_profile,
    load_grade_csv,
    simulate_drive,
    true_motion,
)

__all__ = [
    "DRIVE_CYCLES",
    "GRADE_PROFILES",
    "DriveCycle",
    "DriveParams",
    "GradeProfile",
    "GradeProfileError",
    "Mount",
    "SimulatedDrive",
    "grade_profile",
    "load_grade_csv",
    "simulate_drive",
    "true_motion",
]
