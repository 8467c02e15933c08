"""Benchmark: ``canopy tune`` trials per minute (a trial = real-time renders of the training views plus
their metrics, in one GL context re-used across trials).

Runs a fresh study of a preset (default ``ao`` at 128x128) in a temporary folder with the reference
cache warm (the first run renders the references once and says so), then reports the trials per
minute of the trial phase, the seconds per trial and the per-render time of one training view.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_tune.py [--preset ao] [--size 128] [--trials 60]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

from comparison.tune.engine import Evaluator
from comparison.tune.presets import preset
from comparison.tune.run import run_tune
from realtime.context import gl_info
from reference.variant import activate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="ao")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--trials", type=int, default=60)
    args = ap.parse_args()
    variant = activate()
    spec = preset(args.preset, size=args.size)
    with tempfile.TemporaryDirectory() as tmp:
        result = run_tune(spec, tmp, trials=args.trials, quiet=True, report=False, images=False)
    t = result["timings_s"]
    ev = Evaluator(spec)
    try:
        ev.render(spec.train[0], spec.start_params())
        times = []
        for _ in range(10):
            t0 = time.perf_counter()
            ev.render(spec.train[0], spec.start_params())
            times.append(time.perf_counter() - t0)
    finally:
        ev.release()
    info = gl_info()
    print(f"preset {args.preset} at {args.size}x{args.size}, {len(spec.train)} training views, {args.trials} trials "
          f"({info.renderer}; references {variant}, {t['references']:.1f} s)")
    print(f"trials/minute {result['trials_per_minute']:.1f}; {t['trials'] / args.trials:.2f} s per trial; "
          f"one view's render {1e3 * statistics.median(times):.0f} ms (median of 10); run total {t['total']:.1f} s")


if __name__ == "__main__":
    main()
