"""Reading a user's TOML file (a scene, a tree definition, a leaf material): one place that turns a
missing file or a syntax error into a one-line :class:`scenes.errors.CanopyError` naming the file."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from scenes.errors import CanopyError

__all__ = ["read_toml"]


def read_toml(path: str | os.PathLike, *, missing: str) -> dict:
    """The parsed table of the TOML file ``path``. ``missing``: the error's text when there is no such
    file (what it should be and how to get one), after ``"{path}: "``."""
    path = Path(path)
    if not path.is_file():
        raise CanopyError(f"{path}: {missing}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CanopyError(f"{path}: malformed TOML ({exc}); fix the file") from None
