"""The HL2 map bake (Kusternig 2009, section 3.5.4; Habel et al. 2007): per texel, the sunlight a
leaf transmits, as a function of the sun's direction, projected onto the HL2 basis.

What a coefficient means (units)
--------------------------------
For a sun of irradiance ``E_sun`` (W m^-2, on a plane perpendicular to it) arriving from tangent-space
direction ``l`` on the lit side (``side``, default the front: ``l_z > 0`` along the front normal N),
the radiance leaving the *other* face of the leaf at texel x is reconstructed at run time as::

    L_t(x, l) = E_sun * max(l_z, 0) * sum_i w_i(l) c_i(x)            w_i: hl2.hl2_weights (Valve's)

so ``c_i`` is transmitted radiance per unit irradiance on the leaf plane, in **1/sr** (see
:mod:`realtime.translucency.hl2` for why the cosine stays outside the basis). A flat leaf of uniform
thickness d has, for every texel and every i, ``c_i ~= (T_d(d) / pi) * 3 int_0^1 F_t(mu) mu^2 dmu``
(T_d from :func:`~realtime.translucency.multipole.multipole_rt`, F_t the dielectric Fresnel
transmission of the entry face); i.e. about ``T / pi`` with ``T`` the leaf's diffuse transmittance.

Transport (what is computed, per sun direction l_k and texel)
-------------------------------------------------------------
1. *Entry*: the power entering the surface element above texel x, per unit sun irradiance, is
   ``phi_k(x) = F_t(n.l) max(n.l, 0) / n_z * V_k(x) * A_texel``: ``n`` the normal map's normal (the
   surface patch above a texel has area ``A_texel / n_z``), ``F_t = 1 - F_r`` the unpolarised
   dielectric Fresnel transmission for the material's ``ior``, ``V_k`` the self-shadowing from the
   horizon map (:mod:`.horizon`; height from the normal map by default, or ``thickness / 2``). As in
   Jensen et al. 2001, the diffusion source does not depend on the angle of incidence (the refracted
   ray's depth and lateral offset are not modelled), and the local slab is taken as flat.
2. *Diffusion*: the exitance on the far face at texel y is ``sum_x T(|y - x|; d(y)) phi_k(x)``, with
   the multipole transmittance profile ``T(r; d)`` (1/mm^2, :func:`~.multipole.T_profile`) for the
   thickness ``d(y)`` of the exit texel, truncated at ``cutoff_mm``. The kernel weight of a texel is
   the profile integrated over the texel (5 x 5 sub-samples), rescaled so that the kernel sums to the
   exact closed-form transmittance within the cutoff disc (:func:`~.multipole.T_cumulative`). The
   default cutoff keeps 99.9 % of ``T_d`` for the thickest texel (the rest is lost, as the thesis's
   cutoff loses it).
3. *Exit*: Lambertian, ``L = M / pi`` (the outgoing Fresnel factor of the exit face is left out;
   Donner & Jensen's exitance already accounts for the internal reflection of the boundary).
4. *Projection*: ``c(y) = sum_k P[:, k] L_k(y)`` with the 3 x n least-squares projector ``P`` of
   :func:`.hl2.projection_matrix` over ``directions`` Fibonacci-hemisphere directions (default 128,
   like the thesis).

:func:`transmitted_radiance` runs steps 1-3 for given sun directions and returns the ``L_k`` themselves
(the per-direction multipole, no projection): the leaf experiment's term (a) (:mod:`comparison.leaf_study`).

Efficiency (why it is fast)
---------------------------
Steps 2 and 4 are linear in ``phi``, so the projection is applied *first*: three "projected entry"
maps ``s_i(x) = sum_k P[i, k] phi_k(x)`` are accumulated over the directions (cheap per-texel
arithmetic, only on leaf texels), and only those three maps are convolved. The thickness dependence
of the kernel is bucketed: kernels for ``levels`` thicknesses spanning the leaf's range (spaced so that
``sigma_tr * delta_d <= 0.15``, at most 32), FFT convolutions (``scipy.fft``, up to 4 workers) of the three maps
with each, and per texel a linear interpolation between the two neighbouring levels, rescaled so
that a region of uniform thickness d gets exactly the closed-form total ``T(d)`` (exact for a flat leaf
of any thickness; the interpolation only blends the kernel *shape*). A 1024 x 1024 map takes a few
seconds on 2 cores (``benchmarks/bench_hl2.py``; the thesis needed 45 minutes).

Modes and file
--------------
``mode="510nm"``: the thesis's single wavelength (``material.sigma_*_510``): 3 coefficients per
texel, H x W x 3. At run time it is tinted by the translucency map, e.g. with
:func:`translucency_tint` (``translucency / translucency_G``: green keeps the baked value).
``mode="rgb"``: the material's per-channel coefficients: H x W x 9, channel-major
(``[..., 3 * channel + i]``, channel 0..2 = R, G, B, i = basis vector). The ior (hence the entry
Fresnel term) is one for all channels.

:func:`save_hl2_map` writes one EXR per texture set: channels ``b0 b1 b2`` (510 nm) or ``R.b0 R.b1
R.b2 G.b0 ... B.b2`` (rgb), float32, in 1/sr, image rows as the texture set (row 0 = top = v = 1);
texels outside the leaf (alpha <= 0.5) are 0. :func:`load_hl2_map` reads either layout back.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import scipy.fft as sfft

from scenes.errors import CanopyError
from scenes.imageio import read_exr_channels, write_exr
from scenes.leaf_material import as_leaf_material
from scenes.textures import LeafTextureSet

from . import hl2 as _hl2
from . import horizon as _hz
from . import multipole as _mp

__all__ = ["bake_hl2", "transmitted_radiance", "save_hl2_map", "load_hl2_map", "translucency_tint", "default_cutoff_mm", "texel_size_mm",
           "flat_leaf_coefficient", "HL2_CHANNELS_510", "HL2_CHANNELS_RGB", "MAX_LEVELS"]

HL2_CHANNELS_510 = ("b0", "b1", "b2")
HL2_CHANNELS_RGB = tuple(f"{c}.b{i}" for c in "RGB" for i in range(3))
MAX_LEVELS = 32
_LEVEL_STEP = 0.15  # sigma_tr * delta_d between thickness levels
_SUPERSAMPLE = 5
_KEEP = 0.999  # default cutoff keeps this fraction of T for the thickest texel


def texel_size_mm(textures: LeafTextureSet, size_mm=None) -> tuple[float, float]:
    """``(du, dv)`` in mm: ``size_mm`` (width, length of the texture square), else the set's own
    ``size_mm``, else the default leaf quad of :class:`scenes.scene.LeafQuad` (0.08 x 0.12 m)."""
    if size_mm is None:
        size_mm = getattr(textures, "size_mm", None)
    if size_mm is None:
        from scenes.scene import LeafQuad

        q = LeafQuad()
        size_mm = (q.width * 1000.0, q.length * 1000.0)
    w_mm, l_mm = float(size_mm[0]), float(size_mm[1])
    if not (w_mm > 0 and l_mm > 0):
        raise CanopyError(f"bake_hl2: size_mm = {size_mm} must be positive (width, length) in millimetres")
    h, w = textures.resolution
    return w_mm / w, l_mm / h


def default_cutoff_mm(sigma_a, sigma_s, thickness_mm, ior, g=0.0, keep: float = _KEEP) -> float:
    """Smallest radius (mm) within which the T profile holds ``keep`` of its total, for the given
    (broadcast) parameters' worst case."""
    sa, ss, d = np.broadcast_arrays(np.asarray(sigma_a, np.float64), np.asarray(sigma_s, np.float64),
                                    np.asarray(thickness_mm, np.float64))
    total = _mp.multipole_rt(sa, ss, d, ior, g)[1]
    radii = np.geomspace(1e-3, 50.0, 400)
    cum = _mp.T_cumulative(radii.reshape((-1,) + (1,) * sa.ndim), sa, ss, d, ior, g)
    frac = cum / np.where(total > 0, total, 1.0)
    ok = np.all(frac.reshape(len(radii), -1) >= keep, axis=1)
    return float(radii[np.argmax(ok)]) if ok.any() else float(radii[-1])


