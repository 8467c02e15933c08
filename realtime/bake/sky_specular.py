"""The Preetham sky in the leaf's specular term: a lat-long environment prefiltered with the Beckmann lobe.

The leaf shader's Cook-Torrance layer (thesis section 3.3.3; ``lib/cook_torrance.glsl``) reflects the
sun. Under the sky it also reflects the sky dome::

    L_spec(v) = integral over the hemisphere of L_sky(l) f(l, v) (n . l) dl,   f = D F G / (4 (n.l)(n.v))

Split into two factors ("split sum", Karis 2013), each baked once in NumPy:

* the prefiltered sky (:func:`prefilter_sky`): for every reflection direction r, with n = v = r,

      P(r) = integral L_sky(l) w(l) dl / integral w(l) dl,   w(l) = D(r . h) (r . l) / (4 (h . l)),
      h = normalize(r + l),

  the sky averaged over the Beckmann lobe of roughness m around r (D's distribution of half vectors
  carried to light directions, Jacobian 1 / (4 h.l), weighted by the cosine): a lat-long image in the
  layout of :func:`scenes.sky.envmap_directions`; the sky is black below the horizon (the ground's
  reflection is left out of the specular term);
* the lobe's directional albedo (:func:`specular_albedo_table`): ``E(mu_v) = integral f(l, v) (n.l) dl``
  for the shader's very D, F (dielectric, relative index eta) and G, tabulated over mu_v = n . v.

The shader adds ``E(n.v) P(reflect(-v, n))`` to the leaf's front-side reflected radiance
(``lib/sky_specular.glsl``; :func:`sky_specular` is its NumPy twin). The split is exact for a constant
sky; tests/test_sky_specular.py measures it against a brute-force integration of the full product.

References
----------
* B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course notes (split-sum prefiltering).
* A. J. Preetham, P. Shirley, B. Smits, "A Practical Analytic Model for Daylight", SIGGRAPH 1999.
* Kusternig 2009, diploma thesis, sections 3.3.3 (Cook-Torrance leaf specular) and 6.3.5 (the sky).
"""

from __future__ import annotations

import math

import numpy as np

from scenes.errors import CanopyError

__all__ = ["prefilter_sky", "specular_albedo_table", "sky_specular", "sky_specular_maps", "lobe_weight",
           "lobe_weight_cos", "latlong_lookup", "TABLE_SIZE"]

#: entries of the directional-albedo table over mu_v in [0, 1] (``(i + 0.5) / TABLE_SIZE``)
TABLE_SIZE = 32


def lobe_weight(r: np.ndarray, l: np.ndarray, m: float) -> np.ndarray:
    """``w(l) = D(r.h) (r.l) / (4 h.l)`` for unit r (..., 3) and l (..., 3); 0 where r . l <= 0
    (:func:`lobe_weight_cos` of ``r . l``)."""
    return lobe_weight_cos(np.einsum("...i,...i->...", r, l), m)


def lobe_weight_cos(rl: np.ndarray, m: float) -> np.ndarray:
    """The lobe weight of :func:`lobe_weight` as a function of ``rl = r . l`` alone: with h the unit
    half vector of unit r and l, ``r . h = h . l = sqrt((1 + r.l) / 2)``, so
    ``w = D(c) (r.l) / (4 c)`` with that c (Beckmann D, :func:`realtime.leaf_shading.beckmann_d`);
    0 where r . l <= 0. The prefilter is therefore a convolution with a rotationally symmetric kernel."""
    from realtime.leaf_shading import beckmann_d

    rl = np.asarray(rl, np.float64)
    c = np.clip(np.sqrt(np.clip(0.5 * (1.0 + rl), 0.0, 1.0)), 1e-6, 1.0)
    return np.where(rl > 0.0, beckmann_d(c, m) * rl / (4.0 * c), 0.0)


