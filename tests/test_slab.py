"""reference.slab.slab_rt (Mitsuba volpath) against independent solutions of the same slab:

* a clear slab's closed form (incoherent multiple reflections between two faces);
* an analog Monte Carlo random walk written here in numpy (1-D: an infinite slab's totals depend on
  depth only), with Fresnel reflection/refraction-free escape at both faces and HG scattering;
* adding-doubling (``iadpython``, Prahl), when installed.
"""

from __future__ import annotations

import numpy as np
import pytest

F0 = lambda n: ((n - 1.0) / (n + 1.0)) ** 2  # noqa: E731


def random_walk_slab(sigma_a, sigma_s, d, ior, g=0.0, *, photons=400_000, seed=0, max_events=200_000,
                     exit_cosines=None):
    """Total ``(R, T, R_err, T_err)`` at normal incidence by an analog random walk (independent of Mitsuba).

    Entry: the specular part ``F0`` is added deterministically, the rest enters (no refraction at
    normal incidence). Free paths ``-ln(u) / sigma_t``; at a face the photon is reflected with the
    internal Fresnel reflectance (total internal reflection included) else escapes; at an interaction
    it survives with probability ``albedo`` and takes a Henyey-Greenstein direction. ``exit_cosines``:
    a list that collects the cosines (in air) of the transmitted photons' exit directions.
    """
    rng = np.random.default_rng(seed)
    st = sigma_a + sigma_s
    albedo = sigma_s / st
    z = np.zeros(photons)
    mu = np.ones(photons)
    idx = np.arange(photons)
    r_hit = np.zeros(photons)
    t_hit = np.zeros(photons)
    eta = 1.0 / ior
    for _ in range(max_events):
        if idx.size == 0:
            break
        zn = z - mu * np.log1p(-rng.random(idx.size)) / st
        out = (zn < 0.0) | (zn > d)
        oi = np.flatnonzero(out)
        c = np.abs(mu[oi])
        sin2t = (1.0 - c * c) / (eta * eta)
        cost = np.sqrt(np.clip(1.0 - sin2t, 0.0, 1.0))
        rs = (c - eta * cost) / (c + eta * cost)
        rp = (eta * c - cost) / (eta * c + cost)
        F = np.where(sin2t >= 1.0, 1.0, 0.5 * (rs * rs + rp * rp))
        refl = rng.random(oi.size) < F
        top = zn[oi] < 0.0
        r_hit[idx[oi[~refl & top]]] = 1.0
        t_hit[idx[oi[~refl & ~top]]] = 1.0
        if exit_cosines is not None:  # the refracted exit direction's cosine in air (Snell)
            esc = ~refl & ~top
            exit_cosines.append(np.sqrt(np.clip(1.0 - ior * ior * (1.0 - c[esc] ** 2), 0.0, 1.0)))
        rr = oi[refl]
        z[rr] = np.where(top[refl], 0.0, d)  # memoryless: restart the free path on the face
        mu[rr] = -mu[rr]
        ii = np.flatnonzero(~out)
        z[ii] = zn[ii]
        sc = ii[rng.random(ii.size) < albedo]
        u = rng.random(sc.size)
        if abs(g) < 1e-6:
            ct = 1.0 - 2.0 * u
        else:
            tmp = (1.0 - g * g) / (1.0 - g + 2.0 * g * u)
            ct = (1.0 + g * g - tmp * tmp) / (2.0 * g)
        sn = np.sqrt(np.clip(1.0 - ct * ct, 0.0, 1.0))
        m = mu[sc]
        mu[sc] = np.clip(m * ct + np.sqrt(np.clip(1.0 - m * m, 0.0, 1.0)) * sn * np.cos(2 * np.pi * rng.random(sc.size)),
                         -1.0, 1.0)
        keep = np.zeros(idx.size, dtype=bool)
        keep[sc] = True
        keep[rr] = True
        idx, z, mu = idx[keep], z[keep], mu[keep]
    w = 1.0 - F0(ior)
    sq = np.sqrt(photons)
    return F0(ior) + w * r_hit.mean(), w * t_hit.mean(), w * r_hit.std() / sq, w * t_hit.std() / sq


CASES = {
    "broadleaf green": (4.8034, 5.2841, 0.17, 1.48, 0.0),
    "forward-scattering tissue": (0.5, 30.0, 0.2, 1.4, 0.5),
}


def test_clear_slab_matches_the_closed_form(mitsuba_variant):
    from reference.slab import slab_rt

    for n in (1.33, 1.48):
        res = slab_rt(1e-9, 0.0, 0.2, n, spp=1 << 15)
        F = F0(n)
        # every sample is either R or T: the estimator's variance is binomial
        sd = np.sqrt(F * 2 / (1 + F) * (1 - F) / (1 + F) / res.spp)
        assert abs(res.R - 2 * F / (1 + F)) < 5 * sd + 1e-6
        assert abs(res.T - (1 - F) / (1 + F)) < 5 * sd + 1e-6