def _kernel(sigma_a, sigma_s, d, ior, g, du, dv, cutoff):
    """Texel weights (dimensionless) of T(r; d) within ``cutoff``, summing to T_cumulative(cutoff)."""
    kc, kr = int(math.ceil(cutoff / du)), int(math.ceil(cutoff / dv))
    s = _SUPERSAMPLE
    sub = (np.arange(s) + 0.5) / s - 0.5
    xs = (np.arange(-kc, kc + 1)[:, None] + sub[None, :]).ravel() * du
    ys = (np.arange(-kr, kr + 1)[:, None] + sub[None, :]).ravel() * dv
    r = np.hypot(ys[:, None], xs[None, :])
    prof = np.where(r <= cutoff, _mp.T_profile(r, sigma_a, sigma_s, d, ior, g), 0.0)
    k = prof.reshape(2 * kr + 1, s, 2 * kc + 1, s).sum(axis=(1, 3)) * (du * dv / (s * s))
    target = float(_mp.T_cumulative(cutoff, sigma_a, sigma_s, d, ior, g))
    total = k.sum()
    return k * (target / total) if total > 0 else k


def _fresnel_t32(c: np.ndarray, eta: float) -> np.ndarray:
    """1 - unpolarised Fresnel reflectance, float32, for cosines c in [0, 1] (from air, eta > 1)."""
    eta = np.float32(eta)
    cos_t = np.sqrt(np.float32(1.0) - (np.float32(1.0) - c * c) / (eta * eta))
    rs = (c - eta * cos_t) / (c + eta * cos_t)
    rp = (eta * c - cos_t) / (eta * c + cos_t)
    return np.float32(1.0) - np.float32(0.5) * (rs * rs + rp * rp)


