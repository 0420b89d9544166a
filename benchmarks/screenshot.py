"""Take a screenshot of a Rerun recording (.rrd) in the real, headless Rerun viewer.

Works on a machine with no GPU and no screen, through Mesa's software Vulkan
rasteriser (Debian: ``apt-get install -y mesa-vulkan-drivers``).

    python benchmarks/screenshot.py IN.rrd OUT.png [--time-s SECONDS] [--size 1600x1000]
                                    [--timeline NAME] [--view NAME [--maximize]]
                                    [--timeout 120] [--direct]

By default the viewer is started headless on a free 127.0.0.1 port and driven with
``rerun.experimental.ViewerClient``: it opens the recording, puts the time cursor at
``--time-s`` (or at the end of the timeline), pauses, and screenshots until three
captures in a row are identical, so that data still loading and notification toasts
fading out do not end up in the picture. ``--view NAME`` (a view's title, e.g. "Kalman
filter state") makes that view the active tab of every tab group holding it, by
rewriting the recording's blueprint through the client (``get_blueprint`` /
``set_blueprint``); with ``--maximize`` it fills the window. ``--direct`` uses the viewer's own
``--screenshot-to`` instead: quicker, but it fires as soon as the first frames are
painted, so a recording larger than a few MB comes out with empty plots.

The viewer process is always ended by its PID, also on error, timeout or Ctrl-C.
Exit code 0 on success; 1 on failure, with the reason (and the viewer's last log lines
when the viewer is at fault) on stderr; 2 for bad arguments; 130 when interrupted.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

BACKTRACE_LINE = re.compile(r"^\s*(\d+: |at )")
STABLE_FRAMES = 3  # identical captures in a row that count as "settled"
MIN_CAPTURE_INTERVAL_S = 0.5


class ScreenshotError(Exception):
    """A failure with a message meant for the user; ``viewer_failed`` asks for the viewer's log."""

    def __init__(self, message: str, viewer_failed: bool = False) -> None:
        super().__init__(message)
        self.viewer_failed = viewer_failed


def viewer_binary() -> Path:
    """Locate the native viewer binary shipped in rerun-sdk's ``rerun_cli`` package."""
    try:
        import rerun_cli  # type: ignore[import-not-found]
    except ImportError:
        raise ScreenshotError("rerun-sdk is not installed in this Python") from None
    path = Path(rerun_cli.__file__).parent / "rerun"
    if not path.is_file():
        raise ScreenshotError(f"Rerun viewer binary not found at {path} (is rerun-sdk installed?)")
    return path


def free_port() -> int:
    """Ask the OS for a free TCP port on 127.0.0.1."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``WIDTHxHEIGHT`` (logical points)."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT, e.g. 1600x1000, got {text!r}"
        ) from None
    if width < 100 or height < 100:
        raise argparse.ArgumentTypeError(f"window size too small: {text}")
    return width, height


def headless_args(port: int, size: tuple[int, int]) -> list[str]:
    """Viewer flags: headless, no welcome screen (it would fetch examples), 127.0.0.1 only."""
    width, height = size
    return ["--headless", "--hide-welcome-screen", "--bind", "127.0.0.1", "--port", str(port),
            "--window-size", f"{width}x{height}"]  # fmt: skip


class Viewer:
    """A headless viewer process, ended by its PID on close, with a hard deadline."""

    def __init__(self, args: list[str], deadline_s: float) -> None:
        self.log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - closed in close()
            prefix="rerun-viewer-", suffix=".log", delete=False
        )
        env = os.environ | {"CI": "1", "WGPU_BACKEND": "vulkan"}
        env.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())
        self.proc = subprocess.Popen(
            [str(viewer_binary()), *args],
            stdin=subprocess.DEVNULL,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        self.deadline_s = deadline_s
        self.timed_out = False
        self._timer = threading.Timer(deadline_s, self._on_deadline)
        self._timer.daemon = True
        self._timer.start()

    def _on_deadline(self) -> None:
        self.timed_out = True
        self.stop()

    def check(self) -> None:
        """Raise if the deadline has passed or the viewer has exited."""
        if self.timed_out:
            raise ScreenshotError(f"timed out after {self.deadline_s:g} s", viewer_failed=True)
        code = self.proc.poll()
        if code is not None:
            raise ScreenshotError(f"viewer exited early with code {code}", viewer_failed=True)

    def stop(self) -> None:
        """End the viewer by its PID: SIGTERM, then SIGKILL after 5 s."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)

    def log_tail(self, lines: int = 15) -> str:
        """The last lines of the viewer's output, for error messages."""
        self.log.flush()
        text = Path(self.log.name).read_text(errors="replace")
        text = re.sub(r"\x1b\[[0-9;]*m", "", text)  # drop colour codes
        kept = [ln for ln in text.splitlines() if ln.strip() and not BACKTRACE_LINE.match(ln)]
        tail = "\n".join(kept[-lines:])
        if "No graphics adapter" in text:
            tail += (
                "\nhint: no Vulkan device; install Mesa's: apt-get install -y mesa-vulkan-drivers"
            )
        return tail

    def close(self) -> None:
        """Stop the viewer and remove its log."""
        self._timer.cancel()
        self.stop()
        self.log.close()
        Path(self.log.name).unlink(missing_ok=True)


