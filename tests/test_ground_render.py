"""The ground in both renderers: the real-time ground against the Lambert closed form, a leaf's shadow
on it, the tree bake's ground AO on it, and the reference rendering the same ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from realtime.forward import RenderOptions, render_scene
from scenes.bark import BarkTextureSet
from scenes.ground import GroundSpec
from scenes.scene import Camera, LeafQuad, Scene, Sky, Sun
from tests.helpers import uniform_textures

RHO = np.array([0.12, 0.2, 0.08])
SUN = np.array([0.3, 0.8, 0.2]) / np.linalg.norm([0.3, 0.8, 0.2])
E_SUN = np.array([3.0, 2.85, 2.6])
L_SKY = np.array([0.12, 0.16, 0.24])
HEIGHT = 2.0


def flat_ground(n: int = 8) -> BarkTextureSet:
    normal = np.zeros((n, n, 3), np.float32)
    normal[..., 2] = 1.0
    return BarkTextureSet(albedo=np.broadcast_to(RHO.astype(np.float32), (n, n, 3)).copy(), normal=normal,
                          height=np.full((n, n), 0.5, np.float32), depth_mm=20.0, tile_mm=2000.0, name="flat")


def leaf_over_ground(size: int = 64) -> Scene:
    """A 0.6 m square leaf 2 m above a 20 m ground, seen straight down by an orthographic camera."""
    leaf = LeafQuad(petiole=(0.0, HEIGHT, 0.3), axis=(0.0, 0.0, -1.0), normal=(0.0, 1.0, 0.0), width=0.6, length=0.6)
    cam = Camera(position=(0.0, 30.0, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), width=size, height=size,
                 ortho_size=(8.0, 8.0))
    return Scene(name="leaf-over-ground", cameras={"down": cam}, default_camera="down",
                 sun=Sun(direction=tuple(SUN), irradiance=tuple(E_SUN)), sky=Sky(model="constant", radiance=tuple(L_SKY)),
                 leaves=[leaf], ground=GroundSpec(size=20.0, cells=8)).validate()


def _pixel(scene, world_xz):
    """Row, column of the pixel centre nearest to the ground point (x, z) for the down camera."""
    cam = scene.camera()
    w, h = cam.ortho_size
    col = int((world_xz[0] + 0.5 * w) / w * cam.width)
    row = int((world_xz[1] + 0.5 * h) / h * cam.height)      # up = -z: row 0 at z = -h/2
    return row, col


def test_lit_ground_is_lambert_and_the_leaf_shadow_falls_on_it():
    scene = leaf_over_ground()
    img = render_scene(scene, textures=uniform_textures(), ground_textures=flat_ground(),
                       options=RenderOptions(supersample=2, ao=False))
    lit = RHO / math.pi * E_SUN * SUN[1] + RHO * L_SKY       # constant sky: E_sky = pi L on the ground
    for xz in ((3.0, 3.0), (-3.0, 2.5), (3.0, -3.0)):
        r, c = _pixel(scene, xz)
        np.testing.assert_allclose(img[r, c, :3], lit, rtol=2e-3)
    # the shadow of the leaf centre: the ray towards the sun from the ground meets the leaf
    centre = np.array([0.0, HEIGHT, 0.0])
    shadow = centre - SUN * (HEIGHT / SUN[1])
    r, c = _pixel(scene, (shadow[0], shadow[2]))
    np.testing.assert_allclose(img[r, c, :3], RHO * L_SKY, rtol=0.02)        # the sun gone, the sky left
    off = render_scene(scene, textures=uniform_textures(), ground_textures=flat_ground(),
                       options=RenderOptions(supersample=2, ao=False, ground=False))
    assert off[r, c, 3] == 0.0 and img[r, c, 3] == 1.0        # without the ground: the sky shows there


def test_ground_ao_from_the_tree_bake_darkens_the_ground_under_the_crown():
    from scenes.catalogue import get_scene

    scene = get_scene("tree-dense-ci")
    from realtime.forward import SceneRenderer

    r = SceneRenderer(scene, options=RenderOptions(supersample=1))
    try:
        ao = r.ground.ao
        p = r.ground.mesh.positions
        d = np.linalg.norm(p[:, [0, 2]], axis=1)
        assert ao[d < 1.0].mean() < 0.9 and ao[d > 20.0].min() > 0.99
    finally:
        r.release()


def test_reference_renders_the_same_ground(mitsuba_variant):
    from reference.render import render_reference

    scene = leaf_over_ground(size=32)
    ref = render_reference(scene, spp=64, passes=2, textures=uniform_textures(), max_depth=2,
                           ground_textures=flat_ground())
    rt = render_scene(scene, textures=uniform_textures(), ground_textures=flat_ground(),
                      options=RenderOptions(supersample=2, ao=False))
    r, c = _pixel(scene, (3.0, 3.0))
    # direct light only (max_depth 2): sun plus the constant sky on the ground, as the real-time term
    np.testing.assert_allclose(ref.mean[r - 1:r + 2, c - 1:c + 2, :3].mean(axis=(0, 1)), rt[r, c, :3], rtol=0.03)
    assert ref.mean[..., 3].min() > 0.999                 # the ground covers every pixel
