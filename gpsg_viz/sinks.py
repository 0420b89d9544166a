"""Where a recording goes: a file, a viewer spawned or running, or standard output.

Rerun's conventions (`--save`, `--spawn`, `--connect`, `--stdout`), checked before
any work so that a run never fails at its end for a sink it could have refused at
its start. No rerun import: checking the options must stay cheap.
"""

from __future__ import annotations

import os
import shutil
import socket
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from gpsg_viz.errors import GpsgError, UsageError

DEFAULT_PORT = 9876  # Rerun's viewer listens here unless told otherwise
SCHEMES = ("rerun", "rerun+http", "rerun+https")
CONNECT_TIMEOUT_S = 2.0


def connect_url(address: str) -> str:
    """`HOST:PORT`, `:PORT`, `PORT` or a full `rerun+http://HOST:PORT/proxy` -> Rerun's URL."""
    text = address.strip()
    if "://" not in text:
        host, _, port = text.rpartition(":") if ":" in text else ("", "", text)
        if not port.isdigit():
            raise UsageError(
                f"expected HOST:PORT or rerun+http://HOST:PORT/proxy, got {address!r}", "--connect"
            )
        text = f"rerun+http://{host or '127.0.0.1'}:{port}/proxy"
    parts = urlsplit(text)
    if parts.scheme not in SCHEMES:
        raise UsageError(
            f"expected HOST:PORT or rerun+http://HOST:PORT/proxy, got {address!r}", "--connect"
        )
    try:
        port = parts.port
    except ValueError:
        port = None
        parts = parts._replace(netloc="")
    if not parts.hostname or (parts.path or "/proxy") != "/proxy" or port == 0:
        raise UsageError(
            f"expected HOST:PORT or rerun+http://HOST:PORT/proxy, got {address!r}", "--connect"
        )
    default = 443 if parts.scheme == "rerun+https" else DEFAULT_PORT
    return f"{parts.scheme}://{parts.hostname}:{port or default}/proxy"


@dataclass(frozen=True)
class Sinks:
    """The sinks asked for on one run; any number of save, spawn and connect, or stdout alone."""

    save: Path | None = None
    connect: str | None = None  # Rerun's URL (connect_url)
    spawn: bool = False
    stdout: bool = False

    @property
    def any(self) -> bool:
        return self.save is not None or self.connect is not None or self.spawn or self.stdout

    @property
    def live(self) -> bool:
        """A viewer watches as the data comes (its blueprint should become active)."""
        return self.connect is not None or self.spawn

    def check_usage(self) -> None:
        """Sinks Rerun cannot serve together are a usage error (exit 2).

        `set_sinks` tees a file and gRPC viewers, but standard output is a sink of
        its own (`rec.stdout()`), and the stream there must be nothing but the stream.
        """
        if self.stdout and os.isatty(1):
            raise UsageError(
                "standard output is a terminal: pipe it, e.g. "
                "`gpsg-viz replay LOG --stdout | rerun -`",
                "--stdout",
            )
        if self.stdout:
            for option, given in (
                ("--save", self.save is not None),
                ("--connect", self.connect is not None),
                ("--spawn", self.spawn),
            ):
                if given:
                    raise UsageError(
                        "standard output carries the stream alone: give --stdout or "
                        f"{option}, not both",
                        option,
                    )

    def check_reachable(self) -> None:
        """What can fail before the work, failing now (exit 1): no viewer to spawn, nothing
        listening at --connect's address."""
        if self.spawn and shutil.which("rerun") is None:
            raise GpsgError(
                "--spawn: no 'rerun' viewer in PATH (pip install rerun-sdk, or use --save)"
            )
        if self.connect is not None:
            parts = urlsplit(self.connect)
            try:
                with socket.create_connection(
                    (parts.hostname, parts.port), timeout=CONNECT_TIMEOUT_S
                ):
                    pass
            except OSError as exc:
                reason = exc.strerror or type(exc).__name__
                raise GpsgError(
                    f"--connect: no Rerun viewer at {self.connect} ({reason}); start one with "
                    f"`rerun --port {parts.port}`"
                ) from None

    def described(self) -> str:
        """Where the recording went, for the run's last line."""
        went = []
        if self.save is not None:
            went.append(f"saved {self.save}")
        if self.spawn:
            went.append("streamed to a spawned viewer")
        if self.connect is not None:
            went.append(f"streamed to {self.connect}")
        if self.stdout:
            went.append("streamed to standard output")
        if not went:
            return (
                "no recording saved or streamed "
                "(use --save OUT.rrd, --spawn, --connect ADDR or --stdout)"
            )
        return ", ".join(went)
