"""The scene's bark texture set (scenes.scene.BarkTextureSpec, scenes.bark.bark_textures_for) and the mesh
tangents that the bark shader reads (scenes.mesh.compute_tangents)."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.bark import BARK_SPECIES, generate_bark_textures, save_bark_textures, with_mean_albedo
from scenes.catalogue import TREE_BARK, get_scene
from scenes.errors import CanopyError
from scenes.mesh import Mesh, compute_tangents
from scenes.scene import BarkTextureSpec, load_scene, save_scene


def test_catalogue_trees_name_a_bundled_bark():
    for tree, species in TREE_BARK.items():
        scene = get_scene(tree)
        assert scene.bark_textures.species == species in BARK_SPECIES
        assert scene.bark_textures.repeat == 4 and scene.bark_albedo is None
    bark = get_scene("tree-dense-ci").bark_texture_set()
    ref = generate_bark_textures(seed=1, resolution=512, species="oak")
    assert bark.digest() == ref.digest()                     # the cached set is the generator's
    np.testing.assert_allclose(get_scene("tree-dense-ci").bark_reflectance(), ref.albedo.astype(np.float64).mean(axis=(0, 1)), rtol=1e-9)


def test_bark_spec_and_tint_round_trip_through_toml(tmp_path):
    scene = get_scene("tree-sparse-ci")
    scene.bark_albedo = (0.2, 0.15, 0.11)
    scene.bark_textures = BarkTextureSpec(species="beech", seed=3, resolution=64, repeat=2)
    back = load_scene(save_scene(scene, tmp_path / "s.toml"))
    assert back.bark_textures == scene.bark_textures and back.bark_albedo == scene.bark_albedo
    tinted = back.bark_texture_set()
    np.testing.assert_allclose(tinted.albedo.mean(axis=(0, 1)), (0.2, 0.15, 0.11), rtol=1e-5)
    plain = generate_bark_textures(seed=3, resolution=64, species="beech")
    ratio = tinted.albedo / plain.albedo                     # a per-channel scale: the pattern is kept
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[0, 0], ratio.shape), rtol=1e-4)
    np.testing.assert_array_equal(tinted.normal, plain.normal)
    # without bark_albedo the key is absent and the texture keeps its colour
    scene.bark_albedo = None
    text = (tmp_path / "t.toml")
    save_scene(scene, text)
    assert "bark_albedo" not in text.read_text()
    assert load_scene(text).bark_albedo is None


def test_bark_folder_spec(tmp_path):
    bark = generate_bark_textures(seed=2, resolution=32, species="oak")
    save_bark_textures(bark, tmp_path / "bark")
    scene = get_scene("tree-dense-ci")
    scene.bark_textures = BarkTextureSpec(procedural=False, directory="bark")
    scene.base_dir = str(tmp_path)
    loaded = scene.bark_texture_set()
    np.testing.assert_allclose(loaded.albedo, bark.albedo, rtol=1e-6)
    assert loaded.parallax_scale == pytest.approx(bark.parallax_scale)


@pytest.mark.parametrize("toml, needle", [
    ("[bark_textures]\nspecies = 'birch'\n", "bark_textures.species = 'birch' is unknown; use one of oak, beech"),
    ("[bark_textures]\nrepeat = 0\n", "bark_textures.repeat = 0"),
    ("[bark_textures]\nresolution = 4\n", "bark_textures.resolution = 4"),
    ("[bark_textures]\nprocedural = false\n", "needs directory"),
    ("[bark_textures]\nshine = 1\n", "unknown key(s) ['shine']"),
    ("[scene]\nbark_albedo = [0.2, 1.5, 0.1]\n", "bark_albedo"),
])
def test_bad_bark_settings_are_one_line_errors(tmp_path, toml, needle):
    path = tmp_path / "bad.toml"
    path.write_text("[cameras.a]\n[[leaves]]\n" + toml)
    with pytest.raises(CanopyError) as err:
        load_scene(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_tint_that_leaves_the_reflectance_range_is_refused():
    bark = generate_bark_textures(seed=1, resolution=32, species="oak")
    with pytest.raises(CanopyError, match="above 1"):
        with_mean_albedo(bark, (0.9, 0.9, 0.9))


def test_missing_bark_folder_is_an_error(tmp_path):
    scene = get_scene("tree-dense-ci")
    scene.bark_textures = BarkTextureSpec(procedural=False, directory="nowhere")
    scene.base_dir = str(tmp_path)
    with pytest.raises(CanopyError, match="bark texture folder not found"):
        scene.bark_texture_set()


def test_computed_tangents_match_the_generators():
    """Lengyel's tangents from the uvs equal the generator's analytic ones (the around-direction, w = +1)
    on a real tree, up to the tubes' faceting."""
    from scenes.assets import load_tree

    branches = load_tree("tree-dense-ci").branches
    computed = compute_tangents(Mesh(positions=branches.positions, normals=branches.normals, uvs=branches.uvs,
                                     indices=branches.indices))
    assert np.all(computed[:, 3] == 1.0)
    cos = np.sum(computed[:, :3] * branches.tangents[:, :3], axis=1)
    assert np.percentile(cos, 1) > 0.99 and cos.min() > 0.9


