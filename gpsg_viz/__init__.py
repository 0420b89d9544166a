"""gpsg-viz: replay GPS + G-sensor logs through the thesis speed-correction method.

The Python API (`read_log`, `replay`, `compare`, `Result`: api/) is imported on first
use, so that `import gpsg_viz` stays as light as the command line's start needs.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_API = ("Result", "compare", "read_log", "replay")
__all__ = [*_API, "__version__"]


def __getattr__(name: str) -> Any:
    """The API's names, from api/ once asked for. Imported by name at run time: api/
    sits in the layers above (tests/test_layout.py), and this module below them all."""
    if name in _API:
        return getattr(importlib.import_module("gpsg_viz.api"), name)
    raise AttributeError(f"module 'gpsg_viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
