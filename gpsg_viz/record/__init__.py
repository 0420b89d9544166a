"""The only place that knows Rerun: entity paths, styles, blueprint and the .rrd file."""

from gpsg_viz.record.recording import save_recording

__all__ = ["save_recording"]
