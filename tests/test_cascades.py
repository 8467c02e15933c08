"""Cascaded shadow maps (realtime/shadow.py, lib/shadow.glsl) against independent computations.

* the split depths against the two closed forms the practical split scheme mixes (Zhang et al. 2006):
  equal differences (uniform), equal ratios (logarithmic), and their mean for lambda = 1/2;
* containment, by brute force: points sampled in each slice of the view frustum project inside that
  cascade's clip cube, and every caster of the scene lies inside its depth range;
* stability: a camera moved by a fraction of a texel moves the cascade by whole texels (the grid of
  texels stays put) and a camera turned in place keeps every cascade's size;
* renders on llvmpipe of a small forest from a walker's camera: near the camera the cascaded shadow is
  closer to a sharp reference than the 2048 single map; far from it, no worse;
* the "auto" rule (forests cascade, one tree and the grove keep the single map) and bad settings.

That one cascade is the single map of before, image for image, is the golden tests' job
(tests/test_goldens.py runs tree-dense-ci with the default, "auto", settings).
"""

from dataclasses import replace

import numpy as np
import pytest

from realtime.shadow import (FOREST_CASCADES, ShadowSettings, cascade_splits, cascades_for, fit_cascades,
                             fit_sun_projection, parse_cascades, slice_corners, slice_sphere)
from scenes.errors import CanopyError
from scenes.scene import Camera

SUN = np.array([0.45, 0.75, 0.35]) / np.linalg.norm([0.45, 0.75, 0.35])


def forest_points(rng, side=60.0, height=15.0, n=200):
    """Boxes of trees spread over a square (their corners), as a forest's shadow points."""
    base = np.c_[rng.uniform(-side / 2, side / 2, n), np.zeros(n), rng.uniform(-side / 2, side / 2, n)]
    corners = []
    for dx in (-2.0, 2.0):
        for dy in (0.0, height):
            for dz in (-2.0, 2.0):
                corners.append(base + [dx, dy, dz])
    return np.vstack(corners)


def walker(position=(0.0, 1.8, 25.0), yaw_deg=0.0, pitch_deg=-8.0, width=160, height=90):
    yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
    d = np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), -np.cos(yaw) * np.cos(pitch)])
    return Camera(position=tuple(position), target=tuple(np.add(position, 10.0 * d)), fov_y_deg=60.0, width=width,
                  height=height)


@pytest.mark.parametrize("near,far,count", [(0.1, 100.0, 4), (0.5, 40.0, 3), (2.0, 3.0, 2)])
def test_splits_follow_the_closed_forms(near, far, count):
    uniform = cascade_splits(near, far, count=count, lam=0.0)
    log = cascade_splits(near, far, count=count, lam=1.0)
    assert uniform[0] == near and uniform[-1] == far and log[0] == near and log[-1] == far
    np.testing.assert_allclose(np.diff(uniform), (far - near) / count, rtol=1e-12)          # equal steps
    np.testing.assert_allclose(log[1:] / log[:-1], (far / near) ** (1.0 / count), rtol=1e-12)   # equal ratios
    np.testing.assert_allclose(cascade_splits(near, far, count=count, lam=0.5), 0.5 * (uniform + log), rtol=1e-12)
    mixed = cascade_splits(near, far, count=count, lam=0.75)
    assert np.all(np.diff(mixed) > 0) and np.all(log <= mixed + 1e-12) and np.all(mixed <= uniform + 1e-12)
    assert cascade_splits(near, far, count=1, lam=0.3).tolist() == [near, far]


def test_slice_sphere_holds_the_slice_and_is_smallest_on_its_axis():
    cam = walker()
    for near, far in ((0.1, 3.0), (3.0, 20.0), (20.0, 90.0)):
        centre, r = slice_sphere(cam, near, far)
        corners = slice_corners(cam, near, far)
        d = np.linalg.norm(corners - centre, axis=1)
        assert d.max() <= r * (1 + 1e-12)
        # brute force along the view axis: no centre there gives a smaller enclosing radius
        eye, fwd = np.asarray(cam.position), np.subtract(cam.target, cam.position) / 10.0
        zs = np.linspace(near, far, 2001)
        best = min(np.linalg.norm(corners - (eye + z * fwd), axis=1).max() for z in zs)
        assert r <= best * (1 + 1e-6)


