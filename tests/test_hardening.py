"""Hardening: bad input ends in one line and exit 2, before any work and without debris;
SIGINT / SIGTERM end in a clean 130 / 143; the asset cache survives corruption.

Pure validation cases run the real ``canopy`` entry point in-process (:func:`scenes.signals.run_cli`
on :data:`comparison.cli.app`, stdout and stderr captured): the same code path as the console script,
without a second or two of interpreter start-up per case. A handful of them run again as real
subprocesses (one line on the real stderr, no traceback), and everything about signals, read-only
mounts and a fresh process's cache runs in subprocesses.

Every bad case checks: exit status 2, exactly one non-empty line on stderr starting ``canopy: error:``,
no traceback, the expected words in it, and no file or folder added under the working folder or the
asset cache.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
LONG = "a" * 300


# --------------------------------------------------------------------------------------------------
# helpers

def _tree(path: Path) -> set[str]:
    if not path.exists():
        return set()
    return {str(p.relative_to(path)) for p in path.rglob("*")} | {"."}


def _cache() -> Path:
    from scenes.cache import cache_dir

    return cache_dir()


def assert_one_line_error(rc: int, err: str, needle: str | tuple[str, ...] = ()) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (rc, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("canopy: error: "), err
    assert "Traceback" not in err
    for n in (needle,) if isinstance(needle, str) else needle:
        assert n.lower() in lines[0].lower(), (n, lines[0])
    return lines[0]


def run_inprocess(args: list[str], capsys) -> tuple[int, str, str]:
    from comparison.cli import app
    from scenes.signals import run_cli

    capsys.readouterr()
    rc = run_cli(app, args=[str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def run_canopy(args, *, env=None, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "comparison.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=full_env, cwd=cwd)


def start_canopy(args, *, env=None, cwd=None) -> subprocess.Popen:
    full_env = dict(os.environ, **(env or {}))
    return subprocess.Popen([sys.executable, "-m", "comparison.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=full_env, cwd=cwd)


def _wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None, poll_s: float = 0.01) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(poll_s)
    return False


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working folder with a regular file, a folder, a scene TOML, a camera path and small images."""
    import tomli_w

    from realtime.camera_path import CameraPath
    from scenes.catalogue import get_scene
    from scenes.imageio import write_exr
    from scenes.scene import scene_to_dict

    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a regular file\n")
    (tmp_path / "EDIR").mkdir()
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("not a validation output\n")
    leaf = scene_to_dict(get_scene("leaf"))
    (tmp_path / "leaf.toml").write_text(tomli_w.dumps(leaf))
    path = CameraPath.from_dict({"keys": [
        {"time": 0.0, "position": [0.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0], "fov_y_deg": 40.0},
        {"time": 1.0, "position": [0.2, 0.0, 1.0], "target": [0.0, 0.0, 0.0], "fov_y_deg": 40.0}]})
    path.save(tmp_path / "p.toml")
    far = path.to_dict()
    far["keys"][1]["time"] = 1e9
    (tmp_path / "far.json").write_text(json.dumps(far))
    rng = np.random.default_rng(0)
    img = (0.2 + 0.5 * rng.random((8, 8, 3))).astype(np.float32)
    write_exr(tmp_path / "ref.exr", img)
    write_exr(tmp_path / "tst.exr", img * 1.01)
    write_exr(tmp_path / "black.exr", np.zeros((8, 8, 3), np.float32))
    write_exr(tmp_path / "var.exr", np.full((8, 8, 3), 1e-4, np.float32), channels=("var.R", "var.G", "var.B"))
    return tmp_path


def _scene_variant(work: Path, name: str, edit) -> str:
    import tomllib

    import tomli_w

    data = tomllib.loads((work / "leaf.toml").read_text())
    edit(data)
    (work / name).write_text(tomli_w.dumps(data))
    return name


# --------------------------------------------------------------------------------------------------
# bad options: each exits 2 with one line, before any work, leaving nothing behind

