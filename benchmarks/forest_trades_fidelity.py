"""What the forest's frame-time trades cost in fidelity: forest-1000 from the walker's camera (the
1,000-tree target's view, ``realtime.bench.ground_camera``), each trade's frame against the
full-detail frame (no levels of detail, the default shadows), with the default levels' frame beside.

    PYTHONPATH=. python benchmarks/forest_trades_fidelity.py OUT.json [--size 640x360] [--frames 3]

The trades are those of ``benchmarks/gpu_frame_targets.py``'s ``diagnose`` stage, timed on the lent
GPU (``docs/benchmarks.md``): LOD switch sizes x4, the impostor level off, 2 shadow cascades of 1024
texels, the shadow pass two levels coarser. The frames are animated (the same clock on every side:
``frames`` frames at 60 Hz) and rendered with the real-time pipeline at ``--size``; the metrics are
relMSE and LDR-FLIP (``comparison.metrics.compare_images``) and the coverage mismatch. The images are
the renderer's own, so the same numbers come from llvmpipe and from a GPU (up to rasteriser rounding).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

#: (name, BenchConfig changes) from the full-detail forest; "default LOD" is the 1,000-tree target's
TRADES = (
    ("default LOD", dict(lod=True)),
    ("LOD x2", dict(lod=True, lod_scale=2.0)),
    ("LOD x2, no impostors, 2 cascades, 1024, shadow +2", dict(lod=True, lod_scale=2.0, impostors=False, cascades=2,
                                                               shadow_size=1024, shadow_lod_offset=2)),
    ("LOD x4", dict(lod=True, lod_scale=4.0)),
    ("LOD x4, no impostors", dict(lod=True, lod_scale=4.0, impostors=False)),
    ("LOD x4, 2 cascades, 1024, shadow +2", dict(lod=True, lod_scale=4.0, cascades=2, shadow_size=1024,
                                                 shadow_lod_offset=2)),
    ("LOD x4, no impostors, 2 cascades, 1024, shadow +2", dict(lod=True, lod_scale=4.0, impostors=False, cascades=2,
                                                               shadow_size=1024, shadow_lod_offset=2)),
)


def render(cfg, *, frames: int):
    """The HDR frame (RGBA) after ``frames`` animated frames of configuration ``cfg``."""
    from realtime.bench import bench_camera, bench_render_options, config_scene
    from realtime.pipeline import Pipeline, PipelineSettings

    scene = config_scene(cfg, tree="tree-dense")
    pipe = Pipeline(scene, width=cfg.width, height=cfg.height, settings=PipelineSettings(),
                    render_options=bench_render_options(cfg, None))
    try:
        cam = bench_camera(scene, cfg)
        frame = None
        for _ in range(frames):
            frame = pipe.render(cam, dt=1.0 / 60.0)
        return frame.hdr()
    finally:
        pipe.release()


def main(argv=None) -> int:
    from rich.progress import Progress

    from comparison.metrics import compare_images
    from realtime.bench import BenchConfig, write_bench
    from realtime.shadow import FOREST_CASCADES
    from scenes.errors import CanopyError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="JSON report")
    ap.add_argument("--size", default="640x360", help="frame size WxH (default 640x360)")
    ap.add_argument("--frames", type=int, default=3, help="animated frames before the one compared")
    args = ap.parse_args(argv)
    try:
        w, h = (int(x) for x in args.size.lower().split("x"))
    except ValueError:
        raise CanopyError(f"--size {args.size!r}: write WIDTHxHEIGHT, e.g. 640x360") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or not 1 <= args.frames <= 600:
        raise CanopyError("--size: 16 to 4096 a side; --frames: 1 to 600")
    base = BenchConfig("fidelity", "full detail", trees=1000, width=w, height=h, animated=True, camera="ground",
                       scene="forest-1000", cascades=FOREST_CASCADES)
    t0 = time.perf_counter()
    rows = []
    with Progress(transient=True) as bar:
        task = bar.add_task("full detail", total=len(TRADES) + 1)
        full = render(base, frames=args.frames)
        for name, changes in TRADES:
            bar.update(task, advance=1, description=name)
            img = render(replace(base, name=name, **changes), frames=args.frames)
            m = compare_images(full, img)["metrics"]
            rows.append({"trade": name, **changes, "relmse": m["relmse"], "flip_ldr": m["flip_ldr"],
                         "coverage_mismatch": m["coverage_mismatch"]})
        bar.update(task, advance=1)
    report = {"scene": "forest-1000", "camera": "ground (walker)", "size": [w, h], "frames": args.frames,
              "against": "the full-detail frame (no levels of detail, 3 cascades of 2048)",
              "seconds": time.perf_counter() - t0, "results": rows}
    write_bench(report, args.out)
    for r in rows:
        print(f"{r['trade']:52s} relMSE {r['relmse']:.4f}  LDR-FLIP {r['flip_ldr']:.4f}  "
              f"coverage mismatch {r['coverage_mismatch']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
