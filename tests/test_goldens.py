"""Canopy's own golden set, checked through its pytest plugin (comparison.pytest_plugin).

The goldens in tests/goldens/ are 64x64 real-time views made on Mesa llvmpipe (their sidecars record the
renderer strings) plus one path-traced golden of the back-lit leaf. Regenerate them with
``pytest tests/test_goldens.py --canopy-update-goldens`` after an intended change of the renderer.

Deliberately wrong renders must fail their golden and write a diff page: translucency off, the leaf
texture's v flipped, and the brightness scaled by 5 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

#: name -> (scene, camera, supersample, options)
VIEWS = {
    "leaf-front-lit": ("leaf", "front-lit", 4, {}),
    "leaf-back-lit": ("leaf", "back-lit", 4, {}),
    "leaf-grazing": ("leaf", "grazing", 4, {}),
    "tree-near": ("tree-dense-ci", "near", 2, {"leaf_shader": "thesis", "translucency_model": "lambertian"}),
}


def _render(canopy_render, name, **extra):
    scene, camera, ss, options = VIEWS[name]
    return canopy_render(scene, camera=camera, width=64, height=64, supersample=ss, **{**options, **extra})


@pytest.mark.parametrize("name", sorted(VIEWS))
def test_realtime_golden(canopy_render, canopy_golden, name):
    import json

    result = canopy_golden.check(name, _render(canopy_render, name))
    assert result.passed
    # the same GL renderer and inputs: byte-identical to the stored golden
    sidecar = json.loads((canopy_golden.folder / f"{name}.json").read_text())
    from realtime.context import gl_info

    if sidecar["renderer"]["gl_renderer"] == gl_info().renderer:
        assert result.identical, result.metrics


def test_leaf_against_path_traced_golden(canopy_render, canopy_golden, mitsuba_variant):
    """The back-lit leaf against its path-traced golden (64x64, 128 spp in 16 passes): the same physics
    on both sides, so the difference must be Monte Carlo noise (noise-aware test, alpha 0.01)."""
    from dataclasses import replace

    from reference.render import render_reference
    from scenes.catalogue import get_scene

    def reference():
        scene = get_scene("leaf")
        scene.cameras["back-lit"] = replace(scene.camera("back-lit"), width=64, height=64)
        return render_reference(scene, camera="back-lit", spp=128, passes=16, seed=0)

    result = canopy_golden.check_reference("leaf-back-lit-pathtraced", _render(canopy_render, "leaf-back-lit"),
                                           reference=reference)
    assert result.metrics["noise_aware_pass_fraction"] >= 0.9975


WRONG = {
    "translucency-off": ("leaf-back-lit", lambda r, c: _render(c, "leaf-back-lit", translucency=False)),
    "texture-v-flipped": ("leaf-front-lit", lambda r, c: _render(c, "leaf-front-lit", flip_v=True)),
    "brightness-x1.05": ("leaf-front-lit", lambda r, c: _render(c, "leaf-front-lit").scaled(1.05)),
    "tree-brightness-x1.05": ("tree-near", lambda r, c: _render(c, "tree-near").scaled(1.05)),
}


@pytest.mark.parametrize("wrong", sorted(WRONG))
def test_wrong_render_fails_its_golden(canopy_render, canopy_golden, wrong, request):
    if request.config.getoption("--canopy-update-goldens"):
        pytest.skip("goldens are being rewritten")
    name, make = WRONG[wrong]
    with pytest.raises(pytest.fail.Exception) as info:
        canopy_golden.check(name, make(None, canopy_render))
    message = str(info.value)
    assert f"golden '{name}'" in message and "needs" in message
    page = Path(message.rsplit("diff page: ", 1)[1].strip())
    assert page.is_file()
    html = page.read_text()
    assert "type=range" in html and "flip_ldr" in html and "failing_pixel_share" in html
    assert (page.parent / name / "flip_ldr.png").is_file()


def test_goldens_record_their_renderer():
    import json

    folder = Path(__file__).parent / "goldens"
    sidecars = sorted(folder.glob("*.json"))
    assert {p.stem for p in sidecars} >= set(VIEWS) | {"leaf-back-lit-pathtraced"}
    for p in sidecars:
        data = json.loads(p.read_text())
        assert data["family"] in ("llvmpipe", "gpu")
        assert data["renderer"]["gl_renderer"] and data["params"]
        assert data["thresholds"]["default"]
        assert data["image"]["width"] == 64 and len(data["image"]["sha256"]) == 64
        if data["kind"] == "reference":
            assert data["dof"] == 15 and data["renderer"]["mitsuba_variant"]


def test_realtime_render_is_deterministic(canopy_render):
    """Same inputs, same GL renderer: byte-identical, in this process and in a fresh one."""
    import subprocess
    import sys

    a = _render(canopy_render, "leaf-back-lit").image
    b = _render(canopy_render, "leaf-back-lit").image
    assert a.tobytes() == b.tobytes()
    code = ("import sys, numpy as np; from dataclasses import replace; from scenes.catalogue import get_scene; "
            "from realtime.forward import RenderOptions, render_scene; s = get_scene('leaf'); "
            "s.cameras['back-lit'] = replace(s.camera('back-lit'), width=64, height=64); "
            "sys.stdout.buffer.write(render_scene(s, camera='back-lit', options=RenderOptions(supersample=4)).tobytes())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    assert out == a.tobytes()


def test_reference_with_one_seed_is_identical(mitsuba_variant, leaf_scene):
    from tests.helpers import small

    from reference.render import render_reference

    scene = small(leaf_scene, "back-lit", size=24)
    r1, r2, r3 = (render_reference(scene, camera="back-lit", spp=8, passes=2, seed=s) for s in (5, 5, 6))
    assert r1.mean.tobytes() == r2.mean.tobytes() and r1.variance.tobytes() == r2.variance.tobytes()
    assert not np.array_equal(r1.mean, r3.mean)