def flat_leaf_coefficient(material, thickness_mm, *, mode: str = "510nm", cutoff_mm: float | None = None):
    """The coefficient every texel of a flat, unshadowed leaf of uniform thickness gets:
    ``T_c / pi * 3 int_0^1 F_t(mu) mu^2 dmu`` (``T_c`` the transmittance within the cutoff), by 1-D
    quadrature (independent of the bake's direction set)."""
    from scipy.integrate import quad

    m = as_leaf_material(material, what="HL2 bake: material")
    sa, ss = m.coefficients(mode)
    if cutoff_mm is None:
        cutoff_mm = default_cutoff_mm(sa, ss, thickness_mm, m.ior, m.g)
    t = _mp.T_cumulative(cutoff_mm, sa, ss, thickness_mm, m.ior, m.g)
    ang = 3.0 * quad(lambda mu: float(_mp.fresnel_transmission(mu, m.ior)) * mu * mu, 0.0, 1.0, epsabs=1e-12)[0]
    return np.asarray(t) / np.pi * ang


def _progress(enabled: bool):
    if not enabled:
        return None
    from rich.progress import Progress

    return Progress(transient=True)


def bake_hl2(textures: LeafTextureSet, material, *, directions: int = 128, mode: str = "510nm",
             cutoff_mm: float | None = None, size_mm=None, side: str = "front", height="normal",
             horizon_azimuths: int = 16, horizon_distance_mm: float = 3.0, levels: int | None = None,
             progress: bool = False) -> np.ndarray:
    """Bake the HL2 map of ``textures`` (module docstring): float32 H x W x 3 (``mode="510nm"``) or
    H x W x 9 (``mode="rgb"``), transmitted radiance per unit leaf-plane irradiance (1/sr).

    ``material``: a :class:`scenes.leaf_material.LeafMaterial` or a species name. ``side``: the lit
    face (its normal map shapes the entry and the shadows). ``height``: ``"normal"`` (integrate the
    normal map), ``"thickness"`` (``thickness / 2``) or an H x W array in mm (e.g. the generator's
    ``scenes.textures.leaf_geometry(...).front_height``). ``size_mm``: physical
    (width, length) of the texture square (default: the set's, else 80 x 120 mm).
    """
    if int(directions) < 16:
        raise CanopyError(f"bake_hl2: directions = {directions} is too few; use at least 16 (128 by default)")
    dirs, dw = _hl2.fibonacci_hemisphere(int(directions))
    P = _hl2.projection_matrix(dirs, dw)
    out = _transport(textures, material, dirs, P, mode=mode, cutoff_mm=cutoff_mm, size_mm=size_mm, side=side,
                     height=height, horizon_azimuths=horizon_azimuths, horizon_distance_mm=horizon_distance_mm,
                     levels=levels, progress=progress, what="bake_hl2")
    H, W, C, _ = out.shape
    return out.reshape(H, W, C * 3)  # channel-major: [..., 3 * channel + i]


