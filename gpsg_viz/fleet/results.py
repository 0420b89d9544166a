"""What one task gives back, and its two files under DIR/logs, which let a later run reuse it.

`<key>.json` is exactly the `compare --json` document of that log and configuration;
`<key>.meta.json` holds what the table needs besides (the log's length, the source,
the tool version). The document is written last, so it marks the pair as complete.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from gpsg_viz import json_text
from gpsg_viz.atomic import atomic_output

OK, ERROR = "ok", "error"


@dataclass(frozen=True)
class TaskResult:
    """One (log, configuration): its document when scored, else the one-line reason."""

    key: str
    source: str
    configuration: str
    version: str
    status: str = OK
    message: str = ""
    sha256: str = ""
    log_format: str = ""
    duration_s: float | None = None
    windows: int = 0
    elapsed_s: float = 0.0  # the task's own time, for run.json (never in the table)
    document: dict | None = field(default=None, repr=False)
    reused: bool = False


def document_path(logs_dir: Path, key: str) -> Path:
    return logs_dir / f"{key}.json"


def meta_path(logs_dir: Path, key: str) -> Path:
    return logs_dir / f"{key}.meta.json"


def write_result(logs_dir: Path, result: TaskResult) -> list[Path]:
    """Both files of a scored result, each atomically, the document last; errors write none
    (the next run tries the log again)."""
    if result.status != OK or result.document is None:
        return []
    meta = asdict(replace(result, document=None))
    for transient in ("document", "elapsed_s", "reused"):
        meta.pop(transient)
    written = []
    for path, content in (
        (meta_path(logs_dir, result.key), meta),
        (document_path(logs_dir, result.key), result.document),
    ):
        with atomic_output(path) as temporary:
            temporary.write_text(json_text.dumps(content) + "\n")
        written.append(path)
    return written


def read_result(logs_dir: Path, key: str) -> TaskResult | None:
    """An earlier run's result under `key`, or None when either file is missing or unusable."""
    try:
        meta = json.loads(meta_path(logs_dir, key).read_text())
        document = json.loads(document_path(logs_dir, key).read_text())
    except (OSError, ValueError):
        return None
    with contextlib.suppress(TypeError, KeyError, AttributeError):
        result = TaskResult(**meta, document=document, reused=True)
        tool, source = document["tool"], document["input"]
        if (
            result.key == key
            and result.status == OK
            and tool.get("version") == result.version
            and source.get("sha256") == result.sha256
            and source.get("path") == result.source
        ):
            return result
    return None
