"""The scene catalogue, the asset cache and the scene CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from scenes.assets import load_tree, scene_assets, scene_info
from scenes.cache import cache_dir
from scenes.catalogue import get_scene, scene_names, scene_summary
from scenes.errors import CanopyError


def test_catalogue_has_the_issue_scenes():
    assert {"leaf", "branch", "tree-dense", "tree-sparse", "tree-dense-ci", "tree-sparse-ci", "grove"} <= set(scene_names())
    for name in ("tree-dense-ci", "tree-sparse-ci"):
        scene = get_scene(name)
        assert {"far", "near", "inside"} <= set(scene.cameras)
    assert {"front-lit", "back-lit"} <= set(get_scene("leaf").cameras)


def test_summary_lists_the_cameras_each_scene_builds():
    """``canopy scene list`` reads scene_summary (no tree is built); it must match the built scenes."""
    for name in ("leaf", "branch", "tree-dense-ci", "tree-sparse-ci", "grove"):
        cameras, description = scene_summary(name)
        scene = get_scene(name)
        assert cameras == tuple(scene.cameras) and description
    assert scene_summary("leaf")[1] == get_scene("leaf").description
    a, b = get_scene("tree-dense-ci"), get_scene("tree-sparse-ci")
    assert a.sun is not b.sun and a.sky is not b.sky   # per scene: editing one leaves the others alone
    with pytest.raises(CanopyError, match="unknown scene"):
        scene_summary("no-such-scene")


def test_tree_info_counts():
    info = scene_info(get_scene("tree-dense"))
    assert 49_000 <= info["triangles"] <= 91_000 and 70_000 <= info["vertices"] <= 130_000
    assert info["leaves"] > 10_000 and 1_000 <= info["branches"] <= 2_500
    assert len(info["branches_per_level"]) == 4 and info["levels"] == 4
    assert info["branches_per_level"][3] / info["branches"] > 0.7
    lo, hi = np.array(info["bbox"])
    assert np.all(hi > lo)


def test_grove_is_instanced_and_jittered():
    scene = get_scene("grove-4")
    assert len(scene.trees) == 16
    assets = scene_assets(scene)
    assert len(assets) == 1 and len(assets[0].instances) == 16  # one tree, sixteen instances
    rot = {t.rotation_deg for t in scene.trees}
    scale = {t.scale for t in scene.trees}
    assert len(rot) == 16 and len(scale) == 16
    assert get_scene("grove-4") == scene  # seeded: the same grove every time
    single = scene_info(get_scene("tree-dense-ci"))
    assert scene_info(scene)["triangles"] == 16 * single["triangles"]


def test_branch_scene_is_one_twig_with_leaves():
    info = scene_info(get_scene("branch"))
    assert info["branches"] == 1 and info["branches_per_level"] == [0, 0, 0, 1] and info["leaves"] >= 4


def test_cache_detects_a_corrupt_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path))
    first = load_tree("tree-sparse-ci")
    entries = list((cache_dir() / "trees").glob("*.npz"))
    assert len(entries) == 1
    data = entries[0].read_bytes()
    entries[0].write_bytes(data[: len(data) // 2])  # a partial write
    again = load_tree("tree-sparse-ci")
    np.testing.assert_array_equal(again.leaves.positions, first.leaves.positions)
    assert entries[0].stat().st_size == len(data)  # rebuilt in place
    # flip one byte in the middle of the arrays: the checksum catches it
    raw = bytearray(entries[0].read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    entries[0].write_bytes(bytes(raw))
    np.testing.assert_array_equal(load_tree("tree-sparse-ci").branches.positions, first.branches.positions)


def _canopy(*args):
    return subprocess.run([sys.executable, "-m", "comparison.cli", *args], capture_output=True, text=True, timeout=300)


def test_scene_cli_info_json_and_errors(tmp_path):
    res = _canopy("scene", "info", "tree-dense-ci", "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert {"triangles", "vertices", "leaves", "branches", "branches_per_level", "levels", "bbox"} <= set(data)
    res = _canopy("scene", "export", "tree-dense-ci", "--obj", str(tmp_path / "t.obj"))
    assert res.returncode == 0 and (tmp_path / "t.obj").stat().st_size > 0
    res = _canopy("scene", "info", "no-such-scene")
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "unknown scene" in res.stderr


def test_obj_tree_in_a_scene(tmp_path):
    from scenes.obj import write_obj
    from scenes.scene import TreeInstance

    tree = load_tree("tree-dense-ci")
    write_obj(tmp_path / "mine.obj", tree.branches, tree.leaves)
    scene = get_scene("tree-dense-ci")
    scene.trees = [TreeInstance(tree=str(tmp_path / "mine.obj"))]
    info = scene_info(scene)
    assert info["triangles"] == tree.counts()["triangles"] and info["leaves"] == tree.counts()["leaves"]
    with pytest.raises(CanopyError):
        scene_info(get_scene("tree-dense-ci").__class__(trees=[TreeInstance(tree=str(tmp_path / "none.obj"))]))


def test_texture_cache_matches_generation_and_survives_corruption(tmp_path, monkeypatch):
    from scenes.scene import TextureSetSpec
    from scenes.textures import generate_leaf_textures, texture_set_for

    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path))
    spec = TextureSetSpec(species="beech", seed=3, resolution=64)
    fresh = generate_leaf_textures(seed=3, resolution=64, species="beech").digest()
    assert texture_set_for(spec).digest() == fresh
    (entry,) = (tmp_path / "textures").glob("*.npz")
    entry.write_bytes(entry.read_bytes()[:100])
    assert texture_set_for(spec).digest() == fresh
