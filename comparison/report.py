"""The HTML validation report: per experiment, the two images under a slider (and a toggle), the
error maps, and the metrics against their thresholds; the environment and the timings at the top.

The page is self-contained apart from the PNGs beside it (relative links), so the output folder can
be zipped, published as a CI artifact or opened from disk.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

from scenes.atomic import write_text

__all__ = ["write_report", "render_report"]

REPORT_CSS = """
body{font-family:system-ui,sans-serif;margin:2rem;max-width:1400px;color:#222}
h1{margin-bottom:.2rem} .pass{color:#1a7f37;font-weight:600} .fail{color:#cf222e;font-weight:600}
table{border-collapse:collapse;margin:.5rem 0} td,th{border:1px solid #ccc;padding:.25rem .6rem;text-align:left}
img.px{width:192px;image-rendering:pixelated} .small{font-size:.8rem;color:#444}
th{background:#f3f3f3} td.num{text-align:right;font-variant-numeric:tabular-nums}
.exp{border-top:2px solid #ddd;margin-top:2rem;padding-top:1rem}
.row{display:flex;gap:1.5rem;flex-wrap:wrap;align-items:flex-start}
figure{margin:0} figcaption{font-size:.85rem;color:#555;text-align:center}
.cmp{position:relative;display:inline-block;line-height:0;user-select:none}
.cmp img{image-rendering:pixelated;width:512px;height:auto}
.cmp .top{position:absolute;left:0;top:0;clip-path:inset(0 50% 0 0)}
.cmp .lbl{position:absolute;top:4px;font:12px sans-serif;line-height:1;background:#0008;color:#fff;padding:2px 4px}
.maps img{width:256px;image-rendering:pixelated}
input[type=range]{width:512px}
"""

REPORT_JS = """
function slide(el){const c=el.closest('.exp').querySelector('.top');c.style.clipPath='inset(0 '+(100-el.value)+'% 0 0)';}
function toggle(btn){const e=btn.closest('.exp');const t=e.querySelector('.top');const r=e.querySelector('input[type=range]');
 r.value=(r.value>50)?0:100;slide(r);}
"""


def format_value(v) -> str:
    """A metric value for a report table cell."""
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    return f"{v:.4g}"


def render_report(data: dict) -> str:
    """The report page for a ``metrics.json`` dictionary."""
    e = html.escape
    verdict = '<span class="pass">PASSED</span>' if data["passed"] else '<span class="fail">FAILED</span>'
    env_rows = "".join(f"<tr><th>{e(k)}</th><td>{e(str(v))}</td></tr>" for k, v in data["environment"].items())
    timing_rows = "".join(f"<tr><th>{e(k)}</th><td class=num>{v:.2f} s</td></tr>" for k, v in data["timings_s"].items())
    summary_rows = "".join(
        f"<tr><td><a href='#{e(n)}'>{e(n)}</a></td><td>{'<span class=pass>pass</span>' if x['passed'] else '<span class=fail>fail</span>'}</td>"
        + "".join(f"<td class=num>{format_value(x['metrics'].get(m))}</td>" for m in ("relmse", "psnr_ldr", "ssim_ldr", "flip_ldr"))
        + "</tr>" for n, x in data["experiments"].items())
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>Canopy validation: {e(data['suite'])}</title><style>{REPORT_CSS}</style><script>{REPORT_JS}</script></head><body>",
        f"<h1>{e(data.get('title', 'Canopy validation — suite'))} <code>{e(data['suite'])}</code>: {verdict}</h1>",
        "<p>" + e(data.get("intro", "Real-time renders (moderngl) measured against Mitsuba 3 path-traced references of "
                  "the same scene. Images are linear HDR in the EXR files; the PNGs are tone mapped with one scale per "
                  "experiment, taken from the reference.")) + "</p>",
        "<div class=row><div><h3>Summary</h3><table><tr><th>experiment</th><th>result</th><th>relMSE</th>"
        f"<th>PSNR (LDR)</th><th>SSIM</th><th>FLIP (LDR)</th></tr>{summary_rows}</table></div>",
        f"<div><h3>Environment</h3><table>{env_rows}</table></div>",
        f"<div><h3>Timings</h3><table>{timing_rows}</table></div></div>",
    ]
    refs = data.get("references") or {}
    if refs.get("tasks"):  # where each reference ran (comparison.executor)
        parts.append(f"<h3>References: {e(refs['executor'])}</h3><table><tr><th>task</th><th>host</th><th>pid</th>"
                     "<th>variant</th><th>seconds</th><th>from cache</th></tr>" + "".join(
                         f"<tr><td>{e(t['label'])}</td><td>{e(str(t['host']))}</td><td class=num>{t['pid']}</td>"
                         f"<td>{e(str(t['variant']))}</td><td class=num>{t['seconds']:.2f}</td>"
                         f"<td>{'yes' if t['cached'] else 'no'}</td></tr>" for t in refs["tasks"]) + "</table>")
    for name, x in data["experiments"].items():
        img = x["images"]
        rows = []
        for metric, value in x["metrics"].items():
            th = x["thresholds"].get(metric)
            bound = " and ".join(f"{'≤' if k == 'max' else '≥'} {v:g}" for k, v in (th or {}).items()) or "reported"
            ok = ""
            if th:
                failed = any(f.startswith(metric + " ") for f in x["failures"])
                ok = "<span class=fail>fail</span>" if failed else "<span class=pass>pass</span>"
            rows.append(f"<tr><td>{e(metric)}</td><td class=num>{format_value(value)}</td><td>{e(bound)}</td><td>{ok}</td></tr>")
        maps = "".join(
            f"<figure><img src='{e(img[k])}' alt='{e(k)}'><figcaption>{e(k[:-4].replace('_', ' '))}</figcaption></figure>"
            for k in img if k.endswith("_png") and k not in ("reference_png", "realtime_png"))
        ref = x["reference"]
        status = "<span class=pass>pass</span>" if x["passed"] else "<span class=fail>FAIL</span>"
        parts.append(f"""
<div class=exp id='{e(name)}'>
<h2>{e(name)} — {status}</h2><p>{e(x.get('description', ''))}</p>
<p>{e(ref['label']) if 'label' in ref else f"Reference: {ref['spp']} spp in {ref['passes']} passes, {e(ref['variant'])}, {ref['width']}x{ref['height']}; leaf model {e(ref.get('leaf_model', 'lambert'))}."}</p>
<div class=row>
 <div>
  <div class=cmp>
   <img src='{e(img['reference_png'])}' alt='reference'>
   <img class=top src='{e(img['realtime_png'])}' alt='real-time'>
   <span class=lbl style='left:4px'>{e(x.get('labels', ['real-time', 'reference'])[0])}</span><span class=lbl style='right:4px'>{e(x.get('labels', ['real-time', 'reference'])[1])}</span>
  </div><br>
  <input type=range min=0 max=100 value=50 oninput='slide(this)'> <button onclick='toggle(this)'>toggle</button>
 </div>
 <div><table><tr><th>metric</th><th>value</th><th>threshold</th><th></th></tr>{''.join(rows)}</table>
 <p>Failures: {e('; '.join(x['failures']) or 'none')}</p></div>
</div>
<h3>Error maps</h3><div class='row maps'>{maps}</div>
</div>""")
    anim = data.get("animation")
    if anim:
        status = "<span class=pass>pass</span>" if anim["passed"] else "<span class=fail>FAIL</span>"
        rows = "".join(
            f"<tr><td>{e(k)}</td><td class=num>{format_value(v)}</td><td>"
            + e(" and ".join(f"{'≤' if b == 'max' else '≥'} {x:g}" for b, x in anim["thresholds"].get(k, {}).items()) or "reported")
            + "</td></tr>" for k, v in anim["metrics"].items())
        strips = "".join(f"<figure><img src='{e(p)}' style='max-width:100%'><figcaption>{e(k[:-4].replace('_', ' '))} "
                         f"(0.4 s between frames)</figcaption></figure>" for k, p in anim["images"].items())
        parts.append(f"""<div class=exp id=animation><h2>animation — {status}</h2>
<p>Thesis chapter 5: the beam fit (Eq. 5.3 against Eq. 5.2), the length correction (5.2.2) against the
exact elastica, the motion textures' temporal spectrum (5.4), and the vertex shader against the NumPy
transform on tree-dense-ci. Failures: {e('; '.join(anim['failures']) or 'none')}.</p>
<table><tr><th>check</th><th>value</th><th>threshold</th></tr>{rows}</table>{strips}</div>""")
    vis = data.get("visibility")
    if vis:
        status = "<span class=pass>pass</span>" if vis["passed"] else "<span class=fail>FAIL</span>"
        rows = "".join(f"<tr><td>{e(r['filter'])}</td><td class=num>{r['size']}</td><td class=num>{r['wrong_fraction']:.4f}</td>"
                       f"<td class=num>{r['mean_abs_visibility_error']:.4f}</td></tr>" for r in vis["rows"])
        parts.append(f"""<div class=exp id=visibility><h2>sun visibility — {status}</h2>
<p>The shadow map against ray-traced shadows ({e(vis['scene'])}, camera {e(vis['camera'])}, {vis['pixels']} fully
covered pixels, {vis['shadowed_fraction_reference']:.1%} of them in shadow in the reference): the share of pixels one
calls lit and the other shadowed. Threshold: {e(json.dumps(vis['thresholds']))}.</p>
<table><tr><th>filter</th><th>size</th><th>pixels wrong</th><th>mean |visibility error|</th></tr>{rows}</table></div>""")
    gsh = data.get("ground_shadow")
    if gsh:
        status = "<span class=pass>pass</span>" if gsh["passed"] else "<span class=fail>FAIL</span>"
        rows = "".join(f"<tr><td>{e(r['filter'])}</td><td class=num>{r['size']}</td><td class=num>{r['wrong_fraction']:.4f}</td>"
                       f"<td class=num>{r['mean_abs_visibility_error']:.4f}</td></tr>" for r in gsh["rows"])
        figs = "".join(f"<figure><img src='{e(p)}' style='max-width:100%'></figure>" for p in gsh.get("images", {}).values())
        parts.append(f"""<div class=exp id=ground-shadow><h2>leaf shadows on the ground — {status}</h2>
<p>Thesis section 6.3.4: the leaves' shadows on the ground, the shadow map against ray-traced shadows
({e(gsh['scene'])}, camera {e(gsh['camera'])}, {gsh['pixels']} ground pixels,
{gsh['shadowed_fraction_reference']:.1%} of them in shadow in the reference): the share of pixels one calls lit
and the other shadowed. Threshold: {e(json.dumps(gsh['thresholds']))}.</p>
<table><tr><th>filter</th><th>size</th><th>pixels wrong</th><th>mean |visibility error|</th></tr>{rows}</table>{figs}</div>""")
    aop = data.get("ao_probes")
    if aop:
        status = "<span class=pass>pass</span>" if aop["passed"] else "<span class=fail>FAIL</span>"
        rows = "".join(f"<tr><td>{e(k)}</td><td class=num>{format_value(v)}</td></tr>" for k, v in aop["metrics"].items())
        figs = "".join(f"<figure><img src='{e(p)}' style='max-width:100%'></figure>" for p in aop["images"].values())
        parts.append(f"""<div class=exp id=ao-probes><h2>AO against irradiance probes — {status}</h2>
<p>The sky-plus-indirect irradiance at seeded vertices of tree-dense-ci: the real-time AO x E_sky(n) and the
constant-ambient baseline E_sky(n) against path-traced probes (sun off). Threshold: the AO's median
relative error below the baseline's. Failures: {e('; '.join(aop['failures']) or 'none')}.</p>
<table><tr><th>metric</th><th>value</th></tr>{rows}</table>{figs}</div>""")
    lod = data.get("lod")
    if lod:
        status = "<span class=pass>pass</span>" if lod["passed"] else "<span class=fail>FAIL</span>"
        rows = "".join(f"<tr><td>L{r['level']}{' (impostor)' if r.get('impostor') else ''}</td><td class=num>{r['size_px']:.1f}</td><td class=num>{r['distance_m']:.1f}</td>"
                       f"<td class=num>{format_value(r['relmse_vs_full'])}</td><td class=num>{format_value(r['flip_vs_full'])}</td>"
                       f"<td class=num>{format_value(r['flip_vs_reference'])}</td><td class=num>{format_value(r['full_flip_vs_reference'])}</td></tr>"
                       for r in lod["levels"])
        pop = lod["popping"]
        parts.append(f"""<div class=exp id=lod><h2>levels of detail — {status}</h2>
<p>{e(lod['tree'])}: each level at its switching distance on a {lod['display_height']}-pixel-high display,
against the full-detail real-time image and the path-traced full tree; popping along a receding camera path
of {pop['frames']} frames: largest frame-to-frame FLIP {pop['max_step_flip_lod']:.4f} with levels,
{pop['max_step_flip_full']:.4f} without; largest step-by-step excess {pop['max_step_excess']:.4f}.
Failures: {e('; '.join(lod['failures']) or 'none')}.</p>
<table><tr><th>level</th><th>tree px</th><th>distance m</th><th>relMSE vs full</th><th>FLIP vs full</th>
<th>FLIP vs reference</th><th>full detail's FLIP vs reference</th></tr>{rows}</table></div>""")
    leaf = data.get("leaf")
    if leaf:
        parts.append(leaf_html(leaf))
    parts.append(f"<details><summary>metrics.json</summary><pre>{e(json.dumps(data, indent=2))}</pre></details>")
    parts.append("</body></html>")
    return "\n".join(parts)


def leaf_html(leaf: dict) -> str:
    """The leaf study (comparison.leaf_study): decomposition table, per-direction rows, plots, slab."""
    from comparison.leaf_study import COMPARISONS, SUMMARY_LABELS, score_key

    e = html.escape
    st = leaf["study"]
    status = "<span class=pass>pass</span>" if leaf["passed"] else "<span class=fail>FAIL</span>"
    m = leaf["metrics"]
    head = "".join(f"<th>{h}</th>" for h in ("comparison", "relMSE", "FLIP", "ΔE2000", "area within 3 %",
                                              "mean luminance ratio (median)"))
    drows = "".join(
        f"<tr><td>{e(name)}{'' if against == 'reference' else ' (against ' + e(against) + ')'}</td>"
        + "".join(f"<td class=num>{format_value(m.get(SUMMARY_LABELS[score_key(key, against)] + ' ' + k))}</td>"
                  for k in ("relmse_mean", "flip_ldr_mean", "ciede2000_mean_mean", "within_3pct_mean",
                            "luminance_ratio_median"))
        + "</tr>" for name, key, against in COMPARISONS
        if m.get(SUMMARY_LABELS[score_key(key, against)] + " relmse_mean") is not None)
    th_rows = "".join(f"<tr><td>{e(k)}</td><td class=num>{format_value(m.get(k))}</td><td>"
                      + e(" and ".join(f"{'≤' if b == 'max' else '≥'} {x:g}" for b, x in v.items())) + "</td></tr>"
                      for k, v in leaf["thresholds"].items())
    dir_rows = []
    for r in leaf["rows"]:
        sc = r["scores"]
        imgs = "".join(f"<figure><img class=px src='{e(r['images'][k])}'><figcaption>{e(k)}</figcaption></figure>"
                       for k in ("reference", "reference-multipole", "reference-isotropic", "hl2-510nm", "hl2-510nm_relerr", "hl2-510nm_flip", "multipole",
                                 "multipole_relerr", "lambertian_relerr") if k in r["images"])
        nums = " · ".join(f"{e(k)}: relMSE {format_value(v['relmse'])}, FLIP {format_value(v['flip_ldr'])}, ΔE {format_value(v['ciede2000_mean'])}, "
                          f"within 3 % {v['within_3pct']:.1%}, ratio {v['luminance_ratio']:.2f}"
                          for k, v in sc.items())
        ceil = sc["hl2-510nm"].get("within_3pct_noise_ceiling")
        dir_rows.append(f"<h4>{e(r['direction'])}: sun {r['elevation_deg']:g}° above the {e(r['side'])}, azimuth "
                        f"{r['azimuth_deg']:g}°; camera {e(r['camera'])}"
                        + (f"; noise ceiling of the 3 % test {ceil:.1%}" if ceil is not None else "")
                        + f"</h4><div class='row maps'>{imgs}</div><p class=small>{nums}</p>")
    plots = "".join(f"<figure><img src='{e(p)}' style='max-width:100%'></figure>" for p in leaf["plots"].values())
    slab_rows = "".join(
        f"<tr><td>{e(r['species'])}</td><td>{e(r['kind'])}</td><td class=num>{r['thickness_mm']:.2f}</td>"
        f"<td class=num>{r['R_multipole']:.4f}</td><td class=num>{r['R_path']:.4f} ± {r['R_path_err']:.4f}</td>"
        f"<td class=num>{r['T_multipole']:.4f}</td><td class=num>{r['T_path']:.4f} ± {r['T_path_err']:.4f}</td>"
        + (f"<td class=num>{r['T_ratio']:.2f}</td></tr>" if r.get("multipole_valid", True)
           else "<td>outside the model: d &lt; 1/σt'</td></tr>") for r in leaf["slab"]["rows"])
    return f"""<div class=exp id=leaf><h2>leaf: the HL2 leaf against the path-traced volume leaf — {status}</h2>
<p>{e(st['species'])} leaf (seed {st['seed']}), {st['resolution']}x{st['resolution']} texels of
{st['texel_mm'][0]:.2f} x {st['texel_mm'][1]:.2f} mm, one texel per pixel, orthographic camera on the unlit side, sun of unit
irradiance from {st['directions']} directions; reference: volume leaf (grid {st['grid']}), {st.get('transport_spp', st['spp'])} spp
(the g = 0 media {st['spp']}),
{e(st['estimator'])} estimator, medium {e(st.get('reference_medium', 'transport'))}. Each row compares one approximation (thesis section 3.5; decomposition (a)-(d) in
comparison/leaf_study.py). "Area within 3 %": leaf texels whose transmitted luminance is within 3 % of the
reference (thesis section 3.5.3's claim); the noise ceiling is what a perfect model would score against this
reference's Monte Carlo noise (mean {format_value(m.get('noise_ceiling_mean'))}). Failures: {e('; '.join(leaf['failures']) or 'none')}.</p>
<table><tr>{head}</tr>{drows}</table>
<h3>Thresholds</h3><table><tr><th>metric</th><th>value</th><th>bound</th></tr>{th_rows}</table>
<h3>Error against sun elevation</h3><div class=row>{plots}</div>
<h3>Multipole totals against the path-traced slab (same coefficients: {e(leaf['slab']['model'])}, {e(leaf['slab']['channel'])})</h3>
<table><tr><th>species</th><th>row</th><th>d (mm)</th><th>R multipole</th><th>R path traced</th><th>T multipole</th>
<th>T path traced</th><th>T ratio</th></tr>{slab_rows}</table>
<h3>The reference medium's slab BRDF and BTDF</h3><p class=small>Path traced infinite slab of the study's
material (green, rough faces), azimuthally averaged, per unit irradiance (reference.slab.slab_btdf): measured
leaves transmit close to Lambertian (Walter-Shea &amp; Norman 1991). Totals: {e(', '.join(
    f"sun {r['theta_in_deg']:g}°: R {r['R']:.3f}, T {r['T']:.3f}" for r in leaf.get('btdf', {}).get('rows', [])))}.</p>
<h3>Per direction (error maps: log2 of real-time / reference, red = brighter, blue = darker, ±2 stops)</h3>
{''.join(dir_rows)}</div>"""


def write_report(result, path: str | Path) -> Path:
    """Write the report for a :class:`comparison.validate.SuiteResult` (or its JSON dict)."""
    data = result if isinstance(result, dict) else result.to_json()
    return write_text(path, render_report(data))
