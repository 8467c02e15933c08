"""Daylight after Preetham, Shirley & Smits 1999: the sky, the sun, the real-time sky dome and the
reference environment map.

The thesis renders the sky as a geodesic dome whose vertex colours come from the Preetham skylight
model, turbidity 3.0 by default, and draws the sun separately (Kusternig 2009, section 6.3.5,
Fig. 6.7). This module gives both renderers the same daylight:

* :func:`preetham_xyY`: the sky's CIE xyY for a view direction (Preetham et al. 1999, Appendix A.2,
  with the Perez et al. 1993 all-weather distribution function).
* :func:`sun_spectral_radiance`, :func:`sun_radiance_rgb`, :func:`sun_irradiance_rgb`: the sun's
  extraterrestrial spectral radiance times the paper's atmospheric transmittance (Appendix A.1:
  Rayleigh, Angstrom aerosol from turbidity, ozone, mixed gases, water vapour).
* :func:`sky_radiance_rgb`: world directions (Y up) to linear Rec. 709 radiance.
* :func:`sky_dome`: the geodesic dome mesh with per-vertex colours (thesis section 6.3.5).
* :func:`bake_envmap`, :func:`write_envmap`: the sky as a lat-long image for Mitsuba 3's ``envmap``
  (there is no Preetham emitter in Mitsuba 3; its ``sunsky`` is Hosek-Wilkie).
* :func:`mitsuba_sunsky_dict`: Mitsuba's own Hosek-Wilkie ``sunsky``, as an explicitly named option.

Units: one spectral-to-RGB path for the sky and the sun
-------------------------------------------------------
Every RGB value here is ``M_709 @ (X, Y, Z)`` with ``X = integral L_lambda xbar(lambda) dlambda``
(and ``Y``, ``Z`` likewise) over the CIE 1931 2 degree colour-matching functions, ``L_lambda`` in
W m^-2 sr^-1 nm^-1, and ``M_709`` the XYZ -> linear sRGB matrix of IEC 61966-2-1 (D65 white, no
chromatic adaptation). So radiance is in W m^-2 sr^-1 "per channel" and irradiance in W m^-2; the
luminance of an RGB radiance is ``683 lm/W * (0.2126 R + 0.7152 G + 0.0722 B)`` cd/m^2 (the
photometric definition ``Y_v = 683 lm/W * integral L_lambda ybar dlambda``).

* The sun goes through that integral literally (:func:`sun_radiance_rgb`).
* The sky model gives luminance ``Y`` in kcd/m^2 and chromaticity ``(x, y)``; it enters the same
  path through the photometric definition: ``Y_r = 1000 Y / 683`` W m^-2 sr^-1, ``X_r = x / y Y_r``,
  ``Z_r = (1 - x - y) / y Y_r``. That is exactly what integrating any spectrum of that chromaticity
  and luminance would give (the test suite checks it against the CIE daylight basis spectra of
  Preetham's Appendix A.6 integrated with the same CMFs).

The channels are colour-matching-function weighted integrals, not band irradiances: ``R + G + B``
of the sun is about 0.93 times its 380-750 nm irradiance, which is itself about 45 % of the
broadband (300-4000 nm) value. :func:`sun_band_irradiance` gives the radiometric band integral.
Mitsuba's RGB modes report the ``ybar``-normalised mean instead (W m^-2 sr^-1 nm^-1), smaller by
``integral ybar dlambda = 106.857 nm``; :func:`mitsuba_sunsky_dict` scales for that.

Conventions
-----------
* World: right-handed, Y up; ``sun_direction`` points from the scene towards the sun.
* ``theta``: zenith angle of the view direction; ``gamma``: angle between view and sun;
  ``theta_sun``: the sun's zenith angle; all radians.
* Below the horizon the sky is black by default (no ground emission, as Mitsuba's own sky models);
  ``below_horizon="horizon"`` repeats the horizon radiance of the same azimuth instead (the dome's
  skirt uses it).
* The Preetham model is defined for the sun above the horizon and turbidity about 2-10; this module
  accepts ``1.7 <= turbidity <= 10`` (below about 1.3 the fits break down: ``B`` of the Perez
  function turns positive) and ``0 <= theta_sun <= pi / 2``, else :class:`CanopyError`.

References
----------
* A. J. Preetham, P. Shirley, B. Smits: "A Practical Analytic Model for Daylight", SIGGRAPH 1999,
  pp. 91-100 (Appendix A.1 sunlight, A.2 sky luminance and chromaticity, A.6 spectra from xy).
* R. Perez, R. Seals, J. Michalsky: "All-weather model for sky luminance distribution --
  preliminary configuration and validation", Solar Energy 50(3), 1993.
* M. Iqbal: "An Introduction to Solar Radiation", Academic Press 1983 (ozone, mixed-gas and water
  vapour absorption coefficients, pp. 127-130; the tables below are those of the paper's reference
  implementation by Brian Smits, as also found in Mitsuba 0.5's ``sunmodel.h``).
* F. Kasten: "A new table and approximation formula for the relative optical air mass", 1966.
* IEC 61966-2-1:1999 (sRGB); CIE 015:2018 (colour-matching functions).
* Kusternig 2009, section 6.3.5 (the sky dome).
"""

from __future__ import annotations

