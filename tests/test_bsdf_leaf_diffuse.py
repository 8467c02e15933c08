"""Tests of the ``canopy_leaf_diffuse`` Mitsuba BSDF (reference/bsdfs/leaf_diffuse.py).

Every check compares against an independent closed form of the two-sided Lambertian
reflection + translucency model (f = R/pi same side, T/pi opposite sides), or, for the front
specular layer (section 7), against the real-time shader's NumPy Cook-Torrance
(:func:`realtime.leaf_shading.cook_torrance_radiance`) and its quadrature, never against an
earlier output of the plugin. Random numbers come from NumPy, not from Mitsuba's samplers.
Each test runs on ``llvm_ad_rgb`` (vectorised) and ``scalar_rgb`` (one Python call per sample,
so it uses fewer samples).
"""

from __future__ import annotations

import os

_LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
if os.path.exists(_LIBLLVM):
    # Dr.Jit 1.5's LLVM backend aborts the process with LLVM < 16; must be set before importing it.
    os.environ["DRJIT_LIBLLVM_PATH"] = _LIBLLVM

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

VARIANTS = ["llvm_ad_rgb", "scalar_rgb"]
LUM = np.array([0.212671, 0.715160, 0.072169])  # Rec. 709 / sRGB luminance weights (linear RGB)
R_FURNACE = np.array([0.6, 0.3, 0.5])
T_FURNACE = np.array([0.4, 0.7, 0.5])


@pytest.fixture(params=VARIANTS)
def variant(request):
    name = request.param
    if name not in mi.variants():
        pytest.skip(f"Mitsuba variant {name} is not compiled in")
    mi.set_variant(name)
    from reference.bsdfs import register_plugins

    register_plugins()
    return name


def _scalar() -> bool:
    return mi.variant().startswith("scalar")


def _n(llvm: int, scalar: int) -> int:
    return scalar if _scalar() else llvm


def _leaf(r, t):
    return mi.load_dict({"type": "canopy_leaf_diffuse",
                         "reflectance": {"type": "rgb", "value": list(map(float, r))},
                         "transmittance": {"type": "rgb", "value": list(map(float, t))}})


def _p_reflect(r, t) -> float:
    lr, lt = float(LUM @ r), float(LUM @ t)
    return 0.5 if lr + lt == 0 else lr / (lr + lt)


def _dir(theta_deg: float, phi_deg: float = 30.0) -> np.ndarray:
    th, ph = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])


def _uniform_sphere(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# -- vectorised / looped access to the BSDF with NumPy in and out -----------------------------------

def _si(wi: np.ndarray):
    if _scalar():
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*map(float, wi))
    else:
        si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
        si.wi = mi.Vector3f(*(mi.Float(np.ascontiguousarray(wi[:, k], dtype=np.float32)) for k in range(3)))
    return si


def _vec(a):  # drjit 3-vector (N lanes) -> (N, 3)
    return np.array(a, dtype=np.float64).reshape(3, -1).T


def _flt(a):
    return np.array(a, dtype=np.float64).reshape(-1)


