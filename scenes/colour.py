"""Colour in Canopy: linear RGB with Rec. 709 / sRGB primaries, and its relative luminance.

Every image in Canopy (real-time, path traced, texture maps) is linear RGB with the Rec. 709 / sRGB
primaries. :func:`luminance` is the one home of the luminance weights on the Python side
(``realtime/lib/luminance.glsl`` holds the same numbers for the shaders); ``comparison.metrics``
re-exports it.

References
----------
.. [1] ITU-R Recommendation BT.709-6 (2015), item 3.2, derivation of the luminance signal:
       Y = 0.2126 R + 0.7152 G + 0.0722 B (also the Y row of the IEC 61966-2-1 sRGB -> XYZ matrix).
"""

from __future__ import annotations

import numpy as np

__all__ = ["REC709_LUMINANCE", "luminance"]

#: Rec. 709 / sRGB luminance weights for linear R, G, B [1].
REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
REC709_LUMINANCE.setflags(write=False)


def luminance(rgb) -> np.ndarray:
    """Relative luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` of linear RGB(A) [1].

    ``rgb``: any array whose last axis holds R, G, B (and optionally alpha, ignored): a pixel, a list of
    radiances, an H x W x 3 or x 4 image. Returns float64 without the last axis, in the units of ``rgb``.
    """
    return np.asarray(rgb)[..., :3] @ REC709_LUMINANCE
