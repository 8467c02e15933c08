"""All metrics of one reference/test pair, as the JSON-ready numbers and maps the reports use.

:func:`compare_images` tone-maps both images with ONE exposure taken from the reference
(:func:`~comparison.metrics.tonemap.exposure_scale`), then computes:

==============================  ===================================================  ==============
key                             what                                                 on
==============================  ===================================================  ==============
``relmse``                      relative MSE, eps = 1e-2                              linear HDR
``psnr_ldr``                    PSNR in dB, data_range = 1 (``inf`` if identical)     tone-mapped
``ssim_ldr``                    mean SSIM (Gaussian sigma 1.5)                        tone-mapped
``flip_ldr``                    mean LDR-FLIP                                         tone-mapped
``flip_hdr``                    mean HDR-FLIP (exposure range: see below)             linear HDR
``ciede2000_mean``              mean CIEDE2000                                        tone-mapped
``coverage_mismatch``           fraction of pixels whose coverage differs             alpha (both
                                (only when both images are RGBA)                      RGBA only)
``noise_aware_pass_fraction``   pass fraction of the per-pixel noise-aware test       linear HDR
                                (only when ``reference_variance`` is given; level
                                ``noise_alpha``)
``failing_pixel_share``         share of pixels with any channel (alpha included)     tone-mapped
                                off by more than ``pixel_tolerance`` (only when       (+ alpha)
                                ``pixel_tolerance`` is given; golden checks)
==============================  ===================================================  ==============

HDR-FLIP exposure range: FLIP's automatic range, except that for an RGBA reference the median
luminance that sets the stop exposure is taken over the reference's covered pixels (alpha >= 0.5;
:func:`~comparison.metrics.flip.flip_exposure_range` with a mask). Without that, a silhouette on an
empty (black) background that covers less than half the frame drives FLIP's median to FLT_EPSILON and
the range to ~25 stops: ~12x slower and dominated by near-black pixels. An all-black reference raises
:class:`~scenes.errors.CanopyError` (HDR-FLIP is undefined for it).

Maps (``H x W`` float arrays): ``abs_error`` = |Y_test - Y_ref| (luminance, radiance units),
``relative_error`` = |Y_test - Y_ref| / sqrt(Y_ref^2 + 1e-2) (dimensionless; its square is the
luminance analogue of the relMSE summand), ``flip_ldr`` (LDR-FLIP in [0, 1]), ``ciede2000``
(Delta E 00), with a variance ``z`` (noise-test statistic, max over channels) and, with a
``pixel_tolerance``, ``failing_pixels`` (1 where the pixel fails, else 0).

References
----------
See the modules of the individual metrics: :mod:`~comparison.metrics.tonemap`,
:mod:`~comparison.metrics.pixel`, :mod:`~comparison.metrics.ssim`, :mod:`~comparison.metrics.flip`,
:mod:`~comparison.metrics.ciede2000`, :mod:`~comparison.metrics.coverage`,
:mod:`~comparison.metrics.noise`.
"""

from __future__ import annotations

import numpy as np

from comparison.metrics._validation import as_image, check_nonnegative, positive, same_shape
from comparison.metrics.ciede2000 import ciede2000
from comparison.metrics.coverage import coverage_mismatch
from comparison.metrics.flip import flip, flip_exposure_range
from comparison.metrics.noise import noise_aware_test
from comparison.metrics.pixel import failing_pixels, psnr, relmse
from comparison.metrics.ssim import ssim
from comparison.metrics.tonemap import REC709_LUMINANCE, exposure_scale, tonemap
from scenes.errors import CanopyError

__all__ = ["METRIC_NAMES", "MAP_NAMES", "RELATIVE_EPSILON", "COVERAGE_THRESHOLD", "compare_images"]

#: Every metric key :func:`compare_images` may return, in report order.
METRIC_NAMES = ("relmse", "psnr_ldr", "ssim_ldr", "flip_ldr", "flip_hdr", "ciede2000_mean",
                "coverage_mismatch", "noise_aware_pass_fraction", "failing_pixel_share")
#: Every map key :func:`compare_images` may return.
MAP_NAMES = ("abs_error", "relative_error", "flip_ldr", "ciede2000", "z", "failing_pixels")
#: eps of relMSE and of the relative-error map (squared radiance units).
RELATIVE_EPSILON = 1e-2
#: alpha at or above which a pixel counts as covered (coverage mismatch, HDR-FLIP median).
COVERAGE_THRESHOLD = 0.5


