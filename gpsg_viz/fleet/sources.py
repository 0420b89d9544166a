"""Where a fleet's logs are: files, folders searched by content, globs and fsspec URLs.

A source is a string: a local path as found, or a URL (`file://` ones are read in
place). Files named outright, or matched by a glob, are always taken, so a broken
one shows as an error row; inside a folder only files whose first bytes one of the
readers recognises are logs (a folder holds READMEs, exports, recordings too), and a
folder holding a Sensor Logger export is one log (not searched further).

Nothing but a regular file is ever opened: opening a FIFO for reading waits for a
writer that may never come (a run would hang on it), and a device may never end. In a
folder such entries are passed over and named; named outright, the reader refuses them.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import FORMATS, SNIFF_BYTES
from gpsg_viz.logs.sensorlogger import export_sha256, is_export

GLOB_CHARS = frozenset("*?[")
HASH_READ_BYTES = 8 << 20  # few large reads: the hash is then bound by the disk alone
SPECIALS_NAMED = 5  # entries that are no regular file named in a folder's note, at most
PASSED_NAMED = 5  # files of no known format named in a folder's note, at most (run.json: all)
# A file modified this close to when its entry was written may have been modified again
# within the same tick of its file system's clock (2 s on FAT, 1 s on some network file
# systems), keeping its size and time: such an identity is not trusted, and the log is hashed
# (git's "racily clean" entries).
SETTLED_S = 2.0
REMOTE_TAGS = ("ETag", "etag", "md5Hash", "crc32c")  # what fsspec's stores say changes with content


@dataclass(frozen=True)
class Found:
    """The logs found, sorted and each once, and what was passed over (one note a place;
    `passed_over` every file of a folder that no reader recognised, sorted)."""

    sources: tuple[str, ...]
    notes: tuple[str, ...]
    passed_over: tuple[str, ...] = ()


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
    passed: set[str] = set()
    for text in inputs:
        if is_local(text):
            found, note, passed_here = _local(text, exclude)
        else:
            found, note, passed_here = _remote(text)
        sources.update(found)
        passed.update(passed_here)
        if note:
            notes.append(note)
    return Found(tuple(sorted(sources)), tuple(notes), tuple(sorted(passed - sources)))


def missing_inputs(inputs: Sequence[str]) -> list[str]:
    """The local inputs named outright (no glob) that are not there: refused before any work,
    as a typo would otherwise be found only once a worker tried to read it."""
    return [
        text
        for text in inputs
        if is_local(text)
        and not (_has_glob(text) and not local_path(text).exists())
        and not os.path.lexists(local_path(text))
    ]


def _passed_note(text: str, passed: list[str]) -> str:
    """The note naming the files of a folder no reader recognised (the first few)."""
    named = ", ".join(passed[:PASSED_NAMED])
    more = f" and {len(passed) - PASSED_NAMED} more" if len(passed) > PASSED_NAMED else ""
    what = "1 file" if len(passed) == 1 else f"{len(passed)} files"
    return f"{text}: {what} of no known log format passed over: {named}{more}"


def _has_glob(text: str) -> bool:
    return any(c in GLOB_CHARS for c in text)


def _local(text: str, exclude: Path | None) -> tuple[list[str], str | None, list[str]]:
    path = local_path(text)
    if _has_glob(text) and not path.exists():
        matches = sorted(glob.glob(str(path), recursive=True))
        if not matches:
            return [], f"{text}: matched nothing", []
        found: list[str] = []
        passed: list[str] = []
        specials: list[tuple[str, str]] = []
        for match in matches:
            if os.path.isdir(match):
                logs, passed_here, passed_specials = _folder(Path(match), exclude)
                found += logs
                passed += passed_here
                specials += passed_specials
            else:
                found.append(match)
        notes = (_passed_note(text, passed) if passed else None, _specials_note(text, specials))
        return found, "; ".join(n for n in notes if n) or None, passed
    if path.is_dir():
        found, passed, specials = _folder(path, exclude)
        note = _passed_note(text, passed) if passed else None
        if not found:
            note = f"{text}: no log of a known format in this folder"
        notes = (note, _specials_note(text, specials))
        return found, "; ".join(n for n in notes if n) or None, passed
    return [text], None, []  # a file, or a name that is not there: its row says what is wrong


def special_kind(mode: int) -> str | None:
    """What an entry that is neither a regular file nor a folder is, or None."""
    for test, kind in (
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISSOCK, "socket"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
    ):
        if test(mode):
            return kind
    return None if stat.S_ISREG(mode) or stat.S_ISDIR(mode) else "special file"


def _specials_note(text: str, specials: list[tuple[str, str]]) -> str | None:
    if not specials:
        return None
    named = ", ".join(f"{path} ({kind})" for path, kind in specials[:SPECIALS_NAMED])
    more = f" and {len(specials) - SPECIALS_NAMED} more" if len(specials) > SPECIALS_NAMED else ""
    what = "1 entry that is" if len(specials) == 1 else f"{len(specials)} entries that are"
    return f"{text}: {what} no regular file passed over, never opened: {named}{more}"


def _folder(
    folder: Path, exclude: Path | None
) -> tuple[list[str], list[str], list[tuple[str, str]]]:
    """Logs under `folder` (recursively; hidden entries and `exclude` left out), the other
    files, passed over, and the FIFOs, sockets and devices among them (each with its kind:
    never opened)."""
    if is_export(folder):
        return [str(folder)], [], []
    excluded = exclude.resolve() if exclude is not None else None
    found: list[str] = []
    passed: list[str] = []
    specials: list[tuple[str, str]] = []
    for root, folders, files in os.walk(folder):
        folders[:] = sorted(
            f
            for f in folders
            if not f.startswith(".") and (excluded is None or Path(root, f).resolve() != excluded)
        )
        exports = [f for f in folders if is_export(Path(root, f))]
        found += [os.path.join(root, f) for f in exports]
        folders[:] = [f for f in folders if f not in exports]
        for name in sorted(files):
            if name.startswith("."):
                continue
            path = os.path.join(root, name)
            try:
                kind = special_kind(os.stat(path).st_mode)
            except OSError:
                kind = None  # gone, or a dangling link: the open below says no
            if kind is not None:
                specials.append((path, kind))
            elif _local_head_is_log(path):
                found.append(path)
            else:
                passed.append(path)
    return found, passed, specials


def _local_head_is_log(path: str) -> bool:
    try:
        with open_regular(path) as handle:
            return is_log(handle.read(SNIFF_BYTES))
    except (OSError, GpsgError):
        return False  # unreadable, gone, no longer a regular file: no log to score


def open_regular(path: Path | str) -> BinaryIO:
    """`path` opened for reading in binary, unbuffered; a GpsgError, before any open, when it
    is not a regular file. The open is non-blocking and checked again on the descriptor, so
    an entry swapped for a FIFO in between cannot hang it either."""
    _check_regular(os.stat(path).st_mode, path)
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        _check_regular(os.fstat(descriptor).st_mode, path)
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb", buffering=0)
    except BaseException:
        os.close(descriptor)
        raise


def _check_regular(mode: int, path: Path | str) -> None:
    if not stat.S_ISREG(mode):
        kind = "folder" if stat.S_ISDIR(mode) else special_kind(mode)
        raise GpsgError(f"is not a regular file (a {kind}): not read", path)


def _remote(text: str) -> tuple[list[str], str | None, list[str]]:
    import fsspec

    try:
        fs, root = fsspec.core.url_to_fs(text)
        if _has_glob(root):
            found = [fs.unstrip_protocol(p) for p in sorted(fs.glob(root))]
            return found, None if found else f"{text}: matched nothing", []
        if fs.isdir(root):
            found, passed = [], []
            for path in sorted(fs.find(root)):
                if Path(path).name.startswith("."):
                    continue
                (found if _remote_is_log(fs, path) else passed).append(fs.unstrip_protocol(path))
            if not found:
                return found, f"{text}: no log of a known format here", passed
            return found, _passed_note(text, passed) if passed else None, passed
    except (OSError, ValueError, ImportError) as exc:
        return [text], f"{text}: cannot list ({exc}); tried as one file", []
    return [text], None, []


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
    if isinstance(exc, PermissionError) and not exc.strerror:  # a store's 403: its words
        return f"access refused ({str(exc) or 'no reason given'})"
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def file_sha256(path: Path) -> str:
    """The file's SHA-256 (a GpsgError when it cannot be read); a Sensor Logger export
    folder's, file by file."""
    if os.path.isdir(path):
        return export_sha256(Path(path))
    digest = hashlib.sha256()
    try:
        with open_regular(path) as handle:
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


