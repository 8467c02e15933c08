"""The viewer, headless: under Xvfb (Mesa llvmpipe through GLX) the viewer runs a few frames in a
subprocess, saves a screenshot of the whole window, and the screenshot must show both the ImGui panel
and the tree. Also: the GUI's live edits (shadow map size, filter, sun) on a real window, the generic
dataclass editor's field kinds, and a clean one-line error without a display."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import pytest

# imgui's default dark style: TitleBgActive = (0.16, 0.29, 0.48), the focused window's title bar
IMGUI_TITLE_ACTIVE = np.array([41, 74, 122])
WINDOW = (800, 500)


@pytest.fixture(scope="module")
def xvfb_display():
    """A private Xvfb server; Xvfb picks a free display number itself (-displayfd)."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb); the viewer test needs an X server")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(write_fd), "-screen", "0", "1280x800x24", "-nolisten", "tcp",
                             "-noreset"], pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.close(write_fd)
    number = b""
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not number.endswith(b"\n"):
        ready, _, _ = select.select([read_fd], [], [], 0.2)
        if ready:
            chunk = os.read(read_fd, 16)
            if not chunk:
                break
            number += chunk
        elif proc.poll() is not None:
            break
    os.close(read_fd)
    if not number.strip().isdigit():
        proc.kill()
        err = proc.communicate(timeout=10)[1].decode(errors="replace").strip().splitlines()[-3:]
        pytest.skip(f"Xvfb could not be started: {' | '.join(err) or 'no display number reported'}")
    display = f":{number.decode().strip()}"
    yield display
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


def _env(display: str) -> dict:
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    return env


def _viewer_stats(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.startswith("viewer: ")]
    assert lines, f"no statistics line in the viewer's output:\n{stdout}"
    return json.loads(lines[-1][len("viewer: "):])


