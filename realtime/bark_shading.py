"""The branch shader (``bark.frag.glsl``) in NumPy: the same formulas, per pixel, from the same inputs
(Kusternig 2009, section 3.3.1). Used to test the GLSL and to document it.

Per fragment, with N0 the interpolated normal, V towards the eye, l towards the sun:

* ``N = N0`` if ``N0 . V >= 0`` else ``-N0`` (branch tubes are open: an open end shows the inside);
* ``uv = repeat * (mesh uv)`` (:attr:`scenes.scene.BarkTextureSpec.repeat` tiles around each branch);
* tangent frame ``T = normalize(t - N0 (N0.t))``, ``B = sign(w) cross(N0, T)`` (from the unflipped N0:
  the inside is the mirror image of the outside);
* parallax mapping with offset limiting (Welsh 2004; thesis section 3.3.1 after Kaneko et al. 2001):
  ``v_ts = (V.T, V.B, V.N)``, ``uv' = uv + (h(uv) - 1/2) s v_ts.xy`` with ``s`` the relief depth in
  texture-coordinate units (:attr:`scenes.bark.BarkTextureSet.parallax_scale`): the mesh sits at
  mid-relief, a raised texel shifts towards the viewer;
* ``R = albedo(uv')``; ``n = normalize(x T + y B + z N)``, ``(x, y, z) = normal(uv')``;
* ``L = R / pi (E_sun V [N.l > 0] max(n.l, 0) + E_sky(n) AO)``, ``V`` the shadow-map visibility,
  ``E_sky`` the sky irradiance of :func:`realtime.leaf_shading.sky_irradiance`.

Modes (``RenderOptions.bark_shader``): ``"parallax"`` (all of the above, the default), ``"normal"``
(``uv' = uv``), ``"lambert"`` (the plain Lambert bark: ``R`` the albedo map's mean, ``n = N``).

:func:`sample_bilinear` is OpenGL's bilinear lookup of mip level 0 with ``GL_REPEAT`` (texel centres at
``(i + 1/2) / size``), so the twin can read the same texture arrays as the GPU.

References
----------
- C. Kusternig, "Real-Time Rendering of Dynamic Vegetation", 2009, sections 3.3.1 (normal and parallax
  mapping of the branches), 3.3.2 (shadow mapping), 3.4 (AO).
- T. Kaneko et al., "Detailed Shape Representation with Parallax Mapping", ICAT 2001.
- T. Welsh, "Parallax Mapping with Offset Limiting: A Per-Pixel Approximation of Uneven Surfaces",
  Infiscape Corporation, 2004.
- E. Lengyel, "Computing Tangent Space Basis Vectors for an Arbitrary Mesh", 2001 (the tangent frame).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from realtime.leaf_shading import sky_irradiance

__all__ = ["BARK_MODES", "parallax_offset_limited", "sample_bilinear", "shade_bark"]

#: ``RenderOptions.bark_shader`` -> ``u_bark_mode`` of bark.frag.glsl
BARK_MODES = {"lambert": 0, "normal": 1, "parallax": 2}


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def parallax_offset_limited(uv, h, v_ts, scale: float) -> np.ndarray:
    """``uv + (h - 1/2) scale v_ts.xy`` (lib/parallax.glsl): ``uv`` (P, 2), ``h`` (P,), ``v_ts`` (P, 3)."""
    return np.asarray(uv, np.float64) + (np.asarray(h, np.float64)[:, None] - 0.5) * scale * np.asarray(v_ts)[:, :2]


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup with wrap-around of ``image`` (H x W x C, stored top row first, as the texture sets
    are: row 0 is v = 1) at ``uv`` (P, 2) -> (P, C). Matches ``texture()`` on mip level 0 with
    ``GL_REPEAT`` and ``GL_LINEAR`` up to the GPU's filter-weight precision."""
    img = np.asarray(image, np.float64)[::-1]          # row 0 = v = 0, as uploaded (scenes.textures.uv_rows)
    if img.ndim == 2:
        img = img[..., None]
    h, w = img.shape[:2]
    uv = np.asarray(uv, np.float64)
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0, j0 = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    i1, j1 = (i0 + 1) % w, (j0 + 1) % h
    top = img[j0, i0] * (1 - fx) + img[j0, i1] * fx
    bottom = img[j1, i0] * (1 - fx) + img[j1, i1] * fx
    return top * (1 - fy) + bottom * fy