def transmitted_radiance(textures: LeafTextureSet, material, directions, *, mode: str = "rgb",
                         cutoff_mm: float | None = None, size_mm=None, side: str = "front", height="normal",
                         horizon_azimuths: int = 16, horizon_distance_mm: float = 3.0,
                         levels: int | None = None) -> np.ndarray:
    """The bake's transport *without* the HL2 projection: for each sun direction (n, 3), tangent space
    of the lit ``side`` (z > 0 along that side's normal), the radiance leaving the other face per unit
    sun irradiance normal to the sun (1/sr, the cosine included): float32 (n, H, W, C), C = 1
    (``"510nm"``) or 3 (``"rgb"``). This is steps 1-3 of the module docstring for exactly these
    directions, i.e. the per-direction multipole that the HL2 coefficients approximate
    (``E * max(l_z, 0) * sum_i w_i c_i``). Arguments as :func:`bake_hl2`."""
    l = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    norm = np.linalg.norm(l, axis=1, keepdims=True)
    if not np.all(np.isfinite(l)) or np.any(norm < 1e-12) or np.any(l[:, 2] <= 0):
        raise CanopyError("transmitted_radiance: directions must be finite, non-zero and on the lit side (z > 0)")
    l = l / norm
    out = _transport(textures, material, l, np.eye(len(l)), mode=mode, cutoff_mm=cutoff_mm, size_mm=size_mm,
                     side=side, height=height, horizon_azimuths=horizon_azimuths,
                     horizon_distance_mm=horizon_distance_mm, levels=levels, progress=False,
                     what="transmitted_radiance")
    return np.ascontiguousarray(np.moveaxis(out, 3, 0))


