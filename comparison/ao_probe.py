"""The AO term against path-traced irradiance probes, where the AO lives: at the vertices.

For a seeded subset of tree-dense-ci's vertices (branches and leaf fronts), the real-time prediction of
the sky-plus-indirect irradiance is AO(v) x E_sky(n) (realtime.bake.ao; E_sky from
:meth:`scenes.scene.Scene.sky_ambient`), the constant-ambient baseline E_sky(n) alone (thesis Fig. 3.8),
and the reference is :func:`reference.probes.irradiance_probes` (path traced, sun off). Reported: the
relative error of each, its histogram, and the error against depth into the crown (the distance
below the crown's bounding-sphere surface, as a fraction of the crown radius).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scenes.colour import REC709_LUMINANCE, luminance

__all__ = ["ao_probe_section", "ao_probe_task"]


def _sky_irradiance(scene, n: np.ndarray) -> np.ndarray:
    model, L = scene.sky_ambient()
    if model == 0:
        return np.broadcast_to(math.pi * L, n.shape).copy()
    return math.pi * L[None, :] * 0.5 * (1.0 + n[:, 1:2])


def _points(tree: str, probes: int, seed: int):
    """The scene, its asset and textures, and the seeded probe vertices: ``(ib, il, pts, nrm)``."""
    from scenes.assets import scene_assets
    from scenes.catalogue import get_scene
    from scenes.textures import texture_set_for

    scene = get_scene(tree)
    asset = scene_assets(scene)[0]
    textures = texture_set_for(scene.leaf_textures, scene.base_dir)
    rng = np.random.default_rng(seed)
    nb = probes // 2
    ib = rng.choice(asset.branches.vertex_count, nb, replace=False)
    il = rng.choice(asset.leaves.vertex_count, probes - nb, replace=False)
    pts = np.vstack([asset.branches.positions[ib], asset.leaves.positions[il]]).astype(np.float64)
    nrm = np.vstack([asset.branches.normals[ib], asset.leaves.normals[il]]).astype(np.float64)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return scene, asset, textures, (ib, il, pts, nrm)


def _task(scene, textures, pts, nrm, spp: int, seed: int):
    from comparison.executor import RenderTask

    return RenderTask(fn="comparison.executor:probes", label=f"AO probes ({len(pts)})",
                      kwargs=dict(scene=scene, points=pts, normals=nrm, spp=spp, textures=textures, seed=seed))


def ao_probe_task(*, tree: str = "tree-dense-ci", probes: int = 48, spp: int = 512, seed: int = 5):
    """The path-traced irradiance probes of :func:`ao_probe_section` as a :class:`comparison.executor.RenderTask`."""
    scene, _, textures, (_, _, pts, nrm) = _points(tree, probes, seed)
    return _task(scene, textures, pts, nrm, spp, seed)


def ao_probe_section(out_dir: str | Path, *, tree: str = "tree-dense-ci", probes: int = 48, spp: int = 512,
                     seed: int = 5, executor=None) -> dict:
    """The section; the probes render on ``executor`` (:mod:`comparison.executor`; None: in this process)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from comparison.executor import InProcess
    from realtime.bake.cache import bake_ground, cached_ao
    from scenes.atomic import atomic_path

    out_dir = Path(out_dir)
    scene, asset, textures, (ib, il, pts, nrm) = _points(tree, probes, seed)
    ground, ground_albedo = bake_ground(scene, asset)   # the scene's ground: an occluder that reflects
    ao = cached_ao(asset, textures, bark_albedo=tuple(float(x) for x in scene.bark_reflectance()), ground=ground,
                   ground_albedo=ground_albedo)
    ao_v = np.vstack([ao["branches"][ib], ao["leaves_front"][il]]).astype(np.float64)
    e_sky = _sky_irradiance(scene, nrm)
    pred, base = ao_v * e_sky, e_sky
    executor = executor if executor is not None else InProcess()
    task = _task(scene, textures, pts, nrm, spp, seed)
    arrays = executor.get(task)
    ref, var = arrays["E"], arrays["variance"]
    y_ref, y_pred, y_base = luminance(ref), luminance(pred), luminance(base)
    ok = y_ref > 1e-6
    rel_ao = (y_pred - y_ref)[ok] / y_ref[ok]
    rel_base = (y_base - y_ref)[ok] / y_ref[ok]
    lo, hi = asset.bbox()
    centre, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    depth = (1.0 - np.linalg.norm(pts - centre, axis=1) / radius)[ok]

    images = {}
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    bins = np.linspace(-1.0, 3.0, 41)
    ax[0].hist(np.clip(rel_ao, -1, 3), bins=bins, alpha=0.7, label="AO")
    ax[0].hist(np.clip(rel_base, -1, 3), bins=bins, alpha=0.5, label="constant ambient")
    ax[0].set_xlabel("relative error of the sky + indirect irradiance")
    ax[0].set_ylabel("vertices")
    ax[0].legend()
    ax[1].scatter(depth, np.clip(rel_ao, -1, 3), s=10, label="AO")
    ax[1].scatter(depth, np.clip(rel_base, -1, 3), s=10, label="constant ambient", alpha=0.6)
    ax[1].set_ylim(-1.05, 3.05)
    ax[1].axhline(0.0, color="k", lw=0.5)
    ax[1].set_xlabel("depth into the crown (fraction of its radius)")
    ax[1].set_ylabel("relative error (clipped to [-1, 3])")
    ax[1].legend()
    fig.tight_layout()
    target = out_dir / "ao" / "ao_vs_probes.png"
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    images["ao_vs_probes_png"] = str(target.relative_to(out_dir))
    metrics = {
        "probes": int(ok.sum()),
        "ao_median_abs_relative_error": float(np.median(np.abs(rel_ao))),
        "baseline_median_abs_relative_error": float(np.median(np.abs(rel_base))),
        "ao_mean_relative_error": float(np.mean(rel_ao)),
        "baseline_mean_relative_error": float(np.mean(rel_base)),
        "ao_within_25_percent": float(np.mean(np.abs(rel_ao) < 0.25)),
        "probe_relative_noise_median": float(np.median(np.sqrt((var @ REC709_LUMINANCE ** 2)[ok]) / y_ref[ok])),
    }
    passed = metrics["ao_median_abs_relative_error"] < metrics["baseline_median_abs_relative_error"]
    where = executor.record_of(task) or {}
    return {"metrics": metrics, "images": images, "passed": passed,
            "reference": {"host": where.get("host"), "variant": where.get("variant")},
            "thresholds": {"ao_median_abs_relative_error": "below the constant-ambient baseline's"},
            "failures": [] if passed else ["the AO is no closer to the probes than a constant ambient term"]}
