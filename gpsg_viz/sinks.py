"""Where a recording goes: a file, a viewer spawned or running, or standard output.

Rerun's conventions (`--save`, `--spawn`, `--connect`, `--stdout`), checked before
any work so that a run never fails at its end for a sink it could have refused at
its start. No rerun import: checking the options must stay cheap.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from gpsg_viz.errors import GpsgError, UsageError
from gpsg_viz.redact import redact
from gpsg_viz.runtime import NO_SPACE

DEFAULT_PORT = 9876  # Rerun's viewer listens here unless told otherwise
SCHEMES = ("rerun", "rerun+http", "rerun+https")
CONNECT_TIMEOUT_S = 2.0  # to connect, and then for the viewer's first answer
# HTTP/2's client preface and an empty SETTINGS frame: a gRPC server (Rerun's viewer)
# answers with its own SETTINGS frame at once (10 ms here); something else listening on
# the port (a web server, a silent socket) does not, and Rerun's client would wait on it
# for ever
H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
H2_SETTINGS = 4  # the frame type of the answer
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")


def connect_url(address: str) -> str:
    """`HOST:PORT`, `:PORT`, `PORT` or a full `rerun+http://HOST:PORT/proxy` -> Rerun's URL
    (credentials and query dropped: Rerun's client takes neither)."""
    text = address.strip()
    refused = UsageError(
        f"expected HOST:PORT or rerun+http://HOST:PORT/proxy, got {redact(address)!r}",
        "--connect",
    )
    if "://" not in text:
        host, _, port = text.rpartition(":") if ":" in text else ("", "", text)
        if not port.isdigit():
            raise refused
        text = f"rerun+http://{host or '127.0.0.1'}:{port}/proxy"
    parts = urlsplit(text)
    if parts.scheme not in SCHEMES:
        raise refused
    try:
        port = parts.port
    except ValueError:
        port = None
        parts = parts._replace(netloc="")
    if not parts.hostname or (parts.path or "/proxy") != "/proxy" or port == 0:
        raise refused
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
        """What can fail before the work, failing now (exit 1): no viewer to spawn or no
        screen for it, nothing listening at --connect's address or no Rerun viewer there."""
        if self.spawn and shutil.which("rerun") is None:
            raise GpsgError(
                "--spawn: no 'rerun' viewer in PATH (pip install rerun-sdk, or use --save)"
            )
        if self.spawn and not has_display():
            raise GpsgError(
                "--spawn: no display here (DISPLAY and WAYLAND_DISPLAY are unset), so no viewer "
                "can start; use --save OUT.rrd and open it where there is one"
            )
        if self.connect is not None:
            check_viewer(self.connect)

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


def has_display() -> bool:
    """Whether a window can open: always on macOS and Windows; on Linux and the BSDs, an X or
    Wayland display named in the environment (else the viewer fails at start, and Rerun's
    spawn waits for a port no one will open)."""
    if sys.platform == "darwin" or os.name == "nt":
        return True
    return any(os.environ.get(name) for name in DISPLAY_VARIABLES)


def check_viewer(url: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise the GpsgError for --connect's `url` when nothing listens there or, over plain
    HTTP, what listens does not answer as a gRPC server does, within `timeout_s` each."""
    parts = urlsplit(url)
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout_s) as peer:
            if parts.scheme != "rerun+http":  # TLS (rerun://, rerun+https://): Rerun's to check
                return
            peer.sendall(H2_PREFACE)
            answer = _read_at_most(peer, 9)
    except TimeoutError:
        raise GpsgError(
            f"--connect: {url} accepted the connection but did not answer in {timeout_s:g} s: "
            "no Rerun viewer is listening there"
        ) from None
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise GpsgError(
            f"--connect: no Rerun viewer at {url} ({reason}); start one with "
            f"`rerun --port {parts.port}`"
        ) from None
    if len(answer) < 9 or answer[3] != H2_SETTINGS:
        raise GpsgError(
            f"--connect: what listens at {url} is not a Rerun viewer (it does not speak gRPC)"
        )


def viewer_gone(url: str, timeout_s: float = 1.0) -> bool:
    """Whether nothing listens at the viewer's address any more (the connection is refused);
    a slow or unreachable host is not taken as gone."""
    parts = urlsplit(url)
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=timeout_s).close()
    except ConnectionRefusedError:
        return True
    except OSError:
        return False
    return False


def _read_at_most(peer: socket.socket, size: int) -> bytes:
    """Up to `size` bytes, fewer if the peer closes first."""
    data = b""
    while len(data) < size:
        piece = peer.recv(size - len(data))
        if not piece:
            break
        data += piece
    return data


PIPE_READ_BYTES = 1 << 20


class StdoutPipe:
    """A pipe that Rerun's file sink writes the stream into, and a thread copying it to
    standard output.

    Rerun's own stdout sink deadlocked when the reader went away early (`| head -c 100`:
    4 runs in 13 hung in its set_sinks, deaf to signals); here the error is ours to see.
    When standard output takes no more, the copy goes on reading (Rerun never blocks) and
    drops what it reads; `broken` says the reader went away, `error` what else failed.
    `on_stop` is called once at the first failure (the recording stops early).
    """

    def __init__(self, on_stop: Callable[[], None] | None = None, out_fd: int = 1):
        self._read_fd, self._write_fd = os.pipe()
        self._out_fd = out_fd
        self._on_stop = on_stop
        self.broken = False
        self.error: OSError | None = None
        self._thread = threading.Thread(target=self._copy, name="gpsg-stdout", daemon=True)
        self._thread.start()

    @staticmethod
    def available() -> bool:
        """Whether an open file descriptor has a name to open (`/dev/fd`: Linux, macOS, BSDs)."""
        return os.path.isdir("/dev/fd")

    @property
    def path(self) -> str:
        """The name Rerun opens: the pipe's writing end."""
        return f"/dev/fd/{self._write_fd}"

    def _copy(self) -> None:
        failed = False
        while piece := os.read(self._read_fd, PIPE_READ_BYTES):
            if failed:
                continue
            try:
                view = memoryview(piece)
                while view:
                    view = view[os.write(self._out_fd, view) :]
            except OSError as exc:
                failed = True
                self.broken = isinstance(exc, BrokenPipeError)
                self.error = None if self.broken else exc
                if self._on_stop is not None:
                    self._on_stop()
        os.close(self._read_fd)

    def close(self, timeout_s: float) -> None:
        """Close our writing end (Rerun closed its own) and wait up to `timeout_s` for the
        copy to finish."""
        if self._write_fd >= 0:
            os.close(self._write_fd)
            self._write_fd = -1
        self._thread.join(timeout_s)

    def check(self) -> None:
        """Raise what stopped the copy, if anything did."""
        if self.broken:
            raise GpsgError(
                "standard output was closed before the whole recording was written "
                "(the reader went away)"
            )
        if self.error is not None:
            if self.error.errno in NO_SPACE:
                raise GpsgError("no space left on device writing standard output")
            raise GpsgError(f"cannot write to standard output: {self.error.strerror}")
