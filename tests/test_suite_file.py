"""Suites as TOML files: the bundled ones, a user's own end to end, and one-line errors naming file, line, key."""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from comparison.suite_file import bundled_suite_names, load_suite, suite_from_toml, suite_to_toml
from comparison.suites import get_suite
from scenes.errors import CanopyError


def test_bundled_suites_are_files_that_round_trip():
    assert {"quick", "full"} <= set(bundled_suite_names())
    quick = get_suite("quick")
    assert quick.path.endswith("suite_files/quick.toml")
    assert [e.name for e in quick.experiments][:3] == ["leaf-front-lit", "leaf-back-lit", "leaf-grazing"]
    assert quick.animation and quick.visibility and quick.ao_probes and quick.leaf_study == "quick"
    leaf = {t.metric: t for t in quick.experiments[0].thresholds}
    assert leaf["noise_aware_pass_fraction"].min == 0.9975 and leaf["relmse"].max == 1e-3
    tree = quick.experiments[3]
    assert dict(tree.render) == {"leaf_shader": "thesis", "translucency_model": "lambertian"}
    assert (tree.width, tree.spp, tree.supersample) == (128, 256, 2)
    for name in ("quick", "full"):
        s = get_suite(name)
        again = suite_from_toml(suite_to_toml(s), path=s.path)
        assert replace(again, path=None) == replace(s, path=None)


GOOD = """
format_version = 1
[suite]
name = "mine"
alpha = 0.05

[thresholds.loose]
relmse = { max = 0.01 }
psnr_ldr = { min = 30.0 }

[[experiments]]
name = "a"
scene = "leaf"
camera = "front-lit"
thresholds = "loose"

[[experiments]]
name = "b"
scene = "leaf"
camera = "back-lit"
spp = 64
thresholds = { relmse = { max = 0.02 } }
render = { translucency = true }
"""


def test_good_suite_parses():
    s = suite_from_toml(GOOD, path="mine.toml")
    assert s.name == "mine" and s.alpha == 0.05
    assert [e.name for e in s.experiments] == ["a", "b"]
    assert s.experiments[1].spp == 64 and s.experiments[1].thresholds[0].max == 0.02


# (replace this, with that) in GOOD -> the line and the key the message must name
BAD = [
    ('spp = 64', 'spp = "many"', 21, "experiments[1].spp", "expected an integer"),
    ('spp = 64', 'spp = 64\nsamples = 3', 22, "experiments[1].samples", "unknown key 'samples'"),
    ('relmse = { max = 0.01 }', 'relmse = { max = 0.01 }\nrelmsee = { max = 1 }', 9, "thresholds.loose.relmsee",
     "unknown metric"),
    ('thresholds = "loose"', 'thresholds = "tight"', 15, "experiments[0].thresholds", "no threshold set 'tight'"),
    ('psnr_ldr = { min = 30.0 }', 'psnr_ldr = { min = 30.0, max = 20.0 }', 9, "thresholds.loose.psnr_ldr",
     "min 30 exceeds max 20"),
    ('alpha = 0.05', 'alpha = 1.5', 5, "suite.alpha", "strictly between 0 and 1"),
    ('render = { translucency = true }', 'render = { translucency = 1 }', 23, "experiments[1].render.translucency",
     "expected a bool"),
    ('render = { translucency = true }', 'render = { glow = true }', 23, "experiments[1].render.glow",
     "unknown real-time option"),
    ('camera = "front-lit"\n', '', 11, "experiments[0]", "missing key 'camera'"),
    ('name = "b"', 'name = "a"', 18, "experiments[1].name", "used twice"),
    ('[suite]', '[suit]', 3, "suit", "unknown key 'suit'"),
    ('spp = 64', 'spp = = 64', 21, "", "malformed TOML"),
]


@pytest.mark.parametrize("old,new,line,key,what", BAD, ids=[b[3] or "syntax" for b in BAD])
def test_malformed_suite_names_file_line_and_key(old, new, line, key, what):
    text = GOOD.replace(old, new, 1)
    assert text != GOOD
    with pytest.raises(CanopyError) as info:
        suite_from_toml(text, path="mine.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"mine.toml:{line}: "), msg
    assert key in msg and what in msg, msg


def test_suite_file_paths_are_relative_to_it(tmp_path):
    from scenes.catalogue import get_scene
    from scenes.scene import save_scene

    save_scene(get_scene("leaf"), tmp_path / "scenes" / "my-leaf.toml")
    (tmp_path / "s.toml").write_text(GOOD.replace('scene = "leaf"\ncamera = "front-lit"',
                                                  'scene = "scenes/my-leaf.toml"\ncamera = "front-lit"'))
    s = load_suite(tmp_path / "s.toml")
    assert s.experiments[0].scene == str(tmp_path / "scenes" / "my-leaf.toml")
    with pytest.raises(CanopyError, match=r"no such suite file"):
        get_suite(str(tmp_path / "missing.toml"))
    with pytest.raises(CanopyError, match=r"unknown suite 'quik'"):
        get_suite("quik")


def test_user_suite_runs_end_to_end(tmp_path, mitsuba_variant):
    """``canopy validate --suite FILE.toml``: a user's suite with its own thresholds and alpha."""
    import json

    from typer.testing import CliRunner

    from comparison.cli import app

    suite = tmp_path / "tiny.toml"
    suite.write_text(GOOD.replace('spp = 64', 'spp = 32\npasses = 8\nwidth = 32\nheight = 32')
                     .replace('camera = "front-lit"', 'camera = "front-lit"\nwidth = 32\nheight = 32\nspp = 32'))
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["validate", "--suite", str(suite), "--out", str(out), "--quiet", "--seed", "3"])
    data = json.loads((out / "metrics.json").read_text())
    assert data["suite"] == "mine" and set(data["experiments"]) == {"a", "b"}
    assert data["experiments"]["b"]["reference"]["seed"] == 3 and data["experiments"]["b"]["reference"]["spp"] == 32
    assert data["experiments"]["a"]["thresholds"] == {"relmse": {"max": 0.01}, "psnr_ldr": {"min": 30.0}}
    assert res.exit_code == (0 if data["passed"] else 1)
    assert (out / "report.html").is_file()
    assert re.search(r"suite mine (passed|FAILED)", res.output)
