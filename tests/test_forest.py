"""Forests (scenes.forest): Poisson-disk placement, the species mix, jitter, the fly-through path and
the forest-N scenes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scenes.errors import CanopyError
from scenes.forest import ForestSpec, fly_path, forest_placements, poisson_disk


def _min_distance(p):
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    d[np.diag_indices(len(p))] = np.inf
    return d.min(), d


def test_poisson_disk_spacing_and_coverage():
    p = poisson_disk(40.0, 30.0, 2.0, seed=3)
    dmin, d = _min_distance(p)
    assert dmin >= 2.0
    assert np.all((p >= 0) & (p < [40.0, 30.0]))
    # maximal: every point of the domain lies within 2 r of a sample (Bridson's annulus)
    g = np.stack(np.meshgrid(np.linspace(0.5, 39.5, 40), np.linspace(0.5, 29.5, 30)), -1).reshape(-1, 2)
    assert np.linalg.norm(g[:, None] - p[None], axis=2).min(axis=1).max() < 4.0
    # the density of a maximal Poisson-disk set: between 1 / (2 sqrt 3 r^2) (densest packing / 2) and 0.7 / r^2
    rho = len(p) / 1200.0
    assert 0.14 < rho * 4.0 < 0.8
    np.testing.assert_array_equal(p, poisson_disk(40.0, 30.0, 2.0, seed=3))


def test_forest_placements():
    spec = ForestSpec(count=150, density=300.0, min_spacing=3.5, seed=7)
    trees = forest_placements(spec)
    assert len(trees) == 150
    xz = np.array([[t["position"][0], t["position"][2]] for t in trees])
    assert _min_distance(xz)[0] >= 3.5
    assert np.all(np.abs(xz) <= 0.5 * spec.side)
    assert {t["tree"] for t in trees} == set(spec.species)
    rot = np.array([t["rotation_deg"] for t in trees])
    scale = np.array([t["scale"] for t in trees])
    assert rot.min() >= 0 and rot.max() < 360 and np.ptp(rot) > 300
    assert scale.min() >= 0.85 and scale.max() <= 1.15 and np.ptp(scale) > 0.2
    # the lane of the fly-through is free of trunks: brute force over 2,001 camera positions along it
    lane = np.array([[k["position"][0], k["position"][2]] for k in fly_path(spec, keys=2001)])
    gap = np.linalg.norm(xz[:, None, :] - lane[None], axis=2).min(axis=1)
    assert gap.min() > spec.path_clearance - 0.05   # 0.05 m: the path is sampled, not the exact curve
    assert forest_placements(spec) == trees
    assert forest_placements(ForestSpec(count=150, seed=8)) != trees


def test_trees_stand_on_the_relief():
    from scenes.ground import GroundSpec, ground_height

    g = GroundSpec(size=100.0, relief=0.5)
    trees = forest_placements(ForestSpec(count=30), ground=g)
    for t in trees:
        x, y, z = t["position"]
        assert y == pytest.approx(float(ground_height(g, x, z)))


def test_fly_path_keys():
    spec = ForestSpec(count=200)
    keys = fly_path(spec, keys=9)
    assert [k["time"] for k in keys] == pytest.approx(np.linspace(0, spec.path_seconds, 9))
    pos = np.array([k["position"] for k in keys])
    assert np.allclose(pos[:, 1], spec.path_height)
    assert pos[0, 2] > 0.5 * spec.side and pos[-1, 2] < -0.45 * spec.side     # from outside the edge across
    for k in keys:     # looking ahead, forward (towards -z overall)
        d = np.subtract(k["target"], k["position"])
        assert np.linalg.norm(d) == pytest.approx(10.0, rel=0.05) and d[2] < 0
    from realtime.camera_path import CameraKey, CameraPath

    path = CameraPath(keys=[CameraKey(time=k["time"], position=tuple(k["position"]), target=tuple(k["target"]),
                                      fov_y_deg=k["fov_y_deg"]) for k in keys])
    assert path.sample(0.5 * spec.path_seconds) is not None


@pytest.mark.parametrize("spec, message", [
    (dict(count=0), "count"), (dict(density=-1.0), "density"), (dict(density=2000.0, min_spacing=3.0), "cannot keep"),
    (dict(species=[]), "species"), (dict(scale_jitter=1.5), "scale_jitter")])
def test_forest_spec_errors(spec, message):
    with pytest.raises(CanopyError, match=message):
        ForestSpec(**spec).validate()


def test_forest_scene_file_round_trip(tmp_path):
    from scenes.scene import load_scene, save_scene, scene_from_dict

    d = {"scene": {"name": "f"}, "cameras": {"c": {"position": [0, 2, 50]}},
         "trees": [{"tree": "tree-dense-ci", "position": [0.0, 0.0, 100.0]}],
         "forest": {"count": 20, "density": 200.0, "seed": 2, "species": ["tree-sparse-ci"]}}
    s = scene_from_dict(d)
    assert len(s.trees) == 21 and s.trees[0].position == (0.0, 0.0, 100.0)
    assert s.ground is not None and s.ground.texture.species == "forest-floor"   # a forest gets a floor
    assert {"overview", "fly-start", "fly-inside", "c"} <= set(s.cameras)
    again = load_scene(save_scene(s, tmp_path / "f.toml"))
    assert [t.position for t in again.trees] == [t.position for t in s.trees]
    assert len(scene_from_dict({**d, "ground": False}).trees) == 21


def test_forest_1000_info():
    from typer.testing import CliRunner

    from comparison.cli import app
    from scenes.assets import load_tree

    out = CliRunner().invoke(app, ["scene", "info", "forest-1000", "--json"])
    assert out.exit_code == 0, out.output
    info = json.loads(out.output)
    assert info["instances"] == 1000 and len(info["trees"]) == 2       # two shared meshes, 1000 matrices
    per = {t["name"]: t for t in info["trees"]}
    expected = sum(load_tree(name).counts()["triangles"] * per[name]["instances"] for name in per)
    assert info["triangles"] == expected
    lo, hi = np.array(info["bbox"])
    side = info["forest"]["side_m"]
    assert np.all(hi[[0, 2]] - lo[[0, 2]] > 0.9 * side) and hi[1] > 5.0
    assert info["ground"]["size_m"] > side


def test_scene_path_command(tmp_path):
    from typer.testing import CliRunner

    from comparison.cli import app
    from realtime.camera_path import CameraPath

    out = CliRunner().invoke(app, ["scene", "path", "forest-50", "--out", str(tmp_path / "fly.toml"), "--keys", "5"])
    assert out.exit_code == 0, out.output
    path = CameraPath.load(tmp_path / "fly.toml")
    assert len(path.keys) == 5 and path.scene == "forest-50"
    bad = CliRunner().invoke(app, ["scene", "path", "tree-dense-ci", "--out", str(tmp_path / "x.toml")])
    assert bad.exit_code != 0 and "no forest" in str(bad.exception)