BAD_OPTIONS = [
    # zero or negative means an error, never "use the default"
    (["realtime", "render", "leaf", "--width", "0", "--out", "w0.exr"], "--width"),
    (["realtime", "render", "leaf", "--height", "-3", "--out", "h.exr"], "--height"),
    (["realtime", "render", "leaf", "--supersample", "0", "--out", "s.exr"], "--supersample"),
    (["realtime", "render", "leaf", "--width", "8000", "--supersample", "4", "--out", "big.exr"], "framebuffer"),
    (["reference", "render", "leaf", "--width", "0", "--out", "w0.exr"], "--width"),
    (["reference", "render", "leaf", "--spp", "0", "--out", "r.exr"], "--spp"),
    (["reference", "render", "leaf", "--passes", "1", "--out", "r.exr"], "--passes"),
    (["reference", "render", "leaf", "--seed", "-1", "--out", "r.exr"], "--seed"),
    (["reference", "render", "leaf", "--seed", "99999999999", "--out", "r.exr"], ("--seed", "32-bit")),
    (["reference", "render", "leaf", "--out", "r.png"], ".exr"),
    (["reference", "render", "leaf", "--variant", "gpu_rgb", "--out", "r.exr"], "--variant"),
    (["validate", "--variant", "gpu_rgb", "--out", "v"], "--variant"),
    (["doctor", "--variant", "gpu_rgb"], "--variant"),
    (["validate", "--only", "leaf-back-lit", "--spp", "0", "--out", "v"], "--spp"),
    (["validate", "--only", "leaf-back-lit", "--resolution", "0", "--out", "v"], "--resolution"),
    (["validate", "--only", "leaf-back-lit", "--resolution", "-8", "--out", "v"], "--resolution"),
    (["validate", "--only", "leaf-back-lit", "--resolution", "100000", "--out", "v"], "--resolution"),
    (["validate", "--only", "no-such-experiment", "--out", "v"], "no experiment"),
    (["realtime", "poster", "leaf", "--supersample", "0", "--out", "p.png"], "--supersample"),
    (["realtime", "poster", "leaf", "--tile", "100000", "--out", "p.png"], "--tile"),
    (["realtime", "poster", "leaf", "--tile", "8", "--out", "p.png"], "--tile"),
    (["realtime", "poster", "leaf", "--width", "100000", "--height", "100000", "--out", "p.png"], "memory"),
    (["realtime", "poster", "leaf", "--width", "0", "--out", "p.png"], "width"),
    (["bench", "--frames", "0", "--out", "b.json"], "--frames"),
    (["bench", "--warmup", "-1", "--out", "b.json"], "--warmup"),
    (["bench", "--max-trees", "0", "--out", "b.json"], "--max-trees"),
    (["bench", "--size", "0x10", "--out", "b.json"], "--size"),
    (["bench", "--size", "wide", "--out", "b.json"], "--size"),
    (["bench", "-e", "nope", "--out", "b.json"], "unknown experiment"),
    (["bench", "--flush-every", "0", "--out", "b.json"], "--flush-every"),
    (["bench", "--tree", "no-such-tree", "--out", "b.json"], "no-such-tree"),
    (["view", "leaf", "--width", "0"], "--width"),
    (["view", "leaf", "--height", "-1"], "--height"),
    (["view", "leaf", "--shadow-size", "3"], "shadow map size"),
    (["view", "leaf", "--shadow-cascades", "9"], "--shadow-cascades"),
    (["view", "leaf", "--frames", "-1"], "--frames"),
    (["view", "leaf", "--frames", "1", "--screenshot", "FILE/shot.png"], "is a file"),
    (["path", "play", "leaf", "p.toml", "--fps", "0", "--out", "fr"], "--fps"),
    (["path", "play", "leaf", "p.toml", "--width", "0", "--out", "fr"], "width"),
    (["path", "play", "leaf", "p.toml", "--shadow-filter", "blurry", "--out", "fr"], "shadow filter"),
    (["path", "play", "leaf", "p.toml", "--shadow-cascades", "many", "--out", "fr"], "--shadow-cascades"),
    (["path", "play", "leaf", "p.toml", "--pattern", "../../x_{:03d}.png", "--out", "fr"], "plain file name"),
    (["path", "play", "leaf", "p.toml", "--pattern", "sub/x_{:03d}.png", "--out", "fr"], "plain file name"),
    (["path", "play", "leaf", "p.toml", "--pattern", "frame.png", "--out", "fr"], "{}"),
    (["path", "play", "leaf", "p.toml", "--pattern", "f_{name}.png", "--out", "fr"], "pattern"),
    (["path", "play", "leaf", "p.toml", "--pattern", "f_{:05d}.jpg", "--out", "fr"], ".png"),
    (["path", "play", "leaf", "far.json", "--out", "fr"], "time"),
    (["path", "play", "leaf", "p.toml", "--fps", "1e300", "--out", "fr"], "--fps"),
    (["path", "play", "leaf", "missing.toml", "--out", "fr"], "no such camera path"),
    (["path", "record", "leaf", "fly.txt"], ".toml or .json"),
    (["compare", "ref.exr", "tst.exr", "--dof", "15"], "--variance"),
    (["compare", "ref.exr", "tst.exr", "--variance", "var.exr", "--dof", "0"], "--dof"),
    (["compare", "black.exr", "tst.exr"], "black"),
    (["compare", "ref.exr", "missing.exr"], "missing.exr"),
    # output paths, checked before the work
    (["validate", "--only", "leaf-back-lit", "--out", "FILE"], ("FILE", "not a folder")),
    (["validate", "--only", "leaf-back-lit", "--out", "FILE/v"], ("FILE", "not a folder")),
    (["validate", "--only", "leaf-back-lit", "--out", "foreign"], "other files"),
    (["realtime", "render", "leaf", "--out", "FILE/x.exr"], ("FILE", "not a folder")),
    (["realtime", "render", "leaf", "--out", "EDIR"], "folder"),
    (["realtime", "render", "leaf", "--out", "x.txt"], "file type"),
    (["realtime", "render", "leaf", "--out", LONG + ".exr"], "255"),
    (["realtime", "render", "leaf", "--out", f"new/{LONG}/x.exr"], "255"),
    (["realtime", "poster", "leaf", "--out", "FILE/p.png"], "not a folder"),
    (["reference", "render", "leaf", "--out", "a" * 250 + ".exr"], ("variance", "255")),
    (["reference", "render", "leaf", "--out", "FILE/r.exr"], "not a folder"),
    (["scene", "export", "tree-dense-ci", "--obj", "EDIR"], ("--obj", "folder")),
    (["scene", "export", "tree-dense-ci", "--obj", "FILE/t.obj"], "not a folder"),
    (["scene", "export", "tree-dense-ci", "--toml", "EDIR"], ("--toml", "folder")),
    (["scene", "export", "tree-dense-ci", "--textures", "FILE"], ("--textures", "not a folder")),
    (["scene", "export", "tree-dense-ci", "--bark-textures", "FILE"], ("--bark-textures", "not a folder")),
    (["scene", "export", "tree-dense-ci"], "nothing to do"),
    (["path", "play", "leaf", "p.toml", "--out", "FILE"], "not a folder"),
    (["bench", "--out", "FILE/b.json"], "not a folder"),
    (["bench", "--out", "EDIR"], "folder"),
    # messages
    (["realtime", "render", "no-such-scene.toml", "--out", "x.exr"], "canopy scene list"),
    (["realtime", "render", "grove-0", "--out", "x.exr"], "grove"),
    (["realtime", "render", "leaf", "--camera", "nope", "--out", "x.exr"], "no camera"),
    # usage errors of the option parser are one line too
    (["realtime", "render", "leaf", "--width", "abc", "--out", "x.exr"], ("--width", "--help")),
    (["realtime", "render", "leaf", "--no-such-option"], "no such option"),
    (["validate", "--suite", "nope", "--out", "v"], "unknown suite"),
    # where the references run (comparison.executor): checked before any work
    (["validate", "--workers", "0", "--out", "v"], "--workers"),
    (["validate", "--workers", "2", "--scheduler", "tcp://h:8786", "--out", "v"], "one of them"),
    (["validate", "--scheduler", "localhost:8786", "--out", "v"], "tcp://HOST"),
    (["validate", "--only", "leaf-front", "--scheduler", "tcp://127.0.0.1:1", "--out", "v"], ("tcp://127.0.0.1:1", "reach")),
    (["tune", "--preset", "ao", "--workers", "-1", "--out", "t"], "--workers"),
    (["sweep", "missing.toml", "--out", "s"], "no such sweep spec"),
    (["sweep", "missing.toml", "--workers", "0", "--out", "s"], "--workers"),
]


