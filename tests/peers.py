"""Fake `--connect` peers on 127.0.0.1, each on a free port, served from a daemon thread.

- "silent": accepts and never reads nor answers (something listening that is not Rerun)
- "http1": answers any bytes with an HTTP/1.1 400 and closes (a web server)
- "h2_silent": answers the HTTP/2 preface with a SETTINGS frame, as Rerun's viewer does,
  then reads everything and never answers again (a gRPC peer that stopped)
- "h2_then_gone": the same, but after `cut_bytes` received it closes the connection and
  stops listening (a viewer killed mid-stream: its port then refuses)
"""

from __future__ import annotations

import contextlib
import socket
import threading
from collections.abc import Iterator

SETTINGS_FRAME = bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])  # an empty HTTP/2 SETTINGS frame


class FakePeer:
    def __init__(self, mode: str, cut_bytes: int = 20_000):
        self.mode = mode
        self.cut_bytes = cut_bytes
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(16)
        self.port = self.listener.getsockname()[1]
        self.received = 0
        self.accepted = 0
        self._open: list[socket.socket] = []
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while True:
            try:
                peer, _ = self.listener.accept()
            except OSError:
                return
            self.accepted += 1
            self._open.append(peer)
            if self.mode != "silent":
                threading.Thread(target=self._serve, args=(peer,), daemon=True).start()

    def _serve(self, peer: socket.socket) -> None:
        with contextlib.suppress(OSError):
            if self.mode == "http1":
                peer.recv(1024)
                peer.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                peer.close()
                return
            peer.sendall(SETTINGS_FRAME)
            while piece := peer.recv(1 << 16):
                self.received += len(piece)
                if self.mode == "h2_then_gone" and self.received > self.cut_bytes:
                    self.listener.close()  # later connections are refused
                    peer.close()
                    return

    def close(self) -> None:
        for sock in [self.listener, *self._open]:
            with contextlib.suppress(OSError):
                sock.close()


@contextlib.contextmanager
def fake_peer(mode: str, cut_bytes: int = 20_000) -> Iterator[FakePeer]:
    peer = FakePeer(mode, cut_bytes)
    try:
        yield peer
    finally:
        peer.close()
