"""The reference-render phase of ``canopy validate --suite full --only leaf``, three ways, timed:

1. serially in this process on ``llvm_ad_rgb`` (Dr.Jit uses every core);
2. on a ``LocalCluster`` of ``--workers`` processes (default 8), ``llvm_ad_rgb``, each with
   cores / workers Dr.Jit threads (:mod:`comparison.executor`);
3. serially on ``cuda_ad_rgb`` (skipped, and said so, when it does not render here).

The tasks are exactly those the suite submits (:func:`comparison.tasks.experiment_reference_task` for the
three leaf experiments, :func:`comparison.leaf_study.study_reference_tasks` for the full leaf study's
16 directions x 3 media), rendered without the asset cache. Runs 1 and 2 must give bit-identical images
(same tasks, same seeds, same variant), so the metrics computed from them are identical; run 3 is
compared statistically (per-pixel z = (a - b) / sqrt(var_a + var_b): mean ~0, sd ~1 when both are
unbiased). Only NumPy, Mitsuba, Dr.Jit, dask/distributed and Canopy's scenes/reference are needed: no
matplotlib, scikit-image, pyarrow or FLIP (the real-time side and the metrics are not part of this phase).

Scaling: the serial llvm run renders whole groups (one study direction's 3 references, or one leaf
experiment) in a fixed order until ``--budget-s`` x 0.5 would be exceeded; the other two runs render the
same groups. When not every group fits, the output says how many did ("scaled down").

    PYTHONPATH=. python benchmarks/gpu_cluster_bench.py [--workers 8] [--budget-s 420] [--out gpu-cluster-bench.json]
    python benchmarks/gpu_cluster_bench.py --smoke      # tiny settings, 2 workers: a check of the recipe
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the repository root

HEAVY = ("matplotlib", "skimage", "pyarrow", "flip_evaluator")


def _groups(smoke: bool):
    """``[(name, [tasks])]`` in the order the serial run takes them: study directions interleaved with
    the leaf experiments."""
    from comparison.leaf_study import FULL_LEAF_STUDY, direction_reference_tasks, direction_tag, study_leaf
    from comparison.suites import get_suite
    from comparison.tasks import experiment_reference_task

    study = FULL_LEAF_STUDY
    suite = get_suite("full")
    exps = [e for e in suite.experiments if e.name.startswith("leaf")]
    spp = res = None
    if smoke:
        study = replace(study, resolution=16, spp=64, grid=32, directions=study.directions[:2])
        spp, res = 16, (32, 32)
        exps = exps[:1]
    textures, material, mesh = study_leaf(study)
    dirs = [(f"leaf study {direction_tag(*d)}", list(direction_reference_tasks(study, textures, material, mesh, k).values()))
            for k, d in enumerate(study.directions)]
    exp_groups = [(f"experiment {e.name}", [experiment_reference_task(e, spp=spp, resolution=res)]) for e in exps]
    out = []
    for k in range(max(len(dirs), len(exp_groups))):
        if k < len(dirs):
            out.append(dirs[k])
        if k < len(exp_groups):
            out.append(exp_groups[k])
    return out, study


def _serial(groups, variant: str, *, budget_s: float | None):
    from comparison.executor import InProcess

    ex = InProcess(variant=variant, cache=False)
    results, done = {}, []
    t0 = time.perf_counter()
    last = 0.0
    for name, tasks in groups:
        if budget_s is not None and done and time.perf_counter() - t0 + last > budget_s:
            break
        t = time.perf_counter()
        for task in tasks:
            results[task.cache_key()] = ex.get(task)
        last = time.perf_counter() - t
        done.append(name)
        print(f"  {variant} serial: {name}: {last:.1f} s", flush=True)
    return results, done, time.perf_counter() - t0


def _z_stats(a: dict, b: dict) -> dict:
    import numpy as np

    zs, rel = [], []
    for k in a:
        ma, mb = np.asarray(a[k]["mean"], np.float64)[..., :3], np.asarray(b[k]["mean"], np.float64)[..., :3]
        va, vb = np.asarray(a[k]["variance"], np.float64), np.asarray(b[k]["variance"], np.float64)
        s = np.sqrt(va + vb)
        ok = s > 0
        zs.append(((ma - mb)[ok] / s[ok]).ravel())
        rel.append(float(ma.mean() / max(mb.mean(), 1e-30) - 1.0))
    z = np.concatenate(zs) if zs else np.zeros(0)
    return {"z_mean": float(z.mean()) if z.size else None, "z_sd": float(z.std()) if z.size else None,
            "mean_radiance_rel_diff_max": float(np.max(np.abs(rel))) if rel else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default 8; 2 with --smoke)")
    ap.add_argument("--budget-s", type=float, default=None, help="seconds for the three runs together (default 420)")
    ap.add_argument("--out", default="gpu-cluster-bench.json")
    ap.add_argument("--smoke", action="store_true", help="tiny settings: check the recipe in a minute or two")
    args = ap.parse_args()
    workers = args.workers or (2 if args.smoke else 8)
    budget = args.budget_s if args.budget_s is not None else (120.0 if args.smoke else 420.0)
    os.environ.setdefault("CANOPY_CACHE_DIR", tempfile.mkdtemp(prefix="canopy-bench-cache-"))

    import numpy as np

    from comparison.executor import open_executor
    from reference.variant import activate, detect

    t_all = time.perf_counter()
    detection = detect()
    working = detection.working()
    print(f"machine: {platform.node()}, {os.cpu_count()} cores; Mitsuba variants rendering here: "
          f"{', '.join(working) or 'none'}", flush=True)
    if "llvm_ad_rgb" not in working:
        print("llvm_ad_rgb does not render here: " + next(p.message for p in detection.probes
                                                          if p.variant == "llvm_ad_rgb"))
        return 2
    activate("llvm_ad_rgb")
    groups, study = _groups(args.smoke)
    n_tasks = sum(len(t) for _, t in groups)
    print(f"{len(groups)} groups, {n_tasks} reference tasks (leaf study: {len(study.directions)} directions, "
          f"{study.resolution}^2 texels, {study.spp} spp)", flush=True)

    # 1. serial, llvm
    print("run 1: serial, llvm_ad_rgb", flush=True)
    serial, done, t_serial = _serial(groups, "llvm_ad_rgb", budget_s=0.5 * budget)
    picked = [(n, t) for n, t in groups if n in done]
    tasks = [t for _, ts in picked for t in ts]
    scaled = len(picked) < len(groups)
    # 2. LocalCluster, llvm
    print(f"run 2: LocalCluster of {workers} processes, llvm_ad_rgb", flush=True)
    t = time.perf_counter()
    with open_executor(workers=workers, variant="llvm_ad_rgb", cache=False) as ex:
        t_start = time.perf_counter() - t
        t = time.perf_counter()
        ex.prefetch(tasks)
        ex.wait_all()
        cluster = {task.cache_key(): ex.get(task) for task in tasks}
        t_cluster = time.perf_counter() - t
        hosts = sorted({(r["host"], r["variant"]) for r in ex.records.values()})
    identical = all(np.array_equal(serial[k]["mean"], cluster[k]["mean"])
                    and np.array_equal(serial[k]["variance"], cluster[k]["variance"]) for k in serial)
    # 3. serial, cuda
    cuda = None
    if "cuda_ad_rgb" in working:
        print("run 3: serial, cuda_ad_rgb", flush=True)
        cuda_results, _, t_cuda = _serial(picked, "cuda_ad_rgb", budget_s=None)
        cuda = {"seconds": t_cuda, "speedup_vs_llvm_serial": t_serial / t_cuda, **_z_stats(cuda_results, serial)}
    else:
        msg = next(p.message for p in detection.probes if p.variant == "cuda_ad_rgb")
        print(f"run 3 skipped: cuda_ad_rgb does not render here ({msg})", flush=True)
    report = {
        "machine": platform.node(), "cores": os.cpu_count(), "python": sys.version.split()[0],
        "smoke": args.smoke, "groups_rendered": len(picked), "groups_total": len(groups), "tasks": len(tasks),
        "scaled_down": scaled, "groups": [n for n, _ in picked],
        "llvm_serial_s": t_serial,
        "llvm_cluster": {"workers": workers, "startup_s": t_start, "seconds": t_cluster,
                         "speedup_vs_serial": t_serial / t_cluster,
                         "speedup_incl_startup": t_serial / (t_cluster + t_start),
                         "images_bit_identical_to_serial": identical,
                         "hosts_variants": [list(h) for h in hosts]},
        "cuda_serial": cuda,
        "total_s": time.perf_counter() - t_all,
        "heavy_modules_imported": [m for m in HEAVY if m in sys.modules],
    }
    with open(args.out, "w") as fh:
        json.dump(report, fh, indent=2)
    print(json.dumps(report, indent=2))
    if scaled:
        print(f"SCALED DOWN: {len(picked)} of {len(groups)} groups fit the budget of {budget:.0f} s "
              f"(the serial llvm run stops at half of it); the speed-ups are over these groups only")
    print(f"llvm serial {t_serial:.1f} s | {workers} workers {t_cluster:.1f} s (+{t_start:.1f} s start-up) = "
          f"x{t_serial / t_cluster:.2f} | " + (f"cuda serial {cuda['seconds']:.1f} s = x{cuda['speedup_vs_llvm_serial']:.2f}"
                                             if cuda else "cuda: not run")
          + f" | images identical (serial vs workers): {identical}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
