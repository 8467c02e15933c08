"""Levels of detail (realtime.lod): total leaf area against the closed form, seeded determinism,
nested subsets, valid hierarchy indices, the per-vertex data carried over, and the level choice
(projected size in closed form, hysteresis, a cross-fade continuous in the size)."""

import numpy as np
import pytest

from realtime.lod import (DEFAULT_LODS, LodSelector, LodSpec, fade_weights, leaf_area, lod_chain, projected_size_px,
                          select_levels, simplify_tree)
from scenes.assets import TreeAsset, load_tree
from scenes.errors import CanopyError
from scenes.mesh import Mesh


def _quad_leaves(widths, lengths, *, seed=3):
    """Rectangular leaves w x l (two triangles each) at random places."""
    rng = np.random.default_rng(seed)
    pos, idx, lid = [], [], []
    for i, (w, ln) in enumerate(zip(widths, lengths)):
        o = rng.uniform(-5, 5, 3)
        quad = o + np.array([[-w / 2, 0, 0], [w / 2, 0, 0], [w / 2, ln, 0], [-w / 2, ln, 0]])
        idx += [[4 * i, 4 * i + 1, 4 * i + 2], [4 * i, 4 * i + 2, 4 * i + 3]]
        pos.append(quad)
        lid += [i] * 4
    pos = np.concatenate(pos)
    n = len(pos)
    leaves = Mesh(positions=pos, normals=np.tile([0, 0, 1.0], (n, 1)), uvs=np.zeros((n, 2)), indices=np.array(idx),
                  leaf_id=np.array(lid), branch_id=np.zeros(n, int), level=np.full(n, -1))
    empty = Mesh(positions=np.zeros((0, 3)), normals=np.zeros((0, 3)), uvs=np.zeros((0, 2)), indices=np.zeros((0, 3)))
    return TreeAsset(name="quads", branches=empty, leaves=leaves)


def test_leaf_area_and_its_preservation_closed_form():
    rng = np.random.default_rng(0)
    w, ln = rng.uniform(0.02, 0.1, 500), rng.uniform(0.05, 0.2, 500)
    asset = _quad_leaves(w, ln)
    np.testing.assert_allclose(leaf_area(asset.leaves), w * ln, rtol=1e-4)  # float32 positions
    for keep in (0.5, 0.25, 0.1, 0.01):
        level = simplify_tree(asset, LodSpec(keep), seed=7)
        assert len(level.kept_leaves) < 500
        # total area of the level = the full tree's area, sum w*l (closed form)
        assert leaf_area(level.asset.leaves)[level.kept_leaves].sum() == pytest.approx((w * ln).sum(), rel=1e-5)
        # each kept leaf scaled by the same area factor, about its petiole (base midpoint)
        np.testing.assert_allclose(leaf_area(level.asset.leaves)[level.kept_leaves],
                                   level.area_scale * (w * ln)[level.kept_leaves], rtol=1e-4)
        assert level.area_scale == pytest.approx((w * ln).sum() / (w * ln)[level.kept_leaves].sum(), rel=1e-4)
        assert level.contrast == pytest.approx(np.sqrt(1.0 / level.area_scale))


def test_kept_leaves_scale_about_their_centre_without_ground_truth():
    asset = _quad_leaves([0.1] * 50, [0.2] * 50)   # no generator truth: the centre is the leaf's centroid
    level = simplify_tree(asset, LodSpec(0.2), seed=1)
    s = np.sqrt(level.area_scale)
    p0 = asset.leaves.positions[level.leaf_vertices].astype(np.float64)
    centre = p0.reshape(-1, 4, 3).mean(axis=1)
    p1 = level.asset.leaves.positions.astype(np.float64).reshape(-1, 4, 3)
    np.testing.assert_allclose(p1 - centre[:, None], s * (p0.reshape(-1, 4, 3) - centre[:, None]), atol=1e-5)


def test_seeded_and_nested():
    asset = _quad_leaves([0.05] * 400, [0.1] * 400)
    a = simplify_tree(asset, LodSpec(0.3), seed=11)
    b = simplify_tree(asset, LodSpec(0.3), seed=11)
    c = simplify_tree(asset, LodSpec(0.3), seed=12)
    np.testing.assert_array_equal(a.kept_leaves, b.kept_leaves)
    np.testing.assert_array_equal(a.asset.leaves.positions, b.asset.leaves.positions)
    assert not np.array_equal(a.kept_leaves, c.kept_leaves)
    chain = lod_chain(asset, (LodSpec(1.0), LodSpec(0.5), LodSpec(0.2), LodSpec(0.05)), seed=4)
    for fine, coarse in zip(chain, chain[1:]):
        assert set(coarse.kept_leaves) <= set(fine.kept_leaves)
    # the kept fraction follows keep (binomial: 400 leaves, 3 sigma)
    for lvl in chain[1:]:
        u = lvl.spec.keep
        assert abs(len(lvl.kept_leaves) - 400 * u) <= 3 * np.sqrt(400 * u * (1 - u)) + 1
    with pytest.raises(CanopyError, match="at most as many"):
        lod_chain(asset, (LodSpec(0.5), LodSpec(0.8)))
    with pytest.raises(CanopyError, match="keep fraction"):
        LodSpec(0.0).validate()


