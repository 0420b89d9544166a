"""Calibrations: what a device learns from the log before an outage (axis, lag, bias, grade)."""
