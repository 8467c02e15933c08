"""Path trace the full leaf study's references on a GPU (cuda_ad_rgb) and write them as one .npz, to be
scored on the CPU box (the real-time images, metrics and pictures need GL and the metric libraries;
the references need only Mitsuba and NumPy):

    python benchmarks/gpu_leaf_references.py OUT.npz [variant] [transport_spp] [seconds]

On the CPU box: ``python benchmarks/leaf_study_cpu.py OUT_DIR --references OUT.npz``. Each direction
is saved as it finishes, so a run cut short by its time limit keeps what it rendered; with ``seconds``
the script stops starting new directions when it would run past it.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace


def main() -> None:
    from comparison.leaf_study import (FULL_LEAF_STUDY, direction_references, direction_tag, save_references,
                                       study_leaf)
    from reference.variant import activate

    out = sys.argv[1] if len(sys.argv) > 1 else "leaf-references.npz"
    variant = sys.argv[2] if len(sys.argv) > 2 else "cuda_ad_rgb"
    tspp = int(sys.argv[3]) if len(sys.argv) > 3 else 65536
    budget = float(sys.argv[4]) if len(sys.argv) > 4 else 1e30
    activate(variant)
    # the 2026-12-13 full setting: 64 x 64 texels, 8192 spp for the g = 0 media, more for the forward-peaked one
    study = replace(FULL_LEAF_STUDY, resolution=64, spp=8192, grid=256, ablation=True, transport_spp=tspp)
    t0 = time.perf_counter()
    textures, material, mesh = study_leaf(study)
    refs, per = {}, 0.0
    for k, (elev, azim, side) in enumerate(study.directions):
        if k and time.perf_counter() - t0 + 1.2 * per > budget:
            print(f"stopping before direction {k}: {time.perf_counter() - t0:.0f} s of {budget:.0f}", flush=True)
            break
        t = time.perf_counter()
        refs[direction_tag(elev, azim, side)] = direction_references(study, textures, material, mesh, k)
        per = time.perf_counter() - t
        save_references(out, refs)
        print(f"{direction_tag(elev, azim, side)}: {per:.1f} s (total {time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"wrote {out}: {len(refs)} directions, transport {tspp} spp, others {study.spp} spp, {variant}, "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
