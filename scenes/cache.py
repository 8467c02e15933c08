"""The asset cache: generated assets keyed by a hash of generator version, parameters and seed.

Entries are ``.npz`` files written atomically (temporary file, then rename) with a header (the entry's
kind, key and generator version) and a SHA-256 checksum of header and arrays stored inside. A missing,
truncated, corrupt or stale entry, one whose header names another kind or key (a file copied over
another), or a folder where the entry should be, is detected on load and rebuilt, never trusted.

Location: ``$CANOPY_CACHE_DIR``, else ``$XDG_CACHE_HOME/canopy``, else ``~/.cache/canopy``. On the
first use in a process (:func:`open_cache`) the root is checked: a root that is a file or cannot be
created is a one-line error naming ``CANOPY_CACHE_DIR``; a read-only root is used for reading, and a
missing entry is then built without being stored (one warning line on stderr). Temporary files of
writers that died (killed by SIGKILL, or a crash: :func:`scenes.atomic.stale_temp_files`) are removed.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from scenes.atomic import atomic_path, remove_path, stale_temp_files
from scenes.errors import CanopyError

__all__ = ["cache_dir", "cache_key", "cached_arrays", "array_checksum", "open_cache", "cache_writable",
           "cache_entry_path", "can_store", "warn_not_stored"]

#: version of the entry layout (header + checksum); a change rebuilds every entry
ENTRY_FORMAT = 2
_opened: dict[str, bool] = {}  # cache root -> writable, per process


def cache_dir() -> Path:
    """``$CANOPY_CACHE_DIR``, else ``$XDG_CACHE_HOME/canopy``, else ``~/.cache/canopy``."""
    if os.environ.get("CANOPY_CACHE_DIR"):
        return Path(os.environ["CANOPY_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "canopy"


def cache_key(*parts: object) -> str:
    """A short stable hash of JSON-serialisable ``parts`` (dicts are key-sorted)."""
    blob = json.dumps(parts, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def array_checksum(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def open_cache() -> Path:
    """The cache root, checked once per process: usable (else one-line CanopyError naming
    ``CANOPY_CACHE_DIR``), writable or not (:func:`cache_writable`), stale temporary files removed."""
    root = cache_dir()
    if str(root) in _opened:
        return root
    if root.exists() and not root.is_dir():
        raise CanopyError(f"asset cache {root} is a file, not a folder; point CANOPY_CACHE_DIR at a folder "
                          f"(or remove the file)")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if not root.is_dir():
            raise CanopyError(f"asset cache {root} cannot be created ({exc.strerror}); point CANOPY_CACHE_DIR "
                              f"at a writable folder") from None
    writable = os.access(root, os.W_OK | os.X_OK)
    _opened[str(root)] = writable
    if writable:
        for folder in [root, *(p for p in root.iterdir() if p.is_dir() and not p.is_symlink())]:
            for stale in stale_temp_files(folder):
                remove_path(stale)
    return root


def cache_writable() -> bool:
    """Whether new entries can be stored (the root or the kind folders may be read-only)."""
    root = open_cache()
    return _opened[str(root)]


_warned: set[str] = set()


def warn_not_stored(what: Path) -> None:
    root = str(cache_dir())
    if root not in _warned:
        _warned.add(root)
        print(f"canopy: warning: asset cache {root} is read-only; building {what.parent.name}/{what.name} without "
              f"storing it (point CANOPY_CACHE_DIR at a writable folder to keep it)", file=sys.stderr)


def cache_entry_path(kind: str, name: str) -> Path:
    """``<cache>/<kind>/<name>``, ready to be read or written: a folder occupying the entry (or a file
    occupying the kind's folder) is not an entry and is removed, when the cache is writable."""
    root = open_cache()
    path = root / kind / name
    if _opened[str(root)]:
        if path.parent.exists() and not path.parent.is_dir():
            remove_path(path.parent)
        if path.is_dir() and not path.is_symlink():
            remove_path(path)
    return path


def can_store(path: Path) -> bool:
    """Whether an entry can be written at ``path`` (a writable cache, kind folder and no folder in the way);
    when not, the caller builds without storing and :func:`warn_not_stored` says so once."""
    if not cache_writable():
        return False
    folder = path.parent
    if folder.exists() and not (folder.is_dir() and os.access(folder, os.W_OK | os.X_OK)):
        return False
    return not path.is_dir()


def _header(kind: str, key: str, version: object) -> str:
    return json.dumps({"format": ENTRY_FORMAT, "kind": kind, "key": key, "version": version}, sort_keys=True)


def _load(path: Path, header: str) -> dict[str, np.ndarray] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception:  # missing, truncated or not an npz at all: rebuild
        return None
    stored = arrays.pop("__checksum__", None)
    stored_header = arrays.pop("__header__", None)
    if stored is None or stored_header is None or str(stored_header) != header:
        return None  # no header (an older layout), or an entry of another kind, key or version
    if str(stored) != array_checksum({**arrays, "__header__": np.array(header)}):
        return None
    return arrays


def cached_arrays(kind: str, key: str, build: Callable[[], Mapping[str, np.ndarray]], *,
                  refresh: bool = False, version: object = None,
                  required: tuple[str, ...] = ()) -> tuple[dict[str, np.ndarray], bool]:
    """The arrays cached under ``<cache>/<kind>/<key>.npz``, building and storing them when absent or
    broken. ``version`` (the generator's) goes into the entry's header; an entry lacking any of
    ``required`` arrays counts as corrupt. Returns ``(arrays, hit)``."""
    header = _header(kind, key, version)
    path = cache_entry_path(kind, f"{key}.npz")
    if not refresh and path.is_file():
        arrays = _load(path, header)
        if arrays is not None and all(name in arrays for name in required):
            return arrays, True
    arrays = {k: np.asarray(v) for k, v in build().items()}
    if not can_store(path):
        warn_not_stored(path)
        return arrays, False
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, __checksum__=np.array(array_checksum({**arrays, "__header__": np.array(header)})),
                 __header__=np.array(header), **arrays)
    return arrays, False
