"""Bounds and checks of user input, shared by every command: one place per kind of value.

Every ``canopy`` command checks its options here before any work starts, so that bad input ends in
one line (:class:`scenes.errors.CanopyError`, exit 2) instead of a traceback after the render was paid
for:

* :func:`check_int` / :func:`check_float`: typed, with a range (zero or negative sizes, samples and
  frames are errors, never "use the default");
* :func:`check_seed`: the 32-bit seeds of NumPy and Mitsuba;
* :func:`check_image_size`: pixels per side and the memory the image needs (:func:`memory_budget`:
  half the machine's memory, or of the container's limit);
* :func:`check_output_file` / :func:`check_output_dir`: the parent is a folder (or can be created),
  it is writable, the target is not a folder (or a file), the names fit the file system.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from scenes.errors import CanopyError

__all__ = ["MAX_IMAGE_SIDE", "MAX_SUPERSAMPLE", "MAX_SEED", "MAX_TEXTURE_RESOLUTION", "MAX_FRAMES",
           "memory_bytes", "memory_budget", "check_int", "check_float", "check_seed", "check_image_size",
           "check_memory", "check_output_file", "check_output_dir", "format_bytes"]

#: largest image side of a single (untiled) render, pixels: the framebuffer limit of common GL drivers
MAX_IMAGE_SIDE = 16384
#: largest supersampling factor per axis
MAX_SUPERSAMPLE = 16
#: seeds are 32-bit unsigned integers (NumPy's SeedSequence accepts more, Mitsuba does not)
MAX_SEED = 2**32 - 1
#: largest procedural texture side, texels (GL_MAX_TEXTURE_SIZE of common drivers)
MAX_TEXTURE_RESOLUTION = 16384
#: most frames of one camera-path playback or benchmark configuration
MAX_FRAMES = 1_000_000
#: the file-system limits used when pathconf cannot tell (Linux ext4, tmpfs, ...)
_NAME_MAX, _PATH_MAX = 255, 4096


def memory_bytes() -> int:
    """This machine's memory in bytes: physical RAM, or the cgroup (container) limit when lower."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 << 30
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < total:
            total = int(text)
    return int(total)


def memory_budget() -> int:
    """Bytes one command may plan to allocate for its images and textures: half of :func:`memory_bytes`."""
    return memory_bytes() // 2


def format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def _show(value) -> str:
    return repr(value) if isinstance(value, str) else f"{value}"


