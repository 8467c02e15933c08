"""The thesis leaf shader (``leaf_hl2.frag.glsl``) in NumPy: the same formulas, per pixel, from the same
inputs (Kusternig 2009, sections 3.3 and 3.5). Used to test the GLSL and to document it.

Per fragment, with N the interpolated front normal, V towards the eye, l towards the sun:

* view side ``front = N . V >= 0``; ``Ns = +-N`` the viewed side's geometric normal; that side's maps;
* tangent frame ``T = normalize(t - N (N.t))``, ``B = sign(w) cross(N, T)``; mapped normal
  ``n = normalize(x T + y B + z Ns)`` (the back map's z is out of the back side);
* sun on the viewed side (``Ns . l > 0``): Lambert ``R/pi E max(n.l, 0)``, plus on the FRONT only
  Cook-Torrance ``E D F G / (4 n.v)`` (Beckmann D with RMS slope m, full unpolarised dielectric Fresnel
  F(v.h; ior), Cook-Torrance's masking G = min(1, 2 nh nv / vh, 2 nh nl / vh));
* sun on the other side: HL2 translucency ``E max(l_z, 0) sum_i w_i(l_ts) c_i(uv) tint(uv)`` with
  ``l_ts = (l.T, l.B, l.(-Ns))`` in the tangent space of the lit side, Valve's weights
  (:func:`realtime.translucency.hl2.hl2_weights`), ``c`` the map baked with the sun on that side and
  ``tint`` the exit side's :func:`~realtime.translucency.bake.translucency_tint` (510 nm mode) or 1 (rgb
  mode); or, Lambertian translucency (the thesis's baseline, Fig. 3.10), ``T/pi E |Ns.l|``;
* the sky, as the Lambert shader: ``(R E_sky(Ns) AO_view + T E_sky(-Ns) AO_other) / pi``.

``E`` is the sun irradiance times the shadow-map visibility. The diffuse term is not reduced by the
specular Fresnel (the albedo map is the measured diffuse reflectance).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from realtime.translucency.hl2 import hl2_weights
from scenes.errors import CanopyError
from scenes.multipole import fresnel_dielectric

__all__ = ["beckmann_d", "cook_torrance_g", "cook_torrance_radiance", "sky_irradiance",
           "ambient_irradiance", "shade_leaf", "hl2_maps", "TRANSLUCENCY_MODELS"]

TRANSLUCENCY_MODELS = {"hl2": 0, "lambertian": 1}


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def beckmann_d(nh, m):
    c2 = nh * nh
    m2 = m * m
    return np.exp((c2 - 1.0) / (m2 * c2)) / (np.pi * m2 * c2 * c2)


def cook_torrance_g(nh, nv, nl, vh):
    return np.minimum(1.0, np.minimum(2.0 * nh * nv / vh, 2.0 * nh * nl / vh))


def cook_torrance_radiance(n, v, l, m, eta):
    """Reflected radiance per unit sun irradiance, ``D F G / (4 n.v)`` (1/sr); 0 where n.l or n.v <= 0."""
    nl, nv = _dot(n, l), _dot(n, v)
    h = _unit(l + v)
    nh = np.maximum(_dot(n, h), 1e-6)
    vh = np.maximum(_dot(v, h), 1e-6)
    with np.errstate(all="ignore"):
        val = beckmann_d(nh, m) * fresnel_dielectric(vh, eta) * cook_torrance_g(nh, nv, nl, vh) / (4.0 * nv)
    return np.where((nl > 0) & (nv > 0), val, 0.0)


def sky_irradiance(n, model: int, radiance):
    """lib/sky.glsl: ``pi L`` (model 0) or ``pi L (1 + n_y)/2`` (model 1)."""
    L = np.asarray(radiance, np.float64)
    if model == 0:
        return np.broadcast_to(np.pi * L, n.shape).copy()
    return np.pi * L * 0.5 * (1.0 + n[..., 1:2])


def ambient_irradiance(n, ao, sun_irradiance, *, sky_model: int, sky_radiance, ao_strength: float = 1.0,
                       sky_scale: float = 1.0, indirect_sun: float = 0.0):
    """lib/ambient.glsl: ``AO^k (s_sky E_sky(n) + k_ind E_sun)`` (realtime.params.ShadingParams)."""
    a = np.maximum(np.broadcast_to(np.asarray(ao, np.float64), n.shape), 1e-6) ** float(ao_strength)
    return a * (sky_scale * sky_irradiance(n, sky_model, sky_radiance)
                + indirect_sun * np.asarray(sun_irradiance, np.float64))


def shade_leaf(*, normal, tangent, world, camera_pos, sun_dir, sun_irradiance, visibility=1.0,
               front_albedo, back_albedo, front_normal, back_normal, front_translucency, back_translucency,
               hl2_front_lit, hl2_back_lit, tint_front, tint_back, roughness, ior,
               sky_model: int = 0, sky_radiance=(0.0, 0.0, 0.0), ao_front=1.0, ao_back=1.0,
               translucency_enabled: bool = True, translucency_model: str = "hl2", params=None,
               sky_specular=None) -> np.ndarray:
    """Radiance (P, 3) of P fragments. Geometry: ``normal`` (P, 3) interpolated front normal, ``tangent``
    (P, 4), ``world`` (P, 3). Texture samples at each fragment's uv: ``*_albedo`` / ``*_normal`` /
    ``*_translucency`` (P, 3) (normals as stored, signed, not necessarily unit), ``hl2_*_lit`` (P, 3, 3):
    [fragment, basis i, RGB], ``tint_*`` (P, 3). ``visibility``: the shadow-map factor (scalar or (P,)).
    ``params``: a :class:`realtime.params.ShadingParams` (None: the defaults): the translucency factor on
    all transmitted light, the roughness scale (m clamped to [1e-3, 1]) and the ambient of
    :func:`ambient_irradiance`; ``roughness`` is the material's. ``sky_specular``: ``(prefiltered, table)``
    of :mod:`realtime.bake.sky_specular` (baked at the scaled roughness) to add the sky's Cook-Torrance
    reflection on the front side, ``AO_front^k s_sky E(n.v) P(reflect(-v, n))`` (``lib/sky_specular.glsl``),
    or None (off)."""
    from realtime.params import ShadingParams

    p = params or ShadingParams()
    roughness = min(max(float(roughness) * p.roughness_scale, 1e-3), 1.0)
    tscale = np.asarray(p.translucency_rgb(), np.float64)
    f64 = lambda a: np.asarray(a, np.float64)  # noqa: E731
    N = _unit(f64(normal))
    tg = f64(tangent)
    V = _unit(f64(camera_pos) - f64(world))
    front = _dot(N, V) >= 0.0
    fr = front[:, None]
    Ns = np.where(fr, N, -N)
    T = _unit(tg[:, :3] - N * _dot(N, tg[:, :3])[:, None])
    B = np.where(tg[:, 3:4] < 0.0, -1.0, 1.0) * np.cross(N, T)
    R = np.where(fr, f64(front_albedo), f64(back_albedo))
    Tr = np.where(fr, f64(front_translucency), f64(back_translucency)) * float(bool(translucency_enabled))
    nt = np.where(fr, f64(front_normal), f64(back_normal))
    n = _unit(nt[:, 0:1] * T + nt[:, 1:2] * B + nt[:, 2:3] * Ns)
    l = np.broadcast_to(f64(sun_dir), N.shape)
    E = np.asarray(sun_irradiance, np.float64)[None, :] * np.reshape(f64(visibility), (-1, 1))
    c = _dot(Ns, l)
    lit = c > 0.0
    reflect = R / np.pi * E * np.maximum(_dot(n, l), 0.0)[:, None]
    spec = E * cook_torrance_radiance(n, V, l, roughness, ior)[:, None]
    reflect = reflect + np.where(fr, spec, 0.0)
    if translucency_model not in TRANSLUCENCY_MODELS:
        raise CanopyError(f"translucency_model '{translucency_model}': use {', '.join(TRANSLUCENCY_MODELS)}")
    if translucency_model == "lambertian":
        trans = Tr / np.pi * E * (-c)[:, None]
    else:
        NL = -Ns
        lts = np.stack([_dot(l, T), _dot(l, B), _dot(l, NL)], axis=-1)
        w = hl2_weights(lts)
        coeff_front_view = np.einsum("pi,pic->pc", w, f64(hl2_back_lit)) * f64(tint_front)
        coeff_back_view = np.einsum("pi,pic->pc", w, f64(hl2_front_lit)) * f64(tint_back)
        coeff = np.where(fr, coeff_front_view, coeff_back_view)
        trans = E * np.maximum(lts[:, 2], 0.0)[:, None] * coeff
    trans = trans * float(bool(translucency_enabled)) * tscale
    direct = np.where(lit[:, None], reflect, trans)
    aof = np.broadcast_to(f64(ao_front), N.shape)
    aob = np.broadcast_to(f64(ao_back), N.shape)
    amb = dict(sky_model=sky_model, sky_radiance=sky_radiance, ao_strength=p.ao_strength, sky_scale=p.sky_scale,
               indirect_sun=p.indirect_sun)
    E_view = ambient_irradiance(Ns, np.where(fr, aof, aob), sun_irradiance, **amb)
    E_other = ambient_irradiance(-Ns, np.where(fr, aob, aof), sun_irradiance, **amb)
    out = direct + (R * E_view + Tr * tscale * E_other) / np.pi
    if sky_specular is not None:
        from realtime.bake.sky_specular import sky_specular as _sky_spec

        prefiltered, table = sky_specular
        occlusion = np.maximum(aof, 1e-6) ** float(p.ao_strength) * float(p.sky_scale)
        out = out + np.where(fr, occlusion * _sky_spec(n, V, prefiltered, table), 0.0)
    return out


def hl2_maps(textures, material, mode: str = "510nm", *, directions: int = 128) -> dict[str, np.ndarray]:
    """The shader's HL2 inputs, baked with :func:`~realtime.translucency.bake.bake_hl2` for both lit sides
    and cached (``scenes.cache.cached_arrays``, keyed on the texture digest, the material and the mode):
    ``front_lit`` / ``back_lit``: 3 x H x W x 3 (basis i, image rows, RGB coefficient in 1/sr);
    ``tint_front`` / ``tint_back``: H x W x 3 (510 nm: the exit side's translucency tint; rgb: ones)."""
    from realtime.translucency.bake import bake_hl2, translucency_tint
    from scenes.cache import cache_key, cached_arrays

    if mode not in ("510nm", "rgb"):
        raise CanopyError(f"hl2 mode '{mode}': use '510nm' or 'rgb'")

    def layers(c):
        if mode == "510nm":
            return np.stack([np.repeat(c[..., i:i + 1], 3, axis=-1) for i in range(3)]).astype(np.float32)
        return np.stack([c[..., [i, 3 + i, 6 + i]] for i in range(3)]).astype(np.float32)

    def build():
        out = {"front_lit": layers(bake_hl2(textures, material, mode=mode, side="front", directions=directions)),
               "back_lit": layers(bake_hl2(textures, material, mode=mode, side="back", directions=directions))}
        if mode == "510nm":
            out["tint_front"] = translucency_tint(textures, "front")
            out["tint_back"] = translucency_tint(textures, "back")
        else:
            ones = np.ones(textures.resolution + (3,), np.float32)
            out["tint_front"], out["tint_back"] = ones, ones
        return out

    key = cache_key("hl2-shader-v1", textures.digest(), asdict(material), mode, int(directions))
    return cached_arrays("hl2", key, build)[0]