def _source(sun_direction, turbidity: float, scale: float, width: int):
    """Sky radiance at the centres of a ``width`` x ``width / 2`` equal-angle grid and the texels'
    solid angles: ``(dirs (N, 3), L (N, 3), dOmega (N,))``."""
    from scenes.sky import sky_radiance_rgb

    h = width // 2
    theta = (np.arange(h) + 0.5) * math.pi / h
    phi = (np.arange(width) + 0.5) * 2.0 * math.pi / width
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack([st * np.sin(phi)[None, :], np.broadcast_to(ct, (h, width)), -st * np.cos(phi)[None, :]], -1)
    d = d.reshape(-1, 3)
    L = scale * np.asarray(sky_radiance_rgb(d, np.asarray(sun_direction, np.float64), turbidity), np.float64)
    L = np.where(d[:, 1:2] > 0.0, L, 0.0)
    omega = np.broadcast_to((math.pi / h) * (2.0 * math.pi / width) * st, (h, width)).reshape(-1)
    return d, L, omega


def prefilter_sky(sun_direction, turbidity: float, roughness: float, *, scale: float = 1.0, width: int = 64,
                  source_width: int = 256) -> np.ndarray:
    """``P(r)`` (module docstring) as an ``H x W x 3`` float32 lat-long image (``H = W / 2``), texel (j, i)
    at the direction of :func:`scenes.sky.envmap_directions` (row 0 the zenith); W m^-2 sr^-1.

    The integral is a sum over a ``source_width`` x ``source_width / 2`` equal-angle grid of the
    analytic Preetham sky (:func:`scenes.sky.sky_radiance_rgb` times ``scale``), each texel weighted by
    its solid angle; the lobe must span a few source texels (``roughness >= 0.05`` at the default
    256 x 128, 1.4 degrees per texel)."""
    from scenes.sky import envmap_directions

    if not (math.isfinite(roughness) and 0.05 <= roughness <= 1.0):
        raise CanopyError(f"sky prefilter: roughness {roughness} must lie in [0.05, 1] (Beckmann m)")
    if not (isinstance(width, int) and width >= 8 and width % 4 == 0):
        raise CanopyError(f"sky prefilter: width {width}: a multiple of 4, at least 8")
    dirs, L, omega = _source(sun_direction, float(turbidity), float(scale), int(source_width))
    out_dirs, _, _ = envmap_directions(width)
    r = out_dirs.reshape(-1, 3)
    # the denominator is the same for every r (w is symmetric about r): the lobe's total over the
    # whole sphere, summed once on the same grid, around the pole (a grid direction there as r)
    pole = dirs[np.argmax(dirs[:, 1])]
    total = float((lobe_weight(pole[None, :], dirs, float(roughness)) * omega).sum())
    sky = L.max(axis=1) > 0.0                  # only the lit half of the grid adds to the numerator
    d, wL = dirs[sky], L[sky] * omega[sky, None]
    result = np.empty((len(r), 3))
    for s in range(0, len(r), 128):
        result[s:s + 128] = lobe_weight_cos(r[s:s + 128] @ d.T, float(roughness)) @ wL / total
    return result.reshape(width // 2, width, 3).astype(np.float32)


def specular_albedo_table(roughness: float, eta: float, *, n: int = TABLE_SIZE, quadrature: int = 256) -> np.ndarray:
    """``E(mu_v) = integral f(l, v) (n . l) dl`` of the shader's Cook-Torrance BRDF (Beckmann D, the
    dielectric Fresnel F at v.h, V-cavity G) at ``mu_v = (i + 0.5) / n``, i = 0..n-1: (n,) float32.
    Midpoint quadrature over the hemisphere in (cos theta_l, phi_l), ``quadrature`` x ``2 quadrature``."""
    from realtime.leaf_shading import beckmann_d, cook_torrance_g
    from scenes.multipole import fresnel_dielectric

    mu_l = (np.arange(quadrature) + 0.5) / quadrature
    phi = (np.arange(2 * quadrature) + 0.5) * math.pi / quadrature
    sl = np.sqrt(1.0 - mu_l ** 2)
    l = np.stack([sl[:, None] * np.cos(phi)[None, :], sl[:, None] * np.sin(phi)[None, :],
                  np.broadcast_to(mu_l[:, None], (quadrature, 2 * quadrature))], -1).reshape(-1, 3)
    d_omega = (1.0 / quadrature) * (math.pi / quadrature)     # d(cos theta) d(phi)
    out = np.empty(n)
    for i in range(n):
        mv = (i + 0.5) / n
        v = np.array([math.sqrt(1.0 - mv * mv), 0.0, mv])
        h = l + v
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        nh, vh, nl = h[:, 2], np.maximum(h @ v, 1e-6), l[:, 2]
        g = cook_torrance_g(nh, mv, nl, vh)
        f = beckmann_d(np.clip(nh, 1e-6, 1.0), roughness) * fresnel_dielectric(vh, eta) * g / (4.0 * nl * mv)
        out[i] = float((f * nl).sum() * d_omega)
    return out.astype(np.float32)


def latlong_lookup(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long image (the :func:`scenes.sky.envmap_directions` layout: column i at
    ``u = (i + 0.5) / W``, periodic; row j at ``v = j / (H - 1)``, clamped) at unit directions (..., 3):
    what the shader's ``texture()`` with ``repeat_x`` does."""
    d = np.asarray(d, np.float64)
    h, w = image.shape[:2]
    u = (np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * math.pi)) % 1.0
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / math.pi
    x = u * w - 0.5
    y = v * (h - 1)
    x0 = np.floor(x)
    fx = x - x0
    y0 = np.clip(np.floor(y), 0, h - 2)
    fy = np.clip(y - y0, 0.0, 1.0)
    i0, i1 = x0.astype(int) % w, (x0.astype(int) + 1) % w
    j0 = y0.astype(int)
    img = np.asarray(image, np.float64)
    top = img[j0, i0] * (1 - fx)[..., None] + img[j0, i1] * fx[..., None]
    bot = img[j0 + 1, i0] * (1 - fx)[..., None] + img[j0 + 1, i1] * fx[..., None]
    return top * (1 - fy)[..., None] + bot * fy[..., None]


def sky_specular(n, v, prefiltered: np.ndarray, table: np.ndarray) -> np.ndarray:
    """The NumPy twin of ``lib/sky_specular.glsl``: ``E(n.v) P(reflect(-v, n))`` (..., 3), zero where
    n . v <= 0; ``E`` interpolated linearly in the table (clamped at its end entries)."""
    n = np.asarray(n, np.float64)
    v = np.asarray(v, np.float64)
    nv = np.einsum("...i,...i->...", n, v)
    r = 2.0 * nv[..., None] * n - v
    k = len(table)
    e = np.interp(nv, (np.arange(k) + 0.5) / k, np.asarray(table, np.float64))
    return np.where((nv > 0.0)[..., None], e[..., None] * latlong_lookup(prefiltered, r), 0.0)


def sky_specular_maps(scene, roughness: float, ior: float, *, width: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """``(prefiltered (H, W, 3), table (TABLE_SIZE,))`` of a scene's sky for a leaf of Beckmann ``roughness``
    and index ``ior`` (cached by content): the Preetham sky prefiltered by :func:`prefilter_sky` (scaled by
    ``sky.scale``), or, for a constant sky, that constant (its prefiltered value is the constant itself).
    The roughness is clamped to [0.1, 1], what the 128 x 64 source grid resolves."""
    from scenes.cache import cache_key, cached_arrays

    m = float(min(max(roughness, 0.1), 1.0))
    table_key = cache_key("spec-albedo", m, float(ior), TABLE_SIZE)
    table = cached_arrays("sky-specular", f"albedo-{table_key}",
                          lambda: {"table": specular_albedo_table(m, float(ior))})[0]["table"]
    sky = scene.sky
    if sky.model == "constant":
        prefiltered = np.broadcast_to(np.asarray(sky.radiance, np.float32), (width // 2, width, 3)).copy()
    elif sky.model == "preetham":
        sun = tuple(round(float(x), 9) for x in scene.sun.unit_direction())
        key = cache_key("sky-prefilter", sun, float(sky.turbidity), float(sky.scale), m, width, 128)
        prefiltered = cached_arrays("sky-specular", f"prefilter-{key}", lambda: {
            "rgb": prefilter_sky(sun, sky.turbidity, m, scale=sky.scale, width=width, source_width=128)})[0]["rgb"]
    else:
        raise CanopyError(f"sky model '{sky.model}' has no real-time specular term; use 'preetham' or 'constant'")
    return np.asarray(prefiltered, np.float32), np.asarray(table, np.float32)
