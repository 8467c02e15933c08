"""The ground (scenes.ground): mesh, relief, texture sets, the scene file's [ground] section."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scenes.errors import CanopyError
from scenes.ground import (GROUND_ALBEDO, GROUND_SPECIES, GroundSpec, GroundTextureSpec, generate_ground_textures,
                           ground_height, ground_mesh, ground_normal, ground_textures_for, load_ground_textures)
from scenes.scene import load_scene, save_scene, scene_from_dict, scene_to_dict


def test_flat_patch_geometry():
    spec = GroundSpec(size=10.0, cells=5, centre=(1.0, -2.0))
    m = ground_mesh(spec)
    assert m.vertex_count == 36 and m.triangle_count == 50
    np.testing.assert_allclose(m.positions.min(axis=0), [-4.0, 0.0, -7.0])
    np.testing.assert_allclose(m.positions.max(axis=0), [6.0, 0.0, 3.0])
    p = m.positions[m.indices]
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(face[:, 1] > 0)          # counter-clockwise seen from above
    np.testing.assert_allclose(m.normals, np.tile([0, 1, 0], (36, 1)))
    # uv = (x, -z) / tile: a texture tile is tile_m metres; (T, B, N) = (+x, -z, +y) right-handed
    np.testing.assert_allclose(m.uvs, np.stack([m.positions[:, 0], -m.positions[:, 2]], 1) / 2.0)
    t = m.tangents[:, :3]
    b = np.cross(m.normals, t) * m.tangents[:, 3:]
    np.testing.assert_allclose(b, np.tile([0, 0, -1], (36, 1)), atol=1e-12)


def test_relief_normals_are_the_height_gradient():
    spec = GroundSpec(size=40.0, relief=0.8, relief_scale=12.0, seed=4)
    rng = np.random.default_rng(0)
    x, z = rng.uniform(-20, 20, (2, 200))
    e = 1e-4
    dx = (ground_height(spec, x + e, z) - ground_height(spec, x - e, z)) / (2 * e)
    dz = (ground_height(spec, x, z + e) - ground_height(spec, x, z - e)) / (2 * e)
    fd = np.stack([-dx, np.ones_like(dx), -dz], 1)
    fd /= np.linalg.norm(fd, axis=1, keepdims=True)
    np.testing.assert_allclose(ground_normal(spec, x, z), fd, atol=1e-6)
    assert ground_height(spec, 0.0, 0.0) == pytest.approx(0.0, abs=1e-12)   # a tree at the centre stands at 0
    h = ground_height(spec, *np.meshgrid(np.linspace(-20, 20, 101), np.linspace(-20, 20, 101)))
    assert np.abs(h).max() <= 2 * 0.8 + 1e-9 and np.ptp(h) > 0.3
    np.testing.assert_array_equal(ground_height(spec, x, z), ground_height(GroundSpec(size=40.0, relief=0.8,
                                                                                       relief_scale=12.0, seed=4), x, z))
    assert not np.allclose(ground_height(spec, x, z), ground_height(GroundSpec(relief=0.8, relief_scale=12.0, seed=5), x, z))


@pytest.mark.parametrize("species", GROUND_SPECIES)
def test_texture_sets_tile_and_are_seeded(species):
    t = generate_ground_textures(seed=3, resolution=64, species=species)
    assert t.albedo.shape == (64, 64, 3) and t.normal.shape == (64, 64, 3)
    # tileable: the step across the seam is like a step inside the image
    inner = np.abs(np.diff(t.height, axis=1)).mean()
    seam = np.abs(t.height[:, 0] - t.height[:, -1]).mean()
    assert seam < 2.0 * inner
    again = generate_ground_textures(seed=3, resolution=64, species=species)
    np.testing.assert_array_equal(t.albedo, again.albedo)
    assert not np.array_equal(t.albedo, generate_ground_textures(seed=4, resolution=64, species=species).albedo)


def test_texture_tinted_to_the_documented_albedo(tmp_path, monkeypatch):
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path / "cache"))
    for species in GROUND_SPECIES:
        spec = GroundSpec(texture=GroundTextureSpec(species=species, resolution=32))
        np.testing.assert_allclose(ground_textures_for(spec).mean_albedo, GROUND_ALBEDO[species], rtol=1e-5)
    spec = GroundSpec(albedo=(0.1, 0.12, 0.05), texture=GroundTextureSpec(resolution=32))
    np.testing.assert_allclose(ground_textures_for(spec).mean_albedo, (0.1, 0.12, 0.05), rtol=1e-5)
    # grass-dominated meadow: green above red and blue, visible-band values of the cited sources
    g = np.asarray(GROUND_ALBEDO["meadow"])
    assert g[1] > g[0] > g[2] and 0.04 < g.mean() < 0.12


def test_user_folder(tmp_path):
    from scenes.imageio import write_exr

    with pytest.raises(CanopyError, match="albedo"):
        load_ground_textures(tmp_path)
    write_exr(tmp_path / "albedo.exr", np.full((8, 8, 3), 0.2, np.float32))
    with pytest.raises(CanopyError, match="normal"):
        load_ground_textures(tmp_path)
    write_exr(tmp_path / "normal.exr", np.tile(np.array([0, 0, 1], np.float32), (8, 8, 1)))
    t = load_ground_textures(tmp_path, tile_m=3.0)
    assert t.tile_mm == 3000.0 and np.all(t.height == 0)
    spec = GroundSpec(texture=GroundTextureSpec(procedural=False, directory=str(tmp_path)))
    np.testing.assert_allclose(ground_textures_for(spec).mean_albedo, 0.2, rtol=1e-6)   # its own colour


def _scene_dict(**extra):
    return {"scene": {"name": "t"}, "cameras": {"c": {"position": [0, 1, 5]}}, "trees": [{"tree": "tree-dense-ci"}],
            **extra}


def test_scene_file_ground_section(tmp_path):
    assert scene_from_dict(_scene_dict()).ground is None          # old files: no ground
    assert scene_from_dict(_scene_dict(ground=False)).ground is None
    assert scene_from_dict(_scene_dict(ground=True)).ground == GroundSpec()
    s = scene_from_dict(_scene_dict(ground={"size": 12.0, "relief": 0.2, "centre": [1.0, 2.0], "albedo": [0.1, 0.1, 0.1],
                                            "texture": {"species": "forest-floor", "tile_m": 1.5}}))
    assert s.ground.size == 12.0 and s.ground.centre == (1.0, 2.0) and s.ground.texture.species == "forest-floor"
    path = save_scene(s, tmp_path / "s.toml")
    assert load_scene(path).ground == s.ground
    d = scene_to_dict(scene_from_dict(_scene_dict()))
    assert d["ground"] is False


@pytest.mark.parametrize("ground, message", [
    ({"size": -1.0}, "size"), ({"relief": 50.0}, "relief"), ({"texture": {"species": "lava"}}, "species"),
    ({"albedo": [0.5, 1.5, 0.1]}, "albedo"), ({"centre": [1.0]}, "centre"), ({"colour": 1}, "unknown key"),
    ("yes", "ground = false"), ({"texture": {"procedural": False}}, "directory")])
def test_scene_file_ground_errors(ground, message):
    with pytest.raises(CanopyError, match=message):
        scene_from_dict(_scene_dict(ground=ground))


def test_bundled_tree_scenes_have_a_ground_and_info_reports_it():
    from typer.testing import CliRunner

    from comparison.cli import app
    from scenes.catalogue import get_scene

    assert get_scene("leaf").ground is None and get_scene("branch").ground is None
    for name in ("tree-dense-ci", "tree-sparse", "grove"):
        assert get_scene(name).ground is not None
    out = CliRunner().invoke(app, ["scene", "info", "tree-dense-ci", "--json"])
    assert out.exit_code == 0, out.output
    g = json.loads(out.output)["ground"]
    assert g["size_m"] == 4000.0 and g["albedo"] == pytest.approx(list(GROUND_ALBEDO["meadow"]))
    assert g["texture"]["species"] == "meadow" and g["triangles"] == 2 * 96 ** 2


def test_graded_grid():
    even = ground_mesh(GroundSpec(size=400.0, cells=96))
    graded = ground_mesh(GroundSpec(size=400.0, cells=96, grading=5.0))
    xs = np.unique(graded.positions[:, 0])
    assert xs[0] == pytest.approx(-200.0) and xs[-1] == pytest.approx(200.0) and len(xs) == 97
    step = np.diff(xs)
    assert step.min() == pytest.approx(400.0 / 96 * 5.0 / np.sinh(5.0), rel=0.01)    # 0.28 m under the tree
    assert step.max() > 20 * step.min() and np.allclose(np.diff(np.unique(even.positions[:, 0])), 400.0 / 96)
    with pytest.raises(CanopyError, match="grading"):
        GroundSpec(grading=-1.0).validate()
