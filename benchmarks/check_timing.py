"""What does ``canopy check`` of N images cost? Wall time of the command, process start-up included.

Renders ``--images`` real-time views (the bundled scenes' cameras, with and without AO) at
``--size`` x ``--size`` into ``DIR/goldens`` (through ``canopy check --update``) and ``DIR/renders``,
then times ``canopy check`` on them: all identical (byte-identical renders skip the metrics); with
``--junit --json``; with ``--html`` (a diff page for every image, so every metric and map is computed);
with one image 5 % brighter; and with every image changed (every metric computed).

    python benchmarks/check_timing.py --images 20 --size 256 --out out/check_timing.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def _views():
    cams = [("leaf", c) for c in ("front-lit", "back-lit", "grazing")]
    cams += [(t, c) for t in ("tree-dense-ci", "tree-sparse-ci") for c in ("far", "near", "inside")]
    for (scene, cam), ao in itertools.product(cams, (True, False)):
        yield f"{scene}-{cam}{'' if ao else '-noao'}", scene, cam, ao


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=20)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per configuration (median reported)")
    ap.add_argument("--out", type=Path, default=Path("out/check_timing.json"))
    args = ap.parse_args()

    from realtime.context import gl_info
    from realtime.forward import RenderOptions, render_scene
    from scenes.atomic import write_text
    from scenes.catalogue import get_scene
    from scenes.imageio import write_exr

    views = list(itertools.islice(itertools.cycle(_views()), args.images))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        renders, goldens = root / "renders", root / "goldens"
        t0 = time.perf_counter()
        for k, (name, scene_name, cam, ao) in enumerate(views):
            scene = get_scene(scene_name)
            scene.cameras[cam] = replace(scene.camera(cam), width=args.size, height=args.size)
            img = render_scene(scene, camera=cam, options=RenderOptions(supersample=2, ao=ao))
            write_exr(renders / f"{k:02d}-{name}.exr", img)
        render_s = time.perf_counter() - t0
        canopy = [sys.executable, "-c", "import sys; from comparison.cli import main; sys.argv = ['canopy'] + "
                                        "sys.argv[1:]; main()"]
        base = [*canopy, "check", "--goldens", str(goldens), "--renders", str(renders), "--family", "llvmpipe"]

        def timed(extra, expect):
            times = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                res = subprocess.run(base + extra, capture_output=True, text=True)
                times.append(time.perf_counter() - t)
                if res.returncode != expect:
                    raise SystemExit(f"canopy check {' '.join(extra)}: exit {res.returncode}\n{res.stdout}{res.stderr}")
            return sorted(times)[len(times) // 2]

        results = {"update (writes the goldens)": timed(["--update"], 0)}
        results["identical"] = timed([], 0)
        results["identical, --junit --json"] = timed(["--junit", str(root / "j.xml"), "--json", str(root / "r.json")], 0)
        results["identical, --html"] = timed(["--html", str(root / "html")], 0)
        import numpy as np

        from scenes.imageio import read_exr

        files = sorted(renders.glob("*.exr"))
        img = read_exr(files[0])
        img[..., :3] *= np.float32(1.05)
        write_exr(files[0], img)
        results["one image 5 % brighter, --junit"] = timed(["--junit", str(root / "j.xml")], 1)
        results["one image 5 % brighter, --junit --html"] = timed(["--junit", str(root / "j.xml"), "--html",
                                                                    str(root / "html2")], 1)
        for f in files[1:]:   # every image off by 0.1 %: no byte-identical shortcut, every metric computed
            img = read_exr(f)
            img[..., :3] *= np.float32(1.001)
            write_exr(f, img)
        results["every image differs, --junit"] = timed(["--junit", str(root / "j.xml")], 1)
        startup = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            subprocess.run([*canopy, "--help"], capture_output=True, check=True)
            startup.append(time.perf_counter() - t)
        results["canopy --help (start-up alone)"] = sorted(startup)[len(startup) // 2]
    report = {"images": args.images, "size": args.size, "gl_renderer": gl_info().renderer, "render_s": render_s,
              "load_average": os.getloadavg(), "cpu_count": os.cpu_count(), "median_wall_s": results}
    write_text(args.out, json.dumps(report, indent=2))
    print(f"{args.images} images at {args.size}x{args.size} ({report['gl_renderer']}; load {report['load_average']})")
    for k, v in results.items():
        print(f"  {k:45s} {v:6.2f} s")


if __name__ == "__main__":
    main()
