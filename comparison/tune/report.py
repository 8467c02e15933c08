"""``DIR/report.html`` of ``canopy tune``: the objective against the trial number, the tuned parameters
beside their defaults, the error before and after on every view, optuna's parameter importances, and
per view the reference against the default and the tuned render under the validation report's slider
(:mod:`comparison.report`'s page style and script) with their relative-error maps."""

from __future__ import annotations

import html
import json
from pathlib import Path

from comparison.report import REPORT_CSS, REPORT_JS, format_value
from realtime.params import PARAMS
from scenes.atomic import atomic_path, write_text

__all__ = ["write_tune_report"]


def _plot(result: dict, out_dir: Path) -> str | None:
    values = result["trials"]["values"]
    if not values:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    n = np.array([v[0] for v in values])
    y = np.array([v[1] for v in values])
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.scatter(n, y, s=12, label="trial")
    ax.plot(n, np.minimum.accumulate(y), color="C1", label="best so far")
    ax.axhline(result["train"]["default"], color="k", lw=0.8, ls="--", label="defaults")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (training views)")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    target = out_dir / "objective.png"
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return target.name


def render_tune_report(result: dict, plot: str | None) -> str:
    e = html.escape
    p = result["params"]
    free = p["free"]
    prow = "".join(
        f"<tr><td>{e(k)}{' (free: ' + e(f'[{free[k][0]:g}, {free[k][1]:g}]') + ')' if k in free else ''}</td>"
        f"<td class=num>{format_value(p['default'][k])}</td><td class=num>{format_value(p['tuned'][k])}</td>"
        f"<td>{e(PARAMS[k].unit)}</td><td class=small>{e(PARAMS[k].doc)}</td></tr>"
        for k in p["default"] if k in free or p["default"][k] != p["tuned"][k])
    vrow = "".join(
        f"<tr><td>{e(name)}</td><td>{e(v['set'])}</td><td class=num>{format_value(v['default']['objective'])}</td>"
        f"<td class=num>{format_value(v['tuned']['objective'])}</td>"
        f"<td class=num>{(v['tuned']['objective'] / v['default']['objective'] - 1) * 100 if v['default']['objective'] else 0:+.1f} %</td>"
        f"<td class=num>{v['default']['luminance_ratio']:.3f}</td><td class=num>{v['tuned']['luminance_ratio']:.3f}</td></tr>"
        for name, v in result["views"].items())
    imp = result.get("importances") or {}
    irow = "".join(f"<tr><td>{e(k)}</td><td class=num>{v:.3f}</td></tr>" for k, v in imp.items()) or \
        "<tr><td colspan=2>not enough completed trials</td></tr>"
    env = "".join(f"<tr><th>{e(k)}</th><td>{e(str(v))}</td></tr>" for k, v in result["environment"].items())
    tim = "".join(f"<tr><th>{e(k)}</th><td class=num>{v:.1f} s</td></tr>" for k, v in result["timings_s"].items())
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>Canopy tune: {e(result['spec'])}</title><style>{REPORT_CSS}</style><script>{REPORT_JS}</script></head><body>",
        f"<h1>Canopy tune — <code>{e(result['spec'])}</code></h1>",
        f"<p>Objective {e(json.dumps(result['objective']))} over the pixels both renders cover fully (silhouettes left out), mean over views. "
        f"{result['trials']['completed']} trials in study <code>{e(result['study'])}</code>; best: trial "
        f"{result['trials']['best']}. Spec digest {e(result['spec_digest'])}.</p>",
        "<div class=row><div><h3>Objective</h3><table><tr><th></th><th>defaults</th><th>tuned</th></tr>"
        + "".join(f"<tr><th>{k}</th><td class=num>{format_value(result[k]['default'])}</td>"
                  f"<td class=num>{format_value(result[k]['tuned'])}</td></tr>" for k in ("train", "held_out"))
        + "</table></div>",
        f"<div><h3>Environment</h3><table>{env}</table></div><div><h3>Timings</h3><table>{tim}</table></div></div>",
        f"<h2>Objective against trial</h2><img src='{e(plot)}'>" if plot else "",
        "<h2>Parameters</h2><table><tr><th>parameter</th><th>default</th><th>tuned</th><th>unit</th><th></th></tr>"
        f"{prow}</table>",
        f"<h2>Parameter importances (optuna, fANOVA)</h2><table><tr><th>parameter</th><th>importance</th></tr>{irow}</table>",
        "<h2>Error per view</h2><table><tr><th>view</th><th>set</th><th>defaults</th><th>tuned</th><th>change</th><th>luminance ratio, defaults</th><th>tuned</th></tr>"
        f"{vrow}</table>",
    ]
    for name, v in result.get("images", {}).items():
        f = v["files"]
        parts.append(f"""
<div class=exp id='{e(name)}'><h3>{e(name)} ({e(result['views'][name]['set'])})</h3>
<div class=row><div><div class=cmp>
 <img src='{e(f['reference'])}' alt='reference'><img class=top src='{e(f['tuned'])}' alt='tuned'>
 <span class=lbl style='left:4px'>tuned</span><span class=lbl style='right:4px'>reference</span></div><br>
 <input type=range min=0 max=100 value=50 oninput='slide(this)'> <button onclick='toggle(this)'>toggle</button></div>
<div class='row maps'><figure><img src='{e(f['default'])}'><figcaption>defaults</figcaption></figure>
<figure><img src='{e(f['default_error'])}'><figcaption>relative error, defaults</figcaption></figure>
<figure><img src='{e(f['tuned_error'])}'><figcaption>relative error, tuned (same scale, 0 to {v['error_map_max']:.3g})</figcaption></figure>
</div></div></div>""")
    parts.append(f"<details><summary>metrics.json</summary><pre>{e(json.dumps(result, indent=2, default=float))}</pre></details>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_tune_report(result: dict, out_dir: str | Path) -> Path:
    out_dir = Path(out_dir)
    return write_text(out_dir / "report.html", render_tune_report(result, _plot(result, out_dir)))
