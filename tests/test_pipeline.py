"""The demo pipeline: pass equivalences and the tone mapper against NumPy."""

from dataclasses import replace

import numpy as np
import pytest

from realtime.forward import RenderOptions, render_scene
from realtime.pipeline import PASSES, Pipeline, PipelineSettings
from scenes.catalogue import get_scene
from scenes.imageio import srgb_encode
from scenes.textures import generate_leaf_textures

TEX = generate_leaf_textures(seed=1, resolution=64)
SIZE = 256


@pytest.fixture(scope="module")
def tree():
    from scenes.scene import Sky

    scene = get_scene("tree-dense-ci")
    scene.sky = Sky(model="constant")  # the forward path fills a constant sky exactly like the sky pass
    scene.cameras["near"] = replace(scene.camera("near"), width=SIZE, height=SIZE)
    return scene


def test_hdr_equals_the_forward_renderer_with_and_without_depth_prepass(tree):
    expected = render_scene(tree, camera="near", textures=TEX, options=RenderOptions(supersample=1))
    for prepass in (True, False):
        p = Pipeline(tree, width=SIZE, height=SIZE, textures=TEX, settings=PipelineSettings(depth_prepass=prepass))
        try:
            hdr = p.render(tree.camera("near")).hdr()
        finally:
            p.release()
        # the sky pass fills the background with the same constant sky (no sun in view)
        np.testing.assert_allclose(hdr, expected, atol=1e-6)


def test_linear_depth_from_prepass_and_from_depth_buffer_agree(tree):
    tree = replace(tree, ground=None)     # the tree's own depths (the ground reaches the far plane)
    depths = []
    for prepass in (True, False):
        p = Pipeline(tree, width=SIZE, height=SIZE, textures=TEX, settings=PipelineSettings(depth_prepass=prepass))
        try:
            depths.append(p.render(tree.camera("near")).linear_depth())
        finally:
            p.release()
    a, b = depths
    geometry = a < 999
    assert geometry.mean() > 0.05 and np.array_equal(geometry, b < 999)
    np.testing.assert_allclose(a[geometry], b[geometry], rtol=2e-3)  # 16-bit float target


def test_the_depth_first_pass_holds_the_ground_for_the_post_passes(tree):
    """With a ground, the depth-first pass's linear depth (which the shafts' sky mask and edge AA read)
    covers the terrain as the depth-buffer path does: no ground pixel reads as sky, and the tone-mapped
    frames agree (before the fix the ground was missing from that pass: sky to the shafts)."""
    from realtime.pipeline.pipeline import SKY_DISTANCE_M

    assert tree.ground is not None
    out = []
    for prepass in (True, False):
        p = Pipeline(tree, width=SIZE, height=SIZE, textures=TEX, settings=PipelineSettings(depth_prepass=prepass))
        try:
            frame = p.render(tree.camera("near"))
            out.append((frame.linear_depth() >= 0.999 * SKY_DISTANCE_M, frame.ldr().astype(np.int16)))
        finally:
            p.release()
    (sky_a, ldr_a), (sky_b, ldr_b) = out
    assert (~sky_b).mean() > 0.3                  # the ground and the tree cover much of the view
    assert np.mean(sky_a != sky_b) < 1e-3
    diff = np.abs(ldr_a - ldr_b)
    assert diff.max() <= 2 and np.mean(np.any(diff > 0, axis=-1)) < 0.01


