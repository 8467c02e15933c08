"""``canopy check``: renders against goldens by name, JUnit / JSON / HTML, exit codes 0 / 1 / 2."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from comparison.check import run_check
from comparison.golden import read_golden
from scenes.imageio import read_exr, write_exr

GOLDENS = Path(__file__).parent / "goldens"
REALTIME = ["leaf-back-lit", "leaf-front-lit", "leaf-grazing", "tree-near"]


def _canopy(*args, cwd=None):
    code = "import sys; from comparison.cli import main; sys.argv = ['canopy'] + sys.argv[1:]; main()"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.fixture
def goldens(tmp_path):
    """A copy of the project's real-time goldens."""
    d = tmp_path / "goldens"
    d.mkdir()
    for n in REALTIME:
        for ext in (".exr", ".json"):
            shutil.copy(GOLDENS / f"{n}{ext}", d / f"{n}{ext}")
    return d


def _renders(tmp_path, edits=None):
    """The goldens' images as renders, with ``edits[name](image) -> image or None (left out)``."""
    d = tmp_path / "renders"
    d.mkdir(exist_ok=True)
    for n in REALTIME:
        img = read_exr(GOLDENS / f"{n}.exr")
        if edits and n in edits:
            img = edits[n](img)
            if img is None:
                continue
        write_exr(d / f"{n}.exr", img)
    return d


def test_identical_renders_pass_with_junit_and_json(tmp_path, goldens):
    renders = _renders(tmp_path)
    out = _canopy("check", "--goldens", goldens, "--renders", renders, "--junit", tmp_path / "j.xml",
                  "--json", tmp_path / "r.json", "--family", "llvmpipe")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "4/4 images passed" in out.stdout
    suite = ET.parse(tmp_path / "j.xml").getroot().find("testsuite")
    cases = suite.findall("testcase")
    assert sorted(c.get("name") for c in cases) == REALTIME and suite.get("failures") == "0"
    assert all(c.find("failure") is None for c in cases)
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["passed"] and all(v["identical"] for v in data["images"].values())


def test_each_problem_fails_with_its_own_message(tmp_path, goldens):
    def nan(img):
        img = img.copy()
        img[3, 5, 1] = np.nan
        img[7, 7, 0] = np.inf
        return img

    renders = _renders(tmp_path, {
        "leaf-back-lit": nan,
        "leaf-front-lit": lambda img: img[:32, :48],
        "leaf-grazing": lambda img: None,
        "tree-near": lambda img: np.concatenate([img[..., :3] * 1.05, img[..., 3:]], axis=-1),
    })
    write_exr(renders / "new-view.exr", read_exr(GOLDENS / "leaf-front-lit.exr"))
    out = _canopy("check", "--goldens", goldens, "--renders", renders, "--junit", tmp_path / "j.xml",
                  "--html", tmp_path / "html")
    assert out.returncode == 1, out.stdout + out.stderr
    cases = {c.get("name"): c.find("failure") for c in ET.parse(tmp_path / "j.xml").getroot().iter("testcase")}
    assert set(cases) == set(REALTIME) | {"new-view"}
    msg = {k: v.get("message") for k, v in cases.items()}
    assert msg["leaf-back-lit"] == "render has 2 NaN or infinite pixel(s) of 4096"
    assert msg["leaf-front-lit"] == "size mismatch: render 48x32, golden 64x64"
    assert msg["leaf-grazing"].startswith("missing render: no ")
    assert msg["new-view"].startswith("extra image: ") and "--update" in msg["new-view"]
    assert "relmse = " in msg["tree-near"] and "needs <= 0.0001" in msg["tree-near"]
    html = (tmp_path / "html" / "report.html").read_text()
    assert "tree-near" in html and "type=range" in html
    assert (tmp_path / "html" / "tree-near" / "flip_ldr.png").is_file()


def test_bad_input_exits_2_with_one_line(tmp_path, goldens):
    renders = _renders(tmp_path)
    out = _canopy("check", "--goldens", tmp_path / "nope", "--renders", renders)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "--goldens" in out.stderr
    (goldens / "tree-near.json").write_text("{ not json")
    out = _canopy("check", "--goldens", goldens, "--renders", renders)
    assert out.returncode == 2 and "tree-near.json: malformed sidecar JSON" in out.stderr
    (tmp_path / "bad.toml").write_text("[suite]\nalpha = 2\n")
    out = _canopy("check", "--goldens", goldens, "--renders", renders, "--suite", tmp_path / "bad.toml")
    assert out.returncode == 2 and "bad.toml:2: suite.alpha" in out.stderr


