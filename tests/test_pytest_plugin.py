"""The pytest plugin as a user sees it: a test file of their own, run by pytest with the plugin's options
(pytest's own ``pytester``; the plugin is loaded through its ``pytest11`` entry point)."""

from __future__ import annotations

import json

import pytest

USER_TEST = """
def test_leaf(canopy_render, canopy_golden):
    r = canopy_render("leaf", camera="back-lit", width=24, height=24, supersample=2)
    canopy_golden.check("leaf-24", r.scaled(SCALE), thresholds={"llvmpipe": {"relmse": 1e-5}, "gpu": {"relmse": 1e-3}})
"""


@pytest.fixture(scope="module", autouse=True)
def _imported(tmp_path_factory):
    """pytester's in-process runs drop the modules they import afterwards, and numpy's extension modules
    cannot be loaded twice: import everything a golden check touches here first."""
    from dataclasses import replace

    from comparison.golden import check_image, golden_thresholds, read_golden, write_diff_page, write_golden
    from realtime.forward import RenderOptions, render_scene
    from scenes.catalogue import get_scene

    scene = get_scene("leaf")
    scene.cameras["back-lit"] = replace(scene.camera("back-lit"), width=8, height=8)
    img = render_scene(scene, camera="back-lit", options=RenderOptions(supersample=1))
    d = tmp_path_factory.mktemp("warm")
    write_golden(d, "w", img, family="llvmpipe")
    res = check_image("w", img * 1.1, read_golden(d, "w"), thresholds=golden_thresholds({"relmse": 1e-6}))
    write_diff_page([(res, read_golden(d, "w"), img * 1.1)], d / "page")


def _write(pytester, scale):
    pytester.makepyfile(test_user=USER_TEST.replace("SCALE", repr(scale)))


def test_plugin_update_check_and_diff_page(pytester):
    assert pytester.parseconfig().pluginmanager.has_plugin("canopy")
    _write(pytester, 1.0)
    first = pytester.runpytest("--canopy-update-goldens", "--canopy-family", "llvmpipe")
    first.assert_outcomes(passed=1)
    first.stdout.fnmatch_lines(["*canopy goldens updated*", "leaf-24: new*"])
    sidecar = json.loads((pytester.path / "goldens" / "leaf-24.json").read_text())
    assert sidecar["family"] == "llvmpipe" and sidecar["params"]["scene"] == "leaf"
    assert sidecar["thresholds"] == {"llvmpipe": {"relmse": {"max": 1e-5}}, "gpu": {"relmse": {"max": 1e-3}}}

    pytester.runpytest("--canopy-family", "llvmpipe").assert_outcomes(passed=1)
    again = pytester.runpytest("--canopy-update-goldens", "--canopy-family", "llvmpipe")
    again.stdout.fnmatch_lines(["leaf-24: unchanged (byte-identical)*"])

    # 1 % brighter: fails the llvmpipe bound, passes the gpu family's looser one
    _write(pytester, 1.01)
    diffs = pytester.path / "diffs"
    failed = pytester.runpytest("--canopy-family", "llvmpipe", "--canopy-diff-dir", str(diffs))
    failed.assert_outcomes(failed=1)
    failed.stdout.fnmatch_lines(["*golden 'leaf-24' (realtime, renderer family llvmpipe): relmse = * "
                                 "(needs <= 1e-05); diff page: *report.html*"])
    pages = list(diffs.rglob("report.html"))
    assert len(pages) == 1 and "type=range" in pages[0].read_text()
    pytester.runpytest("--canopy-family", "gpu").assert_outcomes(passed=1)

    changed = pytester.runpytest("--canopy-update-goldens", "--canopy-family", "llvmpipe")
    changed.stdout.fnmatch_lines(["leaf-24: changed (relmse *"])


def test_missing_golden_says_how_to_make_it(pytester):
    _write(pytester, 1.0)
    res = pytester.runpytest()
    res.assert_outcomes(failed=1)
    res.stdout.fnmatch_lines(["*no golden 'leaf-24' in *goldens; run pytest --canopy-update-goldens to create it*"])
