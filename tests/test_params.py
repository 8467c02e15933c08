"""realtime.params: the shading parameter set, its TOML files, and what each knob does in the renderer."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from scenes.errors import CanopyError


def test_defaults_are_the_thesis_model_and_the_shadow_settings():
    from realtime.params import PARAMS, ShadingParams
    from realtime.shadow import ShadowSettings

    p, s = ShadingParams(), ShadowSettings()
    assert (p.shadow_bias_constant, p.shadow_bias_slope, p.shadow_filter_radius) == \
        (s.bias_constant, s.bias_slope, s.poisson_radius)
    assert p.indirect_sun == 0.0 and p.translucency_rgb() == (1.0, 1.0, 1.0)
    for name, spec in PARAMS.items():
        assert spec.lo <= getattr(p, name) <= spec.hi, name
    assert {s.rebake for s in PARAMS.values()} == {None, "ao", "hl2"}


def test_toml_round_trip(tmp_path):
    from realtime.params import ShadingParams, load_params, write_params

    p = ShadingParams(ao_strength=0.731, indirect_sun=0.125, translucency_tint_b=1.5)
    path = write_params(p, tmp_path / "p.toml", info={"objective": 0.01, "spec": "x"})
    assert load_params(path) == p
    (tmp_path / "partial.toml").write_text("[params]\nsky_scale = 2\n")
    assert load_params(tmp_path / "partial.toml") == ShadingParams(sky_scale=2.0)


@pytest.mark.parametrize("text, needle", [
    ("[params]\nao_strenght = 1.0\n", "unknown parameter 'ao_strenght'"),
    ("[params]\nao_strength = 'high'\n", "'ao_strength' = 'high' must be a number in [0, 4]"),
    ("[params]\nao_strength = true\n", "must be a number"),
    ("[params]\nindirect_sun = 3.0\n", "'indirect_sun' = 3 is outside its range [0, 1]"),
    ("ao_strength = 1.0\n", "unknown top-level key 'ao_strength'"),
    ("[tune]\nx = 1\n", "no [params] table"),
    ("[params\n", "not valid TOML"),
])
def test_bad_files_give_one_line_errors(tmp_path, text, needle):
    from realtime.params import load_params

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CanopyError) as info:
        load_params(path)
    msg = str(info.value)
    assert needle in msg and "\n" not in msg and str(path) in msg
    with pytest.raises(CanopyError, match="no such parameter file"):
        load_params(tmp_path / "missing.toml")


def test_constructor_checks_ranges():
    from realtime.params import ShadingParams

    with pytest.raises(CanopyError, match=r"'sky_scale' = -1 is outside its range \[0, 4\]"):
        ShadingParams(sky_scale=-1.0)


def test_cli_rejects_a_bad_params_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[params]\nroughness_scale = 9\n")
    r = subprocess.run([sys.executable, "-c", "from comparison.cli import main; main()", "realtime", "render", "leaf",
                        "--out", str(tmp_path / "x.exr"), "--params", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "roughness_scale" in r.stderr and "[0.25, 4]" in r.stderr
    assert not (tmp_path / "x.exr").exists()


# ----------------------------------------------------------------------------------------------------
# the knobs in the renderer


@pytest.fixture(scope="module")
def tree():
    from scenes.catalogue import get_scene

    scene = get_scene("tree-dense-ci")
    scene.cameras["near"] = replace(scene.camera("near"), width=32, height=32)
    return scene


def _render(scene, **kw):
    from realtime.forward import RenderOptions, render_scene
    from realtime.params import ShadingParams

    params = kw.pop("params", None)
    opts = RenderOptions(supersample=1, leaf_shader="thesis", translucency_model="lambertian",
                         params=None if params is None else ShadingParams(**params), **kw)
    return render_scene(scene, camera="near", options=opts).astype(np.float64)


def test_default_params_render_exactly_as_before(tree, mitsuba_variant):
    np.testing.assert_array_equal(_render(tree), _render(tree, params={}))


def test_sky_term_is_linear_in_sky_scale(tree, mitsuba_variant):
    """The sky scale multiplies the ambient term only: L(2) - L(0) = 2 (L(1) - L(0)) on covered pixels."""
    l0, l1, l2 = (_render(tree, params={"sky_scale": s}) for s in (0.0, 1.0, 2.0))
    cov = l1[..., 3] == 1.0
    d1, d2 = (l1 - l0)[cov, :3], (l2 - l0)[cov, :3]
    assert d1.mean() > 1e-3
    np.testing.assert_allclose(d2, 2.0 * d1, atol=2e-5 + 1e-4 * np.abs(d1).max())


def test_ao_strength_zero_is_no_ao(tree, mitsuba_variant):
    """AO^0 = 1: the AO render at strength 0 equals the constant-ambient render (thesis Fig. 3.8)."""
    np.testing.assert_allclose(_render(tree, params={"ao_strength": 0.0}), _render(tree, ao=False), atol=2e-6)


def test_indirect_sun_adds_ao_times_sun(tree, mitsuba_variant):
    """With the sky off, the indirect sun is a uniform source k E_sun / pi under the AO: the added light
    is linear in k and positive everywhere the crown is seen."""
    a0, a1, a2 = (_render(tree, sky=False, params={"indirect_sun": k}) for k in (0.0, 0.1, 0.2))
    cov = a0[..., 3] == 1.0
    np.testing.assert_allclose((a2 - a0)[cov, :3], 2.0 * (a1 - a0)[cov, :3], atol=2e-5)
    assert np.all((a1 - a0)[cov, :3].sum(axis=-1) > 0.0)


def test_set_params_on_a_live_renderer_matches_a_fresh_one(tree, mitsuba_variant):
    """The tuner's path: one renderer, new parameters (a re-bake of the AO included) between frames."""
    from comparison.tune.engine import Evaluator
    from comparison.tune.spec import spec_from_dict
    from realtime.params import ShadingParams

    spec = spec_from_dict({"free": {"ao_strength": [0.5, 2.0]}, "train": [{"scene": "tree-dense-ci", "camera": "near",
                                                                           "width": 32, "height": 32}],
                           "held_out": [{"scene": "tree-dense-ci", "camera": "far", "width": 32, "height": 32}],
                           "render": {"leaf_shader": "thesis", "translucency_model": "lambertian", "supersample": 1},
                           "reference": {"kind": "realtime"}})
    changed = {"ao_strength": 1.3, "ao_leaf_albedo_scale": 0.4, "ao_bark_albedo_scale": 1.5,
               "shadow_filter_radius": 3.0, "translucency_scale": 1.2}
    ev = Evaluator(spec)
    try:
        ev.render(spec.train[0], ShadingParams())
        live = ev.render(spec.train[0], ShadingParams(**changed)).astype(np.float64)
    finally:
        ev.release()
    np.testing.assert_allclose(live, _render(tree, params=changed), atol=1e-6)


