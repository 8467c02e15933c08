"""Image I/O for every package: OpenEXR (linear float32, channel names kept) and PNG (sRGB encoded).

Conventions
-----------
* Arrays are ``H x W`` or ``H x W x C`` float32, row 0 at the top of the image.
* EXR holds linear values in physical units (radiance in W m^-2 sr^-1 for renders). Channels are named;
  an ``H x W x 3`` array is written as ``R, G, B`` and ``H x W x 4`` as ``R, G, B, A``. Other layouts
  pass explicit ``channels`` names (e.g. ``("var.R", "var.G", "var.B")``).
* PNG holds 8-bit sRGB: :func:`write_png` applies the sRGB encoding (IEC 61966-2-1, through
  colour-science's ``cctf_encoding``) to linear input in [0, 1]; :func:`read_png` decodes back to
  linear. Alpha is stored linearly.

Every write goes through a temporary file and a rename, so a failure never leaves a partial file.
Every read failure raises :class:`~scenes.errors.CanopyError` naming the file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from scenes.atomic import atomic_path
from scenes.errors import CanopyError

__all__ = [
    "write_png_u8",
    "write_exr",
    "read_exr_channels",
    "read_exr",
    "write_png",
    "read_png",
    "read_image",
    "write_image",
    "srgb_encode",
    "srgb_decode",
]

_DEFAULT_NAMES = {1: ("Y",), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1), via colour-science."""
    import colour

    return np.asarray(colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB"), dtype=np.float32)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded [0, 1] -> linear [0, 1] (IEC 61966-2-1), via colour-science."""
    import colour

    return np.asarray(colour.cctf_decoding(np.clip(encoded, 0.0, 1.0), function="sRGB"), dtype=np.float32)


def _as_image(image: np.ndarray, path: Path) -> np.ndarray:
    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0:
        raise CanopyError(f"{path}: cannot write an image of shape {np.shape(image)}; pass H x W or H x W x C")
    return a


def write_exr(path: str | os.PathLike, image: np.ndarray | Mapping[str, np.ndarray], *,
              channels: Sequence[str] | None = None) -> Path:
    """Write linear float32 data to an OpenEXR file (ZIP compression), atomically.

    ``image`` is an ``H x W (x C)`` array, named by ``channels`` (default Y / RGB / RGBA by C), or a
    mapping of channel name to ``H x W`` array.
    """
    import OpenEXR

    path = Path(path)
    if isinstance(image, Mapping):
        layers = {str(k): np.ascontiguousarray(np.asarray(v, dtype=np.float32)) for k, v in image.items()}
        shapes = {v.shape for v in layers.values()}
        if len(shapes) != 1 or len(next(iter(shapes))) != 2:
            raise CanopyError(f"{path}: EXR channels must all be H x W arrays of one size, got {shapes}")
    else:
        a = _as_image(image, path)
        names = tuple(channels) if channels is not None else _DEFAULT_NAMES.get(a.shape[2])
        if names is None or len(names) != a.shape[2]:
            raise CanopyError(f"{path}: {a.shape[2]} channels need {a.shape[2]} channel names, got {names}")
        layers = {n: np.ascontiguousarray(a[..., i]) for i, n in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, layers).write(str(tmp))
    return path


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every channel of an OpenEXR file as float32 ``H x W`` arrays, keyed by channel name."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise CanopyError(f"{path}: no such EXR file; check the path")
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        return {name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}
    except Exception as exc:  # OpenEXR raises RuntimeError with a multi-line message
        raise CanopyError(f"{path}: unreadable EXR ({str(exc).splitlines()[0]}); re-export it as a "
                          f"scanline float EXR") from exc


def read_exr(path: str | os.PathLike, *, channels: Sequence[str] | None = None) -> np.ndarray:
    """Read an OpenEXR file as ``H x W x C`` float32.

    Without ``channels``: RGBA, RGB or Y if present (in that order of preference), else every channel
    in the file's (alphabetical) order.
    """
    layers = read_exr_channels(path)
    if channels is None:
        for names in (("R", "G", "B", "A"), ("R", "G", "B"), ("Y",)):
            if all(n in layers for n in names):
                channels = names
                break
        else:
            channels = sorted(layers)
    missing = [c for c in channels if c not in layers]
    if missing:
        raise CanopyError(f"{path}: EXR has no channel(s) {missing}; it holds {sorted(layers)}")
    return np.stack([layers[c] for c in channels], axis=-1)


def write_png(path: str | os.PathLike, image: np.ndarray, *, encode_srgb: bool = True) -> Path:
    """Write an 8-bit PNG from linear values in [0, 1] (clipped), sRGB-encoding colour channels.

    Alpha (the 4th channel, or the 2nd of a 2-channel image) is written linearly.
    """

    path = Path(path)
    a = _as_image(image, path)
    if not np.all(np.isfinite(a)):
        a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=0.0)
    c = a.shape[2]
    colour_channels = {1: 1, 2: 1, 3: 3, 4: 3}.get(c)
    if colour_channels is None:
        raise CanopyError(f"{path}: PNG needs 1-4 channels, got {c}")
    out = np.clip(a, 0.0, 1.0)
    if encode_srgb:
        out = out.copy()
        out[..., :colour_channels] = srgb_encode(out[..., :colour_channels])
    u8 = np.round(out * 255.0).astype(np.uint8)
    return write_png_u8(path, u8[..., 0] if c == 1 else u8)


def write_png_u8(path: str | os.PathLike, pixels: np.ndarray) -> Path:
    """Write 8-bit pixels as they are (H x W or H x W x C uint8, already display-encoded) to a PNG,
    atomically (:mod:`scenes.atomic`)."""
    import imageio.v3 as iio

    path = Path(path)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, np.ascontiguousarray(pixels), extension=".png")
    return path


def read_png(path: str | os.PathLike, *, decode_srgb: bool = True) -> np.ndarray:
    """Read a PNG (8 or 16 bit) as linear float32 ``H x W x C`` in [0, 1]."""
    import imageio.v3 as iio

    path = Path(path)
    if not path.is_file():
        raise CanopyError(f"{path}: no such PNG file; check the path")
    try:
        raw = iio.imread(path, extension=".png")
    except Exception as exc:
        raise CanopyError(f"{path}: unreadable PNG ({exc}); re-export it as an 8- or 16-bit PNG") from exc
    scale = 65535.0 if raw.dtype == np.uint16 else 255.0
    a = raw.astype(np.float32) / scale
    if a.ndim == 2:
        a = a[..., None]
    if decode_srgb:
        colour_channels = 1 if a.shape[2] <= 2 else 3
        a[..., :colour_channels] = srgb_decode(a[..., :colour_channels])
    return a


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an EXR or PNG as linear float32 ``H x W x C``, choosing by the file's suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".exr":
        return read_exr(path)
    if suffix == ".png":
        return read_png(path)
    raise CanopyError(f"{path}: unsupported image type '{suffix}'; use .exr or .png")


def write_image(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an EXR (linear) or PNG (sRGB, clipped to [0, 1]) by the file's suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".exr":
        return write_exr(path, image)
    if suffix == ".png":
        return write_png(path, image)
    raise CanopyError(f"{path}: unsupported image type '{suffix}'; use .exr or .png")