def shade_bark(*, normal, tangent, world, uv, camera_pos, sun_dir, sun_irradiance, visibility=1.0,
               albedo: Callable[[np.ndarray], np.ndarray], normal_map: Callable[[np.ndarray], np.ndarray],
               height: Callable[[np.ndarray], np.ndarray], parallax_scale: float, mean_albedo=None,
               mode: str = "parallax", repeat: float = 1.0, sky_model: int = 0, sky_radiance=(0.0, 0.0, 0.0),
               ao=1.0, params=None) -> np.ndarray:
    """Radiance (P, 3) of P bark fragments (see the module docstring).

    Geometry: ``normal`` (P, 3) interpolated normal, ``tangent`` (P, 4), ``world`` (P, 3), ``uv`` (P, 2)
    the mesh's texture coordinates (scaled by ``repeat`` here).
    Textures are callables from uv (P, 2) to samples: ``albedo`` -> (P, 3), ``normal_map`` -> (P, 3)
    (signed, not necessarily unit), ``height`` -> (P,) in [0, 1]. ``mean_albedo``: mode "lambert"'s
    constant. ``visibility``: the shadow-map factor (scalar or (P,)); ``ao`` (3,) or (P, 3).
    ``params``: a :class:`realtime.params.ShadingParams` for the ambient term
    (:func:`realtime.leaf_shading.ambient_irradiance`; None: the defaults, ``E_sky AO``)."""
    if mode not in BARK_MODES:
        raise ValueError(f"bark mode '{mode}': use {', '.join(BARK_MODES)}")
    f64 = lambda a: np.asarray(a, np.float64)  # noqa: E731
    N0 = _unit(f64(normal))
    V = _unit(f64(camera_pos) - f64(world))
    N = np.where((_dot(N0, V) < 0.0)[:, None], -N0, N0)
    l = np.broadcast_to(_unit(f64(sun_dir)), N.shape)
    if mode == "lambert":
        R = np.broadcast_to(f64(mean_albedo), N.shape)
        n = N
    else:
        tg = f64(tangent)
        T = _unit(tg[:, :3] - N0 * _dot(N0, tg[:, :3])[:, None])
        B = np.where(tg[:, 3:4] < 0.0, -1.0, 1.0) * np.cross(N0, T)
        st = float(repeat) * f64(uv)
        if mode == "parallax":
            v_ts = np.stack([_dot(V, T), _dot(V, B), _dot(V, N)], axis=-1)
            st = parallax_offset_limited(st, np.reshape(f64(height(st)), -1), v_ts, parallax_scale)
        R = f64(albedo(st))
        nt = f64(normal_map(st))
        n = _unit(nt[:, 0:1] * T + nt[:, 1:2] * B + nt[:, 2:3] * N)
    facing = (_dot(N, l) > 0.0).astype(np.float64)
    vis = facing * np.broadcast_to(f64(visibility), facing.shape)
    E_sun = np.asarray(sun_irradiance, np.float64)[None, :] * vis[:, None]
    if params is None:
        E_sky = sky_irradiance(n, sky_model, sky_radiance) * np.broadcast_to(f64(ao), N.shape)
    else:
        from realtime.leaf_shading import ambient_irradiance

        E_sky = ambient_irradiance(n, ao, sun_irradiance, sky_model=sky_model, sky_radiance=sky_radiance,
                                   ao_strength=params.ao_strength, sky_scale=params.sky_scale,
                                   indirect_sun=params.indirect_sun)
    return R / np.pi * (E_sun * np.maximum(_dot(n, l), 0.0)[:, None] + E_sky)