def _transport(textures: LeafTextureSet, material, dirs: np.ndarray, P: np.ndarray, *, mode: str,
               cutoff_mm, size_mm, side: str, height, horizon_azimuths: int, horizon_distance_mm: float,
               levels, progress: bool, what: str) -> np.ndarray:
    """``sum_k P[j, k] L_k`` per texel for the sun directions ``dirs`` (n, 3): float32 (H, W, C, rows)."""
    m = as_leaf_material(material, what="HL2 bake: material")
    if mode not in ("510nm", "rgb"):
        raise CanopyError(f"{what}: mode '{mode}' is unknown; use '510nm' or 'rgb'")
    if side not in ("front", "back"):
        raise CanopyError(f"{what}: side '{side}' is unknown; use 'front' or 'back'")
    H, W = textures.resolution
    du, dv = texel_size_mm(textures, size_mm)
    mask = textures.alpha > 0.5
    out_c = 1 if mode == "510nm" else 3
    rows = int(P.shape[0])
    out = np.zeros((H, W, out_c, rows), dtype=np.float32)
    if not mask.any():
        return out

    normal = getattr(textures, "back_normal", None) if side == "back" else textures.normal
    if normal is None:
        normal = textures.normal
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    thick = np.asarray(textures.thickness, dtype=np.float64)
    d_leaf = np.maximum(thick[mask], 1e-3)
    dmin, dmax = float(d_leaf.min()), float(d_leaf.max())
    sa, ss = m.coefficients(mode)
    sa, ss = np.atleast_1d(sa), np.atleast_1d(ss)

    if cutoff_mm is None:
        cutoff_mm = default_cutoff_mm(sa, ss, dmax, m.ior, m.g)
    cutoff_mm = max(float(cutoff_mm), 1.5 * max(du, dv))

    # height field and horizons (the lit face)
    if isinstance(height, str):
        if height == "normal":
            hfield = _hz.height_from_normals(n, (du, dv))
        elif height == "thickness":
            hfield = _hz.height_from_thickness(thick)
        else:
            raise CanopyError(f"{what}: height '{height}' is unknown; use 'normal', 'thickness' or an array (mm)")
    else:
        hfield = np.asarray(height, dtype=np.float64)
        if hfield.shape != (H, W):
            raise CanopyError(f"{what}: height array has shape {hfield.shape}, expected {(H, W)}")
    horizon = _hz.horizon_map(hfield, (du, dv), azimuths=horizon_azimuths, max_distance_mm=horizon_distance_mm,
                              mask=mask)
    hz_leaf = horizon[:, mask]  # azimuths x M
    del horizon

    P = np.asarray(P, dtype=np.float32)
    nx, ny = n[..., 0][mask].astype(np.float32), n[..., 1][mask].astype(np.float32)
    nz = np.maximum(n[..., 2][mask], 0.05).astype(np.float32)
    inv_nz = (np.float32(1.0) / nz).astype(np.float32)
    src = np.zeros((rows, nx.size), dtype=np.float32)
    n_az = hz_leaf.shape[0]

    bar = _progress(progress)
    task = None
    if bar is not None:
        bar.start()
        task = bar.add_task("HL2 bake: directions", total=len(dirs))
    try:
        for k, l in enumerate(dirs):
            c = nx * np.float32(l[0]) + ny * np.float32(l[1]) + nz * np.float32(l[2])
            np.clip(c, 0.0, 1.0, out=c)
            phi = _fresnel_t32(c, m.ior) * c * inv_nz
            rxy = math.hypot(l[0], l[1])
            if rxy > 1e-9:
                pos = (math.atan2(l[1], l[0]) % (2.0 * math.pi)) / (2.0 * math.pi) * n_az
                a0 = int(math.floor(pos)) % n_az
                f = np.float32(pos - math.floor(pos))
                hz = (np.float32(1.0) - f) * hz_leaf[a0] + f * hz_leaf[(a0 + 1) % n_az]
                phi *= np.float32(l[2] / rxy) > hz
            for i in range(rows):
                if P[i, k] != 0.0:
                    src[i] += P[i, k] * phi
            if bar is not None:
                bar.advance(task)
        src_img = np.zeros((rows, H, W), dtype=np.float32)
        src_img[:, mask] = src
        del src, hz_leaf

        # thickness levels and per-texel interpolation weights
        sigma_tr = _mp.diffusion_coefficients(sa, ss, m.g)[2]
        if levels is None:
            levels = 1 if dmax - dmin < 1e-6 else int(np.clip(math.ceil((dmax - dmin) * sigma_tr.max() / _LEVEL_STEP) + 1,
                                                               2, MAX_LEVELS))
        levels = max(int(levels), 1)
        d_lv = np.linspace(dmin, dmax, levels) if levels > 1 else np.array([0.5 * (dmin + dmax)])
        table_d = np.linspace(dmin, dmax, 257) if levels > 1 else d_lv
        tc_table = np.stack([_mp.T_cumulative(cutoff_mm, sa[ch], ss[ch], table_d, m.ior, m.g) for ch in range(len(sa))])
        tc_lv = np.stack([_mp.T_cumulative(cutoff_mm, sa[ch], ss[ch], d_lv, m.ior, m.g) for ch in range(len(sa))])
        if levels > 1:
            pos = np.clip((d_leaf - dmin) / (dmax - dmin) * (levels - 1), 0.0, levels - 1 - 1e-9)
            k0 = np.floor(pos).astype(np.int64)
            t = pos - k0
        else:
            k0 = np.zeros(d_leaf.size, dtype=np.int64)
            t = np.zeros(d_leaf.size)

        kernels = [[_kernel(sa[ch], ss[ch], d_lv[kk], m.ior, m.g, du, dv, cutoff_mm) for ch in range(len(sa))]
                   for kk in range(levels)]
        kh, kw = kernels[0][0].shape
        fh, fw = sfft.next_fast_len(H + kh - 1, real=True), sfft.next_fast_len(W + kw - 1, real=True)
        workers = max(1, min(os.cpu_count() or 1, 4))
        S = sfft.rfft2(src_img, s=(fh, fw), workers=workers)
        del src_img
        r0, c0 = kh // 2, kw // 2
        if bar is not None:
            task2 = bar.add_task("HL2 bake: convolutions", total=levels * len(sa))
        for ch in range(len(sa)):
            d_interp = np.interp(d_leaf, table_d, tc_table[ch]) if levels > 1 else np.full(d_leaf.size, tc_lv[ch, 0])
            if levels > 1:
                blend = (1.0 - t) * tc_lv[ch, k0] + t * tc_lv[ch, np.minimum(k0 + 1, levels - 1)]
            else:
                blend = np.full(d_leaf.size, tc_lv[ch, 0])
            scale = np.where(blend > 0, d_interp / np.where(blend > 0, blend, 1.0), 0.0) / np.pi
            acc = np.zeros((rows, d_leaf.size), dtype=np.float64)
            for kk in range(levels):
                wgt = np.where(k0 == kk, 1.0 - t, 0.0) + np.where(k0 + 1 == kk, t, 0.0)
                sel = wgt > 0
                if not sel.any():
                    if bar is not None:
                        bar.advance(task2)
                    continue
                Kf = sfft.rfft2(kernels[kk][ch].astype(np.float32), s=(fh, fw), workers=workers)
                conv = sfft.irfft2(S * Kf[None], s=(fh, fw), workers=workers)[:, r0:r0 + H, c0:c0 + W]
                acc[:, sel] += (wgt[sel] * scale[sel])[None, :] * conv[:, mask][:, sel]
                del conv
                if bar is not None:
                    bar.advance(task2)
            for i in range(rows):
                out[..., ch, i][mask] = acc[i]
    finally:
        if bar is not None:
            bar.stop()
    return out


