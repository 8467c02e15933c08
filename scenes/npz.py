"""Dataclasses of arrays as ``.npz`` files: written atomically with a format version, read back with
one-line :class:`~scenes.errors.CanopyError` messages (the tree ground truth of
:mod:`scenes.trees.generator` and the animation data of :mod:`realtime.animation.hierarchy`)."""

from __future__ import annotations

import os
from dataclasses import fields
from pathlib import Path

import numpy as np

from scenes.atomic import atomic_path
from scenes.errors import CanopyError

__all__ = ["save_npz", "load_npz"]


def save_npz(obj, path: str | os.PathLike, *, version: int) -> Path:
    """Write every field of the dataclass ``obj`` and ``format_version = version`` to ``path``
    (atomically: never a half-written file)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, format_version=np.int32(version), **{f.name: np.asarray(getattr(obj, f.name)) for f in fields(obj)})
    return Path(path)


def load_npz(cls, path: str | os.PathLike, *, what: str, create: str, fix: str,
             version: int | None = None) -> dict[str, np.ndarray]:
    """The arrays of a file written by :func:`save_npz` for the dataclass ``cls``, by field name.

    ``what`` names the file in errors (e.g. "animation-data file"), ``create`` says how to make a
    missing one, ``fix`` what to do about a bad one. ``version``: the format version it must carry
    (None: any)."""
    path = Path(path)
    if not path.is_file():
        raise CanopyError(f"{path}: no such {what}; {create}")
    try:
        with np.load(path, allow_pickle=False) as data:
            if version is not None and int(data.get("format_version", -1)) != version:
                raise CanopyError(f"{path}: {what} of another version; {fix}")
            missing = [f.name for f in fields(cls) if f.name not in data.files]
            if missing:
                raise CanopyError(f"{path}: not a complete {what} (missing {missing}); {fix}")
            return {f.name: data[f.name] for f in fields(cls)}
    except (OSError, ValueError) as exc:
        raise CanopyError(f"{path}: unreadable {what} ({exc}); {fix}") from exc