def test_ao_bounce_albedos_by_linearity_equal_a_direct_bake(mitsuba_variant):
    """ao_for_params combines three bakes (realtime.bake.ao: AO_2 = S + R S, R linear in the albedos); a
    bake run directly with the scaled albedos gives the same colours."""
    from realtime.bake.ao import bake_ao_detail
    from realtime.bake.cache import ao_for_params
    from scenes.assets import load_tree
    from scenes.textures import generate_leaf_textures

    tree = load_tree("tree-dense-ci")
    tex = generate_leaf_textures(species=tree.leaf_texture, resolution=64)
    bark = (0.2, 0.15, 0.1)
    kl, kb = 0.55, 1.7
    combined = ao_for_params(tree, tex, bark_albedo=bark, rays=8, leaf_albedo_scale=kl, bark_albedo_scale=kb)
    direct = bake_ao_detail(tree.branches, tree.leaves, tex, rays=8, bounces=2, bark_albedo=tuple(kb * b for b in bark),
                            leaf_albedo_scale=kl)
    np.testing.assert_allclose(combined["branches"], direct.branches, atol=2e-6)
    np.testing.assert_allclose(combined["leaves_front"], direct.leaves_front, atol=2e-6)
    np.testing.assert_allclose(combined["leaves_back"], direct.leaves_back, atol=2e-6)
    default = ao_for_params(tree, tex, bark_albedo=bark, rays=8)
    assert combined["leaves_front"].mean() != pytest.approx(default["leaves_front"].mean(), rel=1e-3)