def source_identity(source: str) -> dict[str, int | str] | None:
    """What says a source is unchanged without reading it: a local file's size, modification
    and change times (ns) and inode, as git's index keeps them; an object's size and ETag.
    None when there is none to be had (no such file, a store without tags): it is hashed."""
    if is_local(source):
        try:
            found = os.stat(local_path(source))
        except OSError:
            return None
        if not stat.S_ISREG(found.st_mode):
            return None
        return {
            "size": found.st_size,
            "mtime_ns": found.st_mtime_ns,
            "ctime_ns": found.st_ctime_ns,
            "inode": found.st_ino,
        }
    import fsspec

    try:
        fs, path = fsspec.core.url_to_fs(source)
        info = fs.info(path)
    except (OSError, ValueError, ImportError):
        return None
    tag = next((str(info[k]) for k in REMOTE_TAGS if info.get(k)), None)
    if tag is None or not isinstance(info.get("size"), int):
        return None
    return {"size": info["size"], "tag": tag}


def settled(identity: dict[str, int | str] | None, written_ns: int) -> bool:
    """Whether an identity found unchanged can be trusted: its file last changed SETTLED_S or
    more before its entry was written at `written_ns` (a tag, which changes with the content,
    always can)."""
    if identity is None:
        return False
    if "tag" in identity:
        return True
    newest = max(int(identity.get("mtime_ns", 0)), int(identity.get("ctime_ns", 0)))
    return written_ns - newest >= SETTLED_S * 1e9


def _blocks(handle) -> Iterable[bytes]:
    while block := handle.read(HASH_READ_BYTES):
        yield block
