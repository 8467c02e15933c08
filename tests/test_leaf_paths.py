"""The volume leaf's boundary next-event estimator (reference.leaf_paths) against Mitsuba's own
``volpath`` on the same scene (an independent estimator of the same integral), and the leaf study's
building blocks: the per-direction transport without projection, and the orthographic camera."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.errors import CanopyError


@pytest.fixture(scope="module")
def small_leaf():
    from scenes.textures import generate_leaf_textures

    return generate_leaf_textures(seed=1, resolution=24, species="broadleaf")


def _leaf_mean(mean, var, mask):
    g = mean[..., 1][mask]
    return float(g.mean()), float(np.sqrt(var[..., 1][mask].sum()) / mask.sum())


@pytest.mark.parametrize("sun, camera, model", [
    ((0.0, 0.7071, -0.7071), "orthographic-front", "transport"),    # back-lit, transmitted light seen from the front
    ((0.0, 0.7071, -0.7071), "orthographic-front", "transport-isotropic"),  # the g = 0 ablation
    ((0.5, 0.0, 0.866), "orthographic-front", "transport"),          # front-lit, reflected light (outside NEE branch)
])
def test_boundary_nee_agrees_with_volpath(mitsuba_variant, small_leaf, sun, camera, model):
    from reference.leaf import render_volume_leaf, volume_leaf_mesh

    mesh = volume_leaf_mesh(small_leaf, grid=24)
    mask = small_leaf.alpha > 0.99
    kw = dict(sun_direction=sun, width=24, height=24, camera=camera, mesh=mesh, grid=24, model=model)
    m_nee, v_nee = render_volume_leaf(small_leaf, "broadleaf", spp=512, estimator="boundary-nee", seed=3, **kw)
    m_vp, v_vp = render_volume_leaf(small_leaf, "broadleaf", spp=4096, estimator="volpath", tile_mm=None,
                                    batches=16, seed=4, **kw)
    a, sa = _leaf_mean(m_nee, v_nee, mask)
    b, sb = _leaf_mean(m_vp, v_vp, mask)
    assert a > 0 and b > 0
    assert abs(a - b) < 4.0 * np.hypot(sa, sb), (a, sa, b, sb)
    if model == "transport-isotropic" and sun[2] < 0:
        # the point of it for the isotropic medium: far less noise per sample (512 against 4096 samples);
        # with the forward-peaked medium both estimators are about as noisy per sample
        # (reference/leaf_paths.py, "The forward-peaked medium costs noise")
        assert sa < sb


def test_boundary_nee_background_counted_once(mitsuba_variant, small_leaf):
    """Sun off, a constant background of 1: the leaf seen from the front is the face's reflection and
    transmission of the background, the same for both estimators (it used to be counted twice)."""
    from reference.leaf import render_volume_leaf, volume_leaf_mesh

    mesh = volume_leaf_mesh(small_leaf, grid=24)
    mask = small_leaf.alpha > 0.99
    kw = dict(sun_direction=(0, 0, 1), sun_irradiance=0.0, background=1.0, width=24, height=24, mesh=mesh)
    a, sa = _leaf_mean(*render_volume_leaf(small_leaf, "broadleaf", spp=256, estimator="boundary-nee", seed=5, **kw),
                       mask)
    b, sb = _leaf_mean(*render_volume_leaf(small_leaf, "broadleaf", spp=256, estimator="volpath", tile_mm=None,
                                           batches=16, seed=6, **kw), mask)
    assert abs(a - b) < 4.0 * np.hypot(sa, sb) + 1e-4, (a, sa, b, sb)


def test_boundary_nee_rejects_unknown_estimator(mitsuba_variant, small_leaf):
    from reference.leaf import render_volume_leaf

    with pytest.raises(CanopyError, match="estimator"):
        render_volume_leaf(small_leaf, "broadleaf", sun_direction=(0, 0, -1), width=4, height=4, spp=4,
                           estimator="bdpt")


def test_transmitted_radiance_flat_leaf_closed_form():
    """A flat, unshadowed leaf of uniform thickness: L(l) = T_c / pi * F_t(l_z) * l_z for every texel
    (bake module docstring, steps 1-3), independent of the azimuth."""
    from realtime.translucency import multipole as mp
    from realtime.translucency.bake import default_cutoff_mm, transmitted_radiance
    from scenes.leaf_material import leaf_material
    from tests.helpers import uniform_textures

    tx = uniform_textures(resolution=32)
    mat = leaf_material("broadleaf")
    dirs = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [-0.3, 0.5, np.sqrt(1 - 0.34)]])
    L = transmitted_radiance(tx, mat, dirs, mode="510nm", size_mm=(20.0, 20.0))
    sa, ss = mat.coefficients("510nm")
    cut = default_cutoff_mm(sa, ss, 0.2, mat.ior, mat.g)
    Tc = float(mp.T_cumulative(cut, sa, ss, 0.2, mat.ior, mat.g))
    centre = L[:, 16, 16, 0]
    expect = Tc / np.pi * mp.fresnel_transmission(dirs[:, 2], mat.ior) * dirs[:, 2]
    np.testing.assert_allclose(centre, expect, rtol=2e-3)


def test_hl2_bake_is_the_projection_of_the_per_direction_transport(small_leaf):
    from realtime.translucency.bake import bake_hl2, transmitted_radiance
    from realtime.translucency.hl2 import fibonacci_hemisphere, projection_matrix

    dirs, dw = fibonacci_hemisphere(32)
    P = projection_matrix(dirs, dw)
    L = transmitted_radiance(small_leaf, "broadleaf", dirs, mode="rgb")          # (n, H, W, 3)
    c = bake_hl2(small_leaf, "broadleaf", directions=32, mode="rgb")            # (H, W, 9)
    proj = np.einsum("ik,khwc->hwci", P, L.astype(np.float64)).reshape(c.shape)
    np.testing.assert_allclose(c, proj, rtol=1e-3, atol=1e-6 * float(np.abs(c).max()))


def test_transmitted_radiance_rejects_unlit_directions(small_leaf):
    from realtime.translucency.bake import transmitted_radiance

    with pytest.raises(CanopyError, match="lit side"):
        transmitted_radiance(small_leaf, "broadleaf", [[0.0, 0.0, -1.0]])


def test_orthographic_camera_one_texel_per_pixel(small_leaf):
    """The leaf study's real-time view covers the texture square exactly, from both sides: the rendered
    coverage is the texture's alpha mask, texel for texel, in texture layout."""
    from comparison.leaf_study import render_realtime_leaf

    from scipy.ndimage import binary_dilation, binary_erosion

    mask = small_leaf.alpha > 0.5
    inside, outside = binary_erosion(mask), ~binary_dilation(mask)
    for side_seen, sun in (("front", (0.0, 0.6, -0.8)), ("back", (0.3, 0.0, 0.95))):
        img = render_realtime_leaf(small_leaf, "broadleaf", np.asarray(sun), 24, side_seen)
        lit = img[..., 1] > 0
        assert lit[inside].all() and not lit[outside].any(), side_seen
        assert not (lit[::-1][inside].all() and not lit[::-1][outside].any())  # the layout is not symmetric
    # and left-right (the leaf outline is nearly symmetric that way): cut the left third away
    from dataclasses import replace

    albedo, back = small_leaf.albedo.copy(), small_leaf.back_albedo.copy()
    albedo[:, :8, 3] = back[:, :8, 3] = 0.0
    cut = replace(small_leaf, albedo=albedo, back_albedo=back, name="cut")
    mask = cut.alpha > 0.5
    inside, outside = binary_erosion(mask), ~binary_dilation(mask)
    for side_seen, sun in (("front", (0.0, 0.6, -0.8)), ("back", (0.3, 0.0, 0.95))):
        lit = render_realtime_leaf(cut, "broadleaf", np.asarray(sun), 24, side_seen)[..., 1] > 0
        assert lit[inside].all() and not lit[outside].any(), side_seen


def test_orthographic_projection_maps_the_window_to_ndc():
    from realtime.camera import view_projection
    from scenes.scene import Camera

    cam = Camera(position=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), width=30, height=40, ortho_size=(0.3, 0.4))
    vp = view_projection(cam, near=1.0, far=9.0)
    for x, y in ((0.15, 0.2), (-0.15, -0.2)):
        clip = vp @ np.array([x, y, 0.0, 1.0])
        np.testing.assert_allclose(clip[:2] / clip[3], [np.sign(x), np.sign(y)], atol=1e-12)
    np.testing.assert_allclose(cam.pixel_directions()[3, 7], [0.0, 0.0, -1.0])
    for bad in ((0.0, 1.0), 1.0, ("a", 1.0)):
        with pytest.raises(CanopyError, match="ortho_size"):
            Camera(ortho_size=bad).validate()
