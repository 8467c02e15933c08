"""FLIP perceptual error maps (LDR-FLIP and HDR-FLIP), through NVIDIA's ``flip_evaluator``.

``inputsRGB`` in flip-evaluator 1.7 (read from its binding, ``nanobindFLIP.cpp`` /
``flip_python_api.py``): when True, the binding applies the sRGB EOTF (decoding, IEC 61966-2-1) to
both images before FLIP, whose colour pipeline works on *linear* sRGB-primary RGB. Our LDR inputs are
already display-linear (tone-mapped, not encoded), so :func:`flip` passes ``inputsRGB=False`` for LDR;
passing True would decode them a second time. For HDR the Python wrapper forces ``inputsRGB=False``
itself; we pass False as well.

HDR-FLIP's exposure range ([2]; checked against the exposures flip-evaluator 1.7 reports): start = log2(x_max / Y_max),
stop = log2(x_max / max(Y_median, FLT_EPSILON)), where Y is the reference's Rec. 709 luminance and
x_max the input at which the tone mapper reaches 0.85; ``max(2, ceil(stop - start))`` exposures are
evaluated. Two consequences the library does not guard against: a reference whose luminance never
reaches FLT_EPSILON (~1.19e-7, e.g. an all-black render) gives start > stop and the C++ code calls
``exit(-1)`` (so :func:`flip` raises first), and a reference that is more than half black (a
silhouette on an empty background) clamps the median to FLT_EPSILON, so ~25 stops are evaluated
(slow, and dominated by near-black pixels). :func:`flip_exposure_range` reproduces the range and can
restrict the median to a coverage mask; pass its result as ``exposure_range``.

The binding copies ``H * W * 3`` floats from the input buffer without checking the channel count,
and the Python wrapper calls ``sys.exit(1)`` on bad arguments, so :func:`flip` validates everything
first and hands it ``float32``, C-contiguous ``H x W x 3`` arrays.

References
----------
.. [1] P. Andersson, J. Nilsson, T. Akenine-Moeller, M. Oskarsson, K. Astroem, M. D. Fairchild,
       "FLIP: A Difference Evaluator for Alternating Images", Proc. ACM Comput. Graph. Interact. Tech.
       3(2) (HPG 2020), 15:1-15:23, doi:10.1145/3406183. LDR-FLIP: a colour pipeline (error dE_c) and
       a feature (edge/point) pipeline (dE_f), combined per pixel as dE = dE_c^(1 - dE_f). The
       authors' later advice (publication page, "Hindsight") is to pool with the mean, as done here.
.. [2] P. Andersson, J. Nilsson, P. Shirley, T. Akenine-Moeller, "Visualizing Errors in Rendered High
       Dynamic Range Images", Eurographics 2021 short papers. HDR-FLIP: the per-pixel maximum of
       LDR-FLIP over a range of exposures of a tone-mapped (default ACES) image pair.
.. [3] P. Andersson, J. Nilsson, T. Akenine-Moeller, "Visualizing and Communicating Errors in Rendered
       Images", Ray Tracing Gems II (2021). The default viewing condition of 67 pixels per degree.
"""

from __future__ import annotations

import numpy as np

from comparison.metrics._validation import as_rgb, check_display_range, check_nonnegative, positive, same_shape
from scenes.colour import luminance
from scenes.errors import CanopyError

__all__ = ["FLIP_MODES", "FLIP_TONEMAPPERS", "flip_exposure_range", "flip"]

FLIP_MODES = ("LDR", "HDR")

#: HDR-FLIP tone mappers and their rational-curve coefficients (c0 x^2 + c1 x + c2) / (c3 x^2 + c4 x + c5),
#: as in FLIP.h (ACES with its 0.6 pre-exposure cancelled).
FLIP_TONEMAPPERS = {
    "reinhard": (0.0, 1.0, 0.0, 0.0, 1.0, 1.0),
    "aces": (0.6 * 0.6 * 2.51, 0.6 * 0.03, 0.0, 0.6 * 0.6 * 2.43, 0.6 * 0.59, 0.14),
    "hable": (0.231683, 0.013791, 0.0, 0.18, 0.3, 0.018),
}

_FLT_EPSILON = float(np.finfo(np.float32).eps)


def _tonemapper(name: str) -> str:
    key = str(name).lower()
    if key not in FLIP_TONEMAPPERS:
        raise CanopyError(f"tonemapper={name!r} is not an HDR-FLIP tone mapper; use 'ACES', 'Hable' or 'Reinhard'")
    return key


def _x_max(tonemapper: str, target: float = 0.85) -> float:
    """The input at which the tone-mapping curve reaches ``target`` (larger root of its quadratic)."""
    c0, c1, c2, c3, c4, c5 = FLIP_TONEMAPPERS[tonemapper]
    a, b, c = c0 - target * c3, c1 - target * c4, c2 - target * c5
    if a == 0.0:
        return -c / b
    d1 = -0.5 * b / a
    return d1 + float(np.sqrt(d1 * d1 - c / a))