@pytest.mark.parametrize("args,needle", BAD_OPTIONS, ids=[" ".join(a)[:60] for a, _ in BAD_OPTIONS])
def test_bad_option_is_one_line_before_any_work(work, capsys, args, needle):
    before, cache_before = _tree(work), _tree(_cache())
    rc, _, err = run_inprocess(args, capsys)
    line = assert_one_line_error(rc, err, needle)
    assert "canopy scenes list" not in line and "exposure_range=" not in line
    assert _tree(work) == before, "left files behind"
    assert _tree(_cache()) == cache_before, "touched the asset cache"


# scene TOML fields: (file name, edit of the leaf scene's TOML data, needle)
BAD_SCENES = [
    ("tree5.toml", lambda d: d.__setitem__("trees", [{"tree": 5}]), ("trees", "string")),
    ("dir5.toml", lambda d: d["leaf_textures"].update(procedural=False, directory=5), ("directory", "string")),
    ("sun.toml", lambda d: d["sun"].update(irradiance=[3.0, -1.0, 2.0]), "sun.irradiance"),
    ("sky.toml", lambda d: d["sky"].update(radiance=[-0.1, 0.1, 0.1]), "sky.radiance"),
    ("texres.toml", lambda d: d["leaf_textures"].update(resolution=200000), "leaf_textures.resolution"),
    ("texres2.toml", lambda d: d["leaf_textures"].update(resolution=12000), "leaf_textures.resolution"),
    ("barkres.toml", lambda d: d["bark_textures"].update(resolution=200000), "bark_textures.resolution"),
    ("seed.toml", lambda d: d["leaf_textures"].update(seed=-1), "leaf_textures.seed"),
    ("subtree.toml", lambda d: d.__setitem__("trees", [{"tree": "tree-dense-ci", "subtree": -5}]), "subtree"),
    ("camw.toml", lambda d: next(iter(d["cameras"].values())).update(width=0), "image size"),
    ("species.toml", lambda d: d["leaf_textures"].update(species=7), ("species", "string")),
    ("model.toml", lambda d: d["sky"].update(model=1), ("model", "string")),
    ("relief.toml", lambda d: d.__setitem__("ground", {"relief": 1.0e4}), "[ground].relief"),
    ("groundres.toml", lambda d: d.__setitem__("ground", {"texture": {"resolution": 200000}}), "[ground].texture.resolution"),
    ("groundkey.toml", lambda d: d.__setitem__("ground", {"hills": 3}), ("ground", "unknown key")),
    ("forest.toml", lambda d: d.__setitem__("forest", {"count": 5, "density": 5000.0, "min_spacing": 3.0}),
     ("forest", "min_spacing")),
    ("forestn.toml", lambda d: d.__setitem__("forest", {"count": "many"}), ("forest", "count")),
]


