"""The far level of detail's octahedral impostors (realtime/lod/impostor.py, realtime/impostor_draw.py).

Checked against independent computations: the octahedral map against its closed form and inverse;
a bake of the branches alone against a brute-force NumPy rasteriser of the same triangles from the
same views; a grove drawn wholly as impostors against the full meshes (coverage, colour, the shadow it
casts on the ground); the sway against the full tree's own motion under the same wind."""

from dataclasses import replace

import numpy as np
import pytest

from realtime.lod import ImpostorSpec, LodSettings
from realtime.lod.impostor import (blend_frames, frame_basis, frame_directions, octahedral_decode,
                                   octahedral_encode)
from scenes.errors import CanopyError

#: every tree drawn as its impostor (sizes below every switch), or none (impostor off, L0 everywhere)
ALL_IMPOSTOR = LodSettings(switch_px=(1e7, 5e6, 2e6), impostor_px=1e6)


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_octahedral_map_inverts_and_puts_the_poles_and_horizon_where_the_closed_form_does():
    rng = np.random.default_rng(3)
    d = _unit(rng, 2000)
    np.testing.assert_allclose(octahedral_decode(octahedral_encode(d)), d, atol=1e-12)
    uv = rng.uniform(size=(2000, 2))
    np.testing.assert_allclose(octahedral_encode(octahedral_decode(uv)), uv, atol=1e-12)
    # closed form: zenith at the centre, the horizon on the inner diamond |u - 1/2| + |v - 1/2| = 1/2,
    # the nadir at the corners
    np.testing.assert_allclose(octahedral_encode([0.0, 1.0, 0.0]), [[0.5, 0.5]])
    np.testing.assert_allclose(octahedral_encode([1.0, 0.0, 0.0]), [[1.0, 0.5]])
    np.testing.assert_allclose(octahedral_encode([0.0, 0.0, -1.0]), [[0.5, 0.0]])
    assert np.allclose(octahedral_encode([0.0, -1.0, 0.0])[0], [1.0, 1.0])
    horizon = np.c_[np.cos(t := rng.uniform(0, 2 * np.pi, 100)), np.zeros(100), np.sin(t)]
    assert np.allclose(np.abs(octahedral_encode(horizon) - 0.5).sum(axis=1), 0.5)


def test_frames_and_blend_weights():
    dirs = frame_directions(7)
    assert dirs.shape == (7, 7, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=2), 1.0)
    np.testing.assert_allclose(dirs[3, 3], [0.0, 1.0, 0.0], atol=1e-12)   # the centre view looks down
    right, up = frame_basis(dirs.reshape(-1, 3))
    d = dirs.reshape(-1, 3)
    for a, b in ((right, up), (right, d), (up, d)):
        np.testing.assert_allclose((a * b).sum(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(right, up), d, atol=1e-12)        # right-handed: (right, up, towards the viewer)
    # at a view's own direction the blend is that view alone; nearby, the weights move continuously
    cells, w = blend_frames(dirs[2, 5], 7)
    assert w.sum() == pytest.approx(1.0)
    assert [5, 2] in cells[w > 0.999].tolist()
    rng = np.random.default_rng(0)
    for v in _unit(rng, 50):
        cells, w = blend_frames(v, 7)
        assert w.min() >= 0 and w.sum() == pytest.approx(1.0)
        v2 = v + 1e-4 * rng.normal(size=3)
        cells2, w2 = blend_frames(v2 / np.linalg.norm(v2), 7)
        if (cells == cells2).all():
            assert np.abs(w - w2).max() < 1e-2


def _raster_coverage(tris2d: np.ndarray, n: int) -> np.ndarray:
    """Brute force: which of n x n pixel centres of [-1, 1]^2 (row 0 at y = -1) lie in any triangle."""
    g = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    px, py = np.meshgrid(g, g)
    pts = np.stack([px.ravel(), py.ravel()], axis=1)
    inside = np.zeros(len(pts), bool)
    for a, b, c in tris2d:
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        sel = np.flatnonzero((pts[:, 0] >= lo[0]) & (pts[:, 0] <= hi[0]) & (pts[:, 1] >= lo[1]) & (pts[:, 1] <= hi[1]))
        if not len(sel):
            continue
        p = pts[sel]

        def edge(u, v):
            return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])

        e0, e1, e2 = edge(a, b), edge(b, c), edge(c, a)
        inside[sel] |= ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
    return inside.reshape(n, n)


