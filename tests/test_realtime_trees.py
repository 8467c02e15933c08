"""The forward renderer on trees: bark against its closed form, instancing, determinism."""

from dataclasses import replace

import numpy as np
import pytest

from realtime.forward import RenderOptions, render_scene
from realtime.shadow import ShadowSettings
from scenes.catalogue import get_scene
from scenes.textures import generate_leaf_textures

TEXTURES = generate_leaf_textures(seed=1, resolution=64)


def _small(scene, camera, size=64):
    scene.cameras[camera] = replace(scene.camera(camera), width=size, height=size)
    return scene


def test_tree_renders_deterministically_with_plausible_coverage():
    scene = _small(get_scene("tree-dense-ci"), "far")
    a = render_scene(scene, camera="far", textures=TEXTURES, options=RenderOptions(supersample=1, ground=False))
    b = render_scene(scene, camera="far", textures=TEXTURES, options=RenderOptions(supersample=1, ground=False))
    np.testing.assert_array_equal(a, b)
    assert 0.02 < a[..., 3].mean() < 0.6


@pytest.mark.parametrize("bark_shader", ["lambert", "parallax"])
def test_bark_pixels_obey_lambert_bounds(bark_shader):
    """Every bark pixel lies between the closed forms of a surface facing away from the sun (sky only:
    albedo * L) and one facing it (albedo * (L + E / pi)); the near view has both. The untextured
    Lambert bark uses the albedo map's mean and reaches both bounds; the textured, normal- and
    parallax-mapped bark stays between the darkest texel's lower and the brightest texel's upper bound
    (max(n.l, 0) <= 1 and a constant sky give E_sky = pi L for any mapped normal)."""
    from scenes.scene import Sky

    scene = _small(get_scene("tree-dense-ci"), "near", 96)
    scene.sky = Sky(model="constant")  # sky irradiance pi L on every surface: closed-form bounds
    img = render_scene(scene, camera="near", textures=TEXTURES,
                       options=RenderOptions(supersample=1, draw_leaves=False, ao=False, bark_shader=bark_shader,
                                             shadows=ShadowSettings(filter="off"), ground=False))
    bark = scene.bark_texture_set().albedo.reshape(-1, 3)
    lo_albedo, hi_albedo = (np.asarray(scene.bark_reflectance()),) * 2 if bark_shader == "lambert" else \
        (bark.min(axis=0), bark.max(axis=0))
    low = lo_albedo * np.asarray(scene.sky.radiance)
    high = hi_albedo * (np.asarray(scene.sky.radiance) + np.asarray(scene.sun.irradiance) / np.pi)
    px = img[img[..., 3] == 1.0][:, :3]
    assert len(px) > 100
    assert np.all(px >= low * (1 - 1e-5)) and np.all(px <= high * (1 + 1e-5))
    if bark_shader == "lambert":
        assert np.allclose(px.min(axis=0), low, rtol=0.05) and np.allclose(px.max(axis=0), high, rtol=0.05)


def test_instances_multiply_the_drawn_geometry():
    one = _small(get_scene("grove-1"), "far")
    four = _small(get_scene("grove-2"), "far")
    a = render_scene(one, camera="far", textures=TEXTURES, options=RenderOptions(supersample=1, ground=False))
    b = render_scene(four, camera="far", textures=TEXTURES, options=RenderOptions(supersample=1, ground=False))
    assert b[..., 3].sum() > 1.5 * a[..., 3].sum()