@pytest.mark.parametrize("name,edit,needle", BAD_SCENES, ids=[n for n, _, _ in BAD_SCENES])
def test_bad_scene_field_is_one_line(work, capsys, name, edit, needle):
    scene = _scene_variant(work, name, edit)
    before, cache_before = _tree(work), _tree(_cache())
    rc, _, err = run_inprocess(["realtime", "render", scene, "--out", "x.exr"], capsys)
    assert_one_line_error(rc, err, needle)
    assert _tree(work) == before and _tree(_cache()) == cache_before


def test_tree_definition_too_big_for_memory(work, capsys):
    """A tree definition whose branch counts multiply past the machine's memory: refused before generating."""
    import tomli_w

    from scenes.trees import tree_params
    from scenes.trees.params import tree_params_to_dict

    data = tree_params_to_dict(tree_params("tree-dense-ci"))
    for level in data["level"][1:]:
        level["count"] = 400
    (work / "huge-tree.toml").write_text(tomli_w.dumps(data))
    _scene_variant(work, "huge.toml", lambda d: d.__setitem__("trees", [{"tree": "huge-tree.toml"}]))
    before, cache_before = _tree(work), _tree(_cache())
    rc, _, err = run_inprocess(["scene", "info", "huge.toml"], capsys)
    assert_one_line_error(rc, err, ("huge-tree.toml", "memory"))
    assert _tree(work) == before and _tree(_cache()) == cache_before


