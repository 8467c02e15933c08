"""Path-traced total reflectance and transmittance of an infinite homogeneous slab (Mitsuba 3).

:func:`slab_rt` is the ground truth for the multipole model of
:mod:`realtime.translucency.multipole` and for the leaf materials of :mod:`scenes.leaf_material`.

Setup (millimetre units, centred at the origin)
-----------------------------------------------
* The slab: Mitsuba's ``cube`` scaled to ``(L, L, d/2)`` -- a box ``|x|, |y| <= L``, ``|z| <= d/2`` with
  ``L = 30 mm`` (hundreds of transport lengths: the lateral walls are never reached in practice),
  a smooth ``dielectric`` boundary (``int_ior = ior``, ``ext_ior = 1``) and a ``homogeneous`` interior
  medium (``sigma_t = sigma_a + sigma_s``, ``albedo = sigma_s / sigma_t``, ``hg`` phase with ``g``).
  Near the origin Mitsuba's ray-offset epsilon (about ``(1 + |p|) 8.9e-5`` scene units) is ~1e-4 mm,
  far below the leaf's mean free path.
* Measurement by reciprocity: the directional-hemispherical reflectance for light arriving along
  the normal equals the radiance reflected *along the normal* when the slab is lit by unit radiance
  from the whole upper hemisphere (and likewise for transmittance with the lower hemisphere; air on
  both sides makes the slab's BTDF reciprocal). So one ``radiancemeter`` 1 mm above the slab looks
  straight down at the origin, and an ``envmap`` emitter shines radiance (1, 0, 0) from every direction
  above the slab's plane and (0, 1, 0) from every direction below it (a 512 x 1024 lat-long image, the
  horizon on a pixel boundary; ``to_world`` turns the map's +Y pole to +Z). The red channel of the
  measurement is then R, the green channel T, in one render. Specular reflection at the top face and
  the unscattered (ballistic) beam are included -- R and T are *total* hemispherical quantities,
  comparable with :func:`realtime.translucency.multipole.multipole_rt_total`.
* Integrator ``volpath`` with unlimited depth (Russian roulette keeps it unbiased). Shadow rays
  cannot pass the dielectric, so light is collected when a path leaves the slab and hits the
  environment after a refraction (MIS weight 1 after a delta event).
* Error: the spp are split over ``batches`` independent seeds; the standard error of the mean is
  ``std(batch means) / sqrt(batches)``.

Angle-resolved (:func:`slab_btdf`)
----------------------------------
The same reciprocity, per outgoing zenith bin: the radiancemeter looks at the slab from the
*incidence* direction (zenith ``theta_in``), and the environment shines unit radiance only from the
zenith bin ``[a, b)`` (a full ring of azimuths), above the slab for the reflected side, below it for
the transmitted side (one bin per colour channel and side; the slab's medium is grey, so in an RGB
variant the channels are three independent measurements). The meter then reads
``int_bin w f(w_in, w) cos(theta) dw``; over the bin's projected solid angle (about
``pi (sin^2 b - sin^2 a)``) that is the azimuthally averaged, cosine-weighted mean of the slab's BRDF /
BTDF ``f`` (1/sr): the radiance leaving into the bin per unit irradiance arriving from ``theta_in``.
The environment map's rows are linearly interpolated, so a bin's edges are soft over one row (0.125
degrees); the normaliser integrates the same interpolated weight ``w`` where Mitsuba's lookup puts the
rows (``_bin_projected_solid_angle``).

Check without a medium: a clear slab (``sigma_a = sigma_s`` -> 0) has ``R = 2F/(1+F)``, ``T = (1-F)/(1+F)``
(incoherent multiple reflections, ``F = ((n-1)/(n+1))^2``), tested in tests/test_slab.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.errors import CanopyError

__all__ = ["SlabResult", "SlabBTDF", "slab_rt", "slab_btdf", "slab_scene_dict", "face_bsdf", "SLAB_HALF_WIDTH_MM"]

SLAB_HALF_WIDTH_MM = 30.0
_ENV_HEIGHT = 512


@dataclass
class SlabResult:
    """``R``, ``T`` and their standard errors (one sigma), plus the samples used."""

    R: float
    T: float
    R_err: float
    T_err: float
    spp: int

    def __iter__(self):  # so that ``R, T = slab_rt(...)`` works
        return iter((self.R, self.T))


def _hemisphere_env():
    h = _ENV_HEIGHT
    img = np.zeros((h, 2 * h, 3), dtype=np.float32)
    img[: h // 2, :, 0] = 1.0  # local +Y hemisphere -> world +Z (above the slab): R channel
    img[h // 2:, :, 1] = 1.0  # below the slab: G channel
    return img


def slab_scene_dict(sigma_a: float, sigma_s: float, thickness_mm: float, ior: float, g: float = 0.0, *,
                    spp: int = 4096, half_width_mm: float = SLAB_HALF_WIDTH_MM) -> dict:
    """The Mitsuba scene dictionary of the measurement (module docstring); needs a variant set."""
    import mitsuba as mi

    T = mi.ScalarTransform4f
    sigma_t = float(sigma_a) + float(sigma_s)
    albedo = float(sigma_s) / sigma_t if sigma_t > 0 else 0.0
    d = float(thickness_mm)
    return {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": -1},
        "sensor": {
            "type": "radiancemeter",
            "origin": [0.0, 0.0, 0.5 * d + 1.0],
            "direction": [0.0, 0.0, -1.0],
            "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": int(spp)},
        },
        "env": {
            "type": "envmap",
            "bitmap": mi.Bitmap(_hemisphere_env()),
            "to_world": T().rotate([1.0, 0.0, 0.0], 90.0),
        },
        "slab": {
            "type": "cube",
            "to_world": T().scale([half_width_mm, half_width_mm, 0.5 * d]),
            "bsdf": {"type": "dielectric", "int_ior": float(ior), "ext_ior": 1.0},
            "interior": {
                "type": "homogeneous",
                "sigma_t": max(sigma_t, 1e-12),
                "albedo": albedo,
                "scale": 1.0,
                "phase": {"type": "hg", "g": float(g)} if g != 0.0 else {"type": "isotropic"},
            },
        },
    }


def face_bsdf(ior: float, roughness: float) -> dict:
    """The Mitsuba BSDF of a leaf or slab face in air: a smooth ``dielectric`` at ``roughness = 0``, else a
    Beckmann ``roughdielectric`` of that alpha (RMS slope)."""
    if roughness < 0:
        raise CanopyError(f"face roughness {roughness} must be >= 0 (Beckmann RMS slope)")
    if roughness == 0.0:
        return {"type": "dielectric", "int_ior": float(ior), "ext_ior": 1.0}
    return {"type": "roughdielectric", "distribution": "beckmann", "alpha": float(roughness),
            "int_ior": float(ior), "ext_ior": 1.0}


def _check_slab(sigma_a, sigma_s, thickness_mm, ior, g, fn: str) -> None:
    for name, v in (("sigma_a", sigma_a), ("sigma_s", sigma_s)):
        if not (np.isfinite(v) and v >= 0):
            raise CanopyError(f"{fn}: {name} = {v} must be finite and >= 0 (1/mm)")
    if not thickness_mm > 0:
        raise CanopyError(f"{fn}: thickness_mm = {thickness_mm} must be positive")
    if not 1.0 <= ior <= 3.0:
        raise CanopyError(f"{fn}: ior = {ior} outside [1, 3]")
    if not -1.0 < g < 1.0:
        raise CanopyError(f"{fn}: g = {g} must lie in (-1, 1)")


def slab_rt(sigma_a: float, sigma_s: float, thickness_mm: float, ior: float, g: float = 0.0, *,
            spp: int = 1 << 16, batches: int = 16, seed: int = 0, roughness: float = 0.0) -> SlabResult:
    """Total hemispherical ``(R, T)`` of an infinite slab lit at normal incidence, path traced.

    ``sigma_a``, ``sigma_s`` in 1/mm, ``thickness_mm`` in mm, ``ior`` relative to the surrounding air,
    ``g`` the Henyey-Greenstein anisotropy; ``roughness``: Beckmann alpha of both faces (0: smooth, as
    the adding-doubling fits assume). ``spp`` samples in all, split over ``batches`` seeds.
    Returns a :class:`SlabResult` (unpacks as ``R, T``). Activates a Mitsuba variant
    (:func:`reference.variant.activate`) when none is active.
    """
    _check_slab(sigma_a, sigma_s, thickness_mm, ior, g, "slab_rt")
    batches = max(2, int(batches))
    per = max(1, int(spp) // batches)
    from reference.variant import activate, active_variant

    if active_variant() is None:
        activate()
    import mitsuba as mi

    d = slab_scene_dict(sigma_a, sigma_s, thickness_mm, ior, g, spp=per)
    if roughness > 0.0:
        d["slab"]["bsdf"] = face_bsdf(ior, roughness)
    scene = mi.load_dict(d)
    vals = []
    for b in range(batches):
        img = np.asarray(mi.render(scene, spp=per, seed=int(seed) * 1000003 + b), dtype=np.float64).reshape(-1)
        vals.append(img[:3])
    vals = np.asarray(vals)
    mean = vals.mean(axis=0)
    err = vals.std(axis=0, ddof=1) / np.sqrt(batches)
    return SlabResult(R=float(mean[0]), T=float(mean[1]), R_err=float(err[0]), T_err=float(err[1]), spp=per * batches)


_BTDF_ENV_HEIGHT = 1440  # lat-long rows; even, so that the horizon falls between two rows


@dataclass(frozen=True)
class SlabBTDF:
    """Azimuthally averaged reflection and transmission of a slab lit from ``theta_in_deg``.

    ``theta_deg``: the bins' centre zenith angles (degrees from the normal, on each side);
    ``edges_deg``: the bin edges; ``reflected`` / ``transmitted``: mean radiance leaving into each bin per
    unit incident irradiance (1/sr; = the BRDF / BTDF averaged over the bin), with ``*_err`` their
    standard errors. ``R`` and ``T`` are the totals (sum of value x projected solid angle)."""

    theta_in_deg: float
    theta_deg: np.ndarray
    edges_deg: np.ndarray
    reflected: np.ndarray
    transmitted: np.ndarray
    reflected_err: np.ndarray
    transmitted_err: np.ndarray
    spp: int
    #: each bin's projected solid angle (sr) as measured: ~ pi (sin^2 b - sin^2 a), soft edges included
    projected_solid_angle: np.ndarray

    @property
    def R(self) -> float:
        return float(np.sum(self.reflected * self.projected_solid_angle))

    @property
    def T(self) -> float:
        return float(np.sum(self.transmitted * self.projected_solid_angle))


def _ring_rows(lo_deg: float, hi_deg: float) -> tuple[int, int]:
    """The rows ``[r0, r1)`` (counted from the pole of the ring's side) set to 1 for zenith ``[lo, hi)``."""
    row_deg = 180.0 / _BTDF_ENV_HEIGHT
    return int(round(lo_deg / row_deg)), int(round(hi_deg / row_deg))


def _ring_env(lo_deg: float, hi_deg: float, channel: int, side: str) -> np.ndarray:
    """Lat-long map (local +Y = the slab's normal) emitting 1 in ``channel`` from zenith ``[lo, hi)``
    measured from +Z (``side = "up"``) or from -Z (``"down"``)."""
    h = _BTDF_ENV_HEIGHT
    img = np.zeros((h, 2 * h, 3), dtype=np.float32)
    r0, r1 = _ring_rows(lo_deg, hi_deg)
    if side == "up":
        img[r0:r1, :, channel] = 1.0
    else:
        img[h - r1:h - r0, :, channel] = 1.0
    return img


def _bin_projected_solid_angle(lo_deg: float, hi_deg: float) -> float:
    """``int w(theta) cos(theta) dw`` of the ring's weight as Mitsuba's ``envmap`` sees it: its lookup
    scales the polar coordinate by ``rows - 1``, so row ``i`` sits at zenith ``i * 180 / (rows - 1)`` and
    values are linearly interpolated between rows (mitsuba3 src/emitters/envmap.cpp,
    ``eval_spectrum``); integrated numerically on a fine grid. The same for both sides (mirrored)."""
    h = _BTDF_ENV_HEIGHT
    r0, r1 = _ring_rows(lo_deg, hi_deg)
    vals = np.zeros(h)
    vals[r0:r1] = 1.0
    rows_deg = np.arange(h) * (180.0 / (h - 1))
    theta = np.linspace(0.0, 90.0, 180001)
    w = np.interp(theta, rows_deg, vals)
    t = np.radians(theta)
    return float(2.0 * np.pi * np.trapezoid(w * np.cos(t) * np.sin(t), t))


def slab_btdf(sigma_a: float, sigma_s: float, thickness_mm: float, ior: float, g: float, theta_in_deg: float, *,
              roughness: float = 0.0, spp: int = 1 << 15, bins: int = 9, batches: int = 8,
              seed: int = 0) -> SlabBTDF:
    """Path-traced, azimuthally averaged BRDF and BTDF (1/sr) of the infinite slab of :func:`slab_rt`
    lit from zenith ``theta_in_deg``, in ``bins`` equal zenith bins over 0-90 degrees on each side
    (section "Angle-resolved" of the module docstring). ``roughness``: Beckmann alpha of both faces
    (``roughdielectric``; 0 = smooth). ``spp`` samples per bin render, split over ``batches`` seeds.
    Units as :func:`slab_rt`. Activates a Mitsuba variant when none is active."""
    _check_slab(sigma_a, sigma_s, thickness_mm, ior, g, "slab_btdf")
    if not (np.isfinite(theta_in_deg) and 0.0 <= theta_in_deg < 90.0):
        raise CanopyError(f"slab_btdf: theta_in_deg = {theta_in_deg} must lie in [0, 90)")
    if not (np.isfinite(roughness) and 0.0 <= roughness <= 1.0):
        raise CanopyError(f"slab_btdf: roughness = {roughness} must lie in [0, 1] (Beckmann alpha)")
    bins = int(bins)
    if not 1 <= bins <= 90 or (90.0 / bins) / (180.0 / _BTDF_ENV_HEIGHT) % 1.0 > 1e-9:
        raise CanopyError(f"slab_btdf: bins = {bins}: use a divisor of 720 between 1 and 90 (e.g. 6, 9, 18)")
    batches = max(2, int(batches))
    per = max(1, int(spp) // batches)
    from reference.variant import activate, active_variant

    if active_variant() is None:
        activate()
    import mitsuba as mi

    edges = np.linspace(0.0, 90.0, bins + 1)
    jobs = [(b, side) for side in ("up", "down") for b in range(bins)]
    vals = np.zeros((2, bins, batches))
    t_in = np.radians(float(theta_in_deg))
    dist = (0.5 * thickness_mm + 1.0) / np.cos(t_in)
    origin = [dist * np.sin(t_in), 0.0, dist * np.cos(t_in)]
    direction = [-np.sin(t_in), 0.0, -np.cos(t_in)]
    for start in range(0, len(jobs), 3):
        group = jobs[start:start + 3]
        env = sum(_ring_env(edges[b], edges[b + 1], c, side) for c, (b, side) in enumerate(group))
        d = slab_scene_dict(sigma_a, sigma_s, thickness_mm, ior, g, spp=per)
        d["env"]["bitmap"] = mi.Bitmap(np.ascontiguousarray(env, dtype=np.float32))
        d["sensor"]["origin"] = [float(v) for v in origin]
        d["sensor"]["direction"] = [float(v) for v in direction]
        if roughness > 0.0:
            d["slab"]["bsdf"] = face_bsdf(ior, roughness)
        scene = mi.load_dict(d)
        for k in range(batches):
            img = np.asarray(mi.render(scene, spp=per, seed=int(seed) * 1000003 + start * 101 + k),
                             dtype=np.float64).reshape(-1)
            for c, (b, side) in enumerate(group):
                vals[0 if side == "up" else 1, b, k] = img[c]
    omega = np.array([_bin_projected_solid_angle(edges[b], edges[b + 1]) for b in range(bins)])
    mean = vals.mean(axis=2) / omega
    err = vals.std(axis=2, ddof=1) / np.sqrt(batches) / omega
    return SlabBTDF(theta_in_deg=float(theta_in_deg), theta_deg=0.5 * (edges[1:] + edges[:-1]), edges_deg=edges,
                    reflected=mean[0], transmitted=mean[1], reflected_err=err[0], transmitted_err=err[1],
                    spp=per * batches, projected_solid_angle=omega)