def compare_images(reference: np.ndarray, test: np.ndarray, *, reference_variance: np.ndarray | None = None,
                   variance_dof: float | None = None, scale: float | None = None, noise_alpha: float = 0.01,
                   pixel_tolerance: float | None = None) -> dict:
    """Score ``test`` against ``reference`` with every metric (see the module table).

    Parameters
    ----------
    reference, test : (H, W, 3) or (H, W, 4) arrays
        Linear radiance (>= 0, finite), RGB or RGBA (alpha = coverage in [0, 1]).
    reference_variance : (H, W, 3) or (H, W, 4) array, optional
        Variance of the mean of the reference (squared radiance units); enables the noise test.
    variance_dof : float, optional
        Degrees of freedom of that variance estimate (passes - 1); None treats it as exact.
    scale : float, optional
        Tone-mapping exposure; default :func:`exposure_scale` of the reference.
    noise_alpha : float in (0, 1)
        Family-wise level of the noise-aware test (default 0.01, Mitsuba's).
    pixel_tolerance : float, optional
        Per-channel tolerance on the tone-mapped [0, 1] values (and alpha) of
        :func:`~comparison.metrics.pixel.failing_pixel_share`; enables that metric.

    Returns
    -------
    dict
        ``{"metrics": {name: float}, "maps": {name: (H, W) array}, "scale": float}``.
    """
    ref = check_nonnegative(as_image(reference, "reference"), "reference")
    tst = check_nonnegative(as_image(test, "test"), "test")
    same_shape(ref, tst)
    if ref.shape[2] not in (3, 4):
        raise CanopyError(f"reference: {ref.shape[2]} channels; pass RGB (H x W x 3) or RGBA (H x W x 4)")
    ref_rgb, tst_rgb = ref[..., :3], tst[..., :3]
    s = exposure_scale(ref_rgb) if scale is None else positive(scale, "scale")
    ref_ldr = tonemap(ref_rgb, scale=s)
    tst_ldr = tonemap(tst_rgb, scale=s)

    metrics: dict[str, float] = {}
    maps: dict[str, np.ndarray] = {}
    metrics["relmse"] = relmse(ref_rgb, tst_rgb, epsilon=RELATIVE_EPSILON)
    metrics["psnr_ldr"] = psnr(ref_ldr, tst_ldr, data_range=1.0)
    metrics["ssim_ldr"] = ssim(ref_ldr, tst_ldr, data_range=1.0)
    metrics["flip_ldr"], maps["flip_ldr"] = flip(ref_ldr, tst_ldr, mode="LDR")
    mask = ref[..., 3] >= COVERAGE_THRESHOLD if ref.shape[2] == 4 else None
    metrics["flip_hdr"], _ = flip(ref_rgb, tst_rgb, mode="HDR",
                                  exposure_range=flip_exposure_range(ref_rgb, mask=mask))
    metrics["ciede2000_mean"], maps["ciede2000"] = ciede2000(ref_ldr, tst_ldr)
    if ref.shape[2] == 4 and tst.shape[2] == 4:
        metrics["coverage_mismatch"] = coverage_mismatch(ref[..., 3], tst[..., 3], threshold=COVERAGE_THRESHOLD)
    if reference_variance is not None:
        result = noise_aware_test(ref_rgb, reference_variance, tst_rgb, dof=variance_dof, alpha=noise_alpha)
        metrics["noise_aware_pass_fraction"] = result.pass_fraction
        maps["z"] = result.z
    if pixel_tolerance is not None:
        alpha_ref, alpha_tst = (ref[..., 3:], tst[..., 3:]) if ref.shape[2] == 4 == tst.shape[2] else (None, None)
        ref_px = ref_ldr if alpha_ref is None else np.concatenate([ref_ldr, alpha_ref], axis=-1)
        tst_px = tst_ldr if alpha_tst is None else np.concatenate([tst_ldr, alpha_tst], axis=-1)
        fails = failing_pixels(ref_px, tst_px, tolerance=pixel_tolerance)
        metrics["failing_pixel_share"] = float(np.mean(fails))
        maps["failing_pixels"] = fails.astype(np.float64)

    y_ref = ref_rgb @ REC709_LUMINANCE
    y_tst = tst_rgb @ REC709_LUMINANCE
    diff = np.abs(y_tst - y_ref)
    maps["abs_error"] = diff
    maps["relative_error"] = diff / np.sqrt(y_ref * y_ref + RELATIVE_EPSILON)
    ordered = {k: maps[k] for k in MAP_NAMES if k in maps}
    return {"metrics": {k: float(metrics[k]) for k in METRIC_NAMES if k in metrics}, "maps": ordered,
            "scale": float(s)}
