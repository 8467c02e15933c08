"""Benchmark: build ``forest-N`` from an empty asset cache (and again from a warm one).

Builds the scene (Poisson-disk placement, both species' trees, per-instance matrices) and every asset
``canopy scene build`` makes (the two trees, leaf, bark and ground texture sets), in a subprocess with
a fresh ``CANOPY_CACHE_DIR`` so that the cold time includes generating both trees and all textures.
The target (issue 16): ``forest-1000`` in under 20 s on the 2-core development machine.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_forest.py [--trees 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 20.0


def build_seconds(name: str, cache: str) -> float:
    env = dict(os.environ, CANOPY_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "comparison.cli", "scene", "build", name], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trees", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    name = f"forest-{args.trees}"
    cold, warm = [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            cold.append(build_seconds(name, cache))
            warm.append(build_seconds(name, cache))
    out = {"scene": name, "cold_s_median": statistics.median(cold), "warm_s_median": statistics.median(warm),
           "cold_s": cold, "warm_s": warm, "target_s": TARGET_S,
           "passed": statistics.median(cold) < TARGET_S}
    print(json.dumps(out, indent=2))
    return 0 if out["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
