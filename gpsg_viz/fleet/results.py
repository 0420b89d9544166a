"""What one task gives back, and its two files under DIR/logs, which let a later run reuse it.

`<key>.json` is exactly the `compare --json` document of that log and configuration;
`<key>.meta.json` holds what the table needs besides (the log's length, the source,
the tool version), the log's identity (size, times and inode: a later run that finds them
unchanged need not read the log again) and `entry_sha256`, a digest of both files'
contents, so an entry edited or damaged since is scored again rather than trusted. The
document is written last, so it marks the pair as complete. Credentials in the source's
URL are masked in both (redact.py).

Where the workers see this machine's files (in-process, a LocalCluster), the task writes
both files itself and gives back only its table rows and outage errors (`rows`,
`outage_ends`): the document stays where it was made.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from gpsg_viz import json_text
from gpsg_viz.atomic import atomic_output
from gpsg_viz.redact import redact_all

from .schema import Unusable, check_document, check_meta

OK, ERROR = "ok", "error"
DIGEST = "entry_sha256"
SCORES = ("methods", "sweep")  # the document's bulk: method names and numbers, no URL
TRANSIENT = ("document", "elapsed_s", "reused", "rows", "outage_ends")  # never in the meta

OutageEnds = dict[str, tuple[tuple[float | None, float | None], ...]]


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
    identity: dict[str, int | str] | None = None  # sources.source_identity, as scored
    # without the document (written where it was made): its rows and each method's
    # (start_s, end_abs_kmh) per outage, all that the table and the worst outages read
    rows: tuple[dict, ...] | None = field(default=None, repr=False)
    outage_ends: OutageEnds | None = field(default=None, repr=False)


def outage_ends(document: dict) -> OutageEnds:
    """Each method's (start_s, end_abs_kmh) per outage scored (the sweep's, else the
    `--outage` ones): what the worst outages are chosen from (worst.py), small enough to
    travel back from a worker instead of the document."""
    scored = document["sweep"]["methods"] if document.get("sweep") is not None else None
    ends = {}
    for method in document["methods"]:
        found = (scored if scored is not None else document["methods"]).get(method, {})
        ends[method] = tuple((o["start_s"], o["end_abs_kmh"]) for o in found.get("outages", []))
    return ends


def document_path(logs_dir: Path, key: str) -> Path:
    return logs_dir / f"{key}.json"


def meta_path(logs_dir: Path, key: str) -> Path:
    return logs_dir / f"{key}.meta.json"


def write_result(logs_dir: Path, result: TaskResult) -> list[Path]:
    """Both files of a scored result, each atomically, the document last; errors write none
    (the next run tries the log again)."""
    if result.status != OK or result.document is None:
        return []
    meta = asdict(replace(result, document=None, rows=None, outage_ends=None))
    for transient in TRANSIENT:
        meta.pop(transient)
    meta = redact_all(meta)
    text = json_text.dumps(redact_document(result.document)) + "\n"
    meta[DIGEST] = entry_digest(meta, text.encode())
    written = []
    for path, content in (
        (meta_path(logs_dir, result.key), json_text.dumps(meta) + "\n"),
        (document_path(logs_dir, result.key), text),
    ):
        with atomic_output(path) as temporary:
            temporary.write_text(content)
        written.append(path)
    return written


def redact_document(document: dict) -> dict:
    """The document with credentials masked wherever a URL may stand (not in the scores)."""
    return {k: v if k in SCORES else redact_all(v) for k, v in document.items()}


def entry_digest(meta: dict, document_bytes: bytes) -> str:
    """SHA-256 of the meta's values (canonical JSON, the digest itself left out) and of the
    document's bytes: any change to either since it was written shows."""
    values = {k: v for k, v in meta.items() if k != DIGEST}
    canonical = json.dumps(values, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    digest = hashlib.sha256(canonical.encode())
    digest.update(b"\n")
    digest.update(document_bytes)
    return digest.hexdigest()


@dataclass(frozen=True)
class Cached:
    """An earlier run's entry under a key: its result, or why it cannot be used (`problem`);
    both None when there is no complete entry (never written, or interrupted before the
    document)."""

    result: TaskResult | None = None
    problem: str | None = None
    written_ns: int = 0  # when the metadata was written (its file's modification time)


def load_result(logs_dir: Path, key: str) -> Cached:
    """The entry under `key`, checked: its digest, then the shape of both files."""
    try:
        document_bytes = document_path(logs_dir, key).read_bytes()
    except FileNotFoundError:
        return Cached()
    except OSError as exc:
        return Cached(problem=f"cannot read it: {exc.strerror}")
    try:
        meta_bytes = meta_path(logs_dir, key).read_bytes()
        written_ns = meta_path(logs_dir, key).stat().st_mtime_ns
    except FileNotFoundError:
        return Cached(problem=f"no {meta_path(logs_dir, key).name} beside it")
    except OSError as exc:
        return Cached(problem=f"cannot read its metadata: {exc.strerror}")
    try:
        meta = check_meta(_json(meta_bytes, "meta"))
        expected = meta.get(DIGEST)
        if not isinstance(expected, str):
            raise Unusable(f"no {DIGEST} in its metadata")
        if expected != entry_digest(meta, document_bytes):
            raise Unusable("changed since it was written (its digest does not match)")
        document = check_document(_json(document_bytes, "document"))
        values = {k: v for k, v in meta.items() if k != DIGEST}
        for name in TRANSIENT:
            if name in values:
                raise Unusable(f"meta.{name}: not a field of the metadata")
        result = TaskResult(**values, document=document, reused=True)
    except Unusable as exc:
        return Cached(problem=str(exc))
    except TypeError as exc:  # a field TaskResult does not have
        return Cached(problem=f"meta: {exc}")
    tool, given = document["tool"], document["input"]
    if result.key != key or result.status != OK:
        return Cached(problem=f"meta: key {result.key!r}, status {result.status!r}")
    if (tool["version"], given["sha256"], given["path"]) != (
        result.version,
        result.sha256,
        result.source,
    ):
        return Cached(problem="its metadata and document disagree (version, SHA-256 or path)")
    return Cached(result, written_ns=written_ns)


def _json(data: bytes, what: str):
    try:
        return json.loads(data)
    except ValueError as exc:
        raise Unusable(f"{what}: not JSON ({exc})") from None


def read_result(logs_dir: Path, key: str) -> TaskResult | None:
    """An earlier run's result under `key`, or None when either file is missing or unusable."""
    return load_result(logs_dir, key).result