SUBPROCESS_CASES = [
    (["realtime", "render", "leaf", "--width", "0", "--out", "w0.exr"], "--width"),
    (["validate", "--only", "leaf-back-lit", "--out", "FILE"], "not a folder"),
    (["realtime", "render", "leaf", "--width", "abc", "--out", "x.exr"], "--width"),
    (["realtime", "render", "leaf", "--out", LONG + ".exr"], "255"),
]


@pytest.mark.parametrize("args,needle", SUBPROCESS_CASES, ids=[" ".join(a)[:40] for a, _ in SUBPROCESS_CASES])
def test_bad_option_through_the_console_script(work, args, needle):
    before = _tree(work)
    res = run_canopy(args, cwd=work)
    assert_one_line_error(res.returncode, res.stderr, needle)
    assert _tree(work) == before


# --------------------------------------------------------------------------------------------------
# read-only output folders (root ignores chmod: a read-only bind mount in a private mount namespace)

def _can_unshare() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    res = subprocess.run(["unshare", "-m", "true"], capture_output=True)
    return res.returncode == 0


READ_ONLY = [
    (["realtime", "render", "leaf", "--out", "RO/x.exr"], "read-only"),
    (["realtime", "render", "leaf", "--out", "RO/new/x.exr"], "read-only"),
    (["validate", "--only", "leaf-back-lit", "--out", "RO/v"], "read-only"),
    (["scene", "export", "leaf", "--toml", "RO/s.toml"], "read-only"),
    (["path", "play", "leaf", "p.toml", "--out", "RO"], "read-only"),
]


@pytest.mark.skipif(not _can_unshare(), reason="needs root and unshare -m for a read-only bind mount")
def test_read_only_output_folders(work):
    ro = work / "RO"
    ro.mkdir()
    before = _tree(work)
    script = [f"mount --bind {ro} {ro} && mount -o remount,bind,ro {ro} || exit 99"]
    for args, _ in READ_ONLY:
        cmd = " ".join([sys.executable, "-m", "comparison.cli", *args])
        script.append(f"{cmd} 2>err_{len(script)}.txt; echo $? > rc_{len(script)}.txt")
    # the results go to a writable folder outside RO: the working folder itself
    res = subprocess.run(["unshare", "-m", "sh", "-c", " ; ".join(script)], cwd=work, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode != 99, res.stderr
    for k, (args, needle) in enumerate(READ_ONLY, start=1):
        rc = int((work / f"rc_{k}.txt").read_text())
        err = (work / f"err_{k}.txt").read_text()
        assert_one_line_error(rc, err, needle)
        (work / f"rc_{k}.txt").unlink()
        (work / f"err_{k}.txt").unlink()
    assert _tree(work) == before and not any(ro.iterdir())


# --------------------------------------------------------------------------------------------------
# the asset cache

def test_cache_root_that_is_a_file(work, capsys, monkeypatch):
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(work / "FILE"))
    rc, _, err = run_inprocess(["scene", "build", "leaf"], capsys)
    assert_one_line_error(rc, err, ("CANOPY_CACHE_DIR", "file"))
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(work / "FILE" / "cache"))
    rc, _, err = run_inprocess(["scene", "build", "leaf"], capsys)
    assert_one_line_error(rc, err, "CANOPY_CACHE_DIR")
    assert (work / "FILE").read_text() == "a regular file\n"


def test_stale_temp_files_are_removed_when_the_cache_opens(tmp_path, monkeypatch):
    from scenes import cache

    root = tmp_path / "cache"
    (root / "trees").mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = os.getppid()
    stale_dead = root / "trees" / f".t.npz.~{dead.pid}.abcd1234.npz"
    stale_old = root / "trees" / f".u.npz.~{live}.abcd1234.npz"
    fresh = root / "trees" / f".v.npz.~{live}.abcd1234.npz"
    stale_dir = root / f".quick.~{dead.pid}.abcd1234"
    entry = root / "trees" / "t.npz"
    for p in (stale_dead, stale_old, fresh, entry):
        p.write_bytes(b"x" * 100)
    stale_dir.mkdir()
    os.utime(stale_old, (time.time() - 2 * 86400, time.time() - 2 * 86400))
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(root))
    cache.open_cache()
    assert not stale_dead.exists() and not stale_old.exists() and not stale_dir.exists()
    assert fresh.exists() and entry.exists()  # a live writer's file, and a real entry, stay