def sample(bsdf, wi, u1, u2, ctx=None):
    """(wo (N,3), pdf (N,), weight (N,3), sampled_type (N,), sampled_component (N,)) for wi (N,3)."""
    ctx = ctx or mi.BSDFContext()
    n = len(u1)
    wi = np.broadcast_to(wi, (n, 3))
    if _scalar():
        rows = []
        for i in range(n):
            bs, w = bsdf.sample(ctx, _si(wi[i]), float(u1[i]), mi.Point2f(float(u2[i, 0]), float(u2[i, 1])))
            rows.append((list(bs.wo), bs.pdf, list(w), int(bs.sampled_type), int(bs.sampled_component)))
        wo, pdf, w, st, sc = (np.array(c, dtype=np.float64) for c in zip(*rows))
        return wo, pdf, w, st, sc
    f32 = lambda a: mi.Float(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
    bs, w = bsdf.sample(ctx, _si(wi), f32(u1), mi.Point2f(f32(u2[:, 0]), f32(u2[:, 1])))
    return _vec(bs.wo), _flt(bs.pdf), _vec(w), _flt(bs.sampled_type), _flt(bs.sampled_component)


def eval_pdf(bsdf, wi, wo, ctx=None, how="eval_pdf"):
    """(value (N,3), pdf (N,)) via ``eval_pdf`` or via separate ``eval`` and ``pdf``."""
    ctx = ctx or mi.BSDFContext()
    n = len(wo)
    wi = np.broadcast_to(wi, (n, 3))

    def call(si, w):
        if how == "eval_pdf":
            return bsdf.eval_pdf(ctx, si, w)
        return bsdf.eval(ctx, si, w), bsdf.pdf(ctx, si, w)

    if _scalar():
        vals, pdfs = [], []
        for i in range(n):
            v, p = call(_si(wi[i]), mi.Vector3f(*map(float, wo[i])))
            vals.append(list(v))
            pdfs.append(p)
        return np.array(vals, dtype=np.float64), np.array(pdfs, dtype=np.float64)
    w = mi.Vector3f(*(mi.Float(np.ascontiguousarray(wo[:, k], dtype=np.float32)) for k in range(3)))
    v, p = call(_si(wi), w)
    return _vec(v), _flt(p)


def closed_form(r, t, wi, wo):
    """Independent closed form: (f |cos_o| (N,3), pdf (N,)) of the two-sided leaf model."""
    wi = np.broadcast_to(wi, wo.shape)
    prod = wi[:, 2] * wo[:, 2]
    same, opp = (prod > 0)[:, None], (prod < 0)[:, None]
    acos = np.abs(wo[:, 2])
    value = (np.where(same, r, 0.0) + np.where(opp, t, 0.0)) / np.pi * acos[:, None]
    p = _p_reflect(r, t)
    pdf = (np.where(same[:, 0], p, 0.0) + np.where(opp[:, 0], 1 - p, 0.0)) * acos / np.pi
    return value, pdf


INCIDENT = [_dir(0), _dir(35, 10), _dir(70, 200), _dir(88, 300),
            -_dir(20, 50), -_dir(60, 120)]  # the last two come from the back side


# -- 1. energy -----------------------------------------------------------------------------------------

def test_albedo_from_sampling(variant):
    """Directional albedo via ``sample``: total R + T, reflected part R, transmitted part T."""
    rng = np.random.default_rng(1)
    bsdf = _leaf(R_FURNACE * 0.9, T_FURNACE * 0.8)
    r, t = R_FURNACE * 0.9, T_FURNACE * 0.8
    n = _n(40000, 1500)
    p_r = _p_reflect(r, t)
    for wi in INCIDENT:
        wo, pdf, w, st, sc = sample(bsdf, wi, rng.random(n), rng.random((n, 2)))
        refl = (wo[:, 2] * wi[2] > 0)[:, None]
        for part, expect in ((w, r + t), (w * refl, r), (w * ~refl, t)):
            est, se = part.mean(axis=0), part.std(axis=0) / np.sqrt(n)
            assert np.all(np.abs(est - expect) <= 5 * se + 1e-4), (wi, est, expect, se)
        # The fraction of reflected samples is the lobe probability P (binomial standard error).
        frac = refl.mean()
        assert abs(frac - p_r) <= 5 * np.sqrt(p_r * (1 - p_r) / n), (frac, p_r)
        # Cosine-weighted lobes: E[|cos theta_o|] = 2/3 on each side.
        mean_cos = np.abs(wo[:, 2]).mean()
        assert abs(mean_cos - 2 / 3) <= 5 * np.sqrt(1 / 18 / n), mean_cos


def test_albedo_from_eval_uniform_sphere(variant):
    """Directional albedo via ``eval`` with uniform-sphere directions (independent of the sampler)."""
    rng = np.random.default_rng(2)
    r, t = np.array([0.35, 0.5, 0.15]), np.array([0.25, 0.1, 0.6])
    bsdf = _leaf(r, t)
    n = _n(40000, 1500)
    for wi in INCIDENT[::2] + INCIDENT[-1:]:
        wo = _uniform_sphere(rng, n)
        value, _ = eval_pdf(bsdf, wi, wo)
        integrand = value * (4 * np.pi)  # divide by the uniform-sphere pdf 1/(4 pi)
        refl = (wo[:, 2] * wi[2] > 0)[:, None]
        for part, expect in ((integrand, r + t), (integrand * refl, r), (integrand * ~refl, t)):
            est, se = part.mean(axis=0), part.std(axis=0) / np.sqrt(n)
            assert np.all(np.abs(est - expect) <= 5 * se + 1e-4), (wi, est, expect, se)


# -- 2. reciprocity + closed-form value ------------------------------------------------------------------

def test_reciprocity_and_closed_form(variant):
    rng = np.random.default_rng(3)
    r, t = np.array([0.45, 0.6, 0.2]), np.array([0.3, 0.25, 0.5])
    bsdf = _leaf(r, t)
    n = _n(2000, 200)
    a, b = _uniform_sphere(rng, n), _uniform_sphere(rng, n)
    b[: n // 2, 2] = np.abs(b[: n // 2, 2]) * np.sign(a[: n // 2, 2])  # first half: same side
    b[n // 2:, 2] = -np.abs(b[n // 2:, 2]) * np.sign(a[n // 2:, 2])  # second half: opposite sides
    if _scalar():
        fab = np.array([eval_pdf(bsdf, a[i], b[i:i + 1])[0][0] for i in range(n)])
        fba = np.array([eval_pdf(bsdf, b[i], a[i:i + 1])[0][0] for i in range(n)])
    else:
        fab = _eval_pairs(bsdf, a, b)
        fba = _eval_pairs(bsdf, b, a)
    f_ab = fab / np.abs(b[:, 2:3])
    f_ba = fba / np.abs(a[:, 2:3])
    np.testing.assert_allclose(f_ab, f_ba, rtol=1e-4, atol=1e-6)
    expect = np.where(np.arange(n)[:, None] < n // 2, r, t) / np.pi
    np.testing.assert_allclose(f_ab, expect, rtol=1e-4, atol=1e-6)


def _eval_pairs(bsdf, wi, wo):
    w = mi.Vector3f(*(mi.Float(np.ascontiguousarray(wo[:, k], dtype=np.float32)) for k in range(3)))
    return _vec(bsdf.eval(mi.BSDFContext(), _si(wi), w))


# -- 3. pdf / weight consistency -----------------------------------------------------------------------

def test_sample_pdf_weight_consistency(variant):
    rng = np.random.default_rng(4)
    r, t = np.array([0.5, 0.2, 0.35]), np.array([0.1, 0.45, 0.3])
    bsdf = _leaf(r, t)
    n = _n(4000, 300)
    for wi in (INCIDENT[1], INCIDENT[4]):
        wo, pdf, w, st, sc = sample(bsdf, wi, rng.random(n), rng.random((n, 2)))
        np.testing.assert_allclose(np.linalg.norm(wo, axis=1), 1.0, atol=1e-5)
        val_cf, pdf_cf = closed_form(r, t, wi, wo)
        # Sampled pdf == closed form == pdf() == eval_pdf()[1]; weight == eval / pdf.
        np.testing.assert_allclose(pdf, pdf_cf, rtol=2e-4, atol=1e-6)
        v1, p1 = eval_pdf(bsdf, wi, wo, how="eval_pdf")
        v2, p2 = eval_pdf(bsdf, wi, wo, how="separate")
        np.testing.assert_allclose(p1, pdf, rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(p2, pdf, rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(v1, val_cf, rtol=2e-4, atol=1e-6)
        np.testing.assert_allclose(v2, val_cf, rtol=2e-4, atol=1e-6)
        ok = pdf > 0
        np.testing.assert_allclose(w[ok], v1[ok] / pdf[ok, None], rtol=5e-4, atol=1e-6)
        # Closed-form weight: R/P for reflection, T/(1-P) for transmission.
        p_r = _p_reflect(r, t)
        refl = wo[:, 2] * wi[2] > 0
        np.testing.assert_allclose(w[ok], np.where(refl[ok, None], r / p_r, t / (1 - p_r)), rtol=5e-4)
        # Sampled lobe bookkeeping.
        assert np.all(sc == np.where(refl, 0, 1))
        assert np.all(st == np.where(refl, int(mi.BSDFFlags.DiffuseReflection),
                                     int(mi.BSDFFlags.DiffuseTransmission)))


def test_flags_and_components(variant):
    bsdf = _leaf(R_FURNACE, T_FURNACE)
    flags = bsdf.flags()
    for f in (mi.BSDFFlags.DiffuseReflection, mi.BSDFFlags.DiffuseTransmission,
              mi.BSDFFlags.FrontSide, mi.BSDFFlags.BackSide):
        assert mi.has_flag(flags, f)
    assert not mi.has_flag(flags, mi.BSDFFlags.Delta)
    assert bsdf.component_count() == 2
    assert mi.has_flag(bsdf.flags(0), mi.BSDFFlags.DiffuseReflection)
    assert mi.has_flag(bsdf.flags(1), mi.BSDFFlags.DiffuseTransmission)
    params = mi.traverse(bsdf)
    assert "reflectance.value" in params and "transmittance.value" in params
    assert "LeafDiffuseBSDF" in str(bsdf)
    albedo = bsdf.eval_diffuse_reflectance(_si(_dir(20)[None, :] if not _scalar() else _dir(20)))
    np.testing.assert_allclose(np.array(albedo, dtype=np.float64).reshape(-1), R_FURNACE, rtol=1e-6)


def test_defaults(variant):
    """Default reflectance 0.5, transmittance 0: no transmitted energy, P = 1."""
    bsdf = mi.load_dict({"type": "canopy_leaf_diffuse"})
    wi = _dir(40)
    wo = np.array([_dir(10, 80), -_dir(10, 80)])
    value, pdf = eval_pdf(bsdf, wi, wo)
    np.testing.assert_allclose(value[0], 0.5 / np.pi * wo[0, 2], rtol=1e-5)
    np.testing.assert_allclose(value[1], 0.0, atol=0)
    np.testing.assert_allclose(pdf, [wo[0, 2] / np.pi, 0.0], rtol=1e-5, atol=0)


def test_context_selects_one_lobe(variant):
    """A BSDFContext restricted to one component samples/evaluates only that lobe."""
    rng = np.random.default_rng(5)
    r, t = np.array([0.5, 0.2, 0.35]), np.array([0.1, 0.45, 0.3])
    bsdf = _leaf(r, t)
    n = _n(500, 100)
    wi = INCIDENT[2]
    for comp, flag, albedo, side in ((0, mi.BSDFFlags.DiffuseReflection, r, 1.0),
                                     (1, mi.BSDFFlags.DiffuseTransmission, t, -1.0)):
        ctx = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, comp)
        wo, pdf, w, st, sc = sample(bsdf, wi, rng.random(n), rng.random((n, 2)), ctx)
        ok = pdf > 0
        assert ok.mean() > 0.99
        assert np.all(np.sign(wo[ok, 2] * wi[2]) == side)
        np.testing.assert_allclose(w[ok], np.broadcast_to(albedo, w[ok].shape), rtol=1e-5)
        np.testing.assert_allclose(pdf[ok], np.abs(wo[ok, 2]) / np.pi, rtol=2e-4)
        ctx2 = mi.BSDFContext(mi.TransportMode.Radiance, flag, comp)
        both = np.array([_dir(30, 10), -_dir(30, 10)])
        value, p = eval_pdf(bsdf, wi, both, ctx2)
        keep = 0 if side > 0 else 1
        np.testing.assert_allclose(value[1 - keep], 0.0, atol=0)
        np.testing.assert_allclose(value[keep], albedo / np.pi * np.abs(both[keep, 2]), rtol=1e-5)
        np.testing.assert_allclose(p[1 - keep], 0.0, atol=0)


def _sphere_midpoints(n_th: int, n_ph: int, theta_max: float = np.pi):
    """Midpoint-rule directions over the sphere, or the cap ``theta <= theta_max`` (``n_th`` zenith x
    ``n_ph`` azimuth cells), and each cell's solid angle."""
    th = (np.arange(n_th) + 0.5) * theta_max / n_th
    ph = (np.arange(n_ph) + 0.5) * 2 * np.pi / n_ph
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    wo = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], -1).reshape(-1, 3)
    return wo, (np.sin(TH) * (theta_max / n_th) * (2 * np.pi / n_ph)).reshape(-1)


# -- 4. pdf integrates to one ------------------------------------------------------------------------

def test_pdf_integrates_to_one(variant):
    """Midpoint quadrature of pdf over the sphere is 1; over wi's hemisphere it is P."""
    r, t = np.array([0.5, 0.2, 0.35]), np.array([0.1, 0.45, 0.3])
    bsdf = _leaf(r, t)
    n_th, n_ph = _n(400, 60), _n(16, 4)
    wo, d_omega = _sphere_midpoints(n_th, n_ph)
    tol = 2e-3 if _scalar() else 5e-4  # midpoint-rule error ~ (pi/n_th)^2 / 12 relative
    p_r = _p_reflect(r, t)
    for wi in (INCIDENT[1], INCIDENT[3], INCIDENT[5]):
        _, pdf = eval_pdf(bsdf, wi, wo)
        assert abs(np.sum(pdf * d_omega) - 1.0) < tol
        same = wo[:, 2] * wi[2] > 0
        assert abs(np.sum((pdf * d_omega)[same]) - p_r) < tol


def _llvm_chi2():
    """Switch to llvm_ad_rgb with Canopy's plugins (skip where it is not compiled in) and return
    Mitsuba's chi^2 test classes."""
    if "llvm_ad_rgb" not in mi.variants():
        pytest.skip("llvm_ad_rgb not compiled in")
    mi.set_variant("llvm_ad_rgb")
    from reference.bsdfs import register_plugins

    register_plugins()
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    return BSDFAdapter, ChiSquareTest, SphericalDomain


@pytest.mark.parametrize("wi_index", [1, 4])
def test_chi2_sampling_matches_pdf(wi_index):
    """Mitsuba's own chi^2 test: histogram of ``sample`` vs integrated ``pdf`` (llvm only)."""
    BSDFAdapter, ChiSquareTest, SphericalDomain = _llvm_chi2()

    sample_func, pdf_func = BSDFAdapter("canopy_leaf_diffuse", {
        "type": "canopy_leaf_diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.35]},
        "transmittance": {"type": "rgb", "value": [0.1, 0.45, 0.3]}}, wi=mi.Vector3f(*map(float, INCIDENT[wi_index])))
    chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func,
                         sample_dim=3, sample_count=200_000, res=31, ires=8)
    assert chi2.run(), chi2.messages


# -- 5. furnace + constant sky --------------------------------------------------------------------------

# Linear sRGB (D65) -> CIE XYZ; Mitsuba's moment integrator reports its per-pixel moments in XYZ.
RGB_TO_XYZ = np.array([[0.412453, 0.357580, 0.180423],
                       [0.212671, 0.715160, 0.072169],
                       [0.019334, 0.119193, 0.950227]])


def _render(bsdf_dict, emitters, cam_origin, res, spp, rect_scale=1.0, moments=False, fov=40.0):
    integrator = {"type": "path", "max_depth": 8}
    if moments:
        integrator = {"type": "moment", "nested": integrator}
    scene = {
        "type": "scene",
        "integrator": integrator,
        "sensor": {"type": "perspective", "fov": fov,
                   "to_world": mi.ScalarTransform4f().look_at(origin=list(cam_origin), target=[0, 0, 0],
                                                              up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "rect": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(rect_scale), "bsdf": bsdf_dict},
    }
    scene.update(emitters)
    return np.array(mi.render(mi.load_dict(scene), spp=spp, seed=0), dtype=np.float64)


def _check_against_noise(img, spp, expected_rgb, z_pixel=6.0, z_mean=4.0):
    """Moment-integrator image (RGB | XYZ mean | XYZ 2nd moment) vs a constant expected RGB.

    Per pixel and channel, |XYZ - expected| <= z_pixel standard errors (estimated from that
    pixel's own second moment); the image mean is within z_mean standard errors. Pixels with zero
    variance (background seen directly) must equal the expectation exactly. Returns the fraction of
    zero-variance pixels.
    """
    assert img.shape[-1] == 9 and np.all(np.isfinite(img))
    rgb, xyz, m2 = img[..., :3], img[..., 3:6], img[..., 6:9]
    var = np.maximum(m2 - xyz ** 2, 0.0) / spp  # variance of the pixel mean
    expected_xyz = RGB_TO_XYZ @ expected_rgb
    dev = np.abs(xyz - expected_xyz)
    assert np.all(dev <= z_pixel * np.sqrt(var) + 1e-4), (dev / np.sqrt(var + 1e-30)).max()
    n = rgb.shape[0] * rgb.shape[1]
    se_mean = np.sqrt(var.sum(axis=(0, 1))) / n
    assert np.all(np.abs(xyz.mean(axis=(0, 1)) - expected_xyz) <= z_mean * se_mean + 1e-5)
    # Zero variance up to float32 rounding of the accumulated moments (relative 1e-5).
    exact = np.all((m2 - xyz ** 2) <= 1e-5 * np.maximum(xyz ** 2, 1e-12), axis=-1)
    np.testing.assert_allclose(rgb[exact], np.broadcast_to(expected_rgb, rgb[exact].shape), atol=1e-5)
    # RGB and XYZ means agree (the check above really concerns the rendered RGB).
    np.testing.assert_allclose(rgb @ RGB_TO_XYZ.T, xyz, atol=1e-4 + 1e-4 * xyz.max())
    return exact.mean()


def _leaf_dict(r, t):
    return {"type": "canopy_leaf_diffuse", "reflectance": {"type": "rgb", "value": list(map(float, r))},
            "transmittance": {"type": "rgb", "value": list(map(float, t))}}


def _sky(radiance):
    return {"sky": {"type": "constant", "radiance": {"type": "rgb", "value": radiance}}}


@pytest.mark.parametrize("cam_z", [3.0, -3.0])
def test_white_furnace(variant, cam_z):
    """R + T = 1 in a constant environment of radiance 1: every pixel (leaf and background) is 1."""
    res, spp = _n(16, 8), _n(128, 64)
    img = _render(_leaf_dict(R_FURNACE, T_FURNACE), _sky(1.0), (0.4, 0.3, cam_z), res, spp,
                  rect_scale=0.8, moments=True)
    background = _check_against_noise(img, spp, np.ones(3))
    assert 0.1 < background < 0.9  # the frame shows both the leaf and the sky


@pytest.mark.parametrize("cam_z", [3.0, -3.0])
def test_constant_sky_leaf_radiance(variant, cam_z):
    """Unoccluded plane in a constant sky L: leaf radiance is (R + T) L from either side."""
    r, t, sky = np.full(3, 0.3), np.full(3, 0.2), 1.0
    res, spp = _n(16, 8), _n(128, 64)
    img = _render(_leaf_dict(r, t), _sky(sky), (0.3, -0.2, cam_z), res, spp, rect_scale=4.0, moments=True)
    background = _check_against_noise(img, spp, (r + t) * sky)
    assert background == 0.0  # the leaf fills the frame


# -- 6. directional sun: reflection vs transmission ------------------------------------------------------

@pytest.mark.parametrize("sun_from_front", [True, False])
def test_directional_reflection_and_transmission(variant, sun_from_front):
    """Sun of irradiance E at angle theta: lit side shows R E cos/pi, unlit side T E cos/pi."""
    r, t = np.array([0.35, 0.5, 0.15]), np.array([0.2, 0.3, 0.05])
    irradiance = np.array([2.0, 3.0, 1.5])
    d = np.array([0.4, -0.3, -1.0])  # direction of travel of the sunlight
    d = d / np.linalg.norm(d)
    if not sun_from_front:
        d = -d
    cos_sun = abs(d[2])  # |cos| between the sun direction and the leaf normal
    lit_z = 3.0 if sun_from_front else -3.0
    res, spp = _n(8, 4), _n(4, 1)
    emitters = {"sun": {"type": "directional", "direction": list(map(float, d)),
                        "irradiance": {"type": "rgb", "value": list(map(float, irradiance))}}}
    lit = _render(_leaf_dict(r, t), emitters, (0.5, 0.3, lit_z), res, spp, rect_scale=4.0)
    unlit = _render(_leaf_dict(r, t), emitters, (-0.4, 0.2, -lit_z), res, spp, rect_scale=4.0)
    np.testing.assert_allclose(lit, np.broadcast_to(r * irradiance * cos_sun / np.pi, lit.shape), rtol=1e-4)
    np.testing.assert_allclose(unlit, np.broadcast_to(t * irradiance * cos_sun / np.pi, unlit.shape), rtol=1e-4)


# -- registration ---------------------------------------------------------------------------------------

def test_register_plugins_idempotent(variant):
    from reference.bsdfs import register_plugins, registered_variants

    assert register_plugins() == variant
    assert register_plugins() == variant
    assert variant in registered_variants()
    assert mi.load_dict({"type": "canopy_leaf_diffuse"}) is not None


# -- 7. the front specular layer (Cook-Torrance, as the thesis leaf shader) -------------------------------

ALPHA, IOR = 0.25, 1.48


def _leaf_spec(r, t, alpha=ALPHA, ior=IOR, back=None):
    d = {"type": "canopy_leaf_diffuse", "reflectance": {"type": "rgb", "value": list(map(float, r))},
         "transmittance": {"type": "rgb", "value": list(map(float, t))}, "alpha": float(alpha), "int_ior": float(ior)}
    if back is not None:
        d["back_reflectance"] = {"type": "rgb", "value": list(map(float, back))}
    return d


def _ct(wi, wo, alpha=ALPHA, ior=IOR):
    """f_s |cos_o| from the real-time shader's NumPy twin: D F G / (4 n.v), v = wi (towards the eye)."""
    from realtime.leaf_shading import cook_torrance_radiance

    wo = np.atleast_2d(wo)
    wi = np.broadcast_to(wi, wo.shape)
    return cook_torrance_radiance(np.broadcast_to([0.0, 0.0, 1.0], wo.shape), wi, wo, alpha, ior)


_QUAD = None


def _specular_albedo(theta_deg, alpha=ALPHA, ior=IOR):
    """A_s(theta) = int f_s cos_o d omega_o by midpoint quadrature of the NumPy Cook-Torrance."""
    global _QUAD
    if _QUAD is None:
        n_th, n_ph = 720, 360
        _QUAD = _sphere_midpoints(n_th, n_ph, np.pi / 2)
    dirs, w = _QUAD
    return float(np.sum(_ct(_dir(theta_deg, 0.0), dirs, alpha, ior) * w))


SPEC_PAIRS = [(_dir(30, 0), _dir(30, 180)),      # mirror pair: the highlight
              (_dir(30, 0), _dir(40, 170)),      # near the mirror direction
              (_dir(60, 20), _dir(55, 210)),
              (_dir(75, 0), _dir(80, 180)),      # grazing: Fresnel and masking matter
              (_dir(10, 0), _dir(70, 90)),       # far from the highlight
              (_dir(0, 0), _dir(0, 0))]          # normal incidence, retro-reflection


def test_specular_lobe_is_the_realtime_cook_torrance(variant):
    """With R = T = 0 the BSDF is the specular lobe alone: eval = D F G / (4 cos_i), the real-time
    shader's term (the NumPy twin of cook_torrance.glsl), at every pair; nothing on the back side, and
    with R, T the diffuse terms add on top, unscaled by the Fresnel (as in the real-time shader)."""
    spec = mi.load_dict(_leaf_spec((0, 0, 0), (0, 0, 0)))
    both = mi.load_dict(_leaf_spec((0.3, 0.2, 0.1), (0.1, 0.2, 0.05)))
    for wi, wo in SPEC_PAIRS:
        expect = _ct(wi, wo)[0]
        assert expect > 0
        value, _ = eval_pdf(spec, wi, wo[None, :])
        np.testing.assert_allclose(value[0], np.full(3, expect), rtol=2e-4)
        value, _ = eval_pdf(both, wi, wo[None, :])
        np.testing.assert_allclose(value[0], expect + np.array([0.3, 0.2, 0.1]) / np.pi * wo[2], rtol=2e-4)
        # the back side reflects diffusely only; transmission has no specular part
        for a, b in ((-wi, -wo), (wi, -wo), (-wi, wo)):
            value, _ = eval_pdf(spec, a, b[None, :])
            np.testing.assert_allclose(value[0], 0.0, atol=1e-7)


def test_specular_reciprocity_and_flags(variant):
    rng = np.random.default_rng(11)
    bsdf = mi.load_dict(_leaf_spec((0.35, 0.5, 0.2), (0.2, 0.1, 0.3)))
    n = _n(400, 60)
    a, b = _uniform_sphere(rng, n), _uniform_sphere(rng, n)
    a[:, 2], b[:, 2] = np.abs(a[:, 2]), np.abs(b[:, 2])          # both on the front: the specular lobe
    b[n // 2:] *= -1                                             # second half: transmission pairs
    fab = np.array([eval_pdf(bsdf, a[i], b[i:i + 1])[0][0] for i in range(n)]) / np.abs(b[:, 2:3])
    fba = np.array([eval_pdf(bsdf, b[i], a[i:i + 1])[0][0] for i in range(n)]) / np.abs(a[:, 2:3])
    np.testing.assert_allclose(fab, fba, rtol=2e-4, atol=1e-6)
    assert bsdf.component_count() == 3
    assert mi.has_flag(bsdf.flags(2), mi.BSDFFlags.GlossyReflection)
    assert mi.has_flag(bsdf.flags(), mi.BSDFFlags.GlossyReflection)
    assert not mi.has_flag(mi.load_dict(_leaf_spec((0.3,) * 3, (0.2,) * 3, ior=1.0)).flags(), mi.BSDFFlags.GlossyReflection)


@pytest.mark.parametrize("theta", [0.0, 40.0, 70.0, 85.0])
def test_specular_energy_from_sampling_and_quadrature(variant, theta):
    """Directional albedo for light from the front: R + T + A_s(theta), A_s from the NumPy quadrature;
    the transmitted part is T alone; from the back: R_b + T (no specular layer there)."""
    rng = np.random.default_rng(12)
    r, t, rb = np.array([0.3, 0.2, 0.1]), np.array([0.15, 0.3, 0.05]), np.array([0.4, 0.35, 0.2])
    bsdf = mi.load_dict(_leaf_spec(r, t, back=rb))
    a_s = _specular_albedo(theta)
    n = _n(60000, 1500)
    for wi, total, trans in ((_dir(theta, 0.0), r + t + a_s, t), (-_dir(theta, 0.0), rb + t, t)):
        wo, pdf, w, st, sc = sample(bsdf, wi, rng.random(n), rng.random((n, 2)))
        through = (wo[:, 2] * wi[2] < 0)[:, None]
        for part, expect in ((w, total), (w * through, trans)):
            est, se = part.mean(axis=0), part.std(axis=0) / np.sqrt(n)
            assert np.all(np.abs(est - expect) <= 5 * se + 2e-3), (theta, wi, est, expect, se)
        ok = pdf > 0
        v, p = eval_pdf(bsdf, wi, wo[ok])
        np.testing.assert_allclose(p, pdf[ok], rtol=5e-4, atol=1e-7)     # sampled pdf == eval_pdf's
        np.testing.assert_allclose(w[ok], v / p[:, None], rtol=5e-4, atol=1e-6)
        if wi[2] > 0:
            assert np.any(sc[ok] == 2) and np.all(wo[ok & (sc == 2), 2] > 0)     # valid glossy samples: front
        else:
            assert not np.any(sc == 2)


def test_specular_albedo_by_eval_quadrature(variant):
    """The plugin's own eval, integrated over the sphere, gives R + T + A_s (independent of its sampler)."""
    r, t = np.array([0.3, 0.2, 0.1]), np.array([0.15, 0.3, 0.05])
    bsdf = mi.load_dict(_leaf_spec(r, t))
    n_th, n_ph = _n(720, 120), _n(180, 24)
    wo, d_omega = _sphere_midpoints(n_th, n_ph)
    for theta in (20.0, 65.0):
        value, pdf = eval_pdf(bsdf, _dir(theta, 0.0), wo)
        expect = r + t + _specular_albedo(theta)
        np.testing.assert_allclose((value * d_omega[:, None]).sum(axis=0), expect, rtol=_n(3e-3, 3e-2))
        # the mixture pdf integrates to one, less the Beckmann normals that reflect below the leaf
        assert 0.97 < float(np.sum(pdf * d_omega)) <= 1.0 + _n(2e-3, 2e-2)


def test_energy_is_conserved_for_the_bundled_leaves():
    """max over incidence of A_s (each species' roughness and ior) plus the largest R + T of any texel of
    the bundled texture sets (front maps: the specular side) stays below 1; the back side has no
    specular layer and R_b + T < 1."""
    from scenes.leaf_material import LEAF_MATERIALS
    from scenes.textures import generate_leaf_textures

    for species, mat in LEAF_MATERIALS.items():
        a_max = max(_specular_albedo(th, mat.roughness, mat.ior) for th in (0, 60, 80, 85, 88, 89.5))
        tex = generate_leaf_textures(species=species, resolution=256)
        leaf = tex.alpha >= 0.5
        front = (tex.albedo[..., :3] + tex.translucency)[leaf].max()
        back = (np.asarray(tex.back_albedo)[..., :3] + tex.back_translucency)[leaf].max()
        assert front + a_max < 1.0 and back < 1.0, (species, a_max, front, back)


def test_glossy_component_alone(variant):
    """A context restricted to component 2 samples and evaluates only the specular lobe."""
    rng = np.random.default_rng(13)
    bsdf = mi.load_dict(_leaf_spec((0.3, 0.2, 0.1), (0.15, 0.3, 0.05)))
    ctx = mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, 2)
    wi = _dir(35, 10)
    n = _n(4000, 300)
    wo, pdf, w, st, sc = sample(bsdf, wi, rng.random(n), rng.random((n, 2)), ctx)
    ok = pdf > 0
    assert ok.mean() > 0.9 and np.all(sc[ok] == 2) and np.all(wo[ok, 2] > 0)
    np.testing.assert_allclose(w[ok], np.repeat(_ct(wi, wo[ok])[:, None] / pdf[ok, None], 3, axis=1), rtol=5e-4)
    assert abs(w.mean(axis=0)[1] - _specular_albedo(35)) < 5 * w[:, 1].std() / np.sqrt(n) + 1e-3
    value, _ = eval_pdf(bsdf, wi, np.array([_dir(35, 190), -_dir(35, 190)]), ctx)
    np.testing.assert_allclose(value[0], _ct(wi, _dir(35, 190))[0], rtol=2e-4)
    np.testing.assert_allclose(value[1], 0.0, atol=0)


@pytest.mark.parametrize("wi_index", [1, 2])
def test_chi2_sampling_matches_pdf_with_specular(wi_index):
    """Mitsuba's chi^2 test on the mixture of glossy, diffuse reflection and transmission (llvm only)."""
    BSDFAdapter, ChiSquareTest, SphericalDomain = _llvm_chi2()

    sample_func, pdf_func = BSDFAdapter("canopy_leaf_diffuse", _leaf_spec((0.2, 0.1, 0.15), (0.05, 0.2, 0.1), alpha=0.2),
                                        wi=mi.Vector3f(*map(float, INCIDENT[wi_index])))
    chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func,
                         sample_dim=3, sample_count=400_000, res=41, ires=8)
    assert chi2.run(), chi2.messages


def test_specular_leaf_in_a_constant_sky(variant):
    """Seen from the front at theta in a constant sky of radiance 1 (a far, narrow camera: one view
    direction), the leaf's radiance is R + T + A_s(theta), within its Monte Carlo noise; from the back
    it is R_b + T."""
    r, t, rb = np.array([0.3, 0.25, 0.2]), np.array([0.2, 0.25, 0.3]), np.array([0.4, 0.3, 0.25])
    theta = 55.0
    res, spp = _n(8, 4), _n(256, 64)
    for sign, expect in ((1.0, r + t + _specular_albedo(theta)), (-1.0, rb + t)):
        origin = 40.0 * sign * _dir(theta, 0.0)
        img = _render(_leaf_spec(r, t, back=rb), _sky(1.0), tuple(origin), res, spp, rect_scale=4.0, moments=True,
                      fov=0.5)
        assert _check_against_noise(img, spp, expect) == 0.0


def test_specular_highlight_under_the_sun(variant):
    """A directional sun and a far camera near its mirror direction: the lit front shows
    R E cos/pi + E D F G / (4 cos_v) (the real-time shader's sum), exactly."""
    r, t = np.array([0.2, 0.3, 0.1]), np.array([0.1, 0.2, 0.05])
    irradiance = np.array([2.0, 3.0, 1.5])
    l = _dir(35, 0.0)
    for view in (_dir(35, 180.0), _dir(45, 170.0), _dir(20, 90.0)):
        emitters = {"sun": {"type": "directional", "direction": list(map(float, -l)),
                            "irradiance": {"type": "rgb", "value": list(map(float, irradiance))}}}
        img = _render(_leaf_spec(r, t), emitters, tuple(40.0 * view), _n(4, 2), _n(4, 1), rect_scale=4.0, fov=0.02)
        expect = irradiance * (r / np.pi * l[2] + _ct(view, l)[0])
        np.testing.assert_allclose(img, np.broadcast_to(expect, img.shape), rtol=1e-3)
