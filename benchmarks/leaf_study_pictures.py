"""The pictures and tables of docs/leaf-study.md from a leaf-study report (``canopy validate --suite full
--only leaf --out DIR`` or ``benchmarks/gpu_leaf_study.py``, unpacked):

    python benchmarks/leaf_study_pictures.py DIR [docs/images]

Writes ``leaf-error-vs-elevation.png``, ``leaf-slab-sweep.png`` and ``leaf-front-e45.png`` (one
direction: reference, thesis, its log2 error, multipole, its error, Lambertian) and prints the two
Markdown tables.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from PIL import Image

from comparison.leaf_study import COMPARISONS, SUMMARY_LABELS, study_plots, score_key

_ROW_NAMES = {
    "hl2-510nm": "thesis: HL2 510 nm + tint",
    "hl2-rgb": "(d) HL2 RGB bake",
    "multipole": "(a) per-direction multipole",
    "multipole vs reference-multipole": "(a') the same, against the volume with the multipole's own sigma",
    "hl2-rgb-numpy vs multipole": "(b) HL2 projection (against the per-direction multipole; no noise)",
    "lambertian": "(c) Lambertian baseline",
    "hl2-510nm vs reference-isotropic": "ablation: thesis against the g = 0 reference",
    "multipole vs reference-isotropic": "ablation: per-direction multipole against the g = 0 reference",
}


def main() -> None:
    src = Path(sys.argv[1])
    dst = Path(sys.argv[2] if len(sys.argv) > 2 else "docs/images")
    # a suite's metrics.json, or benchmarks/leaf_study_cpu.py's leaf_section.json
    leaf = (json.loads((src / "metrics.json").read_text())["leaf"] if (src / "metrics.json").exists()
            else json.loads((src / "leaf_section.json").read_text()))
    m = leaf["metrics"]
    plots = study_plots(dst, leaf["rows"], leaf["slab"])
    for name in plots.values():
        (dst / name).rename(dst / f"leaf-{name.replace('_', '-')}")
    row = next(r for r in leaf["rows"] if r["direction"].startswith("front-e45"))
    keys = ("reference", "hl2-510nm", "hl2-510nm_relerr", "multipole", "multipole_relerr", "lambertian")
    ims = [Image.open(src / row["images"][k]).convert("RGB").resize((192, 192), Image.NEAREST) for k in keys]
    sheet = Image.new("RGB", (196 * len(ims) - 4, 192), "white")
    for i, im in enumerate(ims):
        sheet.paste(im, (196 * i, 0))
    sheet.save(dst / "leaf-front-e45.png")

    print("| comparison | relMSE | FLIP | ΔE2000 | area within 3 % | luminance ratio (median) |")
    print("|---|---|---|---|---|---|")
    for _, key, against in COMPARISONS:
        k = score_key(key, against)
        lab = SUMMARY_LABELS[k]
        if lab + " relmse_mean" not in m:
            continue
        print(f"| {_ROW_NAMES[k]} | {m[lab + ' relmse_mean']:.3g} | {m[lab + ' flip_ldr_mean']:.3f} | "
              f"{m[lab + ' ciede2000_mean_mean']:.2f} | {100 * m[lab + ' within_3pct_mean']:.2f} % | "
              f"{m[lab + ' luminance_ratio_median']:.2f} |")
    print(f"\nnoise ceiling (mean): {m['noise_ceiling_mean']:.3f}\n")
    print("| lit side | elevation | azimuth | thesis | RGB bake | multipole | multipole, same sigma | projection | "
          "projection within 3 % | Lambertian | noise ceiling |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in leaf["rows"]:
        s = r["scores"]
        print(f"| {r['side']} | {r['elevation_deg']:g} | {r['azimuth_deg']:g} | {s['hl2-510nm']['luminance_ratio']:.2f} | "
              f"{s['hl2-rgb']['luminance_ratio']:.2f} | {s['multipole']['luminance_ratio']:.2f} | "
              f"{s['multipole vs reference-multipole']['luminance_ratio']:.2f} | "
              f"{s['hl2-rgb-numpy vs multipole']['luminance_ratio']:.2f} | "
              f"{100 * s['hl2-rgb-numpy vs multipole']['within_3pct']:.0f} % | {s['lambertian']['luminance_ratio']:.2f} | "
              f"{100 * s['hl2-510nm']['within_3pct_noise_ceiling']:.0f} % |")
    for r in leaf["slab"]["rows"]:
        ratio = "outside the model" if r["T_ratio"] is None else f"{r['T_ratio']:.2f} / {r['R_ratio']:.2f}"
        print(f"slab {r['species']} {r['kind']} d={r['thickness_mm']:.2f}: T {r['T_multipole']:.4f} vs {r['T_path']:.4f}, "
              f"R {r['R_multipole']:.4f} vs {r['R_path']:.4f}, T/R ratio {ratio}")


if __name__ == "__main__":
    main()
