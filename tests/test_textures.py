"""Leaf and bark texture sets against the physical ranges the generators promise (thesis sections 1.2,
3.2 and 3.3.1), not against earlier outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scenes.bark import BARK_SPECIES, BarkTextureSet, generate_bark_textures, load_bark_textures, save_bark_textures
from scenes.errors import CanopyError
from scenes.scene import TextureSetSpec
from scenes.textures import (LEAF_SPECIES, LEAF_SPECIES_SIZE_MM, LeafTextureSet, generate_leaf_textures,
                             leaf_geometry, load_leaf_textures, save_leaf_textures, texture_set_for)
from scenes.imageio import write_exr

RES = 256


@pytest.fixture(scope="module")
def leaf_sets():
    return {sp: (generate_leaf_textures(seed=3, resolution=RES, species=sp),
                 leaf_geometry(seed=3, resolution=RES, species=sp)) for sp in LEAF_SPECIES}


@pytest.fixture(scope="module")
def bark_sets():
    return {sp: generate_bark_textures(seed=3, resolution=RES, species=sp) for sp in BARK_SPECIES}


def _fd_normals(height, du, dv):
    """Our own central differences (interior texels only): n = (-dH/dx, -dH/dy, 1) normalised, y up."""
    h = np.asarray(height, np.float64)
    dx = (h[1:-1, 2:] - h[1:-1, :-2]) / (2 * du)
    dy = (h[:-2, 1:-1] - h[2:, 1:-1]) / (2 * dv)  # row 0 is the top (v = 1)
    n = np.stack([-dx, -dy, np.ones_like(dx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def test_species_list_and_unknown_species():
    assert {"maple", "beech", "broadleaf"} <= set(LEAF_SPECIES)
    assert TextureSetSpec().species in LEAF_SPECIES  # the leaf scene's default keeps working
    with pytest.raises(CanopyError, match="known: maple, beech, broadleaf"):
        generate_leaf_textures(seed=1, resolution=32, species="oak")
    with pytest.raises(CanopyError, match="known: oak"):
        generate_bark_textures(seed=1, resolution=32, species="maple")


@pytest.mark.parametrize("species", LEAF_SPECIES)
def test_thickness_in_range_and_thicker_on_veins(leaf_sets, species):
    ts, geo = leaf_sets[species]
    inside = ts.alpha > 0.5
    t = ts.thickness
    assert 0.1 <= t[inside].min() and t[inside].max() <= 0.4
    assert np.all(t[ts.alpha == 0] == 0)
    on = geo.vein_mask
    off = inside & (geo.veins < 0.05)
    assert on.sum() > 200 and off.sum() > 0.3 * inside.sum()
    assert t[on].mean() > t[off].mean() + 0.05  # mm; lamina ~0.15, primary/secondary veins up to 0.4
    # the two surfaces enclose the thickness
    np.testing.assert_allclose((geo.front_height + geo.back_height)[inside], t[inside], atol=1e-5)
    assert geo.texel_mm == pytest.approx((LEAF_SPECIES_SIZE_MM[species][0] / RES, LEAF_SPECIES_SIZE_MM[species][1] / RES))


@pytest.mark.parametrize("species", LEAF_SPECIES)
def test_normals_are_unit_and_follow_the_height_fields(leaf_sets, species):
    ts, geo = leaf_sets[species]
    du, dv = geo.texel_mm
    inside = (ts.alpha > 0.5)[1:-1, 1:-1]
    for normal, height in ((ts.normal, geo.front_height), (ts.back_normal, geo.back_height)):
        np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, atol=1e-5)
        expected = _fd_normals(height, du, dv)
        cos = np.sum(expected * normal[1:-1, 1:-1], axis=-1)
        assert cos[inside].min() > 0.9999
    # the relief is real: veins tilt the back normals by several degrees
    tilt = np.degrees(np.arccos(np.clip(ts.back_normal[..., 2][geo.vein_mask], -1, 1)))
    assert np.percentile(tilt, 90) > 3.0


@pytest.mark.parametrize("species", LEAF_SPECIES)
def test_veins_are_grooves_on_the_front_and_ridges_on_the_back(leaf_sets, species):
    ts, geo = leaf_sets[species]
    du, dv = geo.texel_mm

    def divergence(n):  # of the (x, y) normal field; > 0 on a ridge (normals fan out), < 0 in a groove
        return np.gradient(n[..., 0], axis=1) / du - np.gradient(n[..., 1], axis=0) / dv

    mask = geo.vein_mask
    assert divergence(ts.normal)[mask].mean() < 0
    assert divergence(ts.back_normal)[mask].mean() > 0
    # and in the height fields: the back surface stands out at the veins
    from scipy import ndimage
    for h, sign in ((geo.front_height, -1), (geo.back_height, 1)):
        local = h - ndimage.gaussian_filter(h.astype(np.float64), 3.0)
        assert sign * local[mask].mean() > 0


@pytest.mark.parametrize("species", LEAF_SPECIES)
def test_alpha_coverage_and_one_silhouette(leaf_sets, species):
    ts, _ = leaf_sets[species]
    coverage = (ts.alpha > 0.5).mean()
    assert 0.4 <= coverage <= 0.9
    assert np.array_equal(ts.back_albedo[..., 3], ts.alpha)
    n = ts.resolution[0]
    assert ts.alpha[-1, n // 2] > 0.5  # the petiole at (u, v) = (0.5, 0)
    assert ts.alpha[0, 0] == ts.alpha[0, -1] == ts.alpha[-1, 0] == ts.alpha[-1, -1] == 0.0


@pytest.mark.parametrize("species", LEAF_SPECIES)
def test_transmittance_reflectance_and_energy(leaf_sets, species):
    ts, geo = leaf_sets[species]
    inside = ts.alpha > 0.5
    for side in (ts.front, ts.back):
        green_t = side.translucency[inside][:, 1].mean()
        assert 0.05 <= green_t <= 0.20  # leaves transmit up to 20 % (thesis section 1.2)
        assert np.all(side.albedo[..., :3][inside] + side.translucency[inside] <= 1.0)
        assert 0.05 <= side.albedo[..., 1][inside].mean() <= 0.25
        # green leaves: green channel above red and blue in both reflectance and transmittance
        assert side.albedo[..., 1][inside].mean() > side.albedo[..., 0][inside].mean()
        assert side.translucency[..., 1][inside].mean() > side.translucency[..., 2][inside].mean()
    # the back is lighter and more uniform (matte, pale spongy mesophyll)
    lamina = inside & (geo.veins < 0.05)
    front_g, back_g = ts.albedo[..., 1][lamina], ts.back_albedo[..., 1][lamina]
    assert back_g.mean() > 1.2 * front_g.mean()
    assert back_g.std() / back_g.mean() < front_g.std() / front_g.mean()


def test_determinism():
    a = generate_leaf_textures(seed=7, resolution=64, species="maple")
    b = generate_leaf_textures(seed=7, resolution=64, species="maple")
    c = generate_leaf_textures(seed=8, resolution=64, species="maple")
    d = generate_leaf_textures(seed=7, resolution=64, species="beech")
    assert a.digest() == b.digest()
    assert len({a.digest(), c.digest(), d.digest()}) == 3
    # the back side is part of the digest
    e = generate_leaf_textures(seed=7, resolution=64, species="maple")
    e.back_normal[5, 5] = (0.0, 0.0, 1.0)
    assert e.digest() != a.digest()
    # the default species too (moved from test_scene.py)
    assert generate_leaf_textures(seed=4, resolution=32).digest() == generate_leaf_textures(seed=4, resolution=32).digest()
    assert generate_leaf_textures(seed=4, resolution=32).digest() != generate_leaf_textures(seed=5, resolution=32).digest()
    assert generate_bark_textures(seed=7, resolution=64).digest() == generate_bark_textures(seed=7, resolution=64).digest()
    assert generate_bark_textures(seed=7, resolution=64).digest() != generate_bark_textures(seed=8, resolution=64).digest()


def test_full_resolution_is_the_default():
    """1024 x 1024 by default (its speed, < 15 s a set, is benchmarks/bench_textures.py's target)."""
    import inspect

    assert inspect.signature(generate_leaf_textures).parameters["resolution"].default == 1024
    assert inspect.signature(leaf_geometry).parameters["resolution"].default == 1024


def test_constructor_defaults_back_to_front_and_validation():
    n = 8
    albedo = np.zeros((n, n, 4), np.float32)
    albedo[..., :3], albedo[..., 3] = 0.1, 1.0
    normal = np.zeros((n, n, 3), np.float32)
    normal[..., 2] = 1
    trans = np.full((n, n, 3), 0.1, np.float32)
    ts = LeafTextureSet(albedo=albedo, normal=normal, thickness=np.full((n, n), 0.2, np.float32),
                        translucency=trans).validate()
    assert np.array_equal(ts.back_albedo, ts.albedo) and ts.back_albedo is not ts.albedo
    assert ts.side("back").translucency is ts.back_translucency
    bad_alpha = ts.back_albedo.copy()
    bad_alpha[0, 0, 3] = 0.0
    with pytest.raises(CanopyError, match="back_albedo.*alpha|alpha.*back_albedo"):
        LeafTextureSet(albedo=albedo, normal=normal, thickness=ts.thickness, translucency=trans,
                       back_albedo=bad_alpha).validate()
    with pytest.raises(CanopyError, match="back_normal map is not unit"):
        LeafTextureSet(albedo=albedo, normal=normal, thickness=ts.thickness, translucency=trans,
                       back_normal=normal * 0.5).validate()
    with pytest.raises(CanopyError, match="back_translucency map has shape"):
        LeafTextureSet(albedo=albedo, normal=normal, thickness=ts.thickness, translucency=trans,
                       back_translucency=trans[:4]).validate()
    with pytest.raises(CanopyError, match="exceeds 1"):
        LeafTextureSet(albedo=albedo, normal=normal, thickness=ts.thickness, translucency=trans,
                       back_translucency=np.full_like(trans, 0.95)).validate()
    with pytest.raises(CanopyError, match="millimetres"):
        LeafTextureSet(albedo=albedo, normal=normal, thickness=ts.thickness * 1000, translucency=trans).validate()


def test_leaf_files_round_trip_with_and_without_back(tmp_path):
    ts = generate_leaf_textures(seed=2, resolution=48, species="maple")
    save_leaf_textures(ts, tmp_path / "full")
    for name in ("albedo", "normal", "translucency", "back_albedo", "back_normal", "back_translucency", "thickness"):
        assert (tmp_path / "full" / f"{name}.exr").is_file()
    loaded = load_leaf_textures(tmp_path / "full")
    assert loaded.digest() == ts.digest()
    assert not np.array_equal(loaded.back_albedo, loaded.albedo)

    save_leaf_textures(ts, tmp_path / "front", previews=False, back=False)
    assert not (tmp_path / "front" / "back_albedo.exr").exists()
    front_only = load_leaf_textures(tmp_path / "front")
    for key in ("albedo", "normal", "translucency"):
        np.testing.assert_array_equal(getattr(front_only, "back_" + key), getattr(ts, key))
    # a back albedo with its own alpha: the front's silhouette wins
    back = ts.back_albedo.copy()
    back[..., 3] = 1.0
    write_exr(tmp_path / "front" / "back_albedo.exr", back)
    mixed = load_leaf_textures(tmp_path / "front")
    np.testing.assert_array_equal(mixed.back_albedo[..., 3], ts.alpha)
    np.testing.assert_array_equal(mixed.back_albedo[..., :3], ts.back_albedo[..., :3])
    # through a scene's texture spec
    spec = TextureSetSpec(procedural=False, directory="full")
    assert texture_set_for(spec, tmp_path).digest() == ts.digest()


@pytest.mark.parametrize("name", ["back_translucency", "thickness", "normal", "back_albedo"])
def test_nan_texture_file_is_rejected_with_its_name(tmp_path, name):
    ts = generate_leaf_textures(seed=2, resolution=32, species="beech")
    save_leaf_textures(ts, tmp_path, previews=False)
    img = getattr(ts, name).copy()
    img[3, 4] = np.nan
    write_exr(tmp_path / f"{name}.exr", img, channels=("Y",) if name == "thickness" else None)
    with pytest.raises(CanopyError, match=rf"{name}\.exr.*NaN"):
        load_leaf_textures(tmp_path)


def test_bad_leaf_files_name_the_file(tmp_path):
    ts = generate_leaf_textures(seed=2, resolution=32, species="broadleaf")
    save_leaf_textures(ts, tmp_path, previews=False)
    write_exr(tmp_path / "back_normal.exr", ts.back_normal[:16, :16])
    with pytest.raises(CanopyError, match=r"back_normal\.exr has shape"):
        load_leaf_textures(tmp_path)
    write_exr(tmp_path / "back_normal.exr", 0.5 * ts.back_normal + 0.5)  # a [0, 1]-encoded map
    with pytest.raises(CanopyError, match=r"back_normal\.exr is not unit length"):
        load_leaf_textures(tmp_path)
    (tmp_path / "back_normal.exr").unlink()
    bright = ts.albedo.copy()
    bright[..., 0] *= 20
    write_exr(tmp_path / "albedo.exr", bright)
    with pytest.raises(CanopyError, match=r"albedo\.exr outside \[0, 1\]"):
        load_leaf_textures(tmp_path)
    (tmp_path / "thickness.exr").unlink()   # a required map missing (moved from test_scene.py)
    with pytest.raises(CanopyError, match="thickness"):
        load_leaf_textures(tmp_path)


# ----------------------------------------------------------------------------------------------------
# bark


def _wrap_is_seamless(img):
    img = np.asarray(img, np.float64)
    for axis in (1, 0):
        a = np.moveaxis(img, axis, 0)
        neighbours = np.abs(np.diff(a, axis=0)).reshape(a.shape[0] - 1, -1).mean(axis=1)
        wrap = np.abs(a[-1] - a[0]).mean()
        assert wrap <= np.percentile(neighbours, 95), (axis, wrap, np.median(neighbours))


@pytest.mark.parametrize("species", BARK_SPECIES)
def test_bark_tiles_and_has_unit_normals_from_its_height(bark_sets, species):
    b = bark_sets[species]
    assert b.albedo.shape == (RES, RES, 3) and b.normal.shape == (RES, RES, 3) and b.height.shape == (RES, RES)
    for img in (b.albedo, b.height, b.normal):
        _wrap_is_seamless(img)
    # a visibly non-tileable image fails the same check
    with pytest.raises(AssertionError):
        _wrap_is_seamless(np.roll(b.height, RES // 3, axis=1)[:, : RES - RES // 5])
    np.testing.assert_allclose(np.linalg.norm(b.normal, axis=-1), 1.0, atol=1e-5)
    assert b.height.min() == pytest.approx(0.0, abs=1e-6) and b.height.max() == pytest.approx(1.0, abs=1e-6)
    assert b.depth_mm > 0 and b.tile_mm > 0 and b.parallax_scale == pytest.approx(b.depth_mm / b.tile_mm)
    # normals from the height in mm, periodic central differences
    h = b.height.astype(np.float64) * b.depth_mm
    t = b.tile_mm / RES
    dx = (np.roll(h, -1, 1) - np.roll(h, 1, 1)) / (2 * t)
    dy = (np.roll(h, 1, 0) - np.roll(h, -1, 0)) / (2 * t)
    n = np.stack([-dx, -dy, np.ones_like(h)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.sum(n * b.normal, axis=-1).min() > 0.9999
    assert 0.02 < b.albedo.mean() < 0.4  # bark reflects ~5-30 %


def test_oak_bark_is_furrowed_along_the_branch(bark_sets):
    b = bark_sets["oak"]
    # vertical ridges: the height changes much faster across the branch (u) than along it (v)
    du = np.abs(np.diff(b.height, axis=1)).mean()
    dv = np.abs(np.diff(b.height, axis=0)).mean()
    assert du > 1.5 * dv
    assert b.depth_mm >= 5.0  # deeply furrowed


def test_bark_files_round_trip_and_reject_nan(tmp_path, bark_sets):
    b = bark_sets["oak"]
    save_bark_textures(b, tmp_path / "oak")
    loaded = load_bark_textures(tmp_path / "oak")
    assert loaded.digest() == b.digest()
    assert (loaded.depth_mm, loaded.tile_mm) == (b.depth_mm, b.tile_mm)
    (tmp_path / "oak" / "bark.json").unlink()
    plain = load_bark_textures(tmp_path / "oak", depth_mm=4.0, tile_mm=80.0)
    assert (plain.depth_mm, plain.tile_mm) == (4.0, 80.0)
    assert plain.parallax_scale == pytest.approx(0.05)
    h = b.height.copy()
    h[7, 9] = np.inf
    write_exr(tmp_path / "oak" / "bark_height.exr", h, channels=("Y",))
    with pytest.raises(CanopyError, match=r"bark_height\.exr.*NaN or infinite"):
        load_bark_textures(tmp_path / "oak")
    write_exr(tmp_path / "oak" / "bark_height.exr", b.height * 2, channels=("Y",))
    with pytest.raises(CanopyError, match=r"bark_height\.exr outside \[0, 1\]"):
        load_bark_textures(tmp_path / "oak")
    (tmp_path / "oak" / "bark_height.exr").unlink()
    with pytest.raises(CanopyError, match=r"bark_height\.exr: missing"):
        load_bark_textures(tmp_path / "oak")
    (tmp_path / "bad").mkdir()
    save_bark_textures(b, tmp_path / "bad", previews=False)
    (tmp_path / "bad" / "bark.json").write_text(json.dumps({"depth_mm": -1}))
    with pytest.raises(CanopyError, match="depth_mm"):
        load_bark_textures(tmp_path / "bad")
    with pytest.raises(CanopyError, match="shape"):
        BarkTextureSet(albedo=b.albedo, normal=b.normal[:8], height=b.height).validate()