def flip_exposure_range(reference: np.ndarray, *, mask: np.ndarray | None = None,
                        tonemapper: str = "ACES") -> tuple[float, float]:
    """HDR-FLIP's automatic exposure range [2], in stops, optionally with the median over ``mask``.

    ``start = log2(x_max / Y_max)`` and ``stop = log2(x_max / max(Y_median, FLT_EPSILON))`` as in
    flip-evaluator 1.7, with Y the Rec. 709 luminance (float32) of the reference, Y_median its upper
    median (element n // 2 of the sorted values) and ``x_max`` where
    the tone mapper reaches 0.85. With ``mask`` (H x W bool, e.g. coverage alpha >= 0.5) the median
    is taken over the masked pixels only (the maximum still over the whole image), so an empty
    background does not stretch the range to ~25 stops.

    Raises :class:`~scenes.errors.CanopyError` if the reference's maximum luminance is below
    FLT_EPSILON (the range is undefined; flip-evaluator would exit the process).
    """
    tm = _tonemapper(tonemapper)
    r = check_nonnegative(as_rgb(reference, "reference"), "reference").astype(np.float32)
    y = luminance(r).astype(np.float32)
    y_max = float(y.max())
    if y_max < _FLT_EPSILON:
        raise CanopyError(f"the reference image is black (max luminance {y_max:.3g} < {_FLT_EPSILON:.3g}), so "
                          f"HDR-FLIP has no exposure range; render the reference with light reaching the camera "
                          f"(check its sun, sky and camera) and compare again")
    values = y.ravel()
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != y.shape:
            raise CanopyError(f"mask: shape {m.shape} does not match the reference's {y.shape}")
        if m.any():
            values = y[m]
    k = values.size // 2  # flip-evaluator 1.7 takes the upper median, element n // 2 of the sorted values
    median = float(np.partition(values, k)[k])
    x_max = _x_max(tm)
    return float(np.log2(x_max / y_max)), float(np.log2(x_max / max(median, _FLT_EPSILON)))


def flip(reference: np.ndarray, test: np.ndarray, *, mode: str, ppd: float | None = None,
         exposure_range: tuple[float, float] | None = None, tonemapper: str = "ACES"
         ) -> tuple[float, np.ndarray]:
    """FLIP error between two images: LDR-FLIP [1] or HDR-FLIP [2].

    Parameters
    ----------
    reference, test : (H, W, 3) or (H, W, 4) arrays
        ``mode="LDR"``: display-linear RGB in [0, 1] (tone-mapped, NOT sRGB-encoded).
        ``mode="HDR"``: linear radiance, >= 0. Alpha is dropped.
    mode : {"LDR", "HDR"}
        Which FLIP (case-insensitive).
    ppd : float, optional
        Observer's pixels per degree of visual angle; default FLIP's 67 PPD (0.7 m from a 0.7 m wide
        3840-pixel display) [3].
    exposure_range : (float, float), optional
        HDR only: (start, stop) exposures in stops, start <= stop; default FLIP's automatic range
        (see :func:`flip_exposure_range`).
    tonemapper : {"ACES", "Hable", "Reinhard"}
        HDR only: the tone mapper HDR-FLIP assumes (default ACES, FLIP's default).

    Returns
    -------
    mean_error : float
        Mean of the error map, in [0, 1]; 0 for identical images.
    error_map : (H, W) float32 array
        Per-pixel FLIP error in [0, 1].
    """
    import flip_evaluator

    m = str(mode).upper()
    if m not in FLIP_MODES:
        raise CanopyError(f"mode={mode!r} is not a FLIP mode; use 'LDR' or 'HDR'")
    r = as_rgb(reference, "reference")
    t = as_rgb(test, "test")
    same_shape(r, t)
    if m == "LDR":
        r = check_display_range(r, "reference")
        t = check_display_range(t, "test")
    else:
        r = check_nonnegative(r, "reference")
        t = check_nonnegative(t, "test")
    parameters: dict = {}
    if m == "HDR":
        parameters["tonemapper"] = _tonemapper(tonemapper)
        if exposure_range is None:
            flip_exposure_range(r, tonemapper=tonemapper)  # raises where flip_evaluator would exit
        else:
            try:
                start, stop = (float(v) for v in exposure_range)
            except (TypeError, ValueError) as exc:
                raise CanopyError(f"exposure_range={exposure_range!r} is not a (start, stop) pair") from exc
            if not (np.isfinite(start) and np.isfinite(stop) and start <= stop):
                raise CanopyError(f"exposure_range={exposure_range!r} must be finite with start <= stop")
            parameters["startExposure"], parameters["stopExposure"] = start, stop
    if ppd is not None:
        parameters["ppd"] = positive(ppd, "ppd")
    ref32 = np.ascontiguousarray(r, dtype=np.float32)
    test32 = np.ascontiguousarray(t, dtype=np.float32)
    error_map, mean_error, _ = flip_evaluator.evaluate(ref32, test32, m, inputsRGB=False, applyMagma=False,
                                                       computeMeanError=True, parameters=parameters)
    return float(mean_error), np.asarray(error_map, dtype=np.float32)[..., 0]
