"""cProfile of ``Pipeline.render`` on this machine: function calls and Python time per frame outside the
GL driver's own calls (the moderngl C methods), and the top 25 by cumulative time.

    PYTHONPATH=. .venv/bin/python benchmarks/profile_render.py [--tree tree-dense] [--trees 1] [--size 256x192]
        [--renders 20] [--animated] [--lod]

Run it with another checkout on PYTHONPATH to compare versions (docs/benchmarks.md, "lean frame loop").
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tree", default="tree-dense")
    ap.add_argument("--trees", type=int, default=1)
    ap.add_argument("--size", default="256x192")
    ap.add_argument("--renders", type=int, default=20)
    ap.add_argument("--animated", action="store_true")
    ap.add_argument("--lod", action="store_true")
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    from realtime.bench import BenchConfig, bench_camera, bench_render_options, bench_scene
    from realtime.context import get_context
    from realtime.pipeline import Pipeline, PipelineSettings

    cfg = BenchConfig("profile", "profile", trees=args.trees, width=w, height=h, animated=args.animated,
                      shadow_size=1024, **({"lod": True, "camera": "ground"} if args.lod else {}))
    scene = bench_scene(args.tree, args.trees)
    pipe = Pipeline(scene, width=w, height=h, settings=PipelineSettings(), render_options=bench_render_options(cfg, None),
                    timers=False)
    cam = bench_camera(scene, cfg)
    ctx = get_context()
    for _ in range(3):
        pipe.render(cam)
    ctx.finish()
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for _ in range(args.renders):
        pipe.render(cam)
    prof.disable()
    wall = (time.perf_counter() - t0) / args.renders * 1e3
    pipe.release()
    stats = pstats.Stats(prof)
    calls = sum(v[1] for v in stats.stats.values()) / args.renders
    gl = sum(v[2] for k, v in stats.stats.items() if k[0] == "~" and "of 'mgl." in k[2])
    total = sum(v[2] for v in stats.stats.values())
    print(f"{args.tree} x {args.trees} at {w}x{h}{' animated' if args.animated else ''}{' LOD' if args.lod else ''}: "
          f"{calls:.0f} function calls per frame; {1e3 * (total - gl) / args.renders:.2f} ms per frame outside the "
          f"moderngl C calls, {1e3 * gl / args.renders:.2f} ms inside them; wall {wall:.1f} ms (finish every frame)")
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(25)
    print(buf.getvalue())


if __name__ == "__main__":
    main()
