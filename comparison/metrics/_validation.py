"""Input checks shared by the metrics (private).

Every check raises :class:`~scenes.errors.CanopyError` with a one-line message naming the argument
and the fix, so a bad image never reaches a metric (or ``flip_evaluator``, which calls ``sys.exit``).
"""

from __future__ import annotations

import numpy as np

from scenes.errors import CanopyError

#: Slack allowed on the [0, 1] bound of display-linear inputs (float rounding), before clipping.
RANGE_TOLERANCE = 1e-6


def as_image(image, name: str) -> np.ndarray:
    """``H x W`` or ``H x W x C`` real array -> finite float64 ``H x W x C`` (a 2-D array gets C = 1)."""
    try:
        a = np.asarray(image)
    except Exception as exc:  # ragged lists and the like
        raise CanopyError(f"{name}: not an array ({exc}); pass an H x W x C float array") from exc
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise CanopyError(f"{name}: dtype {a.dtype} is not a real number type; pass an H x W x C float array")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0 or a.shape[2] == 0:
        raise CanopyError(f"{name}: shape {np.shape(image)} is not an image; pass H x W or H x W x C")
    a = a.astype(np.float64, copy=False)
    finite = np.isfinite(a)
    if not finite.all():
        bad = a.size - int(np.count_nonzero(finite))
        raise CanopyError(f"{name}: {bad} of {a.size} values are NaN or inf; fix the render (or mask them) "
                          f"before comparing")
    return a


def strip_alpha(a: np.ndarray) -> np.ndarray:
    """Drop the 4th (alpha) channel of an RGBA image; other layouts pass unchanged."""
    return a[..., :3] if a.shape[2] == 4 else a


def as_rgb(image, name: str) -> np.ndarray:
    """A finite float64 ``H x W x 3`` colour image from RGB or RGBA input (alpha dropped)."""
    a = strip_alpha(as_image(image, name))
    if a.shape[2] != 3:
        raise CanopyError(f"{name}: shape {np.shape(image)} has no RGB channels; pass H x W x 3 or H x W x 4")
    return a


def same_shape(reference: np.ndarray, test: np.ndarray, names: tuple[str, str] = ("reference", "test")) -> None:
    """Raise unless the two (already validated) arrays have one shape."""
    if reference.shape != test.shape:
        raise CanopyError(f"{names[0]} and {names[1]} differ in shape ({reference.shape} vs {test.shape}); "
                          f"render both at one resolution and channel layout")


def check_display_range(a: np.ndarray, name: str) -> np.ndarray:
    """Raise unless ``a`` lies in [0, 1] (within :data:`RANGE_TOLERANCE`); return it clipped to [0, 1]."""
    lo, hi = float(a.min()), float(a.max())
    if lo < -RANGE_TOLERANCE or hi > 1.0 + RANGE_TOLERANCE:
        raise CanopyError(f"{name}: values span [{lo:.4g}, {hi:.4g}], not display-linear [0, 1]; tone-map "
                          f"linear radiance first (comparison.metrics.tonemap)")
    return np.clip(a, 0.0, 1.0)


def check_nonnegative(a: np.ndarray, name: str) -> np.ndarray:
    """Raise if ``a`` holds negative values (linear radiance is never negative)."""
    lo = float(a.min())
    if lo < 0.0:
        raise CanopyError(f"{name}: holds negative radiance (min {lo:.4g}); clamp it at 0 or use a "
                          f"non-negative reconstruction filter")
    return a


def _number(value, name: str, expected: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise CanopyError(f"{name}={value!r} is not a number; pass {expected}") from exc


def positive(value, name: str) -> float:
    """A finite, strictly positive float, or raise."""
    v = _number(value, name, "a positive float")
    if not np.isfinite(v) or v <= 0.0:
        raise CanopyError(f"{name}={value!r} must be a finite number > 0")
    return v


def open_unit(value, name: str) -> float:
    """A float strictly inside (0, 1), or raise."""
    v = _number(value, name, "a float in (0, 1)")
    if not (0.0 < v < 1.0):
        raise CanopyError(f"{name}={value!r} must lie strictly between 0 and 1")
    return v
