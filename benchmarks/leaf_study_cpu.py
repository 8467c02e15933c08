"""The full leaf study (16 sun directions, with the g = 0 ablation) without the rest of the suite:

    python benchmarks/leaf_study_cpu.py OUT_DIR [--resolution 32] [--spp 2048]
    python benchmarks/leaf_study_cpu.py OUT_DIR --references refs.npz   # rendered on a GPU

Without ``--references`` the references are path traced here, at the full study's 32 x 32 texels and
2048 spp by default (64 x 64 at 8192 spp take hours on 2 cores against the forward-peaked reference;
docs/leaf-study.md). With it, the study takes the references of benchmarks/gpu_leaf_references.py
(64 x 64 texels, more samples) and their settings. Writes OUT_DIR/leaf_section.json and the pictures under
OUT_DIR/leaf/, and prints the summary.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from comparison.leaf_study import FULL_LEAF_STUDY, leaf_section, load_references


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--resolution", type=int, default=32)
    ap.add_argument("--spp", type=int, default=2048)
    ap.add_argument("--references")
    a = ap.parse_args()
    out = Path(a.out)
    if a.references:
        refs = load_references(a.references)
        spps = {(r["spp"]["transport"], r["spp"]["multipole"]) for r in refs.values()}
        if len(spps) != 1:
            raise SystemExit(f"{a.references}: the directions were rendered with different samples {sorted(spps)}")
        tspp, spp = spps.pop()
        directions = tuple(d for d in FULL_LEAF_STUDY.directions
                           if f"{d[2]}-e{d[0]:g}-a{d[1]:g}" in refs)
        study = replace(FULL_LEAF_STUDY, resolution=64, spp=spp, grid=256, ablation=True, transport_spp=tspp,
                        directions=directions)  # benchmarks/gpu_leaf_references.py's texels and mesh
    else:
        refs = None
        study = replace(FULL_LEAF_STUDY, resolution=a.resolution, spp=a.spp, grid=128, ablation=True)
    t0 = time.perf_counter()
    sec = leaf_section(out, study=study, references=refs,
                       progress=lambda msg, k, n: print(f"[{time.perf_counter() - t0:7.0f} s] {msg} ({k}/{n})",
                                                        flush=True))
    (out / "leaf_section.json").write_text(json.dumps(sec, indent=1))
    for k, v in sec["metrics"].items():
        print(f"{k:48s} {v:.4g}")
    print(f"failures: {sec['failures']}; {time.perf_counter() - t0:.0f} s; timings {sec['timings_s']}")


if __name__ == "__main__":
    main()