def write_atomic(path: Path, data: bytes) -> None:
    """Write bytes to a temporary file beside ``path``, then rename it into place."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def check_png(path: Path) -> None:
    """Raise unless ``path`` is a non-trivial PNG file."""
    if not path.is_file() or path.stat().st_size < 1000:
        raise ScreenshotError(f"no screenshot was written to {path}")
    if path.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
        raise ScreenshotError(f"{path} is not a PNG")


def shoot_direct(rrd: Path, out: Path, size: tuple[int, int], timeout: float) -> None:
    """Use the viewer's own ``--screenshot-to`` (may capture before the data has loaded)."""
    tmp = out.with_name(f".{out.stem}.tmp.png")
    tmp.unlink(missing_ok=True)
    viewer = Viewer(
        [*headless_args(free_port(), size), "--screenshot-to", str(tmp), str(rrd)], timeout
    )
    try:
        try:
            code = viewer.proc.wait(timeout=timeout + 1)
        except subprocess.TimeoutExpired:
            code = None
        if viewer.timed_out or code is None:
            raise ScreenshotError(
                f"timed out after {timeout:g} s\nviewer log:\n{viewer.log_tail()}"
            )
        if code != 0:
            raise ScreenshotError(
                f"viewer exited with code {code}\nviewer log:\n{viewer.log_tail()}"
            )
        check_png(tmp)
        tmp.replace(out)
    finally:
        viewer.close()
        tmp.unlink(missing_ok=True)


def connect(viewer: Viewer, url: str) -> Any:
    """Connect a ViewerClient once the viewer answers."""
    from rerun.experimental import ViewerClient

    last_error: Exception | None = None
    while True:
        viewer.check()
        try:
            client = ViewerClient.connect(url)
            client.get_state()
            return client
        except Exception as error:  # the server is not up yet
            last_error = error
            if viewer.timed_out:
                raise ScreenshotError(f"viewer did not answer: {last_error}") from error
            time.sleep(0.2)


def pick_timeline(recording: Any, name: str | None, want_seconds: bool) -> Any:
    """Choose the timeline to seek on: ``name``, else the current one, else a time-like one."""
    timelines = {tl.name: tl for tl in recording.timelines}
    if not timelines:
        raise ScreenshotError("the recording has no timelines")
    if name is not None:
        if name not in timelines:
            raise ScreenshotError(f"no timeline {name!r}; the recording has {sorted(timelines)}")
        chosen = timelines[name]
    else:
        chosen = timelines.get(recording.current_timeline or "")
        if chosen is None or (want_seconds and chosen.time_type == "sequence"):
            time_like = [tl for tl in timelines.values() if tl.time_type != "sequence"]
            chosen = time_like[0] if time_like else next(iter(timelines.values()))
    if want_seconds and chosen.time_type == "sequence":
        raise ScreenshotError(
            f"--time-s needs a duration or timestamp timeline, {chosen.name!r} is a sequence"
        )
    return chosen


def seek(client: Any, recording: Any, timeline_name: str | None, time_s: float | None) -> None:
    """Put the paused time cursor at ``time_s`` (seconds from the timeline's start) or the end."""
    timeline = pick_timeline(recording, timeline_name, time_s is not None)
    if timeline.start is None or timeline.end is None:
        raise ScreenshotError(f"timeline {timeline.name!r} holds no data")
    origin = timeline.start if timeline.time_type == "timestamp" else 0
    if time_s is None:
        value = timeline.end
    else:
        value = origin + round(time_s * 1e9)
        if not timeline.start <= value <= timeline.end:
            print(
                f"warning: {time_s:g} s lies outside timeline {timeline.name!r} "
                f"({(timeline.start - origin) / 1e9:g}..{(timeline.end - origin) / 1e9:g} s)",
                file=sys.stderr,
            )
    kind: dict[str, Any]
    if timeline.time_type == "sequence":
        kind = {"sequence": int(value)}
    elif timeline.time_type == "duration":
        kind = {"duration": np.timedelta64(int(value), "ns")}
    else:
        kind = {"timestamp": np.datetime64(int(value), "ns")}
    client.set_time(timeline.name, play_state="paused", recording=recording.store_id, **kind)


