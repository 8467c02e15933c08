"""Tone mapping from linear HDR radiance to display-linear [0, 1], with a reference-driven exposure.

Both images of a comparison are tone-mapped with the SAME scale, chosen from the reference alone
(:func:`exposure_scale`), so that an exposure error in the test image shows up as an error instead of
being normalised away.

Units: ``image`` / ``reference`` are linear radiance (any consistent unit, e.g. W m^-2 sr^-1), RGB
with sRGB / Rec. 709 primaries; ``scale`` is in inverse radiance units; outputs of :func:`tonemap`
are display-linear values in [0, 1) (not sRGB-encoded: :func:`scenes.imageio.write_png` encodes).

References
----------
.. [1] E. Reinhard, M. Stark, P. Shirley, J. Ferwerda, "Photographic tone reproduction for digital
       images", ACM Trans. Graph. 21(3) (SIGGRAPH 2002), 267-276. Eq. 3: L_d = L / (1 + L).
.. [2] ITU-R Recommendation BT.709-6 (2015), derivation of the luminance signal: Y = 0.2126 R + 0.7152 G + 0.0722 B
       (also the Y row of the IEC 61966-2-1 sRGB -> XYZ matrix).
"""

from __future__ import annotations

import numpy as np

from comparison.metrics._validation import as_image, as_rgb, check_nonnegative, open_unit, positive
from scenes.colour import REC709_LUMINANCE, luminance
from scenes.errors import CanopyError

__all__ = ["REC709_LUMINANCE", "luminance", "tonemap", "exposure_scale"]


def tonemap(image: np.ndarray, *, scale: float) -> np.ndarray:
    """Per-channel Reinhard tone mapping ``x s / (1 + x s)`` ([1], Eq. 3, applied to each of R, G, B).

    Parameters
    ----------
    image : (H, W, C) array
        Linear radiance, finite and >= 0. A 4th (alpha) channel is passed through unchanged.
    scale : float
        Exposure ``s`` > 0 (the "key" scaling of [1], Eq. 2), normally from :func:`exposure_scale`
        of the reference.

    Returns
    -------
    (H, W, C) float64 array
        Display-linear values in [0, 1).
    """
    s = positive(scale, "scale")
    a = check_nonnegative(as_image(image, "image"), "image")
    out = a.copy()
    c = 3 if a.shape[2] == 4 else a.shape[2]
    xs = a[..., :c] * s
    out[..., :c] = xs / (1.0 + xs)
    return out


def exposure_scale(reference: np.ndarray, *, percentile: float = 99.0, target: float = 0.8) -> float:
    """The scale ``s`` that maps the reference's luminance percentile ``p`` to ``target``.

    Solves ``s p / (1 + s p) = target`` ([1], Eq. 3), i.e. ``s = target / ((1 - target) p)``, where
    ``p`` is the ``percentile``-th percentile of the reference's Rec. 709 luminance [2]
    (``numpy.percentile``, linear interpolation).

    Parameters
    ----------
    reference : (H, W, 3) or (H, W, 4) array
        Linear radiance, finite and >= 0 (alpha ignored).
    percentile : float, in [0, 100]
        Which luminance percentile to pin (default 99: highlights, ignoring a few fireflies).
    target : float, in (0, 1)
        Display-linear value the percentile maps to (default 0.8).

    Returns
    -------
    float
        ``s`` > 0, in inverse radiance units. If the percentile is 0 (a mostly black reference), the
        maximum luminance is used instead; an all-black reference gives ``s = 1``.
    """
    if not (0.0 <= float(percentile) <= 100.0):
        raise CanopyError(f"percentile={percentile!r} must lie in [0, 100]")
    t = open_unit(target, "target")
    rgb = check_nonnegative(as_rgb(reference, "reference"), "reference")
    y = luminance(rgb)
    p = float(np.percentile(y, float(percentile)))
    if p <= 0.0:
        p = float(y.max())
    if p <= 0.0:
        return 1.0
    return t / ((1.0 - t) * p)
