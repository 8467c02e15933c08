"""Benchmark: generate the procedural leaf texture sets at full resolution.

Times :func:`scenes.textures.generate_leaf_textures` (millimetre geometry, both sides, Kusternig 2009
section 3.2's maps) per species at its default 1024 x 1024, median of ``--repeat`` runs. Target: under
15 s per set on a 2-core machine (it was a timed unit test before; timings live here now).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_textures.py [--repeat 3] [--resolution 1024] [SPECIES ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

TARGET_S = 15.0


def main(argv: list[str] | None = None) -> int:
    from scenes.textures import LEAF_SPECIES, generate_leaf_textures

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("species", nargs="*", default=list(LEAF_SPECIES))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--resolution", type=int, default=1024)
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} CPUs; target < {TARGET_S:g} s per set")
    worst = 0.0
    for species in args.species:
        times = []
        for seed in range(1, args.repeat + 1):
            t0 = time.perf_counter()
            generate_leaf_textures(seed=seed, resolution=args.resolution, species=species)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        worst = max(worst, med)
        print(f"{species:10s} {args.resolution}x{args.resolution}: median {med:.2f} s "
              f"(min {min(times):.2f}, max {max(times):.2f}, {len(times)} runs)")
    met = worst < TARGET_S
    print(f"target {'met' if met else 'MISSED'}: slowest median {worst:.2f} s")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
