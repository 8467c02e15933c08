"""Format a ``canopy bench`` JSON report as a Markdown table for docs/benchmarks.md.

    python benchmarks/bench_to_markdown.py out/bench.json

Reports from before the throughput/latency split (``cpu_ms_median``, ``gpu_ms_median``) are read too:
their frame time is a latency (a finish every frame).
"""

from __future__ import annotations

import json
import sys

PASS_COLUMNS = ("animation", "shadow", "depth", "color", "sky", "shafts", "luminance", "bloom", "tonemap", "edge_aa")


def _f(x, fmt=".2f") -> str:
    return "-" if x is None or x != x else format(x, fmt)


def table(report: dict) -> str:
    lines = [f"GL: **{report['gl_renderer']}** ({report['gl_vendor']}, {report['gl_version']}); "
             f"tree `{report['tree']}`; medians of {report['frames']} frames after {report['warmup']} warm-up frames"
             + (f", one finish per {report['flush_every']} frames in the throughput column." if "flush_every" in report else "."),
             "",
             "| experiment | configuration | trees | size | throughput ms | FPS | latency ms | CPU ms (render) | floor ms | x floor | GPU total ms | "
             + " | ".join(PASS_COLUMNS) + " |",
             "|" + "---|" * (11 + len(PASS_COLUMNS))]
    for r in report["results"]:
        if r.get("skipped"):
            lines.append(f"| {r['experiment']} | {r['name']} | {r['trees']} | {r['width']}x{r['height']} | "
                         f"skipped: {r['skipped']} |" + " |" * (7 + len(PASS_COLUMNS)))
            continue
        g = r.get("gpu_ms", r.get("gpu_ms_median")) or {}
        latency = r.get("latency_ms", r.get("cpu_ms_median"))
        fl = r.get("floor") or {}
        cells = " | ".join(_f(g.get(p)) for p in PASS_COLUMNS)
        lines.append(f"| {r['experiment']} | {r['name']} | {r['trees']} | {r['width']}x{r['height']} | "
                     f"{_f(r.get('throughput_ms'))} | {_f(r.get('fps'), '.1f')} | {_f(latency)} | {_f(r.get('cpu_ms'))} | "
                     f"{_f(fl.get('throughput_ms'))} | {_f(r.get('ratio_to_floor'))} | {_f(r.get('gpu_total_ms'))} | {cells} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(json.load(open(sys.argv[1]))))
