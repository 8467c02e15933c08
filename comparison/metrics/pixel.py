"""Per-pixel error measures: MSE, relative MSE (relMSE) and PSNR.

Inputs are ``reference`` and ``test`` images of one shape, ``H x W x C`` (or ``H x W``); a 4-channel
image is RGBA and its alpha is dropped, so the measures score colour only (see
:mod:`comparison.metrics.coverage` for alpha). Every mean runs over pixels AND channels.

References
----------
.. [1] F. Rousselle, C. Knaus, M. Zwicker, "Adaptive sampling and reconstruction using greedy error
       minimization", ACM Trans. Graph. 30(6) (SIGGRAPH Asia 2011), 159. The relative MSE
       ``(t - r)^2 / (r^2 + eps)`` used to score Monte Carlo renders.
.. [2] Q. Huynh-Thu, M. Ghanbari, "Scope of validity of PSNR in image/video quality assessment",
       Electronics Letters 44(13) (2008), 800-801. PSNR = 10 log10(MAX^2 / MSE).
.. [3] OpenImageIO ``idiff`` (``-fail`` / ``-failpercent``) and Filament's ``renderdiff`` (``max_pixel_diff``,
       ``allowed_diff_pixels``: a pixel fails when ANY channel differs by more than the tolerance, and a test
       allows a share of failing pixels): the failing-pixel share of :func:`failing_pixel_share`.
       https://openimageio.readthedocs.io/en/latest/idiff.html, https://github.com/google/filament (test/renderdiff)
"""

from __future__ import annotations

import numpy as np

from comparison.metrics._validation import as_image, positive, same_shape, strip_alpha
from scenes.errors import CanopyError

__all__ = ["mse", "relmse", "relmse_map", "psnr", "failing_pixels", "failing_pixel_share"]


def _pair(reference, test) -> tuple[np.ndarray, np.ndarray]:
    r = strip_alpha(as_image(reference, "reference"))
    t = strip_alpha(as_image(test, "test"))
    same_shape(r, t)
    return r, t


def mse(reference: np.ndarray, test: np.ndarray) -> float:
    """Mean squared error over pixels and channels, in squared image units."""
    r, t = _pair(reference, test)
    return float(np.mean((t - r) ** 2))


def relmse_map(reference: np.ndarray, test: np.ndarray, *, epsilon: float = 1e-2) -> np.ndarray:
    """Per-pixel relative squared error ``(t - r)^2 / (r^2 + eps)`` [1], averaged over channels.

    Returns an ``H x W`` float64 map (dimensionless); its mean is :func:`relmse`.
    """
    r, t = _pair(reference, test)
    eps = positive(epsilon, "epsilon")
    return np.mean((t - r) ** 2 / (r * r + eps), axis=-1)


def relmse(reference: np.ndarray, test: np.ndarray, *, epsilon: float = 1e-2) -> float:
    """Relative mean squared error: mean over pixels and channels of ``(t - r)^2 / (r^2 + eps)`` [1].

    Parameters
    ----------
    reference, test : (H, W, C) arrays
        Linear radiance (or any linear quantity), finite; RGBA alpha is dropped.
    epsilon : float > 0
        Regulariser in squared image units (default 1e-2), so that black reference pixels do not
        dominate; it sets the radiance (~sqrt(eps) = 0.1) below which errors count as absolute.

    Returns
    -------
    float
        Dimensionless, >= 0; 0 for identical images.
    """
    return float(np.mean(relmse_map(reference, test, epsilon=epsilon)))


def psnr(reference: np.ndarray, test: np.ndarray, *, data_range: float) -> float:
    """Peak signal-to-noise ratio ``10 log10(data_range^2 / MSE)`` in dB [2].

    Parameters
    ----------
    reference, test : (H, W, C) arrays
        Finite values; RGBA alpha is dropped. For display images, tone-map first (values in [0, 1]).
    data_range : float > 0
        The peak-to-peak range of the signal (1.0 for display-linear images). Required: there is no
        sensible default for float HDR data.

    Returns
    -------
    float
        dB; ``inf`` for identical images.
    """
    peak = positive(data_range, "data_range")
    m = mse(reference, test)
    if m == 0.0:
        return float("inf")
    return float(10.0 * np.log10(peak * peak / m))


def failing_pixels(reference: np.ndarray, test: np.ndarray, *, tolerance: float) -> np.ndarray:
    """``H x W`` bool map: pixels where ANY channel (alpha included) differs by more than ``tolerance`` [3].

    ``tolerance`` is in the images' own units; the golden checks pass tone-mapped, display-linear
    [0, 1] images (so 2/255 is two 8-bit steps).
    """
    r = as_image(reference, "reference")
    t = as_image(test, "test")
    same_shape(r, t)
    tol = float(tolerance)
    if not np.isfinite(tol) or tol < 0.0:
        raise CanopyError(f"tolerance={tolerance!r} must be a finite number >= 0")
    return np.any(np.abs(t - r) > tol, axis=-1)


def failing_pixel_share(reference: np.ndarray, test: np.ndarray, *, tolerance: float) -> float:
    """Share of pixels in [0, 1] that :func:`failing_pixels` marks (idiff's ``-failpercent`` / 100) [3]."""
    return float(np.mean(failing_pixels(reference, test, tolerance=tolerance)))