import math
import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from scenes.colour import luminance
from scenes.errors import CanopyError

__all__ = [
    "SUN_ANGULAR_RADIUS_DEG", "SUN_SOLID_ANGLE_SR", "LUMINOUS_EFFICACY_LM_PER_W", "CIE_Y_INTEGRAL_NM",
    "TURBIDITY_MIN", "TURBIDITY_MAX",
    "perez_coefficients", "perez_distribution", "zenith_luminance", "zenith_chromaticity",
    "preetham_xyY", "xyY_to_rgb", "rgb_luminance",
    "relative_air_mass", "sun_transmittance", "sun_spectral_radiance", "sun_radiance_rgb",
    "sun_irradiance_rgb", "sun_band_irradiance", "spectrum_to_rgb",
    "sky_radiance_rgb", "sky_dome", "envmap_directions", "bake_envmap", "write_envmap",
    "mitsuba_sunsky_dict",
]

#: Angular radius of the sun's disk (mean), degrees.
SUN_ANGULAR_RADIUS_DEG = 0.2667
#: Solid angle of the sun's disk, 2 pi (1 - cos r), about 6.80e-5 sr.
SUN_SOLID_ANGLE_SR = 2.0 * math.pi * (1.0 - math.cos(math.radians(SUN_ANGULAR_RADIUS_DEG)))
#: Maximum luminous efficacy K_m of photopic vision, lm/W (CIE).
LUMINOUS_EFFICACY_LM_PER_W = 683.0
#: integral of the CIE 1931 ybar over 360-830 nm at 1 nm, nm (the value Mitsuba 3 uses too).
CIE_Y_INTEGRAL_NM = 106.856895
TURBIDITY_MIN = 1.7
TURBIDITY_MAX = 10.0

# ---------------------------------------------------------------------------------------------------
# Sky: Preetham et al. 1999, Appendix A.2
# ---------------------------------------------------------------------------------------------------

#: Perez coefficients A..E as (slope, intercept) in turbidity T: coefficient = slope * T + intercept.
_PEREZ = {
    "Y": np.array([[0.1787, -1.4630], [-0.3554, 0.4275], [-0.0227, 5.3251], [0.1206, -2.5771],
                   [-0.0670, 0.3703]]),
    "x": np.array([[-0.0193, -0.2592], [-0.0665, 0.0008], [-0.0004, 0.2125], [-0.0641, -0.8989],
                   [-0.0033, 0.0452]]),
    "y": np.array([[-0.0167, -0.2608], [-0.0950, 0.0092], [-0.0079, 0.2102], [-0.0441, -1.6537],
                   [-0.0109, 0.0529]]),
}

#: Zenith chromaticity: x_z = [T^2, T, 1] @ M_x @ [theta_s^3, theta_s^2, theta_s, 1] (Appendix A.2).
_ZENITH_X = np.array([[0.00166, -0.00375, 0.00209, 0.00000],
                      [-0.02903, 0.06377, -0.03202, 0.00394],
                      [0.11693, -0.21196, 0.06052, 0.25886]])
_ZENITH_Y = np.array([[0.00275, -0.00610, 0.00317, 0.00000],
                      [-0.04214, 0.08970, -0.04153, 0.00516],
                      [0.15346, -0.26756, 0.06670, 0.26688]])


def _check_turbidity(turbidity) -> np.ndarray:
    t = np.asarray(turbidity, dtype=np.float64)
    if not np.all(np.isfinite(t)) or np.any(t < TURBIDITY_MIN) or np.any(t > TURBIDITY_MAX):
        raise CanopyError(f"turbidity {turbidity}: the Preetham model is fitted for turbidity in "
                          f"[{TURBIDITY_MIN}, {TURBIDITY_MAX}]; choose a value in that range (3 = clear)")
    return t


def _check_theta_sun(theta_sun) -> np.ndarray:
    ts = np.asarray(theta_sun, dtype=np.float64)
    if not np.all(np.isfinite(ts)) or np.any(ts < -1e-9) or np.any(ts > 0.5 * math.pi + 1e-9):
        raise CanopyError(f"sun zenith angle {np.degrees(ts)} deg: the sun must be above the horizon "
                          f"(0-90 deg) for the Preetham sky and sun; raise the sun direction's Y")
    return np.clip(ts, 0.0, 0.5 * math.pi)


def perez_coefficients(turbidity: float) -> dict[str, np.ndarray]:
    """Perez coefficients ``(A, B, C, D, E)`` for ``"Y"``, ``"x"`` and ``"y"`` (Appendix A.2).

    Each value is a length-5 array, linear in turbidity. ``turbidity`` is a scalar.
    """
    t = float(_check_turbidity(turbidity))
    return {k: v[:, 0] * t + v[:, 1] for k, v in _PEREZ.items()}


def perez_distribution(theta, gamma, coefficients) -> np.ndarray:
    """Perez et al. 1993 sky distribution ``F(theta, gamma) = (1 + A exp(B / cos theta)) *
    (1 + C exp(D gamma) + E cos^2 gamma)`` (Preetham et al. 1999, section 3 / Appendix A.2).

    ``theta`` (view zenith angle) is clipped to [0, pi/2]; at the horizon ``exp(B / cos theta)``
    takes its limit 0 (``B < 0`` for every turbidity this module accepts).
    """
    a, b, c, d, e = (float(v) for v in coefficients)
    cos_t = np.cos(np.clip(np.asarray(theta, dtype=np.float64), 0.0, 0.5 * math.pi))
    gamma = np.asarray(gamma, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        grad = 1.0 + a * np.exp(b / np.maximum(cos_t, 1e-300))
    return grad * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2)


