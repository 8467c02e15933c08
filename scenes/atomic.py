"""Atomic file writes: write to a temporary file beside the target, then rename.

A crash or an exception mid-write never leaves a half-written output or a corrupt cache entry. The
temporary file is ``.<name>.~<pid>.<random><suffix>``: it carries the writer's process id, so that
:func:`stale_temp_files` can tell the debris of a killed writer (dead pid, or older than a day) from a
write in progress (:mod:`scenes.cache` removes it on the next open of the cache).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from scenes.signals import check_interrupted


def _umask() -> int:
    """The process umask (read once at import: os.umask can only be read by setting it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()

#: ``.<name>.~<pid>.<8 random characters><suffix>``: a temporary file of :func:`atomic_path`
TEMP_MARK = ".~"
_TEMP_RE = re.compile(r"^\..*\.~(\d+)\.[A-Za-z0-9_]{8}")
#: a temporary file older than this is stale even if its pid is alive (pids are reused)
STALE_AFTER_S = 24 * 3600.0


def temp_prefix(path: Path) -> str:
    """The prefix of a temporary file for ``path``: its name (shortened so that the temporary name fits
    a 255-byte file-system limit) and this process's id."""
    name = path.name
    room = 255 - 32 - len(os.fsencode(path.suffix[:32]))
    while len(os.fsencode(name)) > room:
        name = name[:-1]
    return f".{name}{TEMP_MARK}{os.getpid()}."


def temp_owner(name: str) -> int | None:
    """The pid in a temporary file name written by :func:`atomic_path` or :func:`atomic_dir`, else None."""
    m = _TEMP_RE.match(name)
    return int(m.group(1)) if m else None


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stale_temp_files(folder: str | os.PathLike, *, now: float | None = None) -> list[Path]:
    """Temporary files (and folders) in ``folder`` left by a writer that died: its pid is gone, or the file
    is older than :data:`STALE_AFTER_S`; this process's own are never stale."""
    now = time.time() if now is None else now
    out = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return out
    for e in entries:
        pid = temp_owner(e.name)
        if pid is None or pid == os.getpid():
            continue
        try:
            age = now - e.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        if not _pid_alive(pid) or age > STALE_AFTER_S:
            out.append(Path(e.path))
    return out


def remove_path(path: Path) -> None:
    """Remove a file or a folder tree; missing is fine."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    except OSError:
        pass


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    ``suffix`` defaults to the target's own suffix, so that writers which pick a format from the file
    name (OpenEXR, PNG) see the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), dir=path.parent,
                                   suffix=(suffix if suffix is not None else path.suffix)[:32])
        tmp_path = Path(tmp)
        try:
            # mkstemp makes 0600: keep the target's mode, or give a new file the mode open() would
            os.fchmod(fd, (path.stat().st_mode & 0o7777) if path.is_file() else (0o666 & ~_UMASK))
        finally:
            os.close(fd)
        yield tmp_path
        check_interrupted()  # a signal whose exception was swallowed: commit nothing
        os.replace(tmp_path, path)
    finally:
        if tmp_path is not None and tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a new empty temporary folder beside ``path``; on success it replaces ``path`` (an existing
    folder there is removed after the swap), so ``path`` holds the output of one run, never of two.
    On an exception (or a signal) the temporary folder is removed and ``path`` is left as it was."""
    path = Path(os.path.abspath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = None
    try:
        tmp_path = Path(tempfile.mkdtemp(prefix=temp_prefix(path), dir=path.parent))
        os.chmod(tmp_path, 0o777 & ~_UMASK)
        yield tmp_path
        check_interrupted()
        old = None
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=temp_prefix(path), dir=path.parent))
            os.replace(path, old / path.name)
        os.replace(tmp_path, path)
        tmp_path = None
        if old is not None:
            remove_path(old)
    finally:
        if tmp_path is not None:
            remove_path(tmp_path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)