def check_int(value, *, name: str, minimum: int | None = None, maximum: int | None = None,
              unit: str = "", why: str = "") -> int:
    """``value`` as an int within ``[minimum, maximum]``; else one-line :class:`CanopyError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise CanopyError(f"{name} = {_show(value)}: expected a whole number{f' ({unit})' if unit else ''}")
    unit_s = f" ({unit})" if unit else ""
    if minimum is not None and maximum is not None and not minimum <= value <= maximum:
        raise CanopyError(f"{name} = {value}: must lie in {minimum}..{maximum}{unit_s}{f'; {why}' if why else ''}")
    if minimum is not None and value < minimum:
        raise CanopyError(f"{name} = {value}: must be at least {minimum}{unit_s}{f'; {why}' if why else ''}")
    if maximum is not None and value > maximum:
        raise CanopyError(f"{name} = {value}: must be at most {maximum}{unit_s}{f'; {why}' if why else ''}")
    return value


def check_float(value, *, name: str, minimum: float | None = None, maximum: float | None = None,
                exclusive_minimum: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within the bounds (``minimum`` excluded with ``exclusive_minimum``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CanopyError(f"{name} = {_show(value)}: expected a finite number{f' ({unit})' if unit else ''}")
    value = float(value)
    unit_s = f" ({unit})" if unit else ""
    if minimum is not None and (value <= minimum if exclusive_minimum else value < minimum):
        raise CanopyError(f"{name} = {value:g}: must be {'greater than' if exclusive_minimum else 'at least'} "
                          f"{minimum:g}{unit_s}")
    if maximum is not None and value > maximum:
        raise CanopyError(f"{name} = {value:g}: must be at most {maximum:g}{unit_s}")
    return value


def check_seed(value, *, name: str = "seed", maximum: int = MAX_SEED) -> int:
    """A seed: a whole number in ``0..maximum`` (32-bit by default)."""
    return check_int(value, name=name, minimum=0, maximum=maximum, why="seeds are 32-bit unsigned integers"
                     if maximum == MAX_SEED else "")


def check_memory(nbytes: float, *, what: str, fix: str) -> None:
    """Refuse work that would need more than :func:`memory_budget`."""
    budget = memory_budget()
    if nbytes > budget:
        raise CanopyError(f"{what} needs about {format_bytes(nbytes)}, more than half this machine's memory "
                          f"({format_bytes(budget)} of {format_bytes(memory_bytes())}); {fix}")


def check_image_size(width, height, *, name: str = "image", max_side: int | None = MAX_IMAGE_SIDE,
                     bytes_per_pixel: int = 64, fix: str = "render a smaller image") -> tuple[int, int]:
    """``(width, height)``: whole numbers >= 1, each at most ``max_side`` (None: no per-side limit), and
    an image that fits :func:`memory_budget` at ``bytes_per_pixel`` (all copies a command keeps)."""
    w = check_int(width, name=f"{name} width", minimum=1, maximum=max_side, unit="pixels")
    h = check_int(height, name=f"{name} height", minimum=1, maximum=max_side, unit="pixels")
    check_memory(float(w) * float(h) * bytes_per_pixel, what=f"a {w}x{h} {name}", fix=fix)
    return w, h


# --------------------------------------------------------------------------------------------------
# output paths

def _limits(existing: Path) -> tuple[int, int]:
    try:
        return int(os.pathconf(existing, "PC_NAME_MAX")), int(os.pathconf(existing, "PC_PATH_MAX"))
    except (OSError, ValueError):
        return _NAME_MAX, _PATH_MAX


def _check_names(path: Path, name: str) -> None:
    """Every component of ``path`` and the whole path fit the file system's limits (checked before any
    ``stat``, which itself fails on a name that is too long)."""
    absolute = os.path.abspath(path)
    for part in Path(absolute).parts:
        if len(os.fsencode(part)) > _NAME_MAX:
            raise CanopyError(f"{name} {str(path)[:60]}...: a name in it is {len(os.fsencode(part))} bytes long; the "
                              f"file system allows {_NAME_MAX}; choose a shorter name")
    if len(os.fsencode(absolute)) >= _PATH_MAX:
        raise CanopyError(f"{name} {str(path)[:60]}...: the path is {len(os.fsencode(absolute))} bytes long; the "
                          f"file system allows {_PATH_MAX - 1}; choose a shorter path")


def _check_parent(path: Path, name: str) -> Path:
    """The nearest existing ancestor of ``path``: a folder we may write in; names fit the file system."""
    absolute = Path(os.path.abspath(path))
    ancestor = absolute.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        if ancestor.is_symlink():  # a dangling link: mkdir would fail
            raise CanopyError(f"{name} {path}: {ancestor} is a broken symbolic link; fix it or choose another path")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CanopyError(f"{name} {path}: {ancestor} is a file, not a folder; choose another path")
    name_max, path_max = _limits(ancestor)
    for part in absolute.relative_to(ancestor).parts:
        if len(os.fsencode(part)) > name_max:
            raise CanopyError(f"{name} {path}: the name {part[:40]}... is {len(os.fsencode(part))} bytes; the file "
                              f"system allows {name_max}; choose a shorter name")
    if len(os.fsencode(str(absolute))) >= path_max:
        raise CanopyError(f"{name} {path}: the path is {len(os.fsencode(str(absolute)))} bytes; the file system "
                          f"allows {path_max - 1}; choose a shorter path")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise CanopyError(f"{name} {path}: cannot write in {ancestor} (read-only file system or no permission); "
                          f"choose a writable folder")
    return ancestor


def check_output_file(path, *, name: str = "--out", suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` checked as a file to write: not a folder, allowed suffix, names that fit, a writable parent.

    Nothing is created; the writers create missing parents (:func:`scenes.atomic.atomic_path`).
    """
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise CanopyError(f"{name} {str(path)!r}: names a folder; give a file name")
    _check_names(p, name)
    if p.is_dir():
        raise CanopyError(f"{name} {p}: is a folder; give a file name inside it, e.g. {p / ('out' + (suffixes or ('.exr',))[0])}")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise CanopyError(f"{name} {p}: unsupported file type '{p.suffix}'; use {' or '.join(suffixes)}")
    _check_parent(p, name)
    return p


def check_output_dir(path, *, name: str = "--out") -> Path:
    """``path`` checked as a folder to write into: not a file, names that fit, writable (or creatable)."""
    p = Path(path)
    if str(path) == "":
        raise CanopyError(f"{name} '': give a folder")
    _check_names(p, name)
    if p.exists() and not p.is_dir():
        raise CanopyError(f"{name} {p}: is a file, not a folder; choose a folder (it is created if missing)")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise CanopyError(f"{name} {p}: cannot write in it (read-only file system or no permission); "
                              f"choose a writable folder")
        _limits_ok = _limits(p)
        if len(os.fsencode(os.path.abspath(p))) >= _limits_ok[1]:
            raise CanopyError(f"{name} {p}: the path is too long for the file system; choose a shorter one")
        return p
    _check_parent(p, name)
    return p