def test_tonemap_matches_numpy(tree):
    settings = PipelineSettings(bloom=False, shafts=False, edge_aa=False, adaptation=False, key=0.18, white=3.0,
                                saturation=0.8)
    p = Pipeline(tree, width=SIZE, height=SIZE, textures=TEX, settings=settings)
    try:
        frame = p.render(tree.camera("near"))
        hdr, ldr = frame.hdr()[..., :3].astype(np.float64), frame.ldr()
        timings = frame.timings_ms
    finally:
        p.release()
    # the first level takes log luminance of four bilinear taps, each the mean of a 2x2 block
    # (thesis Fig. 6.4); later levels are exact 4x4 means, since 256 = 4^4
    blocks = hdr.reshape(SIZE // 2, 2, SIZE // 2, 2, 3).mean(axis=(1, 3))
    avg = np.exp(np.mean(np.log(1e-4 + blocks @ np.array([0.2126, 0.7152, 0.0722]))))
    c = hdr * settings.key / avg
    L = np.maximum(c @ np.array([0.2126, 0.7152, 0.0722]), 1e-8)
    Ld = L * (1 + L / settings.white ** 2) / (1 + L)
    expected = (np.maximum(c / L[..., None], 0) ** settings.saturation) * Ld[..., None]
    expected = np.round(srgb_encode(expected) * 255)
    assert np.max(np.abs(ldr.astype(np.float64) - expected)) <= 2
    assert set(PASSES) <= set(timings) and all(v >= 0 for v in timings.values())


def test_adaptation_follows_exponentially(tree):
    dark = replace(tree.camera("near"))
    p = Pipeline(tree, width=64, height=64, textures=TEX, settings=PipelineSettings(adaptation_tau_s=1.0))
    try:
        p.render(dark, dt=0.1)
        first = float(np.frombuffer(p.adapted[p._adapt_index].read(), np.float32)[0])
        far = tree.camera("far")
        p.render(far, dt=0.5)
        second = float(np.frombuffer(p.adapted[p._adapt_index].read(), np.float32)[0])
        p.settings.adaptation = False
        p.render(far, dt=0.5)
        target = float(np.frombuffer(p.adapted[p._adapt_index].read(), np.float32)[0])
    finally:
        p.release()
    blend = 1 - np.exp(-0.5 / 1.0)
    assert second == pytest.approx(first + (target - first) * blend, rel=1e-4)


def test_edge_aa_and_bloom_touch_only_their_pixels(tree):
    base = PipelineSettings(bloom=False, shafts=False, edge_aa=False)
    out = {}
    for name, s in (("base", base), ("aa", replace(base, edge_aa=True)), ("bloom", replace(base, bloom=True, bloom_cutoff=0.1))):
        p = Pipeline(tree, width=128, height=128, textures=TEX, settings=s)
        try:
            f = p.render(tree.camera("near"))
            out[name], depth = f.ldr().astype(int), f.linear_depth()
        finally:
            p.release()
    changed = np.any(out["aa"] != out["base"], axis=-1)
    assert 0 < changed.mean() < 0.6
    # only where the depth jumps within the 3x3 neighbourhood
    from scipy import ndimage
    rel = (ndimage.maximum_filter(depth, 3) - ndimage.minimum_filter(depth, 3)) / ndimage.minimum_filter(depth, 3)
    assert np.all(rel[changed] > 0.1 * 0.999)
    assert np.all(out["bloom"] >= out["base"] - 1) and np.any(out["bloom"] > out["base"] + 2)


def test_bloom_blur_conserves_energy():
    """The 9x9 Gaussian is normalised: blurring the quarter-resolution bloom source keeps its total
    (the only bright source is the sun disk in the middle of the frame, away from the borders)."""
    from scenes.scene import Camera

    scene = get_scene("leaf")
    sun = scene.sun.unit_direction()
    cam = Camera(position=(0.0, 0.0, 0.0), target=tuple(sun), up=(0.0, 1.0, 0.0), fov_y_deg=10.0, width=128, height=128)
    p = Pipeline(scene, width=128, height=128, textures=TEX,
                 settings=PipelineSettings(shafts=False, edge_aa=False, adaptation=False, bloom_cutoff=50.0))
    try:
        p.render(cam)
        half = np.frombuffer(p.bloom_half.read(), np.float16).reshape(64, 64, 4)[..., :3].astype(np.float64)
        blurred = np.frombuffer(p.bloom_a.read(), np.float16).reshape(32, 32, 4)[..., :3].astype(np.float64)
    finally:
        p.release()
    assert half.sum() > 0
    # the 4x4-box downsample quarters the pixel count: sum(quarter) = sum(half) / 4, kept by the blur
    np.testing.assert_allclose(blurred.sum(axis=(0, 1)), half.sum(axis=(0, 1)) / 4.0, rtol=0.02)
