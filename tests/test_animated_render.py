"""Animated trees in the renderer: feedback and per-pass modes draw the same frame, the frame moves
with time, and the animated positions equal the NumPy transform (realtime.animation.transform)."""

from dataclasses import replace

import numpy as np
import pytest

from realtime.animation import AnimationParams
from realtime.forward import RenderOptions, SceneRenderer, render_scene
from scenes.catalogue import get_scene
from scenes.textures import generate_leaf_textures

TEX = generate_leaf_textures(seed=1, resolution=64)


@pytest.fixture(scope="module")
def scene():
    sc = get_scene("tree-dense-ci")
    sc.cameras["near"] = replace(sc.camera("near"), width=96, height=96)
    return sc


def opts(**kw):
    base = dict(supersample=1, ao=False, animation=AnimationParams(time=2.0, wind=(0.08, 0.0, 0.0), wind_strength=1.5))
    base.update(kw)
    return RenderOptions(**base)


def test_feedback_and_per_pass_agree(scene):
    a = render_scene(scene, camera="near", textures=TEX, options=opts(animation_mode="feedback"))
    b = render_scene(scene, camera="near", textures=TEX, options=opts(animation_mode="per-pass"))
    same = np.all(np.abs(a - b) < 1e-3, axis=-1)
    assert same.mean() > 0.995


def test_animation_moves_the_tree(scene):
    static = render_scene(scene, camera="near", textures=TEX, options=RenderOptions(supersample=1, ao=False))
    moving = render_scene(scene, camera="near", textures=TEX, options=opts())
    later = render_scene(scene, camera="near", textures=TEX,
                         options=opts(animation=AnimationParams(time=4.0, wind=(0.08, 0.0, 0.0), wind_strength=1.5)))
    assert np.mean(np.any(moving != static, axis=-1)) > 0.02
    assert np.mean(np.any(later != moving, axis=-1)) > 0.02


def test_feedback_buffer_equals_numpy(scene):
    from realtime.animation.transform import animate

    r = SceneRenderer(scene, textures=TEX, options=opts())
    try:
        r.set_time(2.0)
        (a,) = [v for k, v in r.animated.items() if not r.meshes[k].is_leaf]
        anim, out, n = a.animation, a.output, a.vertex_count
        gpu = np.frombuffer(out.read(), np.float32).reshape(n, 10)[:, :3]
        mesh = r.assets[0].branches
        ref, _, _ = animate(mesh, anim.data, anim.motion, anim.params.at(2.0), leaves=False)
    finally:
        r.release()
    err = np.linalg.norm(gpu - ref, axis=1) / np.maximum(np.linalg.norm(ref, axis=1), 0.01)
    assert err.max() < 1e-4


def test_pipeline_animation_is_editable_live(scene):
    from realtime.pipeline import Pipeline, PipelineSettings

    params = AnimationParams(time=1.0, wind=(0.0, 0.0, 0.0), wind_strength=0.2)
    p = Pipeline(scene, width=96, height=96, textures=TEX, settings=PipelineSettings(),
                 render_options=RenderOptions(supersample=1, ao=False, animation=params))
    try:
        p.animation = params
        calm = p.render(scene.camera("near")).hdr()
        same = p.render(scene.camera("near")).hdr()            # the viewer's clock did not move
        params.wind = (0.15, 0.0, 0.0)                          # edited in place, as the GUI does
        p.animation = params
        windy = p.render(scene.camera("near")).hdr()
    finally:
        p.release()
    np.testing.assert_array_equal(calm, same)
    assert np.mean(np.any(windy != calm, axis=-1)) > 0.02
