"""Where a fleet's logs are: files, folders searched by content, globs and fsspec URLs.

A source is a string: a local path as found, or a URL (`file://` ones are read in
place). Files named outright, or matched by a glob, are always taken, so a broken
one shows as an error row; inside a folder only files whose first bytes one of the
readers recognises are logs (a folder holds READMEs, exports, recordings too).
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import FORMATS, SNIFF_BYTES

GLOB_CHARS = frozenset("*?[")
HASH_READ_BYTES = 8 << 20  # few large reads: the hash is then bound by the disk alone


@dataclass(frozen=True)
class Found:
    """The logs found, sorted and each once, and what was passed over (one note a place)."""

    sources: tuple[str, ...]
    notes: tuple[str, ...]


def is_local(source: str) -> bool:
    """A plain path or a `file://` URL: read in place, no copy."""
    return "://" not in source or source.startswith("file://")


def local_path(source: str) -> Path:
    """The path of a local source (a `file://` URL without its scheme)."""
    if source.startswith("file://"):
        from fsspec.implementations.local import LocalFileSystem

        return Path(LocalFileSystem._strip_protocol(source))
    return Path(source)


def is_log(head: bytes) -> bool:
    """Whether any reader recognises these first bytes."""
    return bool(head) and any(spec.sniff(head) for spec in FORMATS.values())


def find_logs(inputs: Sequence[str], exclude: Path | None = None) -> Found:
    """Every log the inputs name; `exclude` (the run's own output folder) is never searched."""
    sources: set[str] = set()
    notes: list[str] = []
    for text in inputs:
        if is_local(text):
            found, note = _local(text, exclude)
        else:
            found, note = _remote(text)
        sources.update(found)
        if note:
            notes.append(note)
    return Found(tuple(sorted(sources)), tuple(notes))


def _has_glob(text: str) -> bool:
    return any(c in GLOB_CHARS for c in text)


def _local(text: str, exclude: Path | None) -> tuple[list[str], str | None]:
    path = local_path(text)
    if _has_glob(text) and not path.exists():
        matches = sorted(glob.glob(str(path), recursive=True))
        if not matches:
            return [], f"{text}: matched nothing"
        found: list[str] = []
        for match in matches:
            if os.path.isdir(match):
                found += _folder(Path(match), exclude)[0]
            else:
                found.append(match)
        return found, None
    if path.is_dir():
        found, passed = _folder(path, exclude)
        note = f"{text}: {passed} files of no known log format passed over" if passed else None
        if not found:
            note = f"{text}: no log of a known format in this folder"
        return found, note
    return [text], None  # a file, or a name that is not there: its row says what is wrong


def _folder(folder: Path, exclude: Path | None) -> tuple[list[str], int]:
    """Logs under `folder` (recursively; hidden entries and `exclude` left out), and how many
    other files were passed over."""
    excluded = exclude.resolve() if exclude is not None else None
    found: list[str] = []
    passed = 0
    for root, folders, files in os.walk(folder):
        folders[:] = sorted(
            f
            for f in folders
            if not f.startswith(".") and (excluded is None or Path(root, f).resolve() != excluded)
        )
        for name in sorted(files):
            if name.startswith("."):
                continue
            path = os.path.join(root, name)
            if _local_head_is_log(path):
                found.append(path)
            else:
                passed += 1
    return found, passed


def _local_head_is_log(path: str) -> bool:
    try:
        with open(path, "rb") as handle:
            return is_log(handle.read(SNIFF_BYTES))
    except OSError:
        return False  # unreadable, a socket, gone: no log to score


def _remote(text: str) -> tuple[list[str], str | None]:
    import fsspec

    try:
        fs, root = fsspec.core.url_to_fs(text)
        if _has_glob(root):
            found = [fs.unstrip_protocol(p) for p in sorted(fs.glob(root))]
            return found, None if found else f"{text}: matched nothing"
        if fs.isdir(root):
            found = [fs.unstrip_protocol(p) for p in sorted(fs.find(root)) if _remote_is_log(fs, p)]
            return found, None if found else f"{text}: no log of a known format here"
    except (OSError, ValueError, ImportError) as exc:
        return [text], f"{text}: cannot list ({exc}); tried as one file"
    return [text], None


def _remote_is_log(fs, path: str) -> bool:
    if Path(path).name.startswith("."):
        return False
    try:
        with fs.open(path, "rb") as handle:
            return is_log(handle.read(SNIFF_BYTES))
    except OSError:
        return False


@contextlib.contextmanager
def local_file(source: str) -> Iterator[Path]:
    """The source as a local file: itself, or a temporary copy (removed afterwards) of a URL.

    The readers need a real file: they read it more than once (sniff, hash, blocks).
    """
    if is_local(source):
        yield local_path(source)
        return
    import fsspec

    suffix = "".join(Path(source.rsplit("/", 1)[-1]).suffixes[-1:])
    handle, name = tempfile.mkstemp(prefix="gpsg-fleet-", suffix=suffix)
    os.close(handle)
    try:
        try:
            with fsspec.open(source, "rb") as remote, open(name, "wb") as copy:
                shutil.copyfileobj(remote, copy, HASH_READ_BYTES)
        except (OSError, ValueError, ImportError) as exc:
            raise GpsgError(f"cannot fetch: {_reason(exc)}", source) from None
        yield Path(name)
    finally:
        Path(name).unlink(missing_ok=True)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def file_sha256(path: Path) -> str:
    """The file's SHA-256 (a GpsgError when it cannot be read)."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb", buffering=0) as handle:
            for block in _blocks(handle):
                digest.update(block)
    except OSError as exc:
        raise GpsgError(f"cannot read: {_reason(exc)}", path) from None
    return digest.hexdigest()


def source_sha256(source: str) -> str:
    """The SHA-256 of a source, local or remote (streamed, not kept)."""
    if is_local(source):
        return file_sha256(local_path(source))
    import fsspec

    digest = hashlib.sha256()
    try:
        with fsspec.open(source, "rb") as handle:
            for block in _blocks(handle):
                digest.update(block)
    except (OSError, ValueError, ImportError) as exc:
        raise GpsgError(f"cannot fetch: {_reason(exc)}", source) from None
    return digest.hexdigest()


def _blocks(handle) -> Iterable[bytes]:
    while block := handle.read(HASH_READ_BYTES):
        yield block
