"""Preloaded in each LocalCluster worker process (Dask's `preload`): set up before any task.

Ctrl-C in a terminal reaches every process of its group, the workers too; the client
alone decides what an interruption does (it keeps what finished and closes the
cluster, whose nannies then stop the workers), so a worker ignores SIGINT rather than
print a traceback of its event loop.
"""

from __future__ import annotations

import signal


def dask_setup(_worker: object) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