def test_screenshot_shows_gui_and_tree(xvfb_display, tmp_path):
    import imageio.v3 as iio

    shot = tmp_path / "viewer.png"
    cmd = [sys.executable, "-m", "realtime.cli_view", "view", "tree-dense", "--camera", "near",
           "--width", str(WINDOW[0]), "--height", str(WINDOW[1]), "--frames", "3", "--screenshot", str(shot),
           "--no-vsync", "--shadow-size", "1024", "--no-ao"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=_env(xvfb_display), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    stats = _viewer_stats(res.stdout)
    assert stats["frames"] == 3 and stats["window"] == list(WINDOW) and stats["render_size"] == list(WINDOW)
    assert stats["gl_renderer"]
    assert set(stats["gpu_ms"]) >= {"shadow", "depth", "color", "tonemap"}
    assert not (tmp_path / "imgui.ini").exists()

    image = iio.imread(shot)
    assert image.shape == (WINDOW[1], WINDOW[0], 3)
    x, y, w, h = (int(round(v)) for v in stats["gui_rect"])
    assert (x, y) == (8, 8) and w >= 300 and y + h <= WINDOW[1]

    # GUI: imgui's title bar colour along the panel's top row, and light text on the dark panel body
    title = image[y + 4:y + 14, x + 60:x + w - 10].reshape(-1, 3).astype(int)
    title_share = np.mean(np.abs(title - IMGUI_TITLE_ACTIVE).max(axis=1) <= 6)
    assert title_share > 0.6, f"imgui title bar colour on {title_share:.0%} of the title row"
    body = image[y + 30:y + h - 10, x + 4:x + w - 4].reshape(-1, 3).astype(int)
    assert np.mean(body.max(axis=1) < 60) > 0.3                     # the panel's dark background
    assert np.mean(body.min(axis=1) > 170) > 0.005                  # text

    # the tree: green leaf pixels in the scene part of the window, right of the panel
    scene = image[:, x + w + 10:].reshape(-1, 3).astype(int)
    r, g, b = scene[:, 0], scene[:, 1], scene[:, 2]
    leafy = np.mean((g > r + 15) & (g > b + 15))
    assert leafy > 0.02, f"green leaf pixels on {leafy:.1%} of the scene region"
    # and the panel is not the scene: no leaf-green inside it
    gui = image[y:y + h, x:x + w].reshape(-1, 3).astype(int)
    assert np.mean((gui[:, 1] > gui[:, 0] + 15) & (gui[:, 1] > gui[:, 2] + 15)) < 0.5 * leafy


def test_tree_dense_opens_on_the_ground_under_a_sky_that_is_not_blown_out(xvfb_display, tmp_path):
    """``canopy view tree-dense`` as a new user opens it (default camera): the lower half of the frame is
    the ground (not the black below-horizon sky), so the eye adaptation no longer blows the sky out to
    white. Measured on llvmpipe: mean sky luminance 0.54 (sRGB-encoded, 0..1) with the ground, 0.998
    without it (issue 16); ground pixels mean 0.35-0.39 per channel, 0.01 without."""
    import imageio.v3 as iio

    shot = tmp_path / "viewer.png"
    cmd = [sys.executable, "-m", "realtime.cli_view", "view", "tree-dense", "--width", str(WINDOW[0]),
           "--height", str(WINDOW[1]), "--frames", "6", "--screenshot", str(shot), "--no-vsync",
           "--shadow-size", "1024", "--no-ao"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=_env(xvfb_display), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    stats = _viewer_stats(res.stdout)
    x, y, w, h = (int(round(v)) for v in stats["gui_rect"])
    image = iio.imread(shot).astype(np.float64) / 255.0
    scene = image[:, x + w + 10:]
    top, bottom = scene[:WINDOW[1] // 4], scene[3 * WINDOW[1] // 4:]
    lum = lambda a: a[..., :3] @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    sky = top[..., 2] >= top[..., 0]                    # blue over red: sky, not leaves or bark
    assert sky.mean() > 0.5
    sky_lum = float(lum(top)[sky].mean())
    assert 0.2 < sky_lum < 0.85, f"mean sky luminance {sky_lum:.3f}: blown out (1) or black (0)"
    assert np.mean(np.all(top[sky] > 0.97, axis=1)) < 0.05          # hardly any white sky pixels
    ground = bottom.reshape(-1, 3)
    assert ground.mean() > 0.15 and np.mean(ground.max(axis=1) < 0.03) < 0.05   # the ground, not a black void


_LIVE_EDITS = r"""
import json, sys
from realtime.viewer.app import Viewer, ViewerOptions, create_window
from realtime.viewer.fly import sun_direction
from scenes.catalogue import get_scene

opts = ViewerOptions(scene="leaf", width=320, height=240, vsync=False, shadow_size=2048, ao=False)
wnd = create_window(opts)
v = Viewer(wnd, get_scene("leaf"), opts)
v.frame(1 / 60); wnd.swap_buffers()
old = v.pipeline.renderer.shadow
v.set_shadow_settings(size=1024, filter="vsm", bias_slope=1.0)
new = v.pipeline.renderer.shadow
v.scene.sun.direction = sun_direction(30.0, 20.0)
v.settings.bloom = False
v.settings.key = 0.3
for _ in range(2):
    v.frame(1 / 60); wnd.swap_buffers()
v.build_pipeline(force=True)   # what a forward-pass option (AO, shading) does: the shadow settings survive
rebuilt = v.pipeline.renderer.shadow.settings.size
wnd.size = (400, 300)           # a window resize rebuilds the pipeline at the new size
for _ in range(3):
    wnd.swap_buffers(); v.frame(1 / 60)
print(json.dumps({"rebuilt": rebuilt, "resized": [v.pipeline.width, v.pipeline.height],
                  "after_resize": v.pipeline.renderer.shadow.settings.size, "replaced": new is not old, "size": new.settings.size, "depth": new.depth.size[0],
                  "filter": new.settings.filter, "bias": new.settings.bias_slope,
                  "options": v.render_options.shadows.size, "frames": v.frames,
                  "history": len(v.history.cpu()), "passes": sorted(v.history.gpu_ms),
                  "animation": v.animation is not None}))
"""


def test_live_edits_recreate_the_shadow_pass(xvfb_display, tmp_path):
    res = subprocess.run([sys.executable, "-c", _LIVE_EDITS], capture_output=True, text=True, timeout=120,
                         env=_env(xvfb_display), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["replaced"] and out["size"] == out["depth"] == out["options"] == out["rebuilt"] == 1024
    assert out["filter"] == "vsm" and out["bias"] == 1.0
    assert out["resized"] == [400, 300] and out["after_resize"] == 1024
    assert out["frames"] == 6 and out["history"] == 6 and "shadow" in out["passes"]
    try:
        from realtime.animation import AnimationParams  # noqa: F401
        available = True
    except ImportError:
        available = False
    assert out["animation"] == available


def test_no_display_is_a_one_line_error(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run([sys.executable, "-m", "realtime.cli_view", "view", "leaf", "--frames", "1"],
                         capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert lines[-1].startswith("canopy: error: cannot open a pyglet window"), res.stderr[-2000:]


def test_dataclass_editor_field_kinds():
    from realtime.pipeline import PipelineSettings
    from realtime.viewer.gui import FrameHistory, default_range, field_kind

    kinds = {name: field_kind(getattr(PipelineSettings(), name)) for name in PipelineSettings.__dataclass_fields__}
    assert kinds["bloom"] == "bool" and kinds["key"] == "float" and kinds["color_shift"] == "vec3"
    assert all(k is not None for k in kinds.values())

    @dataclass
    class Params:
        strength: float = 0.5
        on: bool = True
        levels: int = 4
        wind: tuple = (0.0, -1.0, 0.0)
        name: str = "x"

    assert [field_kind(v) for v in vars(Params()).values()] == ["float", "bool", "int", "vec3", None]
    assert default_range(0.5) == (0.0, 2.0) and default_range((0.0, -1.0, 0.0)) == (-4.0, 4.0)

    h = FrameHistory(length=5)
    for i in range(8):
        h.add(10.0 + i, {"color": 1.0, "shadow": 4294.967295 if i == 0 else 2.0})
    assert len(h.cpu()) == 5 and h.gpu("shadow").tolist() == [2.0] * 5
    assert h.gpu_total().tolist() == [3.0] * 5 and h.latest() == {"color": 1.0, "shadow": 2.0}


def test_view_with_levels_of_detail(xvfb_display, tmp_path):
    """``canopy view --lod`` on a grove: frames render, and the far trees draw fewer triangles than all
    trees at full detail would."""
    from scenes.assets import load_tree

    cmd = [sys.executable, "-m", "realtime.cli_view", "view", "grove", "--width", "320", "--height", "240",
           "--frames", "2", "--no-vsync", "--shadow-size", "1024", "--no-ao", "--lod"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=_env(xvfb_display), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    stats = _viewer_stats(res.stdout)
    full = load_tree("tree-dense-ci").counts()["triangles"] * 9
    assert stats["frames"] == 2 and stats["lod"] and 0 < stats["drawn_triangles"] < full