def test_sigkill_debris_is_removed_on_the_next_open(tmp_path, monkeypatch):
    """SIGKILL cannot be handled: the writer's temporary file stays, and the next open of the cache removes it."""
    from scenes import cache

    root = tmp_path / "c"
    proc = start_canopy(["scene", "build", "tree-dense"], env={"CANOPY_CACHE_DIR": str(root)})
    temps = lambda: [p for p in root.rglob("*") if p.name.startswith(".") and ".~" in p.name]  # noqa: E731
    try:
        seen = _wait_for(temps, 120, proc)
    finally:
        proc.kill()
        proc.communicate()
    if not seen:
        pytest.skip("the build finished before a temporary file was seen")
    assert temps(), "SIGKILL should leave the temporary file"
    monkeypatch.setenv("CANOPY_CACHE_DIR", str(root))
    cache.open_cache()
    assert not temps()


def test_corrupt_cache_entries_are_rebuilt(tmp_path):
    """A valid npz of another kind copied over an entry, and a folder where an entry should be."""
    env = {"CANOPY_CACHE_DIR": str(tmp_path / "c")}
    res = run_canopy(["scene", "build", "tree-dense-ci"], env=env)
    assert res.returncode == 0, res.stderr
    trees = list((tmp_path / "c" / "trees").glob("*.npz"))
    bark = list((tmp_path / "c" / "textures").glob("bark-*.npz"))
    assert len(trees) == 1 and len(bark) == 1
    good = trees[0].read_bytes()
    shutil.copyfile(bark[0], trees[0])  # valid checksum, wrong kind
    res = run_canopy(["scene", "info", "tree-dense-ci", "--json"], env=env)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["branches"] > 0
    assert trees[0].read_bytes() == good  # rebuilt, byte-identical
    trees[0].unlink()
    trees[0].mkdir()
    (trees[0] / "junk").write_text("x")
    res = run_canopy(["scene", "info", "tree-dense-ci"], env=env)
    assert res.returncode == 0, res.stderr
    assert trees[0].is_file() and trees[0].read_bytes() == good
    assert not [p for p in (tmp_path / "c").rglob(".*")]