def translucency_tint(textures: LeafTextureSet, side: str = "back") -> np.ndarray:
    """H x W x 3 factor that turns a 510 nm bake into RGB at run time: ``translucency / translucency_G``
    of the exit side's translucency map (green, near 510 nm, keeps the baked value; 0 where G is 0)."""
    tr = getattr(textures, "back_translucency", None) if side == "back" else textures.translucency
    if tr is None:
        tr = textures.translucency
    tr = np.asarray(tr, dtype=np.float32)
    g = tr[..., 1:2]
    return np.where(g > 1e-6, tr / np.maximum(g, 1e-6), 0.0).astype(np.float32)


def save_hl2_map(path: str | os.PathLike, coeffs: np.ndarray) -> Path:
    """Write an HL2 map (H x W x 3: 510 nm, or H x W x 9: rgb) as a float32 EXR (module docstring)."""
    c = np.asarray(coeffs, dtype=np.float32)
    if c.ndim != 3 or c.shape[2] not in (3, 9):
        raise CanopyError(f"{path}: an HL2 map is H x W x 3 (510 nm) or H x W x 9 (rgb), got shape {c.shape}")
    names = HL2_CHANNELS_510 if c.shape[2] == 3 else HL2_CHANNELS_RGB
    return write_exr(path, c, channels=names)


def load_hl2_map(path: str | os.PathLike) -> np.ndarray:
    """Read an HL2 map written by :func:`save_hl2_map`: H x W x 3 or H x W x 9 float32 (1/sr)."""
    layers = read_exr_channels(path)
    for names in (HL2_CHANNELS_RGB, HL2_CHANNELS_510):
        if all(nm in layers for nm in names):
            return np.stack([layers[nm] for nm in names], axis=-1).astype(np.float32)
    raise CanopyError(f"{path}: not an HL2 map (channels {sorted(layers)}; expected b0 b1 b2 or R.b0 ... B.b2); "
                      f"bake it with bake_hl2 and save_hl2_map")