def select_view(client: Any, store_id: Any, name: str, maximize: bool) -> None:
    """Make the view titled ``name`` the active tab wherever it sits in tabs; maximise it."""
    blueprint = client.get_blueprint(store_id=store_id).blueprint
    views = {
        path.removeprefix("/view/"): parts["ViewBlueprint"].get("display_name", "")
        for path, parts in blueprint.items()
        if path.startswith("/view/") and "ViewBlueprint" in parts
    }
    chosen = [view for view, title in views.items() if title.lower() == name.lower()]
    if not chosen:
        chosen = [view for view, title in views.items() if title.lower().startswith(name.lower())]
    if len(chosen) != 1:
        titles = ", ".join(repr(t) for t in sorted(views.values()))
        what = "no" if not chosen else "more than one"
        raise ScreenshotError(f"{what} view titled {name!r}; the views: {titles}")
    entry = f"view/{chosen[0]}"
    for parts in blueprint.values():
        container = parts.get("ContainerBlueprint")
        tabs = container is not None and container.get("container_kind") == "Tabs"
        if tabs and entry in container.get("contents", []):
            container["active_tab"] = entry
    if maximize:
        blueprint.setdefault("/viewport", {}).setdefault("ViewportBlueprint", {})
        blueprint["/viewport"]["ViewportBlueprint"]["maximized"] = chosen[0]
    client.set_blueprint(blueprint, store_id=store_id)


def shoot_client(
    rrd: Path,
    out: Path,
    size: tuple[int, int],
    timeout: float,
    time_s: float | None,
    timeline: str | None,
    view: str | None = None,
    maximize: bool = False,
) -> None:
    """Open ``rrd`` in a headless viewer, seek, wait until the picture settles, save it."""
    port = free_port()
    viewer = Viewer(headless_args(port, size), timeout)
    last_png = b""
    try:
        try:
            client = connect(viewer, f"rerun+http://127.0.0.1:{port}/proxy")
            opened = client.open(str(rrd))
            if not opened.store_ids:
                raise ScreenshotError(f"the viewer opened no recording from {rrd}")
            store_id = opened.store_ids[0]
            while True:  # wait for the chunk index and the timelines
                viewer.check()
                state = client.get_state()
                recording = next((r for r in state.recordings if r.store_id == store_id), None)
                if recording and recording.timelines and not state.loading:
                    break
                time.sleep(0.2)
            if view is not None:
                select_view(client, store_id, view, maximize)
            seek(client, recording, timeline, time_s)
            hashes: list[str] = []
            while len(hashes) < STABLE_FRAMES or len(set(hashes[-STABLE_FRAMES:])) != 1:
                viewer.check()
                started = time.monotonic()
                last_png = client.take_screenshot()
                hashes.append(hashlib.sha256(last_png).hexdigest())
                time.sleep(max(0.0, MIN_CAPTURE_INTERVAL_S - (time.monotonic() - started)))
            for view in client.get_state().views:
                for report in view.reports:
                    note = f"{report.severity}: view {view.name!r}: {report.summary}"
                    print(note, file=sys.stderr)
        except ScreenshotError:
            raise
        except Exception as error:
            viewer.check()  # prefer "timed out" / "viewer exited" over the raw client error
            raise ScreenshotError(f"{type(error).__name__}: {error}", viewer_failed=True) from error
        write_atomic(out, last_png)
        check_png(out)
    except ScreenshotError as error:
        message = str(error)
        if last_png:
            partial = out.with_name(out.stem + ".unsettled.png")
            write_atomic(partial, last_png)
            message += f" (last capture, before the picture settled: {partial})"
        if error.viewer_failed:
            message += f"\nviewer log (last lines):\n{viewer.log_tail()}"
        raise ScreenshotError(message) from error
    finally:
        viewer.close()


def _raise_on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(f"screenshot: killed by signal {signum}")


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rrd", type=Path, help="recording to show (.rrd)")
    parser.add_argument("out", type=Path, help="PNG to write")
    parser.add_argument(
        "--time-s", type=float, help="time cursor, seconds from the timeline's start (default: end)"
    )
    parser.add_argument("--timeline", help="timeline to seek on (default: the current one)")
    parser.add_argument("--view", help="make the view with this title the active tab")
    parser.add_argument(
        "--maximize", action="store_true", help="with --view: the view fills the window"
    )
    parser.add_argument("--size", type=parse_size, default=(1600, 1000), help="WIDTHxHEIGHT points")
    parser.add_argument("--timeout", type=float, default=120.0, help="give up after this many s")
    parser.add_argument(
        "--direct", action="store_true", help="use the viewer's --screenshot-to (small files only)"
    )
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _raise_on_sigterm)

    rrd: Path = args.rrd.resolve()
    out: Path = args.out.resolve()
    started = time.monotonic()
    try:
        if not rrd.is_file():
            raise ScreenshotError(f"no such recording: {rrd}")
        if not out.parent.is_dir():
            raise ScreenshotError(f"output folder does not exist: {out.parent}")
        if args.direct:
            if args.time_s is not None or args.timeline is not None or args.view is not None:
                raise ScreenshotError("--direct cannot seek: drop --time-s / --timeline / --view")
            shoot_direct(rrd, out, args.size, args.timeout)
        else:
            if args.maximize and args.view is None:
                raise ScreenshotError("--maximize needs --view NAME")
            shoot_client(
                rrd, out, args.size, args.timeout, args.time_s, args.timeline, args.view,
                args.maximize,
            )  # fmt: skip
    except ScreenshotError as error:
        print(f"screenshot failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("screenshot: interrupted", file=sys.stderr)
        return 130
    print(f"wrote {out} in {time.monotonic() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