def test_bake_of_the_branches_matches_a_brute_force_rasteriser():
    """Branches only (no alpha textures): each view's coverage (supersample 1: one sample per texel) is
    the set of texel centres inside the triangles projected on that view's plane, in that view's cell."""
    from realtime.forward import RenderOptions, SceneRenderer
    from realtime.lod.impostor import bake_impostor
    from scenes.catalogue import get_scene

    sc = get_scene("tree-dense-ci")
    r = SceneRenderer(sc, options=RenderOptions(ground=False, ao=False, draw_leaves=False))
    try:
        lo, hi = r.assets[0].bbox()
        c = 0.5 * (lo + hi)
        radius = float(np.linalg.norm(hi - c))
        spec = ImpostorSpec(frames=5, cell_px=48, supersample=1)
        atlas = bake_impostor(r, 0, spec, centre=c, radius=radius)
        mesh = r.assets[0].branches
    finally:
        r.release()
    dirs = frame_directions(5)
    tri = mesh.positions[mesh.indices].astype(np.float64) - c
    for i, j in ((2, 2), (4, 2), (0, 1), (3, 0)):
        right, up = frame_basis(dirs[j, i][None])
        t2 = np.stack([tri @ right[0], tri @ up[0]], axis=-1) / radius
        expected = _raster_coverage(t2, 48)
        baked = atlas.cell("albedo", i, j)[..., 3] > 0.5
        union = (expected | baked).sum()
        iou = (expected & baked).sum() / union
        assert union > 30 and iou > 0.8, (i, j, iou)   # thin twigs: rasterisation rules differ at edges
        n = atlas.cell("normal", i, j)
        covered = baked
        normals = 2.0 * n[..., :3][covered] - 1.0
        assert (normals @ dirs[j, i] > -0.05).mean() > 0.99     # turned towards the view
        depth = n[..., 3][covered]
        assert depth.min() >= 0.0 and depth.max() <= 1.0
    assert np.all(atlas.translucency[..., :3] == 0.0)          # bark transmits nothing


def _grove(width=96):
    from scenes.catalogue import grove
    from scenes.scene import Camera

    sc = grove(2)
    cams = dict(sc.cameras)
    cams["far"] = Camera(**{**cams["far"].__dict__, "width": width, "height": width})
    return replace(sc, cameras=cams)


def test_grove_as_impostors_covers_and_colours_like_the_full_meshes():
    from realtime.forward import RenderOptions, SceneRenderer, render_scene

    sc = _grove()
    cam = sc.camera("far")
    opts = dict(supersample=4, ground=False)
    r = SceneRenderer(sc, options=RenderOptions(lod=ALL_IMPOSTOR, **opts))
    try:
        r.select_lod(cam, height_px=cam.height)
        assert r.drawn_triangles == 4 * r.impostors.card_triangles      # four cards, no mesh
    finally:
        r.release()
    full = render_scene(sc, options=RenderOptions(**opts))
    imp = render_scene(sc, options=RenderOptions(lod=ALL_IMPOSTOR, **opts))
    # measured (llvmpipe, 96x96 x 4x4 samples, 2026-12-18): coverage 0.186 full, 0.156 impostors; the
    # green radiance summed over the covered pixels 145.4 full, 129.1 impostors (0.89): a 64-texel view
    # loses the thinnest twigs, and hashed alpha keeps the mean coverage of what the atlas holds
    cov_full, cov_imp = full[..., 3].mean(), imp[..., 3].mean()
    assert 0.8 * cov_full < cov_imp < 1.2 * cov_full
    green_full = (full[..., 1] * full[..., 3]).sum()
    green_imp = (imp[..., 1] * imp[..., 3]).sum()
    assert 0.8 * green_full < green_imp < 1.2 * green_full


def test_impostors_cast_their_shadows_on_the_ground():
    """The ground under the grove: the shadowed fraction with impostors (cards facing the sun in the
    shadow pass) against the full meshes'."""
    from realtime.forward import RenderOptions, render_scene

    sc = _grove(128)
    base = dict(supersample=2, ao=False)
    full = render_scene(sc, options=RenderOptions(**base))
    imp = render_scene(sc, options=RenderOptions(lod=ALL_IMPOSTOR, **base))
    no_trees = render_scene(sc, options=RenderOptions(draw_leaves=False, draw_branches=False, **base))
    ground = (no_trees[..., 3] > 0.99) & (full[..., 3] > 0.99) & (imp[..., 3] > 0.99)
    # ground pixels darker than the treeless ground by more than 20 %: in shadow
    lit = no_trees[..., 1][ground]

    def shadowed(img):
        return float((img[..., 1][ground] < 0.8 * lit).mean())

    s_full, s_imp = shadowed(full), shadowed(imp)
    # measured (llvmpipe, 128x128 x 2x2, 2026-12-18): 0.265 of 10,240 ground pixels full, 0.256 impostors
    assert s_full > 0.005
    assert 0.5 * s_full < s_imp < 2.0 * s_full


def test_impostor_sways_with_the_tree():
    """A steady wind bends the tree; the impostor's cards move with it: the coverage centroid of the
    crown moves the same way as the full tree's, by a comparable amount."""
    from realtime.animation import AnimationParams
    from realtime.forward import RenderOptions, render_scene

    sc = _grove(128)
    calm = AnimationParams(wind=(0.0, 0.0, 0.0), wind_strength=0.0, time=0.0)
    windy = AnimationParams(wind=(0.6, 0.0, 0.0), wind_strength=0.0, time=0.0)

    def centroid(img):
        a = img[..., 3]
        x = np.arange(a.shape[1])
        return float((a.sum(axis=0) * x).sum() / a.sum())

    shift = {}
    for name, lod in (("full", None), ("impostor", ALL_IMPOSTOR)):
        imgs = [render_scene(sc, options=RenderOptions(supersample=2, ao=False, ground=False, lod=lod, animation=p))
                for p in (calm, windy)]
        shift[name] = centroid(imgs[1]) - centroid(imgs[0])
    # measured (llvmpipe, 128x128, 2026-12-18): the crown's centroid moves -17.7 pixels full, -10.3 impostor
    # (the cards follow the trunk and the first-level branches, not the twigs and leaves)
    assert abs(shift["full"]) > 0.3
    assert np.sign(shift["impostor"]) == np.sign(shift["full"])
    assert 0.4 * abs(shift["full"]) < abs(shift["impostor"]) < 2.5 * abs(shift["full"])