def test_update_writes_goldens_and_reports_changes(tmp_path):
    goldens = tmp_path / "g"
    renders = _renders(tmp_path)
    first = run_check(goldens, renders, update=True, family="llvmpipe")
    assert first.passed and {c.update.status for c in first.cases} == {"new"}
    again = run_check(goldens, renders, update=True, family="llvmpipe")
    assert {c.update.status for c in again.cases} == {"unchanged"}
    img = read_exr(renders / "tree-near.exr")
    img[..., :3] *= 1.05
    write_exr(renders / "tree-near.exr", img)
    changed = run_check(goldens, renders, update=True, family="llvmpipe")
    upd = {c.name: c.update for c in changed.cases}
    assert upd["tree-near"].status == "changed" and upd["leaf-back-lit"].status == "unchanged"
    assert upd["tree-near"].metrics["relmse"] > 1e-4 and "relmse" in upd["tree-near"].describe()
    assert read_golden(goldens, "tree-near").image.tobytes() == img.tobytes()


def test_suite_names_and_golden_thresholds(tmp_path, goldens):
    """With --suite the experiment names pick the renders (NAME/realtime.exr, canopy validate's layout)
    and the suite's [golden] thresholds, per renderer family, replace the sidecars'."""
    suite = tmp_path / "s.toml"
    suite.write_text("""
[suite]
name = "s"
[[experiments]]
name = "tree-near"
scene = "tree-dense-ci"
camera = "near"
[golden]
pixel_tolerance = 0.05
[golden.thresholds.default]
relmse = { max = 1e-6 }
[golden.thresholds.gpu]
relmse = { max = 0.01 }
""")
    renders = tmp_path / "out"
    img = read_exr(GOLDENS / "tree-near.exr")
    img[..., :3] *= 1.02
    write_exr(renders / "tree-near" / "realtime.exr", img)
    strict = run_check(goldens, renders, suite=suite, family="llvmpipe")
    loose = run_check(goldens, renders, suite=suite, family="gpu")
    names = {c.name: c.result for c in strict.cases}
    assert not names["tree-near"].passed and names["tree-near"].thresholds == {"relmse": {"max": 1e-6}}
    assert "is not an experiment of the suite" in names["leaf-front-lit"].failures[0]
    assert {c.name: c.result for c in loose.cases}["tree-near"].passed


def test_failing_pixel_share_counts_pixels_with_any_channel_off():
    """Filament renderdiff / idiff -failpercent semantics, checked on a hand-made pair."""
    from comparison.metrics import compare_images, failing_pixel_share

    ref = np.full((10, 10, 4), 0.5)
    test = ref.copy()
    test[0, 0, 0] += 0.1          # one channel of one pixel
    test[1, 1, :3] += 0.1         # every colour channel of another: still one pixel
    test[2, 2, 3] = 0.0           # coverage alone
    test[3, 3, 1] += 0.01         # within the tolerance
    assert failing_pixel_share(ref, test, tolerance=0.05) == pytest.approx(3 / 100)
    assert failing_pixel_share(ref, test, tolerance=0.0) == pytest.approx(4 / 100)
    # compare_images applies it to the tone-mapped colour (one exposure from the reference) plus alpha
    r = compare_images(ref, test, pixel_tolerance=1e-6)
    assert r["metrics"]["failing_pixel_share"] == pytest.approx(4 / 100)
    assert r["maps"]["failing_pixels"].sum() == 4


def test_identical_shortcut_matches_the_computed_metrics():
    """A byte-identical render skips compare_images; the values it reports are what compare_images gives."""
    from comparison.golden import check_image
    from comparison.metrics import compare_images

    g = read_golden(GOLDENS, "tree-near")
    computed = compare_images(g.image, g.image.copy(), pixel_tolerance=g.thresholds.pixel_tolerance)["metrics"]
    fast = check_image("tree-near", g.image.copy(), g, family="llvmpipe")
    assert fast.identical and fast.comparison is None
    assert fast.metrics == pytest.approx(computed, abs=1e-12)
    assert check_image("tree-near", g.image.copy(), g, family="llvmpipe", maps=True).comparison is not None