@pytest.mark.skipif(not _can_unshare(), reason="needs root and unshare -m for a read-only bind mount")
def test_read_only_cache_builds_without_storing(tmp_path):
    cache_root = tmp_path / "c"
    cache_root.mkdir()
    cmd = (f"mount --bind {cache_root} {cache_root} && mount -o remount,bind,ro {cache_root} || exit 99; "
           f"CANOPY_CACHE_DIR={cache_root} {sys.executable} -m comparison.cli scene build leaf")
    res = subprocess.run(["unshare", "-m", "sh", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("canopy: warning:") and "read-only" in lines[0], res.stderr
    assert not any(cache_root.iterdir())


@pytest.mark.parametrize("content", ["[]", "{}", '"x"', "{\"fingerprint\": 5}", "not json"])
def test_corrupt_variants_cache_is_ignored(tmp_path, monkeypatch, content):
    """A cache that is not the object detect() writes: probed again (no real probes: a stand-in that
    records them), and the cache rewritten whole."""
    from scenes import mitsuba_variant as mv

    monkeypatch.setenv("CANOPY_CACHE_DIR", str(tmp_path))
    path = mv.cache_entry_path(".", "mitsuba-variants.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(content)
    probed = []
    monkeypatch.setattr(mv, "probe_variant", lambda v: probed.append(v) or mv.ProbeResult(v, v == "scalar_rgb", 0.0, ""))
    detection = mv.detect()
    assert probed, "a corrupt cache must not be trusted"
    assert {p.variant for p in detection.probes} == set(mv.VARIANT_ORDER)
    data = json.loads(path.read_text())
    assert data["fingerprint"] == detection.fingerprint and len(data["probes"]) == len(mv.VARIANT_ORDER)
    probed.clear()
    assert mv.detect().probes == detection.probes and not probed   # the rewritten cache is used


def test_variants_cache_claiming_cuda_works(tmp_path, mitsuba_variant):
    """A cached 'cuda_ad_rgb works' on a machine without CUDA: a warning, the next variant, the cache fixed."""
    import mitsuba as mi

    from scenes.cache import cache_dir

    if "cuda_ad_rgb" not in mi.variants():
        pytest.skip("this Mitsuba build has no cuda variant")
    try:
        mi.set_variant("cuda_ad_rgb")
        pytest.skip("CUDA works here")
    except Exception:
        pass
    finally:
        mi.set_variant(mitsuba_variant)
    data = json.loads((cache_dir() / "mitsuba-variants.json").read_text())
    for p in data["probes"]:
        if p["variant"] == "cuda_ad_rgb":
            p["ok"], p["message"] = True, "ok (claimed)"
    root = tmp_path / "c"
    root.mkdir()
    (root / "mitsuba-variants.json").write_text(json.dumps(data))
    res = run_canopy(["reference", "render", "leaf", "--width", "8", "--height", "8", "--spp", "2", "--passes", "2",
                      "--out", tmp_path / "r.exr"], env={"CANOPY_CACHE_DIR": str(root)})
    assert res.returncode == 0, res.stderr
    assert "cuda_ad_rgb" in res.stderr and "Traceback" not in res.stderr
    fixed = {p["variant"]: p["ok"] for p in json.loads((root / "mitsuba-variants.json").read_text())["probes"]}
    assert fixed["cuda_ad_rgb"] is False and (tmp_path / "r.exr").is_file()


# --------------------------------------------------------------------------------------------------
# signals: a clean stop, nothing left behind

@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_during_a_cache_build(tmp_path, signum):
    root = tmp_path / "c"
    proc = start_canopy(["scene", "build", "tree-dense"], env={"CANOPY_CACHE_DIR": str(root)})
    assert _wait_for(root.is_dir, 60, proc), proc.communicate()
    time.sleep(1.5)  # into the tree generator / the texture bake and their cache writes
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    assert not [p for p in root.rglob("*") if p.name.startswith(".")], "temporary files left in the cache"


def test_sigterm_during_a_reference_render(work):
    proc = start_canopy(["reference", "render", "leaf", "--width", "64", "--height", "64", "--spp", "16384",
                         "--passes", "64", "--out", "out/ref.exr"], cwd=work)
    time.sleep(4.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert not (work / "out").exists() or not any((work / "out").iterdir())


def test_validate_replaces_its_folder_and_sigterm_keeps_the_old_run(tmp_path):
    out = tmp_path / "v"
    args = ["validate", "--only", "leaf-back-lit", "--resolution", "16", "--spp", "4", "--quiet", "--out", out]
    res = run_canopy(args)
    assert res.returncode in (0, 1), res.stderr
    assert (out / "metrics.json").is_file() and (out / "report.html").is_file(), res.stderr
    (out / "stray.txt").write_text("from another run")
    old = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    proc = start_canopy(args)
    staging = lambda: [p for p in tmp_path.iterdir() if p.name.startswith(".v.~")]  # noqa: E731
    assert _wait_for(staging, 60, proc), proc.communicate()
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    now = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert now == old, (sorted(set(now) ^ set(old)), err)  # the old run, untouched
    assert not staging(), (staging(), err)
    res = run_canopy(args)  # a complete run replaces the folder: no file of the earlier run stays
    assert res.returncode in (0, 1), res.stderr
    assert not (out / "stray.txt").exists() and (out / "metrics.json").is_file()
    assert not staging()


# --------------------------------------------------------------------------------------------------
# the library-level pieces the commands use

def test_atomic_temp_names_carry_the_pid_and_fit(tmp_path):
    from scenes.atomic import atomic_path, temp_owner

    target = tmp_path / ("b" * 250 + ".exr")
    with atomic_path(target) as tmp:
        assert temp_owner(tmp.name) == os.getpid() and len(tmp.name) <= 255
        tmp.write_bytes(b"x")
    assert target.read_bytes() == b"x" and [p.name for p in tmp_path.iterdir()] == [target.name]


def test_atomic_dir_leaves_the_old_folder_on_failure(tmp_path):
    from scenes.atomic import atomic_dir

    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as tmp:
            (tmp / "new.txt").write_text("new")
            raise RuntimeError("boom")
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "old.txt").read_text() == "old"
    with atomic_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"] and [p.name for p in tmp_path.iterdir()] == ["out"]
