"""How often does the validation gate flip when only the reference's random seed changes?

Runs the quick suite's leaf and tree experiments once with their own seed (0) and then ``--reruns``
times with new reference seeds (1, 2, ...), each at the suite's own size and spp unless ``--resolution``
/ ``--spp`` are given. A *flip* is a rerun whose verdict (all thresholds of the experiment) differs
from the seed-0 verdict. Alongside, the expected false-alarm rates from the noise-aware test's alpha:

* the strict family-wise verdict (every pixel-channel passes the Sidak-corrected test, i.e. pass
  fraction 1.0) fails a correct render with probability ``alpha`` per experiment under the null
  hypothesis (independent pixels, Sidak 1967);
* the suite's gate, pass fraction >= 0.9975, fails under the null with probability
  ``P(Binomial(N, alpha_px) > 0.0025 N)`` (N pixel-channels, alpha_px the Sidak level): ~0.

The tree experiments' thresholds bound approximation error (relMSE, FLIP, ...), not noise, so their
expected rate has no closed form; the measured margins are printed instead.

    python benchmarks/flip_rate.py --reruns 20 --out out/flip_rate.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def expected_rates(*, alpha: float, n_tests: int, min_pass_fraction: float) -> dict:
    from scipy import stats

    from comparison.metrics import sidak_alpha

    a_px = sidak_alpha(alpha, n_tests)
    allowed = int(np.floor((1.0 - min_pass_fraction) * n_tests + 1e-9))
    return {"strict": 1.0 - (1.0 - a_px) ** n_tests,
            "gate": float(stats.binom.sf(allowed, n_tests, a_px)), "alpha_pixel": a_px, "n_tests": n_tests}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reruns", type=int, default=20)
    ap.add_argument("--only", default=None, help="experiment-name prefix (default: every leaf and tree experiment)")
    ap.add_argument("--resolution", type=int, default=None)
    ap.add_argument("--spp", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path("out/flip_rate.json"))
    args = ap.parse_args()

    from rich.progress import Progress

    from comparison.suites import get_suite
    from comparison.validate import RenderHooks, run_experiment
    from reference.variant import activate
    from scenes.atomic import write_text

    variant = activate()
    suite = get_suite("quick")
    exps = [e for e in suite.experiments if e.name.startswith(("leaf", "tree")) and
            (args.only is None or e.name.startswith(args.only))]
    seeds = list(range(args.reruns + 1))
    runs: dict[str, list[dict]] = {e.name: [] for e in exps}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, Progress() as bar:
        task = bar.add_task("flip rate", total=len(seeds) * len(exps))
        textures: dict = {}
        for seed in seeds:
            refs: dict = {}
            for e in exps:
                res = run_experiment(e, Path(tmp) / str(seed), hooks=RenderHooks(), seed=seed, alpha=suite.alpha,
                                     spp=args.spp, resolution=(args.resolution,) * 2 if args.resolution else None,
                                     texture_cache=textures, reference_cache=refs)
                runs[e.name].append({"seed": seed, "passed": res.passed, "failures": res.failures,
                                     "metrics": res.metrics, "width": res.reference["width"],
                                     "height": res.reference["height"], "spp": res.reference["spp"]})
                bar.advance(task)
            # one line and a partial file per seed, so a long run can be watched and cut short
            verdicts = " ".join(f"{e.name}={'pass' if runs[e.name][-1]['passed'] else 'FAIL'}" for e in exps)
            bar.console.print(f"seed {seed} ({time.perf_counter() - t_start:.0f} s): {verdicts}")
            write_text(args.out.with_suffix(".partial.json"), json.dumps(runs))
    seconds = time.perf_counter() - t_start

    summary = {}
    for e in exps:
        rows = runs[e.name]
        base = rows[0]["passed"]
        flips = sum(r["passed"] != base for r in rows[1:])
        entry = {"baseline_passed": base, "flips": flips, "reruns": len(rows) - 1,
                 "failed_runs": sum(not r["passed"] for r in rows),
                 "failing_thresholds": sorted({f.split(" ")[0] for r in rows for f in r["failures"]})}
        th = {t.metric: t for t in e.thresholds}
        margins = {}
        for m, t in th.items():
            vals = np.array([r["metrics"][m] for r in rows if isinstance(r["metrics"].get(m), float)])
            if vals.size:
                margins[m] = {"min": float(vals.min()), "max": float(vals.max()), "mean": float(vals.mean()),
                              "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0, "bound": t.to_json()}
        entry["metrics"] = margins
        if "noise_aware_pass_fraction" in th:
            w, h = rows[0]["width"], rows[0]["height"]
            pf = np.array([r["metrics"]["noise_aware_pass_fraction"] for r in rows])
            entry["strict_failures"] = int(np.count_nonzero(pf < 1.0))
            entry["expected"] = expected_rates(alpha=suite.alpha, n_tests=w * h * 3,
                                               min_pass_fraction=th["noise_aware_pass_fraction"].min)
        summary[e.name] = entry
    any_flip = sum(any(runs[e.name][k]["passed"] != runs[e.name][0]["passed"] for e in exps)
                   for k in range(1, len(seeds)))
    report = {"variant": variant, "reruns": args.reruns, "seconds": seconds, "experiments": summary,
              "reruns_with_any_flip": any_flip, "runs": runs,
              "settings": {"resolution": args.resolution, "spp": args.spp, "only": args.only}}
    write_text(args.out, json.dumps(report, indent=2))
    print(f"{args.reruns} reruns x {len(exps)} experiments in {seconds:.0f} s ({variant}); "
          f"reruns with any flip: {any_flip}")
    for name, s in summary.items():
        exp = s.get("expected")
        extra = (f"; strict noise test failed {s['strict_failures']}/{len(seeds)} (expected rate {exp['strict']:.3f}), "
                 f"gate expected {exp['gate']:.2g}") if exp else ""
        print(f"  {name}: baseline {'pass' if s['baseline_passed'] else 'FAIL'}, flips {s['flips']}/{s['reruns']}, "
              f"failed {s['failed_runs']}/{len(seeds)} {s['failing_thresholds']}{extra}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