def test_tree_levels_keep_hierarchy_and_per_vertex_data():
    full = load_tree("tree-dense-ci")
    truth = full.truth
    chain = lod_chain(full, DEFAULT_LODS, seed=0)
    assert chain[0].triangles == full.counts()["triangles"]
    tris = [lvl.triangles for lvl in chain]
    assert all(b < a for a, b in zip(tris, tris[1:]))
    total = leaf_area(full.leaves).sum()
    for lvl in chain:
        b, lv = lvl.asset.branches, lvl.asset.leaves
        assert b.level.max() <= lvl.spec.max_branch_level
        # ids are L0's: branch ids index the ground truth, with the level it records
        assert 0 <= b.branch_id.min() and b.branch_id.max() < truth.n_branches
        np.testing.assert_array_equal(truth.level[b.branch_id], b.level)
        assert set(np.unique(lv.leaf_id)) == set(lvl.kept_leaves.tolist())
        np.testing.assert_array_equal(lv.branch_id, full.leaves.branch_id[lvl.leaf_vertices])
        assert b.indices.max() < b.vertex_count and lv.indices.max() < lv.vertex_count
        # per-vertex data of L0 restricted to the level: the branch positions are L0's, unchanged
        bp, _ = lvl.vertex_subset(full.branches.positions, full.leaves.positions)
        np.testing.assert_array_equal(bp, b.positions)
        np.testing.assert_array_equal(full.leaves.uvs[lvl.leaf_vertices], lv.uvs)
        assert leaf_area(lv)[lvl.kept_leaves].sum() == pytest.approx(total, rel=1e-4)
        # leaves scale about the generator's petiole: p' - petiole = s (p - petiole)
        pet = truth.leaf_petiole[lv.leaf_id]
        np.testing.assert_allclose(lv.positions - pet, np.sqrt(lvl.area_scale) * (full.leaves.positions[lvl.leaf_vertices]
                                                                                   - pet), atol=2e-5)
    # the pruned levels lost exactly the branch vertices deeper than their max level
    assert chain[2].asset.branches.vertex_count == int((full.branches.level <= 2).sum())


def test_projected_size_closed_form():
    # r = 1 m at 10 m, 90 degree fov, 200 px high: focal 100 px, diameter 2 * 1 / 10 * 100 = 20 px
    s = projected_size_px(np.array([[0, 0, -10.0], [0, 0, 0.5]]), np.array([1.0, 1.0]), (0, 0, 0), fov_y_deg=90.0,
                          height_px=200)
    assert s[0] == pytest.approx(20.0) and np.isinf(s[1])


def test_hysteresis_holds_the_level_near_a_switch():
    switch = (100.0, 40.0, 10.0)
    assert select_levels(np.array([200.0, 60.0, 20.0, 5.0]), switch).tolist() == [0, 1, 2, 3]
    sizes = 100.0 + 5.0 * np.sin(np.linspace(0, 20, 200))      # wobbling +-5 % around the first switch
    level, flips = None, 0
    for x in sizes:
        new = select_levels(np.array([x]), switch, hysteresis=0.1, previous=level)
        flips += int(level is not None and new[0] != level[0])
        level = new
    assert flips == 0
    # without hysteresis the same wobble flips the level every half period
    plain = select_levels(sizes, switch)
    assert np.count_nonzero(np.diff(plain)) > 5
    # a real move passes the hysteresis band
    assert select_levels(np.array([85.0]), switch, hysteresis=0.1, previous=np.array([0])).tolist() == [1]


def test_cross_fade_is_continuous_in_size():
    switch = (100.0, 40.0, 10.0)
    sizes = np.geomspace(300.0, 3.0, 5000)
    fine, fade = fade_weights(sizes, switch, band=0.2)
    cover = np.zeros((len(sizes), 4))
    cover[np.arange(len(sizes)), fine] += 1.0 - fade
    nxt = np.minimum(fine + 1, 3)
    cover[np.arange(len(sizes)), nxt] += fade
    np.testing.assert_allclose(cover.sum(axis=1), 1.0)
    assert np.abs(np.diff(cover, axis=0)).max() < 0.01      # no jump anywhere along the sweep
    assert cover[0, 0] == 1.0 and cover[-1, 3] == 1.0
    with pytest.raises(CanopyError, match="overlap"):
        fade_weights(sizes, (100.0, 90.0), band=0.2)


