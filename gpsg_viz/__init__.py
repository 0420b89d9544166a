"""gpsg-viz: replay GPS + G-sensor logs through the thesis speed-correction method."""

__version__ = "0.1.0"
