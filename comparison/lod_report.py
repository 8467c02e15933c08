"""The ``lod`` section of the validation suites: what the levels of detail cost in fidelity.

For each level ``Lk`` (k >= 1) of :class:`realtime.lod.LodSettings`, the tree is put at its switching
distance: the distance where its bounding sphere spans ``switch_px[k-1] (1 - band) - 5 %`` pixels on
a display ``display_height`` pixels high (switch sizes scaled from their 1080p values), just past
the cross-fade, where ``Lk`` is drawn alone. The image is a crop around the tree at the display's
pixel scale (so the tree is as many pixels as the user sees). Three images per level:

* the real-time renderer with levels of detail (the level the selection picks, ``Lk``);
* the real-time renderer at full detail (no levels);
* the path-traced reference of the full tree (Mitsuba).

Metrics: relMSE and LDR-FLIP of ``Lk`` against full-detail real time, and of both against the
reference (so the level's own error reads against the real-time renderer's). The last level, the
impostor (:mod:`realtime.lod.impostor`), is reported apart (``impostor_*``): a card of a few pixels.

**Popping**: a camera path recedes from the tree across every switching distance (geometric steps),
rendered with levels of detail (selection, hysteresis and dithered cross-fade every frame) and without;
the largest frame-to-frame LDR-FLIP of each path, and ``popping_excess``: the largest difference,
step by step, between the two paths' frame-to-frame FLIP (what the transitions add to what the
camera motion changes anyway).

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, section 7.2.
Cook, R. L., Halstead, J., Planck, M., Ryu, D. (2007). Stochastic Simplification of Aggregate Detail.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

__all__ = ["lod_section", "LOD_STUDIES", "LOD_THRESHOLDS"]

#: settings of the quick and the full suite's section
LOD_STUDIES = {
    "quick": dict(tree="tree-dense-ci", display_height=270, spp=32, passes=2, path_frames=16, supersample=2),
    "full": dict(tree="tree-dense", display_height=540, spp=128, passes=4, path_frames=48, supersample=2),
    # the test suite's end-to-end run (tests/test_lod_report.py), not a measurement
    "test": dict(tree="tree-dense-ci", display_height=270, spp=4, passes=2, path_frames=5, supersample=2),
}

#: the section's bounds per study. Quick, measured on llvmpipe (CPU box, 2026-12-18 12:03 UTC, tree-dense-ci,
#: 270-pixel display, L1..L3 at 76 / 28.5 / 9.5 pixels, 66 s at load average 8): LDR-FLIP of a level
#: against full-detail real time 0.059 / 0.022 / 0.0097 (relMSE 1.5e-3 / 2.6e-4 / 1.2e-4); a level's
#: FLIP against the path-traced full tree minus the full detail's -0.027 / +0.0015 / -0.0009 (both about
#: 0.2-0.3: 32 spp, 2 passes, tiny crops); popping excess (largest step-by-step frame-to-frame FLIP added
#: by the transitions, 16 frames: a fade band spans two or three frames) 0.056. Without the contrast
#: correction the same to three digits (0.0589 at L1). The bounds leave about 1.5 x headroom; what a
#: broken level gives (no area preservation, no fade) was not measured. Full, measured on llvmpipe (CPU box,
#: 2026-12-18 12:06 UTC, tree-dense, 540-pixel display, L1..L3 at 152 / 57 / 19 pixels, 146 s at load
#: average 8): FLIP against full detail 0.059 / 0.038 / 0.116 (relMSE 3.1e-3 / 4.0e-4 / 4.7e-4); FLIP
#: against the reference minus the full detail's -0.031 / +0.0016 / +0.022; popping excess 0.021 (48
#: frames). Bounds about 1.5 x that.
#: With the impostor level (the same day, 14:25-14:31 UTC, llvmpipe, load average about 5; the
#: impostor casts the shadows of L3 and of itself): quick, the impostor at 4.6 pixels: FLIP against full
#: detail 0.220 (relMSE 4.3e-3), against the reference 0.160 where full detail has 0.107 (excess 0.054);
#: L1..L3 0.059 / 0.022 / 0.029; popping excess 0.067 (the path now recedes past the impostor's band).
#: Full, the impostor at 9.1 pixels: FLIP against full detail 0.261 (relMSE 5.3e-3), against the
#: reference 0.257 where full detail has 0.279 (excess -0.021: at that size the alpha-tested leaves of
#: the full mesh fall between the samples, the impostor's area coverage does not); L1..L3 0.059 / 0.038 /
#: 0.127; popping excess 0.023 (347 s). The impostor's bounds are about 1.5 x those (its excess in the
#: full study: at most 0.01 worse than full detail).
LOD_THRESHOLDS = {
    "quick": {"max_flip_vs_full": {"max": 0.09}, "max_relmse_vs_full": {"max": 3e-3},
              "max_flip_vs_reference_excess": {"max": 0.01}, "popping_excess": {"max": 0.085},
              "impostor_flip_vs_full": {"max": 0.33}, "impostor_relmse_vs_full": {"max": 6.5e-3},
              "impostor_flip_vs_reference_excess": {"max": 0.08}},
    "full": {"max_flip_vs_full": {"max": 0.19}, "max_relmse_vs_full": {"max": 5e-3},
             "max_flip_vs_reference_excess": {"max": 0.045}, "popping_excess": {"max": 0.035},
             "impostor_flip_vs_full": {"max": 0.39}, "impostor_relmse_vs_full": {"max": 8e-3},
             "impostor_flip_vs_reference_excess": {"max": 0.01}},
    "test": {},
}


def _render_frames(scene, cameras, options):
    """Real-time renders of ``scene`` from each camera with one renderer (LOD state carried over), as
    :func:`realtime.forward.render_scene` composes them (the seen sky added behind the trees)."""
    from realtime.forward import SceneRenderer

    r = SceneRenderer(scene, options=options)
    ctx = r.ctx
    out = []
    try:
        s = int(options.supersample)
        for cam in cameras:
            w, h = cam.width * s, cam.height * s
            big = replace(cam, width=w, height=h)
            color = ctx.texture((w, h), 4, dtype="f4")
            depth = ctx.depth_renderbuffer((w, h))
            fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            try:
                r.begin_frame(big, height_px=cam.height)   # output pixels: supersampling does not change the level
                r.render_shadows()
                fbo.use()
                ctx.viewport = (0, 0, w, h)
                fbo.clear(*r.background(), 0.0, depth=1.0)
                r.draw(big)
                img = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)[::-1]
            finally:
                fbo.release()
                depth.release()
                color.release()
            img = img.reshape(cam.height, s, cam.width, s, 4).mean(axis=(1, 3))
            if options.sky and scene.sky.model != "constant":   # the seen sky, composited as render_scene does
                img = img.copy()
                img[..., :3] += (1.0 - img[..., 3:4]) * scene.sky_radiance(cam.pixel_directions()).astype(np.float32)
            out.append(img)
    finally:
        r.release()
    return out


def lod_section(out_dir, *, study: str = "quick", thresholds: dict | None = None, settings=None) -> dict:
    """The section's dictionary: ``metrics``, per-level ``levels`` rows, ``popping``, ``thresholds``,
    ``passed``, ``failures``, ``seconds`` (module docstring)."""
    from comparison.metrics.compare import compare_images
    from realtime.forward import RenderOptions
    from realtime.lod import LodSettings
    from reference.render import render_reference
    from scenes.assets import scene_assets
    from scenes.catalogue import get_scene
    from scenes.imageio import write_png
    from scenes.textures import texture_set_for

    import mitsuba as mi

    t0 = time.perf_counter()
    if mi.variant() is None:
        from reference.variant import activate

        activate()
    cfg = LOD_STUDIES[study]
    base = (settings or LodSettings()).validate()
    scale = cfg["display_height"] / 1080.0
    lod = base.scaled(scale).validate()
    switch = lod.all_switch_px   # the geometric levels' switch sizes, then the impostor's
    scene = get_scene(cfg["tree"])
    textures = texture_set_for(scene.leaf_textures, scene.base_dir)
    asset = scene_assets(scene)[0]
    lo, hi = asset.bbox()
    centre = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(hi - centre))
    far = scene.camera("far")
    direction = np.subtract(far.position, far.target)
    direction = direction / np.linalg.norm(direction)
    focal = 0.5 * cfg["display_height"] / math.tan(math.radians(0.5 * far.fov_y_deg))   # display pixels per radian

    def camera_at(size_px: float, crop: int):
        d = 2.0 * radius * focal / size_px          # projected_size_px = 2 r / d * focal
        fov = 2.0 * math.degrees(math.atan(0.5 * crop / focal))
        return replace(far, position=tuple(float(x) for x in centre + direction * d), target=tuple(float(x) for x in centre),
                       fov_y_deg=fov, width=crop, height=crop)

    from realtime.shadow import ShadowSettings

    # the tree alone on both sides (as the sun-visibility section): the ground is the same at every level
    # and would only dilute the levels' differences
    opts = dict(supersample=cfg["supersample"], shadows=ShadowSettings(size=1024), ground=False)
    out_dir = __import__("pathlib").Path(out_dir) / "lod"
    out_dir.mkdir(parents=True, exist_ok=True)
    level_cams = []
    for k in range(1, lod.n_levels):
        size = switch[k - 1] * (1.0 - lod.band) * 0.95
        crop = max(16, int(math.ceil(size * 1.15)))
        level_cams.append((k, size, crop, camera_at(size, crop)))
    # the popping path: receding across every switching distance in geometric steps
    n = int(cfg["path_frames"])
    s_near, s_far = switch[0] * (1.0 + lod.band) * 1.2, switch[-1] * (1.0 - lod.band) * 0.8
    path_crop = max(16, int(math.ceil(switch[0] * 0.6)))
    path = [camera_at(float(s), path_crop) for s in np.geomspace(s_near, s_far, n)]
    cams = [c for *_, c in level_cams] + path
    # one renderer per side: the level views first, then the path (its first frame is far outside every
    # band, so the hysteresis carried over from the level views does not matter)
    with_lod = _render_frames(scene, cams, RenderOptions(lod=lod, **opts))
    full = _render_frames(scene, cams, RenderOptions(**opts))
    rows = []
    for j, (k, size, crop, cam) in enumerate(level_cams):
        name = f"lod-L{k}"
        sc = replace(scene, cameras={**scene.cameras, name: cam})
        ref = render_reference(sc, camera=name, spp=cfg["spp"], passes=cfg["passes"], textures=textures,
                               ground=False).mean
        m_lod_full = compare_images(full[j], with_lod[j])["metrics"]
        m_lod_ref = compare_images(ref, with_lod[j])["metrics"]
        m_full_ref = compare_images(ref, full[j])["metrics"]
        rows.append({"level": k, "impostor": k == len(lod.levels), "size_px": size, "crop_px": crop,
                     "distance_m": float(np.linalg.norm(np.subtract(cam.position, centre))),
                     "relmse_vs_full": m_lod_full["relmse"], "flip_vs_full": m_lod_full["flip_ldr"],
                     "relmse_vs_reference": m_lod_ref["relmse"], "flip_vs_reference": m_lod_ref["flip_ldr"],
                     "full_relmse_vs_reference": m_full_ref["relmse"], "full_flip_vs_reference": m_full_ref["flip_ldr"]})
        for tag, img in (("lod", with_lod[j]), ("full", full[j]), ("reference", ref)):
            write_png(out_dir / f"L{k}-{tag}.png", np.clip(img[..., :3] / max(float(ref[..., :3].max()), 1e-6), 0.0, 1.0))
    frames_lod, frames_full = with_lod[len(level_cams):], full[len(level_cams):]
    exposure = None
    steps_lod, steps_full = [], []

    def step_flip(a, b):
        """LDR-FLIP between consecutive frames at the path's exposure; a tree too small to cover any
        pixel leaves a black frame (below the horizon, without the ground), which FLIP cannot take as
        its reference: the other frame is then the reference, and two black frames differ by 0."""
        nonlocal exposure
        if float(a[..., :3].max()) <= 0.0:
            if float(b[..., :3].max()) <= 0.0:
                return 0.0
            a, b = b, a
        m = compare_images(a, b, scale=exposure)
        exposure = m["scale"] if exposure is None else exposure
        return m["metrics"]["flip_ldr"]

    for a, b, c, d in zip(frames_lod, frames_lod[1:], frames_full, frames_full[1:]):
        steps_full.append(step_flip(c, d))
        steps_lod.append(step_flip(a, b))
    excess = [a - b for a, b in zip(steps_lod, steps_full)]
    popping = {"frames": n, "max_step_flip_lod": float(max(steps_lod)), "max_step_flip_full": float(max(steps_full)),
               "max_step_excess": float(max(excess)), "step_flip_lod": [float(x) for x in steps_lod],
               "step_flip_full": [float(x) for x in steps_full]}
    geometric = [r for r in rows if not r["impostor"]]
    metrics = {"max_flip_vs_full": max((r["flip_vs_full"] for r in geometric), default=0.0),
               "max_relmse_vs_full": max((r["relmse_vs_full"] for r in geometric), default=0.0),
               "max_flip_vs_reference": max((r["flip_vs_reference"] for r in geometric), default=0.0),
               "max_flip_vs_reference_excess": max((r["flip_vs_reference"] - r["full_flip_vs_reference"] for r in geometric),
                                                   default=0.0),
               "popping_excess": popping["max_step_excess"]}
    for r in rows:
        if r["impostor"]:   # the far level, apart: a card of a few pixels against meshes of a few pixels
            metrics.update(impostor_flip_vs_full=r["flip_vs_full"], impostor_relmse_vs_full=r["relmse_vs_full"],
                           impostor_flip_vs_reference_excess=r["flip_vs_reference"] - r["full_flip_vs_reference"])
    thresholds = thresholds or {}
    failures = []
    for name, bound in thresholds.items():
        v = metrics.get(name)
        if v is None and name.startswith("impostor_") and lod.impostor is None:
            continue   # no impostor level to bound
        if v is None:
            failures.append(f"lod: unknown metric '{name}' in the thresholds")
        elif "max" in bound and not v <= bound["max"]:
            failures.append(f"lod {name} = {v:.4g} (needs <= {bound['max']})")
    return {"study": study, "tree": cfg["tree"], "display_height": cfg["display_height"],
            "switch_px": list(switch), "levels": rows, "popping": popping, "metrics": metrics,
            "thresholds": thresholds, "passed": not failures, "failures": failures,
            "seconds": time.perf_counter() - t0}
