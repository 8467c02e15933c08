"""A path tracer for the volume leaf with *boundary next-event estimation* (the low-noise estimator of
:func:`reference.leaf.render_volume_leaf`, ``estimator="boundary-nee"``).

Why Mitsuba's ``volpath`` is too noisy here
-------------------------------------------
The volume leaf (:mod:`reference.leaf`) is a homogeneous medium inside rough dielectric faces, lit
by a directional (delta) sun. ``volpath`` reaches the sun only by next-event estimation at a vertex
*on the lit face*: from the interior direction the path arrived in, the face's rough-dielectric BSDF
is evaluated towards the sun. With Beckmann ``alpha = 0.3`` that BSDF is a narrow lobe around the
refracted sun direction, so only the few paths whose last interior direction falls into it
contribute, with large weights. Measured (broadleaf, 32 x 32, sun 45 degrees behind the leaf, green):
5 % of the samples are non-zero, the per-sample relative standard deviation is 21, single samples
reach 2,500 x the mean. A per-pixel error of 1 % would need about 4 million samples per pixel.

The estimator
-------------
Sunlight enters through the lit face along directions ``w_t`` (propagation, into the leaf) spread by
the face's microfacets. At every path vertex ``v`` inside the leaf (a scattering event in the medium,
an internal reflection, or the camera ray's entry point on the far face), this integrator samples
``w_t`` from the *sun's* refraction lobe, traces from ``v`` back along ``-w_t`` to the surface point
``y`` where that light entered, and adds::

    beta * f_v(-w_t) * exp(-sigma_t |y - v|) * f_y(w_t <- w_s) * V(y, sun) * E_sun / p(w_t)

``f_v`` is the phase function (isotropic or Henyey-Greenstein) or the BSDF at a surface vertex (with
its cosine), ``f_y`` the rough-dielectric BSDF at ``y`` between the interior direction and the sun
``w_s`` (Mitsuba's own ``eval``, radiance transport mode, with its cosine), ``V`` the sun's visibility
from ``y`` (a shadow ray), ``E_sun`` the sun's irradiance normal to it. ``p(w_t)`` is the density of
the mixture ``(1 - eps)`` x "refract ``w_s`` at a Beckmann visible normal of the *macro* lit face"
(Heitz & d'Eon 2014 sampling, the refraction Jacobian of Walter et al. 2007, Eq. 17) ``+ eps`` x
uniform over the whole sphere (``eps`` = :data:`DEFENSIVE`), so every direction the true local
surface can refract into has non-zero density, upward ones too (light entering through a wall or a
steep back-facet of the relief): the estimator is unbiased for any closed leaf mesh. This is
bidirectional path tracing's strategy with a light sub-path of one vertex (Veach 1997, ch. 10), in
place of ``volpath``'s strategy with none; paths ``camera -> ... -> v -> y -> sun`` are counted once,
here and nowhere else: the ordinary sun next-event estimation is done only at vertices *outside* the
leaf (reflection off the lit face seen from the sun's side), where the two sets of paths do not
overlap.

The camera path is otherwise a plain volumetric path tracer: free-flight sampling with the
channel-averaged pdf ``mean_c sigma_t,c exp(-sigma_t,c t)`` (spectral MIS with the balance heuristic,
Miller et al. 2019 / ``volpathmis``; exact for chromatic ``sigma_t``), phase sampling, Mitsuba's
``sample`` of the faces' BSDFs, Russian roulette on the throughput after :data:`RR_DEPTH` vertices.
It runs as a wavefront: all samples of a launch advance one vertex per step, and finished paths are
dropped (compaction) when fewer than 60 % are alive.
The medium is the one of :func:`reference.leaf.volume_leaf_medium` (its ``sigma_t``, albedo and
``g`` are passed in: the scene holds one leaf and nothing else that scatters).

Measured on the same set-up as above: the per-sample relative standard deviation drops from 21 to
about 2 (~100 x fewer samples for the same noise) at about the same cost per sample (0.5-1 M
samples/s on the 2-core CPU box); the leaf-averaged radiance agrees with ``volpath`` within their
combined noise, for transmitted and for reflected light (``tests/test_leaf_paths.py``).

The forward-peaked medium costs noise
-------------------------------------
With the default transport medium (Henyey-Greenstein g = 0.9, sigma_s ~ 93 /mm, optical depth 16;
:mod:`scenes.leaf_material`) the same set-up gives a per-sample relative standard deviation of about
12 (green; 27 % per texel at 2048 spp, against 4.6 % for the isotropic medium at the same cost): the
connection's phase function ``f_v`` ranges over a factor of ~7,000 between the forward and backward
directions, and both it and the sun's refraction lobe are narrow, so only the rare vertices whose
direction of travel lies near the refracted sun direction carry most of the estimate. Adding phase
sampling towards the lit face as a second, MIS-weighted strategy (balance heuristic) was tried: 4 %
less noise at twice the cost, not kept. A light sub-path of more than one vertex (bidirectional path
tracing) is what would help; until then, more samples (the GPU) are the remedy.

Ray offsets
-----------
Mitsuba offsets rays spawned at a surface by ``(1 + max_i |p_i|) 8.94e-5`` scene units, which at the
tip of a leaf modelled in millimetres is 3 % of the lamina's thickness and makes the slab act
thinner (:mod:`reference.leaf`, "Ray-offset bias"; that is why ``volpath`` renders are tiled). This
integrator spawns its own rays with :data:`OFFSET_REL` ``= 4e-6`` instead: 0.2 um at 55 mm, about 60
float32 ulps of the coordinate there (well above the intersection error, so no self-intersection)
and 0.1 % of a 0.17 mm lamina, so the whole leaf renders at once, untiled. The shadow test towards
the sun and the camera rays use the same offsets.

Camera
------
Orthographic, along the leaf's normal, covering a rectangle of the leaf plane with one ray per
sample through a uniformly jittered point of its pixel (a box pixel filter, as the reference's
``box`` rfilter): ``front`` looks along -z from above the front face, else along +z from below.
Images are in texture layout (row 0 at ``+y``, column 0 at ``-x``) for both cameras.

References
----------
* Veach 1997, *Robust Monte Carlo Methods for Light Transport Simulation*, PhD thesis, ch. 10.
* Walter, Marschner, Li, Torrance 2007, "Microfacet models for refraction through rough surfaces",
  EGSR (Eq. 17: the half-vector Jacobian of refraction).
* Heitz, d'Eon 2014, "Importance sampling microfacet-based BSDFs using the distribution of visible
  normals", EGSR.
* Miller, Georgiev, Jarosz 2019, "A null-scattering path integral formulation of light transport",
  SIGGRAPH (spectral MIS, Mitsuba's ``volpathmis``).
* Kusternig 2009, section 3.5.3 (the one-layer homogeneous leaf this renders).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["render_boundary_nee", "DEFENSIVE", "RR_DEPTH", "MAX_DEPTH", "OFFSET_REL"]

#: weight of the uniform inward hemisphere in the sampling mixture of w_t
DEFENSIVE = 0.2
#: Russian roulette starts after this many path vertices
RR_DEPTH = 4
#: hard cap on the path length (the roulette keeps the estimate unbiased well before)
MAX_DEPTH = 256
#: ray-origin offset relative to (1 + max |p_i|) (module docstring, "Ray offsets")
OFFSET_REL = 4e-6
#: compact the wavefront when fewer than this fraction of its paths are alive
_COMPACT = 0.6
#: lanes (camera samples) per wavefront launch
_LANES = 1 << 20


def _hg_eval(mu, g: float):
    """Henyey-Greenstein phase function for the cosine ``mu`` of the deflection angle (1/sr)."""
    import drjit as dr

    if g == 0.0:
        return dr.full(type(mu), 1.0 / (4.0 * math.pi), dr.width(mu))
    d = 1.0 + g * g - 2.0 * g * mu
    return (1.0 - g * g) / (4.0 * math.pi * d * dr.sqrt(d))


def _hg_sample(axis, u1, u2, g: float):
    """A direction deflected from ``axis`` (unit) with the HG cosine distribution."""
    import drjit as dr
    import mitsuba as mi

    if g == 0.0:
        return mi.warp.square_to_uniform_sphere(mi.Point2f(u1, u2))
    s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1)
    mu = (1.0 + g * g - s * s) / (2.0 * g)
    sin = dr.safe_sqrt(1.0 - mu * mu)
    phi = 2.0 * math.pi * u2
    local = mi.Vector3f(sin * dr.cos(phi), sin * dr.sin(phi), mu)
    return mi.Frame3f(axis).to_world(local)


def _spawn_origin(p, n, d):
    """``p`` moved off its surface (geometric normal ``n``) to the side ``d`` points to, by
    :data:`OFFSET_REL` x (1 + max |p_i|) mm instead of Mitsuba's 8.94e-5 x (1 + max |p_i|): see
    "Ray offsets" in the module docstring."""
    import drjit as dr

    mag = 1.0 + dr.maximum(dr.maximum(dr.abs(p.x), dr.abs(p.y)), dr.abs(p.z))
    return p + n * dr.select(dr.dot(d, n) >= 0, 1.0, -1.0) * (OFFSET_REL * mag)


def _transmission_pdf(ws_loc, wt_loc, distr, eta: float):
    """Solid-angle density of the refracted direction ``wt_loc`` (z < 0) when ``ws_loc`` (z > 0) is
    refracted at a visible-normal sample of ``distr`` (Walter et al. 2007, Eq. 17)."""
    import drjit as dr
    import mitsuba as mi

    h = -(ws_loc + eta * wt_loc)
    h = dr.normalize(dr.select(h.z < 0, -h, h))
    i_h = dr.dot(ws_loc, h)
    t_h = dr.dot(wt_loc, h)
    denom = i_h + eta * t_h
    jac = eta * eta * dr.abs(t_h) / dr.maximum(denom * denom, 1e-20)
    ok = (i_h > 0) & (t_h < 0) & (h.z > 0)
    return dr.select(ok, distr.pdf(ws_loc, h) * jac, 0.0)


def render_boundary_nee(scene, *, sun_direction, sun_irradiance: float, sigma_t, albedo, g: float,
                        ior: float, roughness: float, front: bool, rect_mm, pixels, distance_mm: float,
                        spp: int, seed: int, background: float | None = None,
                        max_depth: int = MAX_DEPTH) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, variance of the mean)`` per pixel (H x W x 3 float64 each; the variance from the
    per-sample second moment, ``spp - 1`` degrees of freedom) of the radiance of the loaded
    volume-leaf ``scene`` seen by an
    orthographic camera over ``rect_mm = (x0, x1, y0, y1)`` (leaf frame, mm) with ``pixels = (W, H)``,
    ``spp`` samples per pixel (module docstring). ``sun_direction``: unit, towards the sun;
    ``sigma_t`` (1/mm) and ``albedo``: RGB of the interior medium; ``ior`` and ``roughness``: the lit
    face's dielectric (for *sampling* only; the scene's BSDFs are what is evaluated). ``max_depth``:
    ``-1`` or a cap on path vertices (``-1`` is :data:`MAX_DEPTH`)."""
    import drjit as dr
    import mitsuba as mi

    from scenes.errors import CanopyError

    W, H = int(pixels[0]), int(pixels[1])
    if W < 1 or H < 1 or int(spp) < 1:
        raise CanopyError(f"render_boundary_nee: pixels {pixels} and spp {spp} must be positive")
    x0, x1, y0, y1 = (float(v) for v in rect_mm)
    ws = np.asarray(sun_direction, dtype=np.float64)
    ws = ws / np.linalg.norm(ws)
    st = [float(v) for v in np.broadcast_to(np.asarray(sigma_t, np.float64), (3,))]
    alb = [float(v) for v in np.broadcast_to(np.asarray(albedo, np.float64), (3,))]
    sigma_t_c = mi.Color3f(*st)
    sigma_s_c = mi.Color3f(*(a * s for a, s in zip(alb, st)))
    depth_cap = MAX_DEPTH if max_depth is None or int(max_depth) < 0 else int(max_depth)
    eta = float(ior)
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.Beckmann, max(float(roughness), 1e-3), True)
    lit_n = mi.ScalarVector3f(0.0, 0.0, 1.0 if ws[2] >= 0 else -1.0)
    lit_frame = mi.Frame3f(mi.Vector3f(lit_n))
    ws_world = mi.Vector3f(*[float(v) for v in ws])
    ws_loc = lit_frame.to_local(ws_world)
    E = float(sun_irradiance)
    ctx = mi.BSDFContext()
    npix = W * H
    out = np.zeros((npix, 3), dtype=np.float64)
    out2 = np.zeros((npix, 3), dtype=np.float64)
    per_launch = max(1, min(int(spp), _LANES // max(npix, 1)))
    done = 0
    launch = 0
    while done < spp:
        k = min(per_launch, spp - done)
        n = npix * k
        idx = dr.arange(mi.UInt32, n)
        pix = idx // k
        rng = mi.PCG32(size=n, initstate=mi.UInt64(np.uint64((int(seed) * 2654435761 + launch * 40503) % (1 << 63))),
                       initseq=mi.UInt64(idx))
        px = mi.Float(pix % W)
        py = mi.Float(pix // W)
        x = x0 + (px + rng.next_float32()) * ((x1 - x0) / W)
        y = y1 - (py + rng.next_float32()) * ((y1 - y0) / H)
        z0 = distance_mm if front else -distance_mm
        ray = mi.Ray3f(mi.Point3f(x, y, mi.Float(z0)), mi.Vector3f(0.0, 0.0, -1.0 if front else 1.0))
        beta = mi.Color3f(1.0)
        L = dr.zeros(mi.Color3f, n)
        L_total = dr.zeros(mi.Color3f, n)
        lane = dr.arange(mi.UInt32, n)
        active = dr.full(mi.Bool, True, n)
        inside = dr.full(mi.Bool, False, n)
        for depth in range(depth_cap):
            si = scene.ray_intersect(ray, active)
            valid = si.is_valid()
            if background is not None:
                L[active & ~valid & ~inside] += beta * float(background)
            active &= valid
            # free flight inside the medium (spectral MIS over the three channels)
            u_c = rng.next_float32()
            st_sel = dr.select(u_c < 1.0 / 3.0, st[0], dr.select(u_c < 2.0 / 3.0, st[1], st[2]))
            t = -dr.log(1.0 - rng.next_float32()) / st_sel
            scatter = active & inside & (t < si.t)
            surf = active & ~scatter
            dist = dr.select(scatter, t, si.t)
            tr = dr.exp(-sigma_t_c * dist)
            p_scatter = (sigma_t_c[0] * tr[0] + sigma_t_c[1] * tr[1] + sigma_t_c[2] * tr[2]) / 3.0
            p_pass = (tr[0] + tr[1] + tr[2]) / 3.0
            med = active & inside
            beta[med & scatter] *= sigma_s_c * tr / dr.maximum(p_scatter, 1e-30)
            beta[med & ~scatter] *= tr / dr.maximum(p_pass, 1e-30)
            p = dr.select(scatter, ray(t), si.p)
            bsdf = si.bsdf(ray)

            # boundary next-event estimation: sample w_t (sunlight refracted through the lit face)
            u_mix = rng.next_float32()
            u2 = mi.Point2f(rng.next_float32(), rng.next_float32())
            m_loc, _ = distr.sample(ws_loc, u2)
            _, cos_t, _, eta_ti = mi.fresnel(dr.dot(ws_loc, m_loc), eta)
            wt_mf = mi.refract(ws_loc, m_loc, cos_t, eta_ti)
            wt_un = mi.warp.square_to_uniform_sphere(u2)
            wt_loc = dr.normalize(dr.select(u_mix < DEFENSIVE, wt_un, wt_mf))
            pdf = (1.0 - DEFENSIVE) * _transmission_pdf(ws_loc, wt_loc, distr, eta) \
                + DEFENSIVE / (4.0 * math.pi)
            d_nee = -lit_frame.to_world(wt_loc)
            nee = active & (pdf > 0)
            nee &= scatter | (surf & (dr.dot(d_nee, si.n) < 0))
            f_surf = bsdf.eval(ctx, si, si.to_local(d_nee), nee & surf)
            f_med = _hg_eval(dr.dot(d_nee, ray.d), g)
            f_v = dr.select(scatter, mi.Color3f(f_med), f_surf)
            o_spawn = _spawn_origin(si.p, si.n, d_nee)
            nee_ray = mi.Ray3f(dr.select(scatter, p, o_spawn), d_nee)
            si_y = scene.ray_intersect(nee_ray, nee)
            nee &= si_y.is_valid() & (dr.dot(ws_world, si_y.n) > 0)
            f_y = si_y.bsdf(nee_ray).eval(ctx, si_y, si_y.to_local(ws_world), nee)
            nee &= ~scene.ray_test(mi.Ray3f(_spawn_origin(si_y.p, si_y.n, ws_world), ws_world), nee)
            L[nee] += beta * f_v * dr.exp(-sigma_t_c * si_y.t) * f_y * (E / dr.maximum(pdf, 1e-30))

            # ordinary sun next-event estimation at vertices outside the leaf
            out_surf = surf & ~inside
            ds, em_w = scene.sample_emitter_direction(si, mi.Point2f(rng.next_float32(), rng.next_float32()),
                                                      True, out_surf)
            f_d = bsdf.eval(ctx, si, si.to_local(ds.d), out_surf & (ds.pdf > 0))
            L[out_surf & (ds.pdf > 0)] += beta * f_d * em_w

            # continue the camera path
            d_ph = _hg_sample(ray.d, rng.next_float32(), rng.next_float32(), g)
            bs, w = bsdf.sample(ctx, si, rng.next_float32(), mi.Point2f(rng.next_float32(), rng.next_float32()), surf)
            d_bs = si.to_world(bs.wo)
            beta[surf] *= w
            new_d = dr.select(scatter, d_ph, d_bs)
            new_o = dr.select(scatter, p, _spawn_origin(si.p, si.n, d_bs))
            inside = dr.select(surf, dr.dot(d_bs, si.n) < 0, inside)
            active &= ~(surf & (dr.max(w) <= 0))
            ray = mi.Ray3f(new_o, new_d)
            if depth + 1 >= RR_DEPTH:
                q = dr.minimum(dr.max(beta), 0.95)
                survive = rng.next_float32() < q
                beta[active & survive] *= 1.0 / dr.maximum(q, 1e-30)
                active &= survive
            dr.eval(ray, beta, L, active, inside, rng)
            alive = dr.count(active)
            if alive == 0:
                break
            if alive < _COMPACT * dr.width(active):  # wavefront compaction: drop finished paths
                dr.scatter_add(L_total, L, lane)
                keep = dr.compress(active)
                ray, beta, inside, rng, lane = (dr.gather(type(v), v, keep) for v in (ray, beta, inside, rng, lane))
                L = dr.zeros(mi.Color3f, dr.width(keep))
                active = dr.full(mi.Bool, True, dr.width(keep))
                dr.eval(ray, beta, inside, rng, lane, L)
        dr.scatter_add(L_total, L, lane)
        img = np.asarray(L_total, dtype=np.float64).T  # Dr.Jit gives (3, lanes)
        img = img.reshape(npix, k, 3)
        out += img.sum(axis=1)
        out2 += (img * img).sum(axis=1)
        done += k
        launch += 1
    mean = out / spp
    var = np.maximum(out2 / spp - mean * mean, 0.0) * (spp / max(spp - 1, 1)) / spp if spp > 1 \
        else np.full_like(mean, np.nan)
    return mean.reshape(H, W, 3), var.reshape(H, W, 3)
