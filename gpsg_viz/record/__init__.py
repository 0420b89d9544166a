"""The only place that knows Rerun: entity paths, styles, blueprint and the .rrd file."""

from gpsg_viz.record.recording import Recording, open_recording, save_recording

__all__ = ["Recording", "open_recording", "save_recording"]