def test_selector_draws_sum_to_one():
    from scenes.scene import Camera

    centres = np.c_[np.zeros(50), np.zeros(50), -np.geomspace(2.0, 400.0, 50)]
    sel = LodSelector(centres, np.ones(50), (100.0, 40.0, 10.0), hysteresis=0.05, band=0.2)
    out = sel.update(Camera(position=(0, 0, 0), target=(0, 0, -1), fov_y_deg=60.0), height_px=720)
    total = np.zeros(50)
    for idx, cov in out.draws(sel.n_levels):
        np.add.at(total, idx, cov)
    np.testing.assert_allclose(total, 1.0)
    assert out.shadow_levels(1, sel.n_levels).min() >= 1


def _dithered_out(dither, xy):
    """NumPy twin of lib/lod_dither.glsl."""
    n = np.modf(52.9829189 * np.modf(xy @ np.array([0.06711056, 0.00583715]))[0])[0]
    if dither == 0.0:
        return np.zeros(len(xy), bool)
    return n < dither if dither > 0 else n >= -dither


def test_asset_lods_dither_masks_are_complementary():
    from realtime.lod import AssetLods, LodSettings
    from scenes.scene import Camera

    full = load_tree("tree-dense-ci")
    n = 60
    mats = np.tile(np.eye(4), (n, 1, 1))
    mats[:, 2, 3] = -np.geomspace(3.0, 600.0, n)
    lods = AssetLods(full, mats, LodSettings())
    per_level = lods.frame(Camera(position=(0, 2, 0), target=(0, 2, -1), fov_y_deg=50.0), height_px=1080)
    yy, xx = np.mgrid[0:64, 0:64]
    xy = np.c_[xx.ravel(), yy.ravel()].astype(np.float64)
    drawn = np.zeros((n, len(xy)))
    for idx, dither in per_level:
        for i, d in zip(idx, dither):
            drawn[i] += ~_dithered_out(float(d), xy)
    np.testing.assert_array_equal(drawn, 1.0)      # every pixel of every instance drawn by exactly one level
    assert any(np.any(d != 0) for _, d in per_level)   # some instance is inside a fade band
    shadow = lods.shadow()
    assert len(shadow[0][0]) == 0                       # the shadow pass is one level coarser ...
    drawn = np.zeros((n, len(xy)))
    for idx, dither in shadow:
        for i, d in zip(idx, dither):
            drawn[i] += ~_dithered_out(float(d), xy)
    np.testing.assert_array_equal(drawn, 1.0)           # ... and cross-faded too: complementary masks
    assert any(np.any(d != 0) for _, d in shadow)
    sel = lods.selection
    coarse = np.minimum(sel.fine + 1, lods.n_levels - 1)
    for k, (idx, dither) in enumerate(shadow):          # whole casters sit at their view level + 1
        whole = idx[dither == 0]
        np.testing.assert_array_equal(coarse[whole], k)
    assert [lvl.triangles for lvl in lods.levels] == sorted((lvl.triangles for lvl in lods.levels), reverse=True)


@pytest.mark.parametrize("kw, needle", [
    (dict(switch_px=(100.0, 200.0, 10.0)), "decreasing"),
    (dict(switch_px=(100.0, 40.0)), "switch sizes"),
    (dict(levels=(LodSpec(0.5, 3), LodSpec(0.2, 2))), "full tree"),
    (dict(shadow_offset=7), "shadow_offset"),
    (dict(hysteresis=0.3, band=0.2), "hysteresis"),
    (dict(switch_px=(100.0, 90.0, 10.0)), "overlap"),
])
def test_bad_lod_settings_are_one_line_errors(kw, needle):
    from realtime.forward import RenderOptions
    from realtime.lod import LodSettings

    with pytest.raises(CanopyError, match=needle) as err:
        RenderOptions(lod=LodSettings(**kw)).validate()
    assert "\n" not in str(err.value)


def test_level_draws_match_a_per_level_brute_force():
    """``LodSelection.level_draws`` (one stable sort) against the definition level by level: level k
    draws the instances whose fine level is k at coverage 1 - fade, then those fading in from k - 1 at
    coverage fade, each group in index order; nothing past the last level."""
    from realtime.lod.select import LodSelection

    rng = np.random.default_rng(11)
    for _ in range(200):
        n, levels = int(rng.integers(0, 40)), int(rng.integers(1, 6))
        fine = rng.integers(0, levels, n).astype(np.int32)
        fade = np.where(rng.random(n) < 0.4, rng.random(n), 0.0)
        got = LodSelection(fine.copy(), fine, fade).level_draws(levels)
        assert len(got) == levels
        for k, (idx, cov, own) in enumerate(got):
            mine = [i for i in range(n) if fine[i] == k]
            incoming = [i for i in range(n) if k > 0 and fine[i] == k - 1 and fade[i] > 0.0]
            assert idx.tolist() == mine + incoming
            assert cov.tolist() == [1.0 - fade[i] for i in mine] + [fade[i] for i in incoming]
            assert own.tolist() == [True] * len(mine) + [False] * len(incoming)
