"""Deprecated, and a no-op: the GIL switch interval is set once, for the whole command,
by gpsg_viz.runtime at the entry point; a library call no longer changes it.

Kept only so the two remaining uses (gpsg_viz/logs/native.py,
gpsg_viz/record/recording.py, removed on their own branches) still import;
delete this module at their merge.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def short_switch_interval() -> Iterator[None]:
    """Does nothing (see the module docstring)."""
    yield