def _slice_samples(rng, cam, near, far, n=4000):
    """Points of the frustum slice [near, far]: uniform view depth and image position."""
    eye = np.asarray(cam.position, float)
    f = np.subtract(cam.target, cam.position)
    f = f / np.linalg.norm(f)
    right = np.cross(f, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    depth = rng.uniform(near, far, n)
    th = np.tan(np.radians(cam.fov_y_deg) / 2)
    x, y = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    x[:8], y[:8] = np.repeat([-1, 1], 4), np.tile([-1, 1], 4)        # the corners themselves
    depth[:8] = np.where(np.arange(8) % 2 == 0, near, far)
    return eye + depth[:, None] * (f + x[:, None] * th * cam.width / cam.height * right + y[:, None] * th * up)


def test_every_slice_point_projects_inside_its_cascade():
    rng = np.random.default_rng(17)
    pts = forest_points(rng)
    cam = walker()
    near, far = 0.1, 500.0
    cascades = fit_cascades(pts, SUN, cam, near, far, count=4, lam=0.75, size=2048)
    assert len(cascades) == 4
    assert [c.fitted for c in cascades[:3]] == ["slice"] * 3    # the near ones fitted to their slices
    fwd = np.subtract(cam.target, cam.position) / 10.0
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    reach = float(((box - np.asarray(cam.position)) @ fwd).max())     # the casters' box's farthest depth
    assert reach >= float(((pts - np.asarray(cam.position)) @ fwd).max())
    assert cascades[-1].far_depth == pytest.approx(min(far, reach))   # no slice past the last shadow
    scene_fit = fit_sun_projection(pts, SUN)
    for c in cascades:
        hom = np.c_[pts, np.ones(len(pts))] @ c.view_proj.T
        assert np.all(hom[:, 2] / hom[:, 3] >= -1.0)       # every caster lies on the sun's side of the far plane
        if c.fitted == "scene":
            np.testing.assert_array_equal(c.view_proj, scene_fit[0])   # the single map, as the scene has it
            continue
        p = _slice_samples(rng, cam, c.near_depth, c.far_depth)
        clip = np.c_[p, np.ones(len(p))] @ c.view_proj.T
        ndc = clip[:, :3] / clip[:, 3:]
        assert np.all(np.abs(ndc) <= 1.0), f"slice [{c.near_depth:.2f}, {c.far_depth:.2f}] leaves its cascade"
        # the texel is the snapped sphere's diameter over the map's texels
        assert c.texel_m * 2048 >= 2 * slice_sphere(cam, c.near_depth, c.far_depth)[1]


def _texel_of(c, point, size=2048):
    """``point``'s position in ``c``'s map, in texels."""
    clip = c.view_proj @ np.r_[point, 1.0]
    return (clip[:2] / clip[3] * 0.5 + 0.5) * size


def test_sub_texel_moves_keep_the_texel_grid_and_turns_keep_the_size():
    rng = np.random.default_rng(3)
    pts = forest_points(rng)
    cam = walker()
    base = fit_cascades(pts, SUN, cam, 0.1, 500.0, count=3, lam=0.75, size=2048)
    assert [c.fitted for c in base[:2]] == ["slice", "slice"]
    probe = np.array([1.234, 0.5, -3.21])           # any fixed world point: where the texel grid lies
    texel = base[0].texel_m
    for step in rng.uniform(-0.45, 0.45, (6, 3)) * texel:
        moved = replace(cam, position=tuple(np.add(cam.position, step)), target=tuple(np.add(cam.target, step)))
        new = fit_cascades(pts, SUN, moved, 0.1, 500.0, count=3, lam=0.75, size=2048)
        for a, b in zip(base, new):
            if a.fitted != "slice":
                continue
            assert b.texel_m == a.texel_m                  # the same size: the quantised sphere
            shift = _texel_of(b, probe) - _texel_of(a, probe)
            np.testing.assert_allclose(shift, np.round(shift), atol=1e-6)   # whole texels only
    for yaw, pitch in ((25.0, -8.0), (-70.0, 5.0), (160.0, -30.0)):
        turned = fit_cascades(pts, SUN, walker(yaw_deg=yaw, pitch_deg=pitch), 0.1, 500.0, count=3, lam=0.75, size=2048)
        for a, b in zip(base, turned):
            if a.fitted == b.fitted == "slice" and (a.near_depth, a.far_depth) == (b.near_depth, b.far_depth):
                assert b.texel_m == a.texel_m


def test_bad_settings_raise_one_line_errors():
    for bad in (dict(cascades=0), dict(cascades=5), dict(cascades="two"), dict(cascades=True), dict(cascades=2.5),
                dict(cascade_split=-0.1), dict(cascade_split=1.5), dict(cascade_split=float("nan")),
                dict(cascade_blend=0.6), dict(cascade_blend=-1.0)):
        with pytest.raises(CanopyError) as e:
            ShadowSettings(**bad).validate()
        assert "\n" not in str(e.value)
    for text in ("0", "5", "x", "-1", "2.0"):
        with pytest.raises(CanopyError):
            parse_cascades(text)
    assert parse_cascades("auto") == "auto" and parse_cascades(" 3 ") == 3
    with pytest.raises(CanopyError):
        cascade_splits(0.0, 10.0, count=3, lam=0.5)


def test_auto_cascades_forests_only():
    from scenes.catalogue import get_scene

    auto = ShadowSettings()
    assert cascades_for(get_scene("forest-5"), auto) == FOREST_CASCADES
    assert cascades_for(get_scene("grove"), auto) == 1
    assert cascades_for(get_scene("tree-dense-ci"), auto) == 1
    assert cascades_for(get_scene("forest-5"), ShadowSettings(cascades=1)) == 1
    assert cascades_for(get_scene("grove"), ShadowSettings(cascades=2)) == 2


# --- renders (llvmpipe) -------------------------------------------------------------------------------
W, H, SS = 128, 96, 2


def _render(scene, cam, shadows, *, ground=True, focus=None):
    """H x W x 4 linear radiance (sun only: sky off, AO off) and the renderer's cascades; ``focus``:
    world points the single map is fitted to instead of the scene's."""
    from realtime.forward import RenderOptions, SceneRenderer

    r = SceneRenderer(scene, options=RenderOptions(supersample=SS, ao=False, sky=False, shadows=shadows, ground=ground))
    ctx = r.ctx
    big = replace(cam, width=W * SS, height=H * SS)
    color = ctx.texture((W * SS, H * SS), 4, dtype="f4")
    depth = ctx.depth_renderbuffer((W * SS, H * SS))
    fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    try:
        r.begin_frame(big, height_px=H)
        if focus is not None:
            r.shadow_points = lambda: focus
        r.render_shadows()
        fbo.use()
        ctx.viewport = (0, 0, W * SS, H * SS)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        r.draw(big)
        img = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(H * SS, W * SS, 4)[::-1]
        cascades, near = list(r.shadow.cascades), r.view_projection(big)[1]
    finally:
        for x in (fbo, depth, color):
            x.release()
        r.release()
    return img.reshape(H, SS, W, SS, 4).mean(axis=(1, 3)), cascades, near


@pytest.fixture(scope="module")
def forest_walk():
    """forest-30 from a walker 2 m up, looking 15 degrees down: sun visibility per ground pixel for the
    2048 single map, the 4096 single map, 3 cascades of 2048, and a 4096 single map fitted to the
    near slices only (the sharp reference near the camera)."""
    from scenes.catalogue import get_scene
    from scenes.ground import ground_height

    sc = get_scene("forest-30")
    c0 = sc.camera("fly-inside")
    pos = np.asarray(c0.position, float)
    f = np.subtract(c0.target, c0.position)
    f[1] = 0.0
    f /= np.linalg.norm(f)
    fwd = np.r_[f[0] * np.cos(np.radians(15)), -np.sin(np.radians(15)), f[2] * np.cos(np.radians(15))]
    cam = Camera(position=tuple(pos), target=tuple(pos + 10 * fwd), fov_y_deg=60.0, width=W, height=H)
    off, _, _ = _render(sc, cam, ShadowSettings(filter="off"))
    bare, _, _ = _render(sc, cam, ShadowSettings(filter="off"), ground=False)
    csm, cascades, near = _render(sc, cam, ShadowSettings(cascades=3))
    split = cascades[1].far_depth                     # the first two cascades: "near the camera"
    corners = slice_corners(cam, near, split)
    focus = np.vstack([corners, corners + 100.0 * np.asarray(sc.sun.unit_direction())])   # and the casters sunwards
    csm4, cascades4, _ = _render(sc, cam, ShadowSettings(cascades=4))
    out = {"csm": csm, "csm4": csm4, "single2048": _render(sc, cam, ShadowSettings(cascades=1))[0],
           "single4096": _render(sc, cam, ShadowSettings(cascades=1, size=4096))[0],
           "focused4096": _render(sc, cam, ShadowSettings(cascades=1, size=4096), focus=focus)[0]}
    # ground pixels: covered with the ground, empty without it (no tree in front)
    ground = (off[..., 3] > 0.999) & (bare[..., 3] < 1e-3)
    d = cam.pixel_directions()
    y0 = float(ground_height(sc.ground, pos[0], pos[2]))
    depth = (y0 - pos[1]) / d[..., 1] * (d @ fwd)     # view depth of the ground plane under the camera
    lit = np.maximum(off[..., :3].sum(-1), 1e-9)
    vis = {k: img[..., :3].sum(-1) / lit for k, img in out.items()}
    return {"vis": vis, "ground": ground, "depth": depth, "split": split, "cascades": cascades,
            "cascades4": cascades4}


def test_cascades_sharpen_the_shadow_near_the_camera(forest_walk):
    """Sun visibility on the ground within the first two cascades (view depth < the second split),
    against a 4096 map fitted to those slices alone (2-4x finer texels than the near cascades, 8-20x
    finer than the 2048 map of the whole forest). The filter's footprint is a fixed number of texels
    (``poisson_radius``), so the error against the sharp reference measures the penumbra's width: the
    cascades must at least halve the single map's mean squared visibility error (measured: 10x,
    0.0014 against 0.0141)."""
    fw = forest_walk
    assert [c.fitted for c in fw["cascades"]][:2] == ["slice", "slice"]
    near = fw["ground"] & (fw["depth"] > 0) & (fw["depth"] < fw["split"])
    assert near.sum() > 2000
    ref = fw["vis"]["focused4096"][near]
    err = {k: float(np.mean((fw["vis"][k][near] - ref) ** 2)) for k in ("csm", "single2048")}
    assert err["csm"] < 0.5 * err["single2048"], err


def test_cascades_keep_the_far_shadow(forest_walk):
    """The fraction of ground in shadow beyond the second split of 3 cascades, against the 4096 map of
    the whole forest: 3 cascades (there: the last one, for this camera the forest's own map) and 4
    cascades (there: a third fitted to its slice, then the forest's map) come at least as close as the
    2048 single map (1e-3 of slack for the cross-fade band). A caster range or a shadow reach cut too
    short would lose far shadows and fail this."""
    fw = forest_walk
    assert [c.fitted for c in fw["cascades4"]] == ["slice", "slice", "slice", "scene"]
    far = fw["ground"] & (fw["depth"] > fw["split"])
    assert far.sum() > 500
    frac = {k: float(np.mean(1.0 - fw["vis"][k][far])) for k in ("csm", "csm4", "single2048", "single4096")}
    assert 0.05 < frac["single4096"] < 0.95, frac     # a view with shadows and light in it
    for k in ("csm", "csm4"):
        assert abs(frac[k] - frac["single4096"]) <= abs(frac["single2048"] - frac["single4096"]) + 1e-3, frac


def test_cascades_need_the_frames_camera():
    from realtime.forward import RenderOptions, SceneRenderer
    from scenes.catalogue import get_scene

    r = SceneRenderer(get_scene("forest-3"), options=RenderOptions(supersample=1, ao=False))
    try:
        assert r.shadow.cascade_count == FOREST_CASCADES
        with pytest.raises(CanopyError, match="begin_frame"):
            r.render_shadows()
    finally:
        r.release()


def test_live_changes_reallocate_the_atlas():
    """What the viewer's shadow panel does: new settings on a live renderer take effect at the next
    shadow pass, which re-allocates the atlas (2 x 2 tiles for 3 cascades) and, for VSM, its moments."""
    from realtime.forward import RenderOptions, SceneRenderer
    from scenes.catalogue import get_scene

    sc = get_scene("forest-3")
    r = SceneRenderer(sc, options=RenderOptions(supersample=1, ao=False, shadows=ShadowSettings(size=1024, cascades=1)))
    try:
        cam = replace(sc.camera("fly-inside"), width=64, height=48)
        r.begin_frame(cam, height_px=48)
        r.render_shadows()
        assert r.shadow.depth.size == (1024, 1024) and r.shadow.cascades == [] and r.shadow.moments is None
        r.shadow.settings = replace(r.shadow.settings, cascades=3, filter="vsm").validate()
        r.render_shadows()
        assert r.shadow.depth.size == (2048, 2048) and len(r.shadow.cascades) == 3
        assert r.shadow.moments.size == (2048, 2048)
        r.shadow.settings = replace(r.shadow.settings, cascades=2, filter="pcf").validate()
        r.render_shadows()
        assert r.shadow.depth.size == (2048, 1024) and len(r.shadow.cascades) == 2
    finally:
        r.release()


def test_each_cascade_draws_only_the_casters_that_reach_its_tile():
    """forest-30 with levels of detail and 3 cascades from the walker's camera: each cascade's casters
    (the count every level mesh draws there) hold every instance whose world bounding box reaches into
    the cascade's tile (brute force over the 8 corners in the cascade's clip x, y), and the near cascade
    draws fewer than all of them; the single map draws them all."""
    from realtime.forward import RenderOptions, SceneRenderer
    from realtime.lod import LodSettings
    from scenes.catalogue import get_scene

    sc = get_scene("forest-30")
    c0 = sc.camera("fly-inside")
    cam = Camera(position=c0.position, target=c0.target, fov_y_deg=60.0, width=96, height=72)
    for cascades in (3, 1):
        # geometric levels only, so that every caster is a mesh the count can be read from (the impostor
        # level's casters are culled by the same selection)
        r = SceneRenderer(sc, options=RenderOptions(supersample=1, ao=False, lod=LodSettings(impostor=None),
                                                    shadows=ShadowSettings(cascades=cascades)))
        try:
            r.begin_frame(cam, height_px=cam.height)
            r.render_shadows()
            leaf_meshes = [k for k, d in enumerate(r.meshes) if d.is_leaf]   # one leaf mesh per level
            per_asset = {}
            for a_index, asset in enumerate(r.assets):
                if a_index in r.lods:
                    per_asset[a_index] = asset.instance_corners()
            total = sum(len(c) for c in per_asset.values())
            if cascades == 1:
                assert not r.shadow.cascades
                drawn = sum(r.instances(k, shadow=True)[1] for k in leaf_meshes)
                assert drawn >= total
                continue
            assert len(r.shadow.cascades) == 3
            for c, cascade in enumerate(r.shadow.cascades):
                m = cascade.view_proj
                drawn = 0
                expected = 0
                for a_index, corners in per_asset.items():
                    clip = corners @ m[:2, :3].T + m[:2, 3]
                    reaches = np.all((clip.min(axis=1) <= 1.0) & (clip.max(axis=1) >= -1.0), axis=1)
                    expected += int(reaches.sum())
                    # every instance casts from exactly one level outside a fade band, two inside one
                    drawn_levels = [r.instances(k, shadow=True, cascade=c)[1] for k in leaf_meshes
                                    if r.meshes[k].asset_index == a_index]
                    drawn += sum(drawn_levels)
                assert drawn >= expected or expected == 0, (c, drawn, expected)
                if c == 0:
                    assert drawn < total, (drawn, total)
        finally:
            r.release()
