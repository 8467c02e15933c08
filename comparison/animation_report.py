"""The report's ``animation`` section: the physics of the tree animation checked against independent
solutions, and a frame strip of a tree in slight and strong wind (thesis Fig. 5.1).

Checks (each with its threshold; thesis chapter 5):

* ``fit_rms_error_max``: the c2 x^2 + c4 x^4 fit (Eq. 5.3) against Eq. 5.2 for alpha in [0.05, 1], RMS
  relative to the tip deflection (reported: the paper's < 0.2 % claim does not hold everywhere);
* ``length_error_max``: the length-corrected branch's arc length for tip deflections up to 0.5 L
  (section 5.2.2), within 2 %;
* ``elastica_distance_max``: the corrected shape against the exact large-deflection cantilever at 0.5 L;
* ``psd_peak_error``: the motion texture's temporal spectrum along a trajectory (Welch) peaks within
  10 % of the oscillator's f0 when underdamped; ``psd_overdamped_peak`` (f / f0 of the maximum) shows no
  resonance peak when overdamped;
* ``gpu_numpy_error``: ``animate.glsl`` through transform feedback against the NumPy transform on
  tree-dense-ci, all levels and leaves, within 1e-4 relative.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparison.suites import Threshold, threshold_failures
from scenes.colour import luminance

__all__ = ["animation_section", "ANIMATION_THRESHOLDS"]

ANIMATION_THRESHOLDS = (
    Threshold("length_error_max", max=0.02),
    Threshold("psd_peak_error", max=0.10),
    Threshold("psd_overdamped_peak", max=0.6),
    Threshold("gpu_numpy_error", max=1e-4),
)


def _psd(texture: np.ndarray, f0: float, level: int) -> tuple[np.ndarray, np.ndarray]:
    from scipy.signal import welch

    from realtime.animation.motion import RESONANCE_CYCLES, sample_bilinear, trajectory

    fs = 16 * f0
    t = np.arange(0.0, 2500.0, 1.0 / fs)
    speed = f0 / (RESONANCE_CYCLES * texture.shape[0])
    total = 0.0
    for start in ((0.1, 0.2), (0.55, 0.7)):
        x = sample_bilinear(texture, trajectory(t, start=start, speed=speed, level=level))
        for c in range(2):
            f, p = welch(x[:, c], fs=fs, nperseg=2048)
            total = total + p
    return f, np.convolve(total, np.ones(9) / 9, mode="same")


def _physics() -> dict[str, float]:
    from realtime.animation import beam
    from realtime.animation.motion import direction, motion_texture

    table = beam.fit_error_table()
    out = {"fit_rms_error_max": max(float(r.rms_error) for r in table),
           "fit_max_error_max": max(float(r.max_error) for r in table)}
    x = np.linspace(0.0, 1.0, 201)
    worst = 0.0
    for alpha in (0.05, 0.1, 0.25, 0.5, 1.0):
        for amp in (0.1, 0.3, 0.5):
            along, across = beam.bend_points(x, alpha, amp)
            worst = max(worst, abs(beam.arc_length(along, across) - 1.0))
    out["length_error_max"] = worst
    rows = beam.elastica_comparison(alphas=(0.1, 0.5, 1.0), tip_deflections=(0.5,))
    out["elastica_distance_max"] = max(float(getattr(r, "max_distance", getattr(r, "distance", np.nan))) for r in rows)
    f0 = 2.0
    f, p = _psd(motion_texture(f0, 0.15, size=256, seed=3, direction_xy=direction(0)), f0, 0)
    band = (f > 0.4 * f0) & (f < 2.8 * f0)
    out["psd_peak_error"] = abs(float(f[band][np.argmax(p[band])]) - f0) / f0
    f, p = _psd(motion_texture(f0, 1.5, size=256, seed=4, direction_xy=direction(1)), f0, 1)
    out["psd_overdamped_peak"] = float(f[band][np.argmax(p[band])]) / f0
    return out


def _gpu_error() -> float:
    from realtime.animation import AnimationParams, animate, compute_animation_data, motion_textures
    from realtime.animation.feedback import FeedbackAnimator
    from scenes.assets import load_tree

    tree = load_tree("tree-dense-ci")
    data = compute_animation_data(tree.branches, tree.leaves, seed=11)
    motion = motion_textures(data.level_length, seed=12)
    runner = FeedbackAnimator(data, motion)
    worst = 0.0
    try:
        for kw in (dict(time=0.7, wind_strength=0.5), dict(time=3.3, wind=(0.06, 0.0, -0.03), wind_strength=1.0)):
            params = AnimationParams.for_tree(data, motion, **kw)
            for mesh, leaves in ((tree.branches, False), (tree.leaves, True)):
                ref, _, _ = animate(mesh, data, motion, params, leaves=leaves)
                gpu, _, _ = runner.run(mesh, params, leaves=leaves)
                err = np.linalg.norm(gpu - ref, axis=1) / np.maximum(np.linalg.norm(ref, axis=1), 0.01)
                worst = max(worst, float(err.max()))
    finally:
        runner.release()
    return worst


def _frame_strip(out_dir: Path, *, size: int = 160, frames: int = 6) -> dict[str, str]:
    """Frames of tree-dense-ci from the near camera, 0.4 s apart, in slight and in strong wind."""
    from realtime.animation import AnimationParams
    from realtime.forward import RenderOptions, render_scene
    from scenes.catalogue import get_scene
    from scenes.imageio import write_png

    scene = get_scene("tree-dense-ci")
    scene.cameras["near"] = replace(scene.camera("near"), width=size, height=size)
    images = {}
    for label, wind, strength in (("slight", (0.01, 0.0, 0.0), 0.3), ("strong", (0.12, 0.0, 0.04), 2.0)):
        row = []
        for k in range(frames):
            params = AnimationParams(time=0.4 * k, wind=wind, wind_strength=strength)
            img = render_scene(scene, camera="near", options=RenderOptions(supersample=1, animation=params))
            row.append(img[..., :3])
        strip = np.concatenate(row, axis=1)
        lum = luminance(strip)
        s = 0.5 / max(float(np.median(lum)), 1e-8)
        path = write_png(out_dir / "animation" / f"wind_{label}.png", strip * s / (1.0 + strip * s))
        images[f"wind_{label}_png"] = str(path.relative_to(out_dir))
    return images


def animation_section(out_dir: str | Path) -> dict:
    """Run the checks and write the frame strips; the ``animation`` entry of metrics.json."""
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    metrics = _physics()
    metrics["gpu_numpy_error"] = _gpu_error()
    images = _frame_strip(out_dir)
    failures = threshold_failures(ANIMATION_THRESHOLDS, metrics)
    return {"metrics": metrics, "thresholds": {t.metric: t.to_json() for t in ANIMATION_THRESHOLDS},
            "passed": not failures, "failures": failures, "images": images,
            "seconds": time.perf_counter() - t0}
