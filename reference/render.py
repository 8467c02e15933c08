"""Path-traced reference images with a per-pixel Monte Carlo variance.

The ``spp`` samples per pixel are split into ``passes`` independent renders with different seeds.
The mean image is the average of the pass means; the variance of that mean is estimated per pixel
and channel from the spread of the pass means,

    var_mean = sum_k (m_k - m)^2 / (K (K - 1)),

an unbiased estimator of the variance of the mean with K - 1 degrees of freedom (so noise-aware tests use Student's t with
``dof = K - 1``). It is written next to the mean as ``var.R, var.G, var.B``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from scenes.errors import CanopyError
from scenes.scene import Scene
from scenes.textures import LeafTextureSet

__all__ = ["ReferenceImage", "render_reference"]


@dataclass
class ReferenceImage:
    mean: np.ndarray          # H x W x 4: RGB radiance, alpha
    variance: np.ndarray      # H x W x 3: variance of the mean, per channel
    spp: int
    passes: int
    variant: str
    seconds: float

    @property
    def dof(self) -> int:
        return self.passes - 1


#: most passes of one reference render, and most samples per pixel
MAX_PASSES = 4096
MAX_SPP = 1 << 24
#: pass k of a render with ``seed`` uses Mitsuba seed ``seed * SEED_STRIDE + k`` (a 32-bit unsigned integer)
SEED_STRIDE = 1_000_003


def max_seed(passes: int) -> int:
    """The largest ``seed`` whose every pass seed fits Mitsuba's 32-bit seed."""
    return (2**32 - 1 - max(int(passes), 0)) // SEED_STRIDE


def render_reference(scene: Scene, *, camera: str | None = None, spp: int = 256, passes: int = 16,
                     seed: int = 0, textures: LeafTextureSet | None = None, translucency: bool = True,
                     max_depth: int = 8, sky: bool = True, leaf_model: str = "lambert", bark_textures=None,
                     progress: Callable[[int, int], None] | None = None, ground: bool = True,
                     ground_textures=None) -> ReferenceImage:
    """Render ``scene`` with the active Mitsuba variant (:func:`reference.variant.activate` first).

    ``max_depth = 2`` renders direct lighting only; ``sky = False`` leaves the sky out (sun only);
    ``leaf_model``: ``"lambert"`` (the Lambertian leaf) or ``"thesis"`` (back albedo on the back,
    Cook-Torrance layer on the front; :func:`reference.scene_dict.leaf_bsdf`). ``bark_textures``
    replaces the scene's bark set (a :class:`scenes.bark.BarkTextureSet`); ``ground = False`` leaves the
    scene's ground out, ``ground_textures`` replaces its texture set (same layout).
    ``progress(done, total)`` is called after each pass.
    """
    from reference.scene_dict import mitsuba_scene_dict
    from reference.variant import active_variant

    variant = active_variant()
    if variant is None:
        raise CanopyError("no Mitsuba variant is active; call reference.variant.activate() first")
    if passes < 2 or spp < passes:
        raise CanopyError(f"spp = {spp}, passes = {passes}: need passes >= 2 and spp >= passes")
    if not 0 <= seed <= max_seed(passes):
        raise CanopyError(f"seed = {seed}: use 0..{max_seed(passes)} (pass seeds are 32-bit: seed * "
                          f"{SEED_STRIDE} + pass)")
    import mitsuba as mi

    t0 = time.perf_counter()
    mscene = mi.load_dict(mitsuba_scene_dict(scene, camera=camera, textures=textures, translucency=translucency,
                                             max_depth=max_depth, sky=sky, leaf_model=leaf_model,
                                             bark_textures=bark_textures, ground=ground,
                                             ground_textures=ground_textures))
    per_pass = [spp // passes + (1 if k < spp % passes else 0) for k in range(passes)]
    images = []
    # the directly seen sky is hidden in the render (alpha = coverage) and composited back exactly;
    # Mitsuba's own sunsky has no closed form here, so it stays visible in the render instead
    background = np.zeros(3)
    if sky and scene.sky.model != "hosek-wilkie":
        background = scene.sky_radiance(scene.camera(camera).pixel_directions())
    for k, n in enumerate(per_pass):
        img = np.asarray(mi.render(mscene, spp=n, seed=seed * SEED_STRIDE + k), dtype=np.float64)
        img[..., :3] += (1.0 - img[..., 3:4]) * background  # the directly seen sky, exactly
        images.append(img)
        if progress is not None:
            progress(k + 1, passes)
    stack = np.stack(images)                         # K x H x W x 4
    weights = np.asarray(per_pass, dtype=np.float64)[:, None, None, None]
    mean = (stack * weights).sum(axis=0) / weights.sum()
    k = len(images)
    variance = ((stack[..., :3] - stack[..., :3].mean(axis=0)) ** 2).sum(axis=0) / (k * (k - 1))
    if not np.all(np.isfinite(mean)):
        raise CanopyError(f"the {variant} render produced NaN or infinite pixels; check the scene's textures")
    return ReferenceImage(mean=mean.astype(np.float32), variance=variance.astype(np.float32), spp=spp,
                          passes=k, variant=variant, seconds=time.perf_counter() - t0)