@pytest.mark.parametrize("case", list(CASES))
def test_slab_rt_agrees_with_an_independent_random_walk(mitsuba_variant, case):
    from reference.slab import slab_rt

    sa, ss, d, n, g = CASES[case]
    pt = slab_rt(sa, ss, d, n, g, spp=1 << 18, seed=1)
    R, T, Re, Te = random_walk_slab(sa, ss, d, n, g, seed=2)
    assert abs(pt.R - R) < 4.0 * np.hypot(pt.R_err, Re), (pt, R, Re)
    assert abs(pt.T - T) < 4.0 * np.hypot(pt.T_err, Te), (pt, T, Te)
    assert 0 < pt.R_err < 0.003 and 0 < pt.T_err < 0.003


@pytest.mark.parametrize("case", list(CASES))
def test_random_walk_and_slab_rt_agree_with_adding_doubling(mitsuba_variant, case):
    iad = pytest.importorskip("iadpython")
    from reference.slab import slab_rt

    sa, ss, d, n, g = CASES[case]
    s = iad.Sample(a=ss / (sa + ss), b=(sa + ss) * d, g=g, n=n, n_above=1.0, n_below=1.0, quad_pts=32)
    R_ad, T_ad = (float(v) for v in s.rt()[:2])
    pt = slab_rt(sa, ss, d, n, g, spp=1 << 18, seed=3)
    assert abs(pt.R - R_ad) < 4.0 * pt.R_err + 5e-4 and abs(pt.T - T_ad) < 4.0 * pt.T_err + 5e-4


def test_default_leaves_path_traced(mitsuba_variant, capsys):
    """The leaf materials' ``transport`` coefficients, path traced, give the PROSPECT targets; the
    ``multipole`` coefficients do so only in the diffusion model (printed: the report's table)."""
    from realtime.translucency.multipole import multipole_rt_total
    from reference.slab import slab_rt
    from scenes.leaf_material import LEAF_MATERIALS

    lines = []
    for name, m in LEAF_MATERIALS.items():
        for mode in ("rgb", "510nm"):
            sa, ss = (np.atleast_1d(v) for v in m.coefficients(mode))
            ta, ts = (np.atleast_1d(v) for v in m.coefficients(mode, model="transport"))
            tg = m.phase_g("transport")
            R_t, T_t = (np.atleast_1d(v) for v in m.targets(mode))
            labels = "RGB" if mode == "rgb" else ["510"]
            for k, ch in enumerate(labels):
                Rm, Tm = (float(v) for v in multipole_rt_total(sa[k], ss[k], m.thickness_mm, m.ior, m.g))
                pm = slab_rt(float(sa[k]), float(ss[k]), m.thickness_mm, m.ior, m.g, spp=1 << 13, seed=5)
                pt = slab_rt(float(ta[k]), float(ts[k]), m.thickness_mm, m.ior, tg, spp=1 << 15, seed=6 + k)
                assert abs(pt.R - R_t[k]) < 4 * pt.R_err + 1e-3 and abs(pt.T - T_t[k]) < 4 * pt.T_err + 1e-3, (name, ch, pt)
                lines.append(f"{name:9s} {ch:3s} target R={R_t[k]:.4f} T={T_t[k]:.4f} | multipole coeffs: model "
                             f"R={Rm:.4f} T={Tm:.4f}, path traced R={pm.R:.4f} T={pm.T:.4f} | transport coeffs "
                             f"path traced R={pt.R:.4f}+-{pt.R_err:.4f} T={pt.T:.4f}+-{pt.T_err:.4f}")
    with capsys.disabled():
        print("\nslab R/T at normal incidence, default thickness:\n  " + "\n  ".join(lines))


@pytest.mark.parametrize("model", ["transport", "transport-isotropic"])
def test_transport_coefficients_refit_by_adding_doubling(model):
    iad = pytest.importorskip("iadpython")
    from scipy.optimize import least_squares

    from scenes.leaf_material import LEAF_MATERIALS

    for m in LEAF_MATERIALS.values():
        for mode in ("rgb", "510nm"):
            ta, ts = (np.atleast_1d(v) for v in m.coefficients(mode, model=model))
            R_t, T_t = (np.atleast_1d(v) for v in m.targets(mode))
            for k in range(len(ta)):
                def resid(p):
                    sa, ss = np.exp(p)
                    smp = iad.Sample(a=ss / (sa + ss), b=(sa + ss) * m.thickness_mm, g=m.phase_g(model), n=m.ior, n_above=1.0,
                                     n_below=1.0, quad_pts=32)
                    return np.array([float(v) for v in smp.rt()[:2]]) - [R_t[k], T_t[k]]
                sol = least_squares(resid, np.log([ta[k] * 1.3, ts[k] * 0.7]), xtol=1e-13, ftol=1e-13)
                np.testing.assert_allclose(np.exp(sol.x), [ta[k], ts[k]], rtol=3e-4)


