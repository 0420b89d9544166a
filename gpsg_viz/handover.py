"""A short GIL switch interval while threads that need the GIL briefly run beside Python code.

The reader's numpy workers and the thread sending samples to Rerun spend most
of their time without the GIL, but take it at every numpy or Rerun call, while
the main thread runs Python (pynmea2, the method) and holds it. At Python's
default 5 ms switch interval each of those calls can wait up to 5 ms for it.
Measured on a day at 125 Hz, 2 CPUs: the read 5.1 -> 4.0 s (with larger
blocks), the method beside the sample thread 2.03 -> 1.79 s, at 0.1 ms.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator

SWITCH_INTERVAL_S = 1e-4

_lock = threading.Lock()
_holders = 0
_saved_s = 0.0


@contextlib.contextmanager
def short_switch_interval() -> Iterator[None]:
    """The switch interval at most SWITCH_INTERVAL_S while any thread is inside this block."""
    global _holders, _saved_s
    with _lock:
        if _holders == 0:
            _saved_s = sys.getswitchinterval()
            sys.setswitchinterval(min(_saved_s, SWITCH_INTERVAL_S))
        _holders += 1
    try:
        yield
    finally:
        with _lock:
            _holders -= 1
            if _holders == 0:
                sys.setswitchinterval(_saved_s)
