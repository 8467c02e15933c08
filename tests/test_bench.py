"""canopy bench on tiny configurations: the report's structure, the timing loop against a known
sleep, the floor (timings are measured, not asserted beyond what the loop guarantees)."""

import json
import subprocess
import sys
import time
from dataclasses import replace

import pytest

from realtime.bench import bench_configs, run_bench, time_frames, write_bench
from realtime.pipeline import PASSES


def test_time_frames_against_a_known_cost():
    """A render of 2 ms CPU sleep and a finish of 5 ms: throughput = 2 + 5/4 per frame with a finish
    every 4 frames, latency = 2 + 5, CPU (thread time) ~ 0 because sleeping uses no CPU."""
    calls = {"render": 0, "finish": 0}

    def render():
        calls["render"] += 1
        time.sleep(0.002)

    def finish():
        calls["finish"] += 1
        time.sleep(0.005)

    t = time_frames(render, finish, frames=8, warmup=1, flush_every=4)
    assert calls["render"] == 1 + 8 + 8 and calls["finish"] == 1 + 2 + 8
    assert 3.25 <= t.throughput_ms < 3.25 + 3.0
    assert 7.0 <= t.latency_ms < 7.0 + 4.0
    assert t.cpu_ms < 1.0 and t.render_wall_ms >= 2.0


def test_bench_report_structure(tmp_path):
    configs = [replace(c, width=96, height=64) for c in bench_configs(experiments=("shading", "shadow"),
                                                                        shadow_sizes=(1024,))]
    report = run_bench(tree="tree-dense-ci", configs=configs, frames=2, warmup=1, timers=True, floor=True,
                       flush_every=2)
    assert report["gl_renderer"] and report["gl_version"] and report["timers"] and report["floor"]
    names = [r["name"] for r in report["results"]]
    assert names == ["full shading", "unshaded", "shadow 1024"]
    for r in report["results"]:
        assert set(r["gpu_ms"]) <= set(PASSES) and r["frames"] == 2
        assert r["throughput_ms"] > 0 and r["latency_ms"] > 0 and r["cpu_ms"] > 0 and r["triangles"] == 10_016
        assert r["floor"]["throughput_ms"] > 0 and r["ratio_to_floor"] == pytest.approx(
            r["throughput_ms"] / r["floor"]["throughput_ms"])
    path = write_bench(report, tmp_path / "bench.json")
    data = json.loads(path.read_text())
    assert data["results"][0]["shading"] == "full" and "gpu_ms" in data["results"][0]


def test_bench_without_timers_has_no_gpu_times():
    cfg = replace(bench_configs(experiments=("shading",))[0], width=64, height=48)
    report = run_bench(tree="tree-dense-ci", configs=[cfg], frames=1, warmup=0)
    r = report["results"][0]
    assert r["gpu_ms"] == {} and r["gpu_total_ms"] is None and "floor" not in r


def test_bench_grove_of_any_count():
    from realtime.bench import bench_scene

    assert len(bench_scene("tree-dense-ci", 10).trees) == 10


def test_bench_cli_rejects_bad_size(tmp_path):
    res = subprocess.run([sys.executable, "-m", "comparison.cli", "bench", "--size", "big", "--out",
                          str(tmp_path / "b.json")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "WIDTHxHEIGHT" in res.stderr


def test_bench_cli_rejects_unknown_experiment(tmp_path):
    res = subprocess.run([sys.executable, "-m", "comparison.cli", "bench", "-e", "flor", "--out",
                          str(tmp_path / "b.json")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "floor" in res.stderr


def test_bench_and_view_cli_check_lod_scale(tmp_path):
    """``--lod-scale``, ``--lod-shadow-offset`` and ``--no-lod-impostors`` are checked before any work:
    a one-line error, exit 2, no report written."""
    for args, needle in ((["bench", "--lod-scale", "0", "--out", str(tmp_path / "b.json")], "--lod-scale"),
                         (["bench", "--lod-scale", "100", "--out", str(tmp_path / "b.json")], "at most 16"),
                         (["view", "--lod-scale", "2", "--frames", "1"], "needs --lod"),
                         (["bench", "--lod-shadow-offset", "5", "--out", str(tmp_path / "b.json")], "0..4"),
                         (["bench", "--no-lod-impostors", "--lod-shadow-offset", "4", "--out", str(tmp_path / "b.json")],
                          "0..3"),
                         (["view", "--lod", "--lod-shadow-offset", "-1", "--frames", "1"], "--lod-shadow-offset"),
                         (["view", "--no-lod-impostors", "--frames", "1"], "need --lod")):
        res = subprocess.run([sys.executable, "-m", "comparison.cli", *args], capture_output=True, text=True,
                             timeout=120)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert res.returncode == 2 and len(lines) == 1 and needle in lines[0], res.stderr
    assert not (tmp_path / "b.json").exists()


def test_bench_lod_knobs_reach_the_renderer_options():
    """BenchConfig's shadow level offset, impostor switch and LOD scale become the renderer's
    LodSettings; a bad offset is the LodSettings' own one-line error."""
    from realtime.bench import BenchConfig, bench_render_options
    from realtime.lod import LodSettings
    from scenes.errors import CanopyError

    base = LodSettings()
    lod = bench_render_options(BenchConfig("t", "x", lod=True, lod_scale=2.0, shadow_lod_offset=2, impostors=False),
                               None).lod
    assert lod.shadow_offset == 2 and lod.impostor is None
    assert lod.switch_px == tuple(2.0 * x for x in base.switch_px)
    assert bench_render_options(BenchConfig("t", "x", lod=True), None).lod == base
    with pytest.raises(CanopyError, match="shadow_offset"):
        bench_render_options(replace(BenchConfig("t", "x", lod=True), shadow_lod_offset=9), None)
