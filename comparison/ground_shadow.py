"""Leaf shadows on the ground: the shadow map against ray-traced visibility where the thesis claims them.

Kusternig 2009, section 6.3.4: the sunlight "casts detailed shadows of each leaf onto the ground". The
tree scenes' ``ground-shadow`` camera looks at the ground where the crown's shadow falls
(:func:`scenes.catalogue.ground_shadow_camera`). As in the sun-visibility section
(:mod:`comparison.visibility`), both renderers draw the scene lit by the sun alone (no sky, direct light
only) and each is divided by the real-time render without shadows, giving a per-pixel sun visibility
from the shadow map and from Mitsuba's shadow rays through the leaves' alpha. Only ground pixels count:
those where the unshadowed real-time render with the trees equals the one of the ground alone (no tree
in front), fully covered on both sides. The ground and the bark are drawn flat (their maps' mean
albedo, flat normals: Mitsuba's ``normalmap`` carries a bump-terminator factor the real-time shader has
not). A pixel is wrong when one side calls it lit (visibility > 0.5) and the other shadowed.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np

__all__ = ["ground_shadow_table", "GROUND_SHADOW_MAX_WRONG"]

#: the section's bound on the default filter's wrong-pixel share (poisson12 at 2048 texels). Measured on
#: tree-dense-ci's ground-shadow camera at 128x128, 64 spp, llvm_ad_rgb (CPU box): 0.0097 of 16,177 ground
#: pixels (pcf 0.0115-0.0128, vsm 0.016-0.036; 11.7 % of the pixels are in shadow in the reference, so
#: the shadow map off scores 0.117): the bound is three times the measurement, far below "off"
GROUND_SHADOW_MAX_WRONG = 0.03


def ground_shadow_table(scene_name: str = "tree-dense-ci", camera: str = "ground-shadow", *, size: int = 128,
                        spp: int = 64, filters=("pcf", "poisson12", "vsm"), sizes=(1024, 2048, 4096),
                        supersample: int = 4, out_dir=None, executor=None) -> dict:
    """The table; the reference renders on ``executor`` (:mod:`comparison.executor`; None: in this process)."""
    from comparison.executor import InProcess, RenderTask
    from comparison.visibility import flat_bark
    from realtime.forward import RenderOptions, render_scene
    from realtime.shadow import ShadowSettings
    from scenes.catalogue import get_scene
    from scenes.colour import luminance as lum
    from scenes.textures import texture_set_for

    scene = get_scene(scene_name)
    scene.cameras[camera] = replace(scene.camera(camera), width=size, height=size)
    textures = texture_set_for(scene.leaf_textures, scene.base_dir)
    bark = flat_bark(scene.bark_texture_set())
    ground = flat_bark(scene.ground_texture_set())
    base = dict(supersample=supersample, sky=False, ao=False)
    kw = dict(camera=camera, textures=textures, bark_textures=bark, ground_textures=ground)
    off = ShadowSettings(filter="off")
    unshadowed = render_scene(scene, options=RenderOptions(shadows=off, **base), **kw)
    ground_only = render_scene(scene, options=RenderOptions(shadows=off, draw_branches=False, draw_leaves=False,
                                                            **base), **kw)
    executor = executor if executor is not None else InProcess()
    task = RenderTask(fn="comparison.executor:scene_reference", label=f"ground shadow {camera} reference",
                      kwargs=dict(scene=scene, camera=camera, spp=spp, passes=4, textures=textures, max_depth=2,
                                  sky=False, bark_textures=bark, ground_textures=ground))
    ref = SimpleNamespace(mean=executor.get(task)["mean"])
    l0 = lum(unshadowed)
    on_ground = np.abs(l0 - lum(ground_only)) <= 1e-5 * np.maximum(l0, 1e-6)
    valid = on_ground & (unshadowed[..., 3] == 1.0) & (ref.mean[..., 3] > 0.999) & (l0 > 1e-6)
    v_ref = lum(ref.mean) / np.where(valid, l0, 1.0)
    rows, maps = [], {}
    for filt in filters:
        for n in sizes:
            img = render_scene(scene, options=RenderOptions(shadows=ShadowSettings(size=n, filter=filt), **base), **kw)
            v_rt = lum(img) / np.where(valid, l0, 1.0)
            wrong = valid & ((v_rt > 0.5) != (v_ref > 0.5))
            rows.append({"filter": filt, "size": n, "wrong_fraction": float(wrong.sum() / max(valid.sum(), 1)),
                         "mean_abs_visibility_error": float(np.abs(v_rt - v_ref)[valid].mean()) if valid.any() else 0.0})
            if filt == "poisson12" and n == 2048:
                maps = {"real-time": np.where(valid, v_rt, np.nan), "reference": np.where(valid, v_ref, np.nan),
                        "wrong": wrong}
    out = {"scene": scene_name, "camera": camera, "pixels": int(valid.sum()), "reference_spp": spp,
           "shadowed_fraction_reference": float(((v_ref < 0.5) & valid).sum() / max(valid.sum(), 1)), "rows": rows}
    if out_dir is not None and maps:
        out["images"] = _pictures(out_dir, maps, ref.mean)
    return out


def _pictures(out_dir, maps: dict, reference: np.ndarray) -> dict:
    """The sun visibility on the ground seen by both sides and the disagreeing pixels, as one PNG."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scenes.atomic import atomic_path

    out_dir = Path(out_dir)
    fig, axes = plt.subplots(1, 4, figsize=(12, 3.2))
    axes[0].imshow(np.clip(reference[..., :3] / max(float(np.percentile(reference[..., :3], 99)), 1e-6), 0, 1) ** (1 / 2.2))
    axes[0].set_title("reference (sun only)")
    for ax, key in zip(axes[1:3], ("reference", "real-time")):
        ax.imshow(maps[key], vmin=0, vmax=1, cmap="gray")
        ax.set_title(f"ground visibility: {key}")
    axes[3].imshow(maps["wrong"], cmap="Reds")
    axes[3].set_title("lit on one side only")
    for ax in axes:
        ax.axis("off")
    path = out_dir / "ground_shadow" / "ground_shadow.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return {"ground_shadow_png": str(path.relative_to(out_dir))}