def test_swaying_impostors_shade_every_pixel_finitely():
    """A blended normal can vanish (the four views' normals cancel at a texel): the shader then faces the
    surface to the viewer instead of normalising a zero vector. This view, time and wind produced one
    NaN pixel before (llvmpipe, 2026-12-18)."""
    from realtime.animation import AnimationParams
    from realtime.forward import RenderOptions, render_scene
    from scenes.catalogue import grove

    anim = AnimationParams(wind=(0.3, 0.0, 0.1), wind_strength=1.0, time=0.7)
    img = render_scene(grove(2), options=RenderOptions(supersample=1, lod=ALL_IMPOSTOR, animation=anim))
    assert np.isfinite(img).all()
    assert (img[..., 3] > 0).mean() > 0.01


@pytest.mark.parametrize("kw, needle", [
    (dict(impostor=ImpostorSpec(frames=1)), "frames"),
    (dict(impostor=ImpostorSpec(cell_px=4)), "cell_px"),
    (dict(impostor=ImpostorSpec(frames=32, cell_px=512)), "exceeds"),
    (dict(impostor_px=60.0), "impostor_px"),
    (dict(impostor_px=45.0), "overlap"),
    (dict(impostor="octahedral"), "ImpostorSpec"),
])
def test_bad_impostor_settings_are_one_line_errors(kw, needle):
    with pytest.raises(CanopyError, match=needle) as err:
        LodSettings(**kw).validate()
    assert "\n" not in str(err.value)


def test_set_params_rebakes_the_impostors_from_the_new_ao():
    """A changed AO bounce albedo (``ShadingParams.ao_leaf_albedo_scale``) re-bakes the far level:
    the live renderer's atlas after :meth:`set_params` equals the atlas of a renderer built with the
    new parameters, and differs from the old one."""
    from realtime.forward import RenderOptions, SceneRenderer
    from realtime.params import ShadingParams

    sc = _grove(48)
    new = ShadingParams(ao_leaf_albedo_scale=0.2)
    live = SceneRenderer(sc, options=RenderOptions(lod=ALL_IMPOSTOR, supersample=1, ground=False))
    fresh = SceneRenderer(sc, options=RenderOptions(lod=ALL_IMPOSTOR, supersample=1, ground=False, params=new))
    try:
        (a,) = live.impostors.atlases
        before = live.impostors.atlases[a].ao.copy()
        assert "ao" in live.set_params(new)
        after, expected = live.impostors.atlases[a].ao, fresh.impostors.atlases[a].ao
        assert np.abs(after - before).max() > 0.01        # less bounce light: darker far-side AO
        np.testing.assert_allclose(after, expected, atol=1e-6)
        stored = np.frombuffer(live.impostors.textures[a][3].read(), np.uint8).reshape(expected.shape)
        np.testing.assert_array_equal(stored, np.clip(np.round(expected * 255.0), 0, 255).astype(np.uint8))
    finally:
        live.release()
        fresh.release()


def test_swaying_impostors_draw_every_instance():
    """An animated impostor draw is one instanced call over the level's instances, however many
    first-level branches the card follows: a 6 x 6 grove (36 cards, more than the 32 branches a card
    can follow) under no wind covers what the static cards cover, and the renderer counts 36 cards."""
    from realtime.animation import AnimationParams
    from realtime.forward import RenderOptions, SceneRenderer, render_scene
    from scenes.catalogue import grove
    from scenes.scene import Camera

    sc = grove(6)
    cams = dict(sc.cameras)
    cams["far"] = Camera(**{**cams["far"].__dict__, "width": 96, "height": 96})
    sc = replace(sc, cameras=cams)
    still = AnimationParams(wind=(0.0, 0.0, 0.0), wind_strength=0.0, time=0.0)
    opts = dict(supersample=1, ground=False, ao=False, lod=ALL_IMPOSTOR)
    r = SceneRenderer(sc, options=RenderOptions(animation=still, **opts))
    try:
        r.select_lod(sc.camera("far"), height_px=96)
        assert r.drawn_triangles == 36 * r.impostors.card_triangles
    finally:
        r.release()
    static = render_scene(sc, options=RenderOptions(**opts))
    animated = render_scene(sc, options=RenderOptions(animation=still, **opts))
    cov_static, cov_animated = static[..., 3].mean(), animated[..., 3].mean()
    assert cov_static > 0.05
    assert abs(cov_animated - cov_static) < 0.02 * cov_static, (cov_static, cov_animated)
