"""End to end: the quick suite at a tiny resolution, and deliberately wrong renders that must fail."""

import json

import pytest

from comparison.suites import get_suite
from comparison.validate import RenderHooks, run_suite

SIZE, SPP = (64, 64), 128


@pytest.fixture(scope="module")
def good(tmp_path_factory, mitsuba_variant):
    out = tmp_path_factory.mktemp("quick")
    return out, run_suite(get_suite("quick"), out, resolution=SIZE, spp=SPP, quiet=True, only="leaf")


def test_quick_suite_agrees(good):
    """The Lambertian leaf shader has the reference's physics (Lambertian reflection and transmission, sun +
    unoccluded constant sky), so the images must agree to within Monte Carlo noise and sampling.
    What it still lacks against a real leaf, and what the thesis shader adds on both sides: normal mapping,
    Cook-Torrance specularity on the front, the HL2 subsurface translucency map from a volumetric slab,
    shadows and ambient occlusion (one leaf casts none on itself)."""
    out, result = good
    assert result.passed, [e.failures for e in result.experiments]
    for e in result.experiments:
        assert e.metrics["relmse"] < 1e-3
        assert e.metrics["noise_aware_pass_fraction"] >= 0.9975


def test_outputs_and_json_keys(good):
    out, result = good
    data = json.loads((out / "metrics.json").read_text())
    assert {"suite", "passed", "environment", "experiments", "timings_s"} <= set(data)
    assert {"gl_renderer", "mitsuba_variant"} <= set(data["environment"])
    assert data["suite"] == "quick" and data["passed"] is True
    for name, exp in data["experiments"].items():
        assert {"metrics", "thresholds", "passed"} <= set(exp)
        for key in ("reference_exr", "realtime_exr", "reference_png", "realtime_png", "flip_ldr_png"):
            assert (out / exp["images"][key]).is_file(), (name, key)
    html = (out / "report.html").read_text()
    assert "type=range" in html and "flip_ldr" in html and "leaf-back-lit" in html


def test_translucency_off_fails(tmp_path, mitsuba_variant):
    result = run_suite(get_suite("quick"), tmp_path, resolution=SIZE, spp=SPP, quiet=True, only="leaf",
                       hooks=RenderHooks(translucency=False))
    assert not result.passed
    back = next(e for e in result.experiments if e.name == "leaf-back-lit")
    assert not back.passed and back.metrics["psnr_ldr"] < 30


def test_flipped_leaf_fails(tmp_path, mitsuba_variant):
    result = run_suite(get_suite("quick"), tmp_path, resolution=SIZE, spp=SPP, quiet=True, only="leaf",
                       hooks=RenderHooks(flip_v=True))
    assert not any(e.passed for e in result.experiments)
    # tip and petiole swapped: the silhouette moves (the grazing view sees the leaf edge-on, so less)
    assert all(e.metrics["coverage_mismatch"] > 0.01 for e in result.experiments if e.name != "leaf-grazing")


def test_tree_experiments_pass_at_their_size(tmp_path, mitsuba_variant):
    """The quick suite's tree experiments at their own size and spp (128x128, 256 spp): the thresholds
    bound what the shadow-map, AO and dome approximations reach against path-traced GI."""
    result = run_suite(get_suite("quick"), tmp_path, quiet=True, only="tree-near")
    assert [e.name for e in result.experiments] == ["tree-near", "tree-near-constant-ambient"]
    assert result.passed, [e.failures for e in result.experiments]
    # the reference is rendered once and shared by the AO and the baseline experiment
    assert result.experiments[1].timings_s["reference"] < 0.5 * result.experiments[0].timings_s["reference"]


def test_animation_section(tmp_path):
    """The report's animation checks pass their thresholds and the frame strips are written; a strong
    wind moves the tree more than a slight one."""
    import numpy as np

    from comparison.animation_report import animation_section
    from scenes.imageio import read_png

    section = animation_section(tmp_path)
    assert section["passed"], section["failures"]
    assert section["metrics"]["gpu_numpy_error"] < 1e-4
    slight = read_png(tmp_path / section["images"]["wind_slight_png"])
    strong = read_png(tmp_path / section["images"]["wind_strong_png"])
    frames = lambda img: np.split(img, 6, axis=1)  # noqa: E731
    motion = [np.mean([np.abs(f - frames(img)[0]).mean() for f in frames(img)[1:]]) for img in (slight, strong)]
    assert motion[1] > motion[0] > 0


def test_params_file_reaches_the_renders_and_the_report(tmp_path, mitsuba_variant):
    """``--params`` (canopy tune's tuned.toml): the real-time side renders with it and the report names it."""
    params = tmp_path / "tuned.toml"
    params.write_text("[params]\nsky_scale = 3.0\n[tune]\nspec = 'test'\n")
    kw = dict(resolution=(32, 32), spp=32, quiet=True, only="leaf-front")
    plain = run_suite(get_suite("quick"), tmp_path / "plain", **kw)
    tuned = run_suite(get_suite("quick"), tmp_path / "tuned", params_file=params, **kw)
    assert tuned.environment["shading_params_file"] == str(params.resolve())
    assert "sky_scale = 3" in tuned.environment["shading_params"]
    assert "shading_params_file" not in plain.environment
    assert tuned.experiments[0].metrics["relmse"] > plain.experiments[0].metrics["relmse"]
    assert str(params.resolve()) in (tmp_path / "tuned" / "report.html").read_text()
    data = json.loads((tmp_path / "tuned" / "metrics.json").read_text())
    assert data["environment"]["shading_params_file"] == str(params.resolve())
