"""Image metrics for holding realtime renders against path-traced references.

Small pure functions over numpy arrays in the style of scikit-image: ``reference`` and ``test``
first (``H x W x C`` float arrays of linear radiance, RGB; RGBA is accepted and alpha dropped where a
metric is colour-only), options keyword-only, bad input (shape mismatch, NaN / inf, out-of-range
values) raising :class:`~scenes.errors.CanopyError`. Each module cites its model's paper.

* :mod:`.tonemap` -- :func:`luminance`, :func:`tonemap` (per-channel Reinhard), :func:`exposure_scale`
* :mod:`.pixel` -- :func:`mse`, :func:`relmse`, :func:`relmse_map`, :func:`psnr`, :func:`failing_pixel_share`
* :mod:`.ssim` -- :func:`ssim`
* :mod:`.flip` -- :func:`flip` (LDR- and HDR-FLIP), :func:`flip_exposure_range`
* :mod:`.ciede2000` -- :func:`ciede2000`, :func:`delta_e_ciede2000`, :func:`linear_srgb_to_lab`
* :mod:`.coverage` -- :func:`coverage_mismatch`, :func:`coverage_iou`, :func:`coverage_mask`
* :mod:`.noise` -- :func:`noise_aware_test`, :func:`two_sample_noise_test`, :func:`sidak_alpha`
* :mod:`.compare` -- :func:`compare_images`, every metric of one pair under stable report keys
"""

from comparison.metrics.ciede2000 import ciede2000, delta_e_ciede2000, linear_srgb_to_lab
from comparison.metrics.compare import MAP_NAMES, METRIC_NAMES, compare_images
from comparison.metrics.coverage import coverage_iou, coverage_mask, coverage_mismatch
from comparison.metrics.flip import flip, flip_exposure_range
from comparison.metrics.noise import NoiseTestResult, noise_aware_test, sidak_alpha, two_sample_noise_test
from comparison.metrics.pixel import failing_pixel_share, failing_pixels, mse, psnr, relmse, relmse_map
from comparison.metrics.ssim import ssim
from comparison.metrics.tonemap import REC709_LUMINANCE, exposure_scale, luminance, tonemap

__all__ = [
    "REC709_LUMINANCE",
    "luminance",
    "tonemap",
    "exposure_scale",
    "mse",
    "relmse",
    "relmse_map",
    "psnr",
    "failing_pixels",
    "failing_pixel_share",
    "ssim",
    "flip",
    "flip_exposure_range",
    "linear_srgb_to_lab",
    "delta_e_ciede2000",
    "ciede2000",
    "coverage_mask",
    "coverage_mismatch",
    "coverage_iou",
    "NoiseTestResult",
    "sidak_alpha",
    "noise_aware_test",
    "two_sample_noise_test",
    "METRIC_NAMES",
    "MAP_NAMES",
    "compare_images",
]
