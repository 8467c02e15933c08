"""benchmarks/gpu_frame_targets.py end to end with --smoke (the lead runs it once on the GPU machine; this
makes sure it cannot crash there for a reason a CPU machine would show)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from realtime.shadow import FOREST_CASCADES

ROOT = Path(__file__).resolve().parents[1]


def test_gpu_frame_targets_smoke(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "gpu_frame_targets.py"), str(tmp_path / "out"),
                          "--smoke", "--frames", "1"], capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    out = tmp_path / "out"
    files = sorted(p.name for p in out.iterdir())
    assert files == ["profile-1-tree.txt", "profile-1000-trees.txt", "results.json", "summary.txt"]   # <= 8 come back
    data = json.loads((out / "results.json").read_text())
    assert {"environment", "targets", "sweep", "feedback", "animation_modes", "verdicts"} <= set(data)
    targets = data["targets"]
    assert [r["name"] for r in targets["results"]] == ["thesis reference (1 tree)", "100 trees", "1,000 trees with LOD"]
    for r in targets["results"]:
        assert not r.get("skipped"), r
        assert r["throughput_ms"] > 0 and r["floor"]["throughput_ms"] > 0 and r["gpu_ms"]
    sweep = data["sweep"]["results"]   # the smoke run: one LOD scale, one configuration without the depth pass
    assert [r["name"] for r in sweep] == ["1,000 trees, LOD x2", "1,000 trees, LOD x1, no depth pass"]
    assert all(r["throughput_ms"] > 0 and r["gpu_ms"] for r in sweep)
    assert sweep[1]["gpu_ms"]["depth"] < 0.2 * sweep[1]["gpu_ms"]["color"]   # no depth-first geometry drawn
    assert sweep[0]["lod_scale"] == 2.0 and sweep[1]["depth_prepass"] is False
    assert len(data["animation_modes"]["results"]) == 8 and len(data["feedback"]["variants"]) == 7
    diagnose = data["diagnose"]["results"]   # the shadow trades and the forest without impostors
    assert [(r["cascades"], r["shadow_size"], r["shadow_lod_offset"], r["impostors"]) for r in diagnose] == \
        [(2, 1024, 2, True), (FOREST_CASCADES, 1024, 1, False)]
    assert all(r["throughput_ms"] > 0 and r["gpu_ms"] for r in diagnose)
    summary = (out / "summary.txt").read_text()
    assert "== targets ==" in summary and "== verdicts ==" in summary and "NOT MET" in summary
    assert "cumulative" in (out / "profile-1-tree.txt").read_text()
    assert "UTC" in res.stdout