def zenith_luminance(theta_sun, turbidity: float) -> np.ndarray:
    """Zenith luminance ``Y_z`` in kcd/m^2 (Appendix A.2):
    ``(4.0453 T - 4.9710) tan chi - 0.2155 T + 2.4192`` with ``chi = (4/9 - T/120)(pi - 2 theta_s)``."""
    t = float(_check_turbidity(turbidity))
    ts = _check_theta_sun(theta_sun)
    chi = (4.0 / 9.0 - t / 120.0) * (math.pi - 2.0 * ts)
    return (4.0453 * t - 4.9710) * np.tan(chi) - 0.2155 * t + 2.4192


def zenith_chromaticity(theta_sun, turbidity: float) -> tuple[np.ndarray, np.ndarray]:
    """Zenith chromaticity ``(x_z, y_z)`` from the cubic-in-theta_s, quadratic-in-T polynomials of
    Appendix A.2."""
    t = float(_check_turbidity(turbidity))
    ts = _check_theta_sun(theta_sun)
    tv = np.array([t * t, t, 1.0])
    powers = np.stack([ts ** 3, ts ** 2, ts, np.ones_like(ts)], axis=-1)
    return powers @ (tv @ _ZENITH_X), powers @ (tv @ _ZENITH_Y)


def preetham_xyY(theta, gamma, theta_sun, turbidity: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Preetham sky's chromaticity ``x, y`` and luminance ``Y`` (kcd/m^2) for a view direction.

    ``theta``: view zenith angle, ``gamma``: angle between the view and the sun, ``theta_sun``: the
    sun's zenith angle (radians, broadcast together). Each quantity is
    ``Q = Q_z F_Q(theta, gamma) / F_Q(0, theta_s)`` with the Perez function of :func:`perez_distribution`,
    the zenith values of :func:`zenith_luminance` and :func:`zenith_chromaticity` and the coefficients
    of :func:`perez_coefficients` (Preetham et al. 1999, Appendix A.2). ``theta`` beyond pi/2 is
    evaluated at the horizon; callers decide what lies below it.
    """
    coeffs = perez_coefficients(turbidity)
    theta, gamma, ts = np.broadcast_arrays(np.asarray(theta, dtype=np.float64),
                                           np.asarray(gamma, dtype=np.float64),
                                           _check_theta_sun(theta_sun))
    y_z = zenith_luminance(ts, turbidity)
    x_z, yc_z = zenith_chromaticity(ts, turbidity)
    out = []
    for key, zenith in (("x", x_z), ("y", yc_z), ("Y", y_z)):
        c = coeffs[key]
        out.append(zenith * perez_distribution(theta, gamma, c) / perez_distribution(0.0, ts, c))
    return out[0], out[1], out[2]


# ---------------------------------------------------------------------------------------------------
# Colour: one spectral -> RGB path
# ---------------------------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _colour_data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(wavelengths nm at 1 nm, CIE 1931 2 deg CMFs (n, 3), XYZ -> linear sRGB matrix)."""
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    return np.asarray(cmfs.wavelengths, dtype=np.float64), np.asarray(cmfs.values, dtype=np.float64), m


def spectrum_to_rgb(wavelengths_nm, values) -> np.ndarray:
    """Linear Rec. 709 RGB of a spectrum: ``M_709 @ integral values(lambda) cmf(lambda) dlambda``.

    ``values`` (..., n) per nm at ``wavelengths_nm`` (n,) are linearly interpolated onto the 1 nm
    CMF grid (zero outside the given range) and summed with 1 nm steps. Radiance per nm in gives
    RGB radiance (the module's convention).
    """
    wl, cmf, m = _colour_data()
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    flat = values.reshape(-1, values.shape[-1])
    resampled = np.stack([np.interp(wl, wavelengths_nm, v, left=0.0, right=0.0) for v in flat])
    xyz = resampled @ cmf  # 1 nm steps
    return (xyz @ m.T).reshape(values.shape[:-1] + (3,))


def xyY_to_rgb(x, y, luminance_kcd) -> np.ndarray:
    """Linear Rec. 709 RGB radiance (W m^-2 sr^-1 per channel) of chromaticity ``x, y`` and luminance
    ``Y`` in kcd/m^2, through the photometric definition ``Y_r = 1000 Y / 683`` (module docstring)."""
    _, _, m = _colour_data()
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    y_r = np.asarray(luminance_kcd, dtype=np.float64) * (1000.0 / LUMINOUS_EFFICACY_LM_PER_W)
    safe_y = np.where(np.abs(y) > 1e-12, y, 1e-12)
    xyz = np.stack([x / safe_y * y_r, y_r, (1.0 - x - y) / safe_y * y_r], axis=-1)
    return xyz @ m.T


def rgb_luminance(rgb) -> np.ndarray:
    """Luminance in cd/m^2 (or lux for irradiance) of RGB in this module's convention."""
    rgb = np.asarray(rgb, dtype=np.float64)
    return LUMINOUS_EFFICACY_LM_PER_W * luminance(rgb)


# ---------------------------------------------------------------------------------------------------
# Sun: Preetham et al. 1999, Appendix A.1 (after Iqbal 1983)
# ---------------------------------------------------------------------------------------------------

#: Extraterrestrial solar spectral radiance, W m^-2 sr^-1 nm^-1, 380-750 nm in 10 nm steps (the
#: paper's reference implementation; times the disk's solid angle it is about 1.73 W m^-2 nm^-1 at
#: 550 nm). Taken as zero outside 380-750 nm: the CMF weight lost is below 0.1 %.
_SOL_WL = np.arange(380.0, 751.0, 10.0)
_SOL_RAD = np.array([
    16559.0, 16233.7, 21127.5, 25888.2, 25829.1, 24232.3, 26760.5, 29658.3, 30545.4, 30057.5,
    30663.7, 28830.4, 28712.1, 27825.0, 27100.6, 27233.6, 26361.3, 25503.8, 25060.2, 25311.6,
    25355.9, 25134.2, 24631.5, 24173.2, 23685.3, 23212.1, 22827.7, 22339.8, 21970.2, 21526.7,
    21097.9, 20728.3, 20240.4, 19870.8, 19427.2, 19072.4, 18628.9, 18259.2])

#: Ozone absorption coefficient k_o, cm^-1 (Iqbal 1983 p. 127).
_KO_WL = np.array([
    300, 305, 310, 315, 320, 325, 330, 335, 340, 345, 350, 355, 445, 450, 455, 460, 465, 470, 475, 480,
    485, 490, 495, 500, 505, 510, 515, 520, 525, 530, 535, 540, 545, 550, 555, 560, 565, 570, 575, 580,
    585, 590, 595, 600, 605, 610, 620, 630, 640, 650, 660, 670, 680, 690, 700, 710, 720, 730, 740, 750,
    760, 770, 780, 790], dtype=np.float64)
_KO = np.array([
    10.0, 4.8, 2.7, 1.35, .8, .380, .160, .075, .04, .019, .007, .0, .003, .003, .004, .006, .008,
    .009, .012, .014, .017, .021, .025, .03, .035, .04, .045, .048, .057, .063, .07, .075, .08, .085,
    .095, .103, .110, .12, .122, .12, .118, .115, .12, .125, .130, .12, .105, .09, .079, .067, .057,
    .048, .036, .028, .023, .018, .014, .011, .010, .009, .007, .004, .0, .0])
#: Mixed (uniformly mixed) gases absorption coefficient k_g, cm^-1 (Iqbal 1983 p. 130; O2 A band).
_KG_WL = np.array([759.0, 760.0, 770.0, 771.0])
_KG = np.array([0.0, 3.0, 0.210, 0.0])
#: Water vapour absorption coefficient k_wa, cm^-1 (Iqbal 1983 p. 130).
_KWA_WL = np.array([689.0, 690, 700, 710, 720, 730, 740, 750, 760, 770, 780, 790, 800])
_KWA = np.array([0.0, 0.160e-1, 0.240e-1, 0.125e-1, 0.100e+1, 0.870, 0.610e-1, 0.100e-2, 0.100e-4,
                 0.100e-4, 0.600e-3, 0.175e-1, 0.360e-1])

_OZONE_CM = 0.35       # ozone column l, cm (NTP)
_WATER_CM = 2.0        # precipitable water vapour w, cm
_ANGSTROM_ALPHA = 1.3  # wavelength exponent of the aerosol extinction


def relative_air_mass(theta_sun) -> np.ndarray:
    """Relative optical air mass ``m = 1 / (cos theta_s + 0.15 (93.885 - theta_s[deg])^-1.253)``
    (Kasten 1966, as Preetham et al. 1999 Appendix A.1); about 38 at the horizon."""
    ts = _check_theta_sun(theta_sun)
    return 1.0 / (np.cos(ts) + 0.15 * (93.885 - np.degrees(ts)) ** -1.253)


def sun_transmittance(theta_sun: float, turbidity: float, wavelengths_nm, *,
                      components: bool = False):
    """Spectral transmittance of the atmosphere along the sun's path (Appendix A.1).

    ``tau = tau_R tau_a tau_o tau_g tau_wa`` with air mass ``m`` (:func:`relative_air_mass`),
    ``lambda`` in micrometres:

    * Rayleigh: ``tau_R = exp(-0.008735 lambda^-4.08 m)``;
    * aerosol (Angstrom): ``tau_a = exp(-beta lambda^-alpha m)``, ``alpha = 1.3``,
      ``beta = 0.04608 T - 0.04586``;
    * ozone: ``tau_o = exp(-k_o l m)``, ``l = 0.35`` cm;
    * mixed gases: ``tau_g = exp(-1.41 k_g m / (1 + 118.93 k_g m)^0.45)``;
    * water vapour: ``tau_wa = exp(-0.2385 k_wa w m / (1 + 20.07 k_wa w m)^0.45)``, ``w = 2`` cm.

    Returns the product, or with ``components=True`` a dict of the five factors and ``"total"``.
    """
    t = float(_check_turbidity(turbidity))
    m = float(relative_air_mass(float(theta_sun)))
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    lam = wl / 1000.0
    beta = 0.04608 * t - 0.04586
    k_o = np.interp(wl, _KO_WL, _KO, left=_KO[0], right=0.0)
    k_g = np.interp(wl, _KG_WL, _KG, left=0.0, right=0.0)
    k_wa = np.interp(wl, _KWA_WL, _KWA, left=0.0, right=_KWA[-1])
    parts = {
        "rayleigh": np.exp(-0.008735 * lam ** -4.08 * m),
        "aerosol": np.exp(-beta * lam ** -_ANGSTROM_ALPHA * m),
        "ozone": np.exp(-k_o * _OZONE_CM * m),
        "gases": np.exp(-1.41 * k_g * m / (1.0 + 118.93 * k_g * m) ** 0.45),
        "water": np.exp(-0.2385 * k_wa * _WATER_CM * m / (1.0 + 20.07 * k_wa * _WATER_CM * m) ** 0.45),
    }
    total = np.prod(np.stack(list(parts.values())), axis=0)
    if components:
        return {**parts, "total": total}
    return total


def sun_spectral_radiance(theta_sun: float, turbidity: float, wavelengths_nm=None):
    """The sun's spectral radiance at the ground, W m^-2 sr^-1 nm^-1: the extraterrestrial table
    (380-750 nm, zero outside) times :func:`sun_transmittance`.

    Returns ``(wavelengths_nm, radiance)``; the default grid is 380-750 nm in 1 nm steps.
    """
    wl = np.arange(380.0, 751.0, 1.0) if wavelengths_nm is None else np.asarray(wavelengths_nm, float)
    extraterrestrial = np.interp(wl, _SOL_WL, _SOL_RAD, left=0.0, right=0.0)
    return wl, extraterrestrial * sun_transmittance(theta_sun, turbidity, wl)


def sun_radiance_rgb(theta_sun: float, turbidity: float) -> np.ndarray:
    """Linear Rec. 709 radiance of the sun's disk, W m^-2 sr^-1 per channel (module convention).

    Near the horizon the reddened sun lies outside the Rec. 709 gamut (blue turns slightly negative
    below about 2 deg elevation); negative components are clipped to 0.
    """
    wl, rad = sun_spectral_radiance(theta_sun, turbidity)
    return np.maximum(spectrum_to_rgb(wl, rad), 0.0)


def sun_irradiance_rgb(theta_sun: float, turbidity: float) -> np.ndarray:
    """Irradiance of the sun on a surface perpendicular to it, W m^-2 per channel:
    :func:`sun_radiance_rgb` times the disk's solid angle :data:`SUN_SOLID_ANGLE_SR` (the value for
    ``Sun.irradiance`` and Mitsuba's ``directional`` emitter)."""
    return sun_radiance_rgb(theta_sun, turbidity) * SUN_SOLID_ANGLE_SR


def sun_band_irradiance(theta_sun: float, turbidity: float, band_nm=(380.0, 750.0)) -> float:
    """Radiometric direct-normal irradiance of the sun in ``band_nm`` (within 380-750 nm), W m^-2."""
    lo, hi = float(band_nm[0]), float(band_nm[1])
    if not (380.0 <= lo < hi <= 750.0):
        raise CanopyError(f"band {band_nm} nm: the solar table covers 380-750 nm; choose a band inside it")
    wl = np.linspace(lo, hi, int(round(hi - lo)) * 4 + 1)
    _, rad = sun_spectral_radiance(theta_sun, turbidity, wl)
    return float(np.trapezoid(rad, wl) * SUN_SOLID_ANGLE_SR)


# ---------------------------------------------------------------------------------------------------
# Directions
# ---------------------------------------------------------------------------------------------------

def _unit_sun(sun_direction) -> np.ndarray:
    s = np.asarray(sun_direction, dtype=np.float64).reshape(-1)
    n = float(np.linalg.norm(s)) if s.shape == (3,) else float("nan")
    if not np.isfinite(n) or n < 1e-12:
        raise CanopyError(f"sun direction {tuple(s)}: give a non-zero 3-vector pointing towards the sun")
    s = s / n
    if s[1] < -1e-9:
        raise CanopyError(f"sun direction {tuple(np.round(s, 4))} is below the horizon (Y < 0); the "
                          f"Preetham sky needs the sun above it")
    return s


def _sky_terms(theta_sun: float, turbidity: float) -> tuple[np.ndarray, np.ndarray]:
    """Perez coefficients (3, 5) for x, y, Y and the factors ``Q_z / F_Q(0, theta_s)`` (3,)."""
    coeffs = perez_coefficients(turbidity)
    x_z, y_z = zenith_chromaticity(theta_sun, turbidity)
    zenith = np.array([float(x_z), float(y_z), float(zenith_luminance(theta_sun, turbidity))])
    table = np.stack([coeffs["x"], coeffs["y"], coeffs["Y"]])
    denom = np.array([float(perez_distribution(0.0, theta_sun, c)) for c in table])
    return table, zenith / denom


def _sky_rgb(cos_theta, cos_gamma, table: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """RGB radiance from (broadcastable) cos(view zenith) and cos(view-sun angle): the same
    :func:`preetham_xyY` / :func:`xyY_to_rgb` chain, arranged for speed (the envmap bake calls it for
    millions of directions)."""
    cos_theta = np.clip(cos_theta, 0.0, 1.0)
    cos_gamma = np.clip(cos_gamma, -1.0, 1.0)
    gamma = np.arccos(cos_gamma)
    cg2 = cos_gamma * cos_gamma
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        inv_cos = 1.0 / np.maximum(cos_theta, 1e-300)
        xyY = [factor[q] * (1.0 + table[q, 0] * np.exp(table[q, 1] * inv_cos))
               * (1.0 + table[q, 2] * np.exp(table[q, 3] * gamma) + table[q, 4] * cg2) for q in range(3)]
    return np.maximum(xyY_to_rgb(*np.broadcast_arrays(*xyY)), 0.0)


def sky_radiance_rgb(directions, sun_direction, turbidity: float, *,
                     below_horizon: str = "black") -> np.ndarray:
    """Linear Rec. 709 sky radiance (W m^-2 sr^-1 per channel) for world directions (Y up).

    ``directions``: (..., 3), need not be normalised; ``sun_direction``: towards the sun. Returns
    (..., 3) float64: :func:`preetham_xyY` through :func:`xyY_to_rgb`, negative (out-of-gamut)
    components clipped to 0. ``below_horizon``: ``"black"`` (default) gives 0 for directions with
    Y < 0; ``"horizon"`` gives the horizon radiance of the same azimuth. The sun's disk is not part
    of the sky (see :func:`sun_irradiance_rgb`).
    """
    if below_horizon not in ("black", "horizon"):
        raise CanopyError(f"below_horizon='{below_horizon}': use 'black' or 'horizon'")
    s = _unit_sun(sun_direction)
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise CanopyError(f"directions of shape {d.shape}: pass an (..., 3) array of vectors")
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    d = d / np.where(norm > 0.0, norm, 1.0)
    below = d[..., 1] < 0.0
    if below_horizon == "horizon" and np.any(below):
        flat = d[below].copy()
        flat[:, 1] = 0.0
        h = np.linalg.norm(flat, axis=-1, keepdims=True)
        flat = np.where(h > 1e-12, flat / np.where(h > 1e-12, h, 1.0), np.array([1.0, 0.0, 0.0]))
        d = d.copy()
        d[below] = flat
    theta_sun = math.acos(min(1.0, max(-1.0, float(s[1]))))
    table, factor = _sky_terms(theta_sun, turbidity)
    rgb = _sky_rgb(d[..., 1], d @ s, table, factor)
    if below_horizon == "black":
        rgb[below] = 0.0
    return rgb


# ---------------------------------------------------------------------------------------------------
# The real-time sky dome (thesis section 6.3.5)
# ---------------------------------------------------------------------------------------------------

def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Unit icosahedron with vertices at +-Y: a pole, a ring of 5 at y = +-1/sqrt5, a pole."""
    ring_y, ring_r = 1.0 / math.sqrt(5.0), 2.0 / math.sqrt(5.0)
    verts = [(0.0, 1.0, 0.0)]
    verts += [(ring_r * math.cos(2 * math.pi * k / 5), ring_y, ring_r * math.sin(2 * math.pi * k / 5))
              for k in range(5)]
    verts += [(ring_r * math.cos(2 * math.pi * (k + 0.5) / 5), -ring_y,
               ring_r * math.sin(2 * math.pi * (k + 0.5) / 5)) for k in range(5)]
    verts += [(0.0, -1.0, 0.0)]
    faces = []
    for k in range(5):
        u0, u1 = 1 + k, 1 + (k + 1) % 5
        l0, l1 = 6 + k, 6 + (k + 1) % 5
        faces += [(0, u0, u1), (u0, l0, u1), (u1, l0, l1), (l0, 11, l1)]
    return np.array(verts), np.array(faces, dtype=np.int64)


def _subdivide(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints, pushed onto the unit sphere."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    mid = verts[unique[:, 0]] + verts[unique[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    n, f = len(verts), len(faces)
    inverse = inverse.reshape(-1)
    m01, m12, m20 = (n + inverse[:f], n + inverse[f:2 * f], n + inverse[2 * f:])
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    new = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                          np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)])
    return np.concatenate([verts, mid]), new


def sky_dome(sun_direction, turbidity: float = 3.0, *, subdivisions: int = 4
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The geodesic sky dome of thesis section 6.3.5 (Fig. 6.7) with per-vertex Preetham colours.

    An icosahedron with a vertex at the zenith, each triangle split ``subdivisions`` times into four
    with the new vertices pushed onto the unit sphere (almost uniform vertex spacing, as the thesis
    asks). From one subdivision on, the horizon is a polyline of mesh edges, so no triangle spans
    it. Kept: every triangle touching or above the horizon, i.e. the upper hemisphere plus a skirt
    of the triangles that touch the horizon from below (about 63.4 deg / 2^subdivisions deep).

    Returns ``(positions, indices, colours)``: (N, 3) float32 unit vectors, (M, 3) uint32 triangles
    wound counter-clockwise seen from the dome's centre (the front side faces the viewer inside),
    and (N, 3) float32 linear Rec. 709 radiance, W m^-2 sr^-1 per channel:
    ``sky_radiance_rgb(positions, sun_direction, turbidity, below_horizon="horizon")`` (the skirt
    repeats the horizon colour of its azimuth).
    """
    if not (isinstance(subdivisions, (int, np.integer)) and 1 <= subdivisions <= 7):
        raise CanopyError(f"subdivisions={subdivisions}: use an integer from 1 to 7 (4 gives 2562 "
                          f"vertices on the full sphere)")
    verts, faces = _icosahedron()
    for _ in range(int(subdivisions)):
        verts, faces = _subdivide(verts, faces)
    # Snap round-off: vertices within 1e-12 of the horizon are on it.
    verts[np.abs(verts[:, 1]) < 1e-12, 1] = 0.0
    keep = verts[faces].max(axis=1)[:, 1] >= 0.0
    faces = faces[keep]
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    positions = verts[used]
    faces = remap[faces]
    # Wind counter-clockwise seen from the centre: the geometric normal points inwards.
    p0, p1, p2 = positions[faces[:, 0]], positions[faces[:, 1]], positions[faces[:, 2]]
    outward = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) > 0.0
    faces[outward] = faces[outward][:, [0, 2, 1]]
    colours = sky_radiance_rgb(positions, sun_direction, turbidity, below_horizon="horizon")
    return (positions.astype(np.float32), faces.astype(np.uint32), colours.astype(np.float32))


# ---------------------------------------------------------------------------------------------------
# The reference environment map (Mitsuba 3 `envmap`)
# ---------------------------------------------------------------------------------------------------

def envmap_directions(width: int, height: int | None = None):
    """World directions of the texels of a Mitsuba 3 ``envmap`` lat-long image (identity to_world).

    Mitsuba 3 (checked on 3.9.1 by evaluating an ``envmap`` built from a known bitmap) maps a
    direction ``d`` to ``u = atan2(d.x, -d.z) / (2 pi)`` (wrapped into [0, 1)) and
    ``v = acos(d.y) / pi``, then reads the image bilinearly with column ``i`` centred at
    ``u = (i + 0.5) / W`` (periodic in u) and row ``j`` at ``v = j / (H - 1)``: row 0 is the zenith
    (+Y), row H-1 the nadir. So texel (j, i) holds direction
    ``theta_j = pi j / (H - 1)``, ``phi_i = 2 pi (i + 0.5) / W``,
    ``d = (sin theta sin phi, cos theta, -sin theta cos phi)``.

    Returns ``(directions (H, W, 3), theta (H,), phi (W,))``.
    """
    w = int(width)
    h = w // 2 if height is None else int(height)
    theta = math.pi * np.arange(h) / (h - 1)
    phi = 2.0 * math.pi * (np.arange(w) + 0.5) / w
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack([st * np.sin(phi)[None, :], np.broadcast_to(ct, (h, w)), -st * np.cos(phi)[None, :]], -1)
    return d, theta, phi


def bake_envmap(sun_direction, turbidity: float = 3.0, *, width: int = 2048, supersample: int = 4
                ) -> np.ndarray:
    """The Preetham sky as an ``H x W x 3`` float32 lat-long image for Mitsuba 3's ``envmap``.

    ``H = W / 2``; the texel layout is that of :func:`envmap_directions` (row j at polar angle
    ``pi j / (H - 1)`` from +Y, column i at azimuth ``2 pi (i + 0.5) / W`` with
    ``u = atan2(x, -z) / 2 pi``). Each texel is the solid-angle-weighted mean of
    ``supersample x supersample`` stratified directions over its cell
    (``theta_j +- pi / (2 (H - 1))``, ``phi_i +- pi / W``), so the rows either side of the horizon
    (which falls exactly between rows H/2 - 1 and H/2) hold the mean of the sky above and the black
    ground below, and the horizon is blurred over one row only (0.18 deg at W = 2048).
    ``supersample=1`` gives point samples at the texel directions. No sun disk: the sun is a
    separate ``directional`` emitter with :func:`sun_irradiance_rgb`. Values in W m^-2 sr^-1.
    """
    if not (isinstance(width, (int, np.integer)) and width >= 8 and width % 4 == 0):
        raise CanopyError(f"envmap width {width}: use a multiple of 4, at least 8 (2048 for references)")
    if not (isinstance(supersample, (int, np.integer)) and 1 <= supersample <= 16):
        raise CanopyError(f"supersample={supersample}: use an integer from 1 to 16")
    s = _unit_sun(sun_direction)
    w, h, n = int(width), int(width) // 2, int(supersample)
    d_theta, d_phi = math.pi / (h - 1), 2.0 * math.pi / w
    offsets = ((np.arange(n) + 0.5) / n - 0.5) if n > 1 else np.zeros(1)
    image = np.zeros((h, w, 3), dtype=np.float64)
    phi = 2.0 * math.pi * (np.arange(w) + 0.5) / w
    sub_phi = (phi[:, None] + offsets[None, :] * d_phi).reshape(-1)  # (W * n,)
    sin_p, cos_p = np.sin(sub_phi), np.cos(sub_phi)
    rows = [j for j in range(h) if math.pi * j / (h - 1) - 0.5 * d_theta < 0.5 * math.pi]
    theta_sun = math.acos(min(1.0, max(-1.0, float(s[1]))))
    table, factor = _sky_terms(theta_sun, turbidity)
    horizontal = sin_p * s[0] - cos_p * s[2]  # sun . (sin phi, 0, -cos phi)
    chunk = max(1, (1 << 20) // (w * n * n))
    for start in range(0, len(rows), chunk):
        js = np.array(rows[start:start + chunk])
        # Sub-rows may reach past the pole (theta < 0): that is a valid direction across it.
        sub_theta = math.pi * js[:, None] / (h - 1) + offsets[None, :] * d_theta  # (rows, n)
        weight = np.abs(np.sin(sub_theta)) + 1e-300 if n > 1 else np.ones_like(sub_theta)
        st, ct = np.sin(sub_theta)[:, :, None], np.cos(sub_theta)[:, :, None]
        rad = _sky_rgb(ct, ct * s[1] + st * horizontal[None, None, :], table, factor)
        rad = np.where((ct < 0.0)[..., None], 0.0, rad)  # black below the horizon
        rad = rad.reshape(len(js), n, w, n, 3)
        image[js] = np.einsum("rawbc,ra->rwc", rad, weight) / (n * weight.sum(axis=1)[:, None, None])
    return image.astype(np.float32)


def write_envmap(path: str | os.PathLike, sun_direction, turbidity: float = 3.0, *, width: int = 2048,
                 supersample: int = 4) -> Path:
    """Bake (:func:`bake_envmap`) and write the envmap as an RGB OpenEXR (atomically); returns the path.

    Use it in Mitsuba 3 as ``{"type": "envmap", "filename": str(path)}`` with no ``to_world`` (the
    world is Y up like the envmap's own frame).
    """
    from scenes.imageio import write_exr

    return write_exr(path, bake_envmap(sun_direction, turbidity, width=width, supersample=supersample))


# ---------------------------------------------------------------------------------------------------
# Mitsuba's own Hosek-Wilkie sunsky (an explicit alternative, never a silent substitute)
# ---------------------------------------------------------------------------------------------------

#: Rotation taking ``sunsky``'s local frame (Z up, X north) to the Y-up world: (x, y, z) -> (x, z, -y).
_SUNSKY_TO_WORLD = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, -1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def mitsuba_sunsky_dict(sun_direction, turbidity: float = 3.0, *, albedo: float = 0.3,
                        units: str = "canopy", transform=None) -> dict:
    """A plain dict for Mitsuba 3's ``sunsky`` emitter: the Hosek-Wilkie sun and sky (2012/2013),
    NOT the Preetham model of the rest of this module (use it only where that is what you ask for).

    Parameters are Mitsuba 3.9's: ``sun_direction`` (world space), ``turbidity`` in [1, 10],
    ``albedo`` (ground, [0, 1]), ``sun_scale``, ``sky_scale`` and ``to_world``. The plugin's local
    frame is Z up, so ``to_world`` rotates Z to the world's +Y (``(x, y, z) -> (x, z, -y)``).
    ``units="canopy"`` sets ``sun_scale = sky_scale = 106.857`` (the ybar integral, nm), turning
    Mitsuba's W m^-2 sr^-1 nm^-1 RGB output into this module's CMF-integrated W m^-2 sr^-1;
    ``units="mitsuba"`` leaves both at 1.

    ``to_world`` is returned as a 4x4 tuple of rows; pass ``transform=mi.ScalarTransform4f`` (any
    callable taking that matrix) to get a dict ``mi.load_dict`` accepts. Nothing here imports Mitsuba.
    """
    s = _unit_sun(sun_direction)
    if not (1.0 <= float(turbidity) <= 10.0):
        raise CanopyError(f"turbidity {turbidity}: Mitsuba's sunsky accepts 1 to 10")
    if not (0.0 <= float(albedo) <= 1.0):
        raise CanopyError(f"albedo {albedo}: Mitsuba's sunsky accepts a ground albedo in [0, 1]")
    if units not in ("canopy", "mitsuba"):
        raise CanopyError(f"units='{units}': use 'canopy' (W m^-2 sr^-1 per channel) or 'mitsuba' (per nm)")
    scale = CIE_Y_INTEGRAL_NM if units == "canopy" else 1.0
    matrix = [list(row) for row in _SUNSKY_TO_WORLD]
    return {
        "type": "sunsky",
        "sun_direction": [float(v) for v in s],
        "turbidity": float(turbidity),
        "albedo": float(albedo),
        "sun_scale": scale,
        "sky_scale": scale,
        "to_world": transform(matrix) if transform is not None else tuple(tuple(r) for r in matrix),
    }


def upper_hemisphere_quadrature(n_theta: int = 48, n_phi: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint quadrature of the upper hemisphere (Y up): ``(directions (N, 3), solid angles (N,))``,
    equal steps in cos(theta) and phi, so every cell has the solid angle 2 pi / N."""
    mu = (np.arange(n_theta) + 0.5) / n_theta
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2.0 * np.pi
    m, p = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - m * m)
    dirs = np.stack([s * np.cos(p), m, s * np.sin(p)], axis=-1).reshape(-1, 3)
    return dirs, np.full(len(dirs), 2.0 * np.pi / len(dirs))