# ----------------------------------------------------------------------------------------------------
# the forward-peaked leaf medium: no see-through beam, near-Lambertian transmission


def test_transport_media_have_no_see_through_beam():
    """At normal incidence the unscattered transmittance exp(-(sigma_a + sigma_s) d) is at most 1 % of
    the total T, in every channel of every species (the g = 0 ablation: most of the green)."""
    from scenes.leaf_material import LEAF_MATERIALS

    for m in LEAF_MATERIALS.values():
        for mode in ("rgb", "510nm"):
            sa, ss = (np.atleast_1d(v) for v in m.coefficients(mode, model="transport"))
            T = np.atleast_1d(m.targets(mode)[1])
            ballistic = np.exp(-(sa + ss) * m.thickness_mm) / T  # at most 1 % unscattered, without the faces
            assert np.all(ballistic <= 0.01), (m.species, mode, ballistic)
            # with the faces' Fresnel transmission the beam is a little smaller still
            assert np.all(np.atleast_1d(m.unscattered_fraction(mode)) <= ballistic)
        assert m.unscattered_fraction("rgb", "transport-isotropic")[1] > 0.5


def _green(model="transport"):
    from scenes.leaf_material import leaf_material

    m = leaf_material("broadleaf")
    sa, ss = (float(np.atleast_1d(v)[1]) for v in m.coefficients("rgb", model=model))
    return sa, ss, m.thickness_mm, m.ior, m.phase_g(model)


@pytest.mark.parametrize("theta_in", [0.0, 30.0, 60.0])
def test_slab_btdf_is_near_lambertian_like_measured_leaves(mitsuba_variant, theta_in):
    """Walter-Shea & Norman 1991: measured leaf transmission is close to Lambertian. The transport
    medium's transmitted radiance over view zenith 0-60 degrees stays within +-25 % of its mean."""
    from reference.slab import slab_btdf

    b = slab_btdf(*_green(), theta_in, spp=1 << 15, bins=6, seed=int(theta_in))
    view = b.theta_deg < 60.0
    t = b.transmitted[view]
    assert np.all(b.transmitted_err[view] < 0.1 * t.mean()), b.transmitted_err  # resolves the +-25 % band
    assert np.all(np.abs(t / t.mean() - 1.0) <= 0.25), (theta_in, t / t.mean())


def test_slab_btdf_of_the_isotropic_ablation_shows_the_beam(mitsuba_variant):
    """With g = 0 the refracted sun direction carries a beam: at 37.5 degrees incidence (parallel faces:
    the beam leaves at 37.5 degrees, the centre of the 30-45 degree bin) that bin is the largest and
    several times the mean of the other bins up to 60 degrees (the see-through leaf)."""
    from reference.slab import slab_btdf

    b = slab_btdf(*_green("transport-isotropic"), 37.5, spp=1 << 14, bins=6, seed=2)
    assert int(np.argmax(b.transmitted)) == 2, b.transmitted
    others = np.delete(b.transmitted[:4], 2)
    assert b.transmitted[2] > 3.0 * others.mean(), b.transmitted


def test_slab_btdf_agrees_with_the_random_walk_per_angle(mitsuba_variant):
    """Normal incidence: the transmitted radiance per zenith bin against the NumPy walk's histogram of
    exit directions (independent of Mitsuba); the walk's totals against the material's PROSPECT targets
    (independent of the adding-doubling fit), and slab_btdf's total T against the walk's."""
    from reference.slab import slab_btdf

    sa, ss, d, n, g = _green()
    b = slab_btdf(sa, ss, d, n, g, 0.0, spp=1 << 15, bins=6, seed=5)
    cos = []
    R, T, R_err, T_err = random_walk_slab(sa, ss, d, n, g, photons=300_000, seed=7, exit_cosines=cos)
    from scenes.leaf_material import leaf_material

    R_target, T_target = (float(np.atleast_1d(v)[1]) for v in leaf_material("broadleaf").targets("rgb"))
    assert abs(R - R_target) < 4 * R_err + 1e-3 and abs(T - T_target) < 4 * T_err + 1e-3, (R, T)
    theta = np.degrees(np.arccos(np.concatenate(cos)))
    counts, _ = np.histogram(theta, bins=b.edges_deg)
    F0_n = F0(n)
    walk = (1.0 - F0_n) * counts / 300_000 / b.projected_solid_angle
    walk_err = (1.0 - F0_n) * np.sqrt(np.maximum(counts, 1)) / 300_000 / b.projected_solid_angle
    view = b.theta_deg < 75.0
    z = np.abs(b.transmitted - walk)[view] / np.hypot(b.transmitted_err, walk_err)[view]
    assert np.all(z < 4.0), (b.transmitted, walk, z)
    assert abs(b.T - T) < 4 * np.hypot(np.sqrt(np.sum((b.transmitted_err * b.projected_solid_angle) ** 2)), T_err), \
        (b.T, T)
