"""Levels of detail drawn by the real-time renderer: with every instance at L0 the image is the full
renderer's, bit for bit (static and animated); forced to the coarsest level it draws that level's
triangles, covers about the same pixels and keeps the frame's brightness close."""

import numpy as np

from realtime.animation import AnimationParams
from realtime.forward import RenderOptions, SceneRenderer, render_scene
from realtime.lod import LodSettings
from scenes.catalogue import grove
from scenes.scene import Camera

FULL = LodSettings(switch_px=(1.0, 0.5, 0.2), shadow_offset=0, impostor=None)   # every tree larger than a pixel: L0
COARSEST = LodSettings(switch_px=(1e6, 5e5, 2e5), impostor=None)        # every tree smaller: L3 (no impostor)


def _scene():
    sc = grove(2)
    cams = dict(sc.cameras)
    cams["far"] = Camera(**{**cams["far"].__dict__, "width": 96, "height": 96})
    from dataclasses import replace

    return replace(sc, cameras=cams)


def test_all_at_l0_is_the_full_render():
    sc = _scene()
    a = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False))
    b = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False, lod=FULL))
    np.testing.assert_array_equal(a, b)
    anim = AnimationParams(wind=(0.05, 0.0, 0.02), wind_strength=1.0, time=1.3)
    a = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False, animation=anim))
    b = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False, animation=anim, lod=FULL))
    np.testing.assert_array_equal(a, b)


def test_coarsest_level_draws_its_triangles_and_covers_the_same_crowns():
    sc = _scene()
    cam = sc.camera("far")
    r = SceneRenderer(sc, options=RenderOptions(supersample=1, ao=False, ground=False, lod=COARSEST))
    try:
        r.select_lod(cam, height_px=cam.height)
        levels = r.lods[0].levels
        assert r.drawn_triangles == levels[-1].triangles * 4
        assert levels[-1].triangles < 0.25 * levels[0].triangles
    finally:
        r.release()
    full = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False))
    coarse = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False, lod=COARSEST))
    # measured (llvmpipe, 96x96, this grove): coverage 0.110 at L0, 0.121 / 0.140 / 0.168 at L1 / L2 / L3,
    # mean green 0.1048 at L0, 0.1031 / 0.1019 / 0.1003: the area is preserved, but a tenth of the leaves
    # at 3.2 x their size overlap each other less, so they cover more of the crown (the lod section of
    # the suites measures what that costs against the full tree)
    cov_full, cov_coarse = (full[..., 3] > 0).mean(), (coarse[..., 3] > 0).mean()
    assert cov_full < cov_coarse < 1.7 * cov_full
    lum_full, lum_coarse = full[..., 1].mean(), coarse[..., 1].mean()
    assert abs(lum_coarse - lum_full) < 0.1 * lum_full


def test_contrast_correction_lowers_the_leaf_colour_spread():
    """At L3 (a tenth of the leaves) the contrast correction pulls the leaf colours towards their mean by
    sqrt(u) ~ 0.3: the spread of the covered pixels' chromaticity drops, the mean stays."""
    sc = _scene()
    imgs = {}
    for cc in (True, False):
        lod = LodSettings(switch_px=(1e6, 5e5, 2e5), contrast_correction=cc, impostor=None)
        imgs[cc] = render_scene(sc, options=RenderOptions(supersample=1, ao=False, ground=False, lod=lod, draw_branches=False))
    spread = {}
    for cc, img in imgs.items():
        covered = img[..., 3] > 0.99
        chroma = img[..., 1][covered] / np.maximum(img[..., :3][covered].sum(axis=1), 1e-6)
        spread[cc] = chroma.std()
    assert spread[True] < 0.95 * spread[False]
    np.testing.assert_allclose(imgs[True][..., 3], imgs[False][..., 3])   # same leaves, same coverage


def test_lod_scale_moves_every_switch_and_coarsens_the_selection():
    """``LodSettings.scaled`` (``--lod-scale``): every switch size times the factor, so from the same
    camera each tree's level (fine level plus its cross-fade) never gets finer as the factor grows, and
    the largest factor draws fewer triangles than full detail (a tree inside a fade band draws both of
    its levels, so the count alone need not fall at every step)."""
    import pytest

    from scenes.errors import CanopyError

    base = LodSettings(impostor=None)
    k4 = base.scaled(4.0)
    assert k4.switch_px == tuple(4.0 * x for x in base.switch_px) and k4.impostor_px == 4.0 * base.impostor_px
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "2"):
        with pytest.raises(CanopyError, match="level-of-detail scale"):
            base.scaled(bad)
    sc = _scene()
    cam = sc.camera("far")
    levels, triangles = [], []
    for k in (0.25, 1.0, 4.0, 16.0, 64.0):
        r = SceneRenderer(sc, options=RenderOptions(supersample=1, ao=False, ground=False, lod=base.scaled(k)))
        try:
            r.select_lod(cam, height_px=1080)
            (lods,) = r.lods.values()
            levels.append(lods.selection.fine + lods.selection.fade)
            triangles.append(r.drawn_triangles)
        finally:
            r.release()
    for a, b in zip(levels, levels[1:]):
        assert np.all(b >= a), levels
    assert levels[0].max() == 0.0 and levels[-1].min() > 0.0
    assert triangles[-1] < triangles[0], triangles
