"""Leaf materials from PROSPECT-D (:func:`scenes.leaf_material.from_prospect`): the bundled species
regenerate through it, material files round-trip and reach both renderers through a scene file, and
bad input fails with one line naming the parameter and its range."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from scenes.errors import CanopyError
from scenes.leaf_material import LEAF_MATERIALS, LeafMaterial, from_prospect, load_material, save_material

pytest.importorskip("prosail")
pytest.importorskip("iadpython")


def _values(m: LeafMaterial) -> dict:
    return {f.name: getattr(m, f.name) for f in fields(LeafMaterial)}


@pytest.mark.parametrize("species", sorted(LEAF_MATERIALS))
def test_bundled_materials_regenerate_through_prospect(species):
    stored = LEAF_MATERIALS[species]
    new = from_prospect(**dict(stored.prospect), thickness_mm=stored.thickness_mm, ior=stored.ior,
                        roughness=stored.roughness, g=stored.transport_g, species=species)
    for name, v in _values(stored).items():
        w = getattr(new, name)
        if isinstance(v, str) or name == "prospect":
            assert v == w, name
        else:
            np.testing.assert_allclose(np.asarray(w, float), np.asarray(v, float), rtol=5e-4, err_msg=name)


def test_prospect_targets_are_the_research_notes_leaf():
    """N = 1.5, Cab = 40 (research notes): R ~ 0.07, T ~ 0.05 at 510 nm."""
    from scenes.leaf_material import PROSPECT_DEFAULTS, prospect_targets

    t = prospect_targets(**PROSPECT_DEFAULTS)
    assert abs(t["R_510"] - 0.07) < 0.01 and abs(t["T_510"] - 0.05) < 0.01


def test_material_file_round_trips(tmp_path):
    m = LEAF_MATERIALS["beech"]
    path = save_material(m, tmp_path / "beech.toml")
    assert load_material(path) == m


def test_scene_file_names_a_material_for_both_renderers(tmp_path):
    from dataclasses import replace

    from scenes.catalogue import get_scene
    from scenes.scene import load_scene, save_scene

    custom = replace(LEAF_MATERIALS["broadleaf"], species="custom", roughness=0.42)
    save_material(custom, tmp_path / "my-leaf.toml")
    scene = get_scene("leaf")
    scene.leaf_textures = replace(scene.leaf_textures, material="my-leaf.toml")
    save_scene(scene, tmp_path / "scene.toml")
    loaded = load_scene(tmp_path / "scene.toml")
    # realtime.forward.SceneRenderer and reference.scene_dict.scene_dict both take Scene.leaf_material()
    assert loaded.leaf_material() == custom
    assert get_scene("leaf").leaf_material() == LEAF_MATERIALS["broadleaf"]


@pytest.mark.parametrize("bad, word", [
    (dict(N=0.9), "N = 0.9: must be at least 1"),
    (dict(cab=-1.0), "cab = -1: must be at least 0"),
    (dict(cw=-0.01), "cw = -0.01: must be at least"),
    (dict(ant=float("nan")), "ant = nan: expected a finite number"),
    (dict(thickness_mm=0.0), "thickness_mm = 0: must be at least"),
    (dict(thickness_mm=-0.1), "thickness_mm = -0.1: must be at least"),
    (dict(thickness_mm=0.005), "cannot reach"),
])
def test_bad_prospect_input_is_one_line(bad, word):
    kw = dict(N=1.5, cab=40.0, car=8.0, ant=0.0, cbrown=0.0, cw=0.01, cm=0.009, thickness_mm=0.17)
    kw.update(bad)
    with pytest.raises(CanopyError) as exc:
        from_prospect(**kw)
    assert word in str(exc.value) and "\n" not in str(exc.value)


def test_material_fit_command(tmp_path):
    out = tmp_path / "leaf.toml"
    canopy = [sys.executable, "-m", "comparison.cli"]
    ok = subprocess.run(canopy + ["material", "fit", "--N", "1.6", "--cab", "30", "--out", str(out)],
                        capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert ok.returncode == 0, ok.stderr
    m = load_material(out)
    assert dict(m.prospect)["cab"] == 30.0 and np.all(m.unscattered_fraction("rgb") < 0.01)
    bad = subprocess.run(canopy + ["material", "fit", "--N", "0.5", "--out", str(tmp_path / "x.toml")],
                         capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert bad.returncode == 2 and "N = 0.5" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.toml").exists()


def test_material_file_out_of_range(tmp_path):
    import tomllib

    good = save_material(LEAF_MATERIALS["broadleaf"], tmp_path / "good.toml")
    text = Path(good).read_text()
    data = tomllib.loads(text)
    for key, value, word in (("transport_g", 1.5, "transport_g = 1.5: must be at most"), ("g", 1.2, "g = 1.2: must be at most"),
                             ("target_T_510", 0.95, "R + T must stay below 1")):
        bad = text.replace(f"{key} = {data[key]}\n", f"{key} = {value}\n")
        assert bad != text
        (tmp_path / "bad.toml").write_text(bad)
        with pytest.raises(CanopyError) as exc:
            load_material(tmp_path / "bad.toml")
        assert word in str(exc.value) and "bad.toml" in str(exc.value) and "\n" not in str(exc.value)
    missing = "\n".join(line for line in text.splitlines() if not line.startswith("isotropic_sigma_a_510"))
    (tmp_path / "bad.toml").write_text(missing)
    with pytest.raises(CanopyError, match="missing key.*isotropic_sigma_a_510"):
        load_material(tmp_path / "bad.toml")


def test_bad_material_file(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('format = "canopy-leaf-material"\nversion = 1\nspecies = "x"\nior = "high"\n')
    with pytest.raises(CanopyError, match="ior must be a non-negative number"):
        load_material(p)
    p.write_text('format = "canopy-leaf-material"\nversion = 1\nspecies = "x"\n')
    with pytest.raises(CanopyError, match="missing key"):
        load_material(p)