def test_computed_tangents_of_a_mirrored_quad():
    """A quad whose v runs against N x T gets w = -1; tangents are unit and perpendicular to the normal."""
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    for uv, t, w in ((np.array([[0, 0], [1, 0], [1, 1], [0, 1]]), (1, 0, 0), 1.0),
                     (np.array([[0, 1], [1, 1], [1, 0], [0, 0]]), (1, 0, 0), -1.0),
                     (np.array([[0, 0], [0, 1], [-1, 1], [-1, 0]]), (0, -1, 0), 1.0)):
        tg = compute_tangents(Mesh(positions=p, normals=n, uvs=uv, indices=tri))
        np.testing.assert_allclose(tg[:, :3], np.tile(t, (4, 1)), atol=1e-6)
        assert np.all(tg[:, 3] == w)


def test_export_bark_textures_and_use_them_from_a_folder(tmp_path):
    """``canopy scene export --bark-textures DIR --toml`` then a scene that reads the folder: the same maps."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "comparison.cli", "scene", "export", "tree-dense-ci", "--bark-textures",
                          str(tmp_path / "bark"), "--toml", str(tmp_path / "s.toml")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "s.toml").read_text().replace("procedural = true\nspecies = \"oak\"",
                                                      "procedural = false\nspecies = \"oak\"\ndirectory = \"bark\"")
    assert 'directory = "bark"' in text
    (tmp_path / "s.toml").write_text(text)
    scene = load_scene(tmp_path / "s.toml")
    np.testing.assert_allclose(scene.bark_texture_set().albedo, get_scene("tree-dense-ci").bark_texture_set().albedo,
                               rtol=1e-6)


def test_obj_tree_gets_tangents_and_renders_like_the_generated_one(tmp_path):
    """An OBJ import carries no tangents; the renderer derives them from the uvs, so the parallax-mapped
    bark of the imported tree matches the generated tree's (analytic tangents) closely."""
    from dataclasses import replace

    from realtime.forward import RenderOptions, render_scene
    from scenes.assets import load_tree
    from scenes.obj import write_obj
    from scenes.scene import TreeInstance
    from tests.helpers import uniform_textures

    tree = load_tree("tree-dense-ci")
    write_obj(tmp_path / "mine.obj", tree.branches, tree.leaves)
    scenes = []
    for ref in ("tree-dense-ci", str(tmp_path / "mine.obj")):
        scene = get_scene("tree-dense-ci")
        scene.trees = [TreeInstance(tree=ref)]
        scene.cameras["near"] = replace(scene.camera("near"), width=64, height=64)
        scenes.append(scene)
    opts = RenderOptions(supersample=1, ao=False, draw_leaves=False)
    a, b = (render_scene(s, camera="near", textures=uniform_textures(), options=opts) for s in scenes)
    m = (a[..., 3] == 1.0) & (b[..., 3] == 1.0)
    assert m.sum() > 100 and np.all(np.isfinite(b))
    rel = np.abs(a[m][:, :3] - b[m][:, :3]).mean() / a[m][:, :3].mean()
    assert rel < 0.02, rel
