"""Seeded synthetic drives (`drive`) and their writer into a device log (`native_writer`).

The simulator owns its writer: the readers in `gpsg_viz.logs` know nothing of it,
and a simulated log feeds them like any device's would.
"""

from gpsg_viz.simulate.drive import (
    GRADE_PROFILES,
    DriveParams,
    GradeProfile,
    GradeProfileError,
    SimulatedDrive,
    grade_profile,
    load_grade_csv,
    simulate_drive,
    true_motion,
)

__all__ = [
    "GRADE_PROFILES",
    "DriveParams",
    "GradeProfile",
    "GradeProfileError",
    "SimulatedDrive",
    "grade_profile",
    "load_grade_csv",
    "simulate_drive",
    "true_motion",
]
