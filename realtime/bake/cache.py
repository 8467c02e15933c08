"""The AO bake through the asset cache: keyed by the tree's geometry, the leaf textures, the bark
albedo and the bake's settings, so a tree is baked once per machine (thesis section 6.2.3: AO is
preprocessed offline)."""

from __future__ import annotations

import numpy as np

from scenes.assets import TreeAsset
from scenes.cache import array_checksum, cache_key, cached_arrays
from scenes.textures import LeafTextureSet

__all__ = ["cached_ao", "ao_for_params", "bake_ground", "AO_VERSION"]

AO_VERSION = 1


def bake_ground(scene, asset: TreeAsset):
    """``(ground mesh in the asset's object space, its mean albedo)`` for the asset's AO bake, or
    ``(None, None)`` when the scene has no ground (:mod:`scenes.ground`).

    A tree placed once, unrotated and unscaled, bakes with the scene's own ground mesh, so the bake's
    ground AO is the real-time ground's (:attr:`realtime.bake.ao.AOBake.ground`). A tree placed several
    times (a grove, a forest) bakes in object space over a flat local patch of the scene's ground
    texture albedo, three crown widths across (the neighbouring trees are not in its bake); the real-time
    ground takes that patch's AO under every instance (:mod:`realtime.bake.ground_ao`)."""
    if scene.ground is None:
        return None, None
    from scenes.ground import GroundSpec, ground_mesh

    albedo = tuple(float(x) for x in scene.ground_texture_set().mean_albedo)
    if len(asset.instances) == 1 and np.allclose(asset.instances[0], np.eye(4)):
        return scene.ground_mesh(), albedo
    lo, hi = asset.bbox()
    width = 3.0 * float(max(hi[0] - lo[0], hi[2] - lo[2]))
    local = GroundSpec(size=min(width, float(scene.ground.size)), centre=(0.5 * float(lo[0] + hi[0]),
                       0.5 * float(lo[2] + hi[2])), cells=32)
    return ground_mesh(local), albedo


def cached_ao(asset: TreeAsset, textures: LeafTextureSet, *, bark_albedo, rays: int = 128, bounces: int = 2,
              seed: int = 0, progress=None, leaf_albedo_scale: float = 1.0, ground=None,
              ground_albedo=None) -> dict[str, np.ndarray]:
    """``{"branches": (Nb, 3), "leaves_front": (Nl, 3), "leaves_back": (Nl, 3), "ground": (Ng, 3)}``, baked
    on first use; ``ground`` / ``ground_albedo``: the reflecting ground occluder (:func:`bake_ground`).

    Needs a vectorised Mitsuba variant; one is activated (:func:`scenes.mitsuba_variant.activate_variant`)
    when none is set.
    """
    geometry = array_checksum({f"{part}.{k}": getattr(getattr(asset, part), k)
                               for part in ("branches", "leaves") for k in ("positions", "normals", "uvs", "indices")})
    key = cache_key("ao", AO_VERSION, geometry, textures.digest(), [float(x) for x in bark_albedo], rays, bounces, seed)
    if float(leaf_albedo_scale) != 1.0:  # only then, so that the entries baked before the knob stay valid
        key = cache_key(key, "leaf_albedo_scale", float(leaf_albedo_scale))
    if ground is not None:
        key = cache_key(key, "ground", array_checksum({k: getattr(ground, k) for k in ("positions", "normals", "indices")}),
                        [float(x) for x in ground_albedo])

    def build() -> dict:
        import mitsuba as mi

        from realtime.bake.ao import bake_ao_detail

        if mi.variant() is None or mi.variant().startswith("scalar"):
            from scenes.mitsuba_variant import activate_variant

            activate_variant()
        bake = bake_ao_detail(asset.branches, asset.leaves, textures if asset.leaves.triangle_count else None,
                              rays=rays, bounces=bounces, seed=seed, bark_albedo=tuple(bark_albedo), progress=progress,
                              leaf_albedo_scale=float(leaf_albedo_scale), ground=ground,
                              ground_albedo=ground_albedo if ground is not None else (0.0, 0.0, 0.0))
        return {"branches": bake.branches, "leaves_front": bake.leaves_front, "leaves_back": bake.leaves_back,
                "ground": bake.ground}

    arrays, _ = cached_arrays("ao", f"{asset.name.replace('/', '_').replace('#', '_')}-{key}", build)
    return arrays


def ao_for_params(asset: TreeAsset, textures: LeafTextureSet, *, bark_albedo, rays: int = 128, bounces: int = 2,
                  seed: int = 0, leaf_albedo_scale: float = 1.0, bark_albedo_scale: float = 1.0,
                  progress=None, ground=None, ground_albedo=None) -> dict[str, np.ndarray]:
    """The AO bake with the bounce albedos of leaves and bark scaled by ``leaf_albedo_scale`` and
    ``bark_albedo_scale`` (:class:`realtime.params.ShadingParams`).

    With two bounces the bake is linear in the albedos (:mod:`realtime.bake.ao`: ``AO_2 = S + R S`` with
    ``R = R_leaf + R_bark``, each linear in its albedo, over one fixed set of rays), so

        AO_2(k_l, k_b) = S + k_l (A_l - S) + k_b (A - A_l)

    with ``S`` the one-bounce bake, ``A_l`` the two-bounce bake with black bark and ``A`` the default
    bake, all three from the same seed and therefore the same rays. Those three are baked once (cached
    by content); any pair of scales then costs no bake at all. Other bounce counts bake the scaled
    albedos directly, cached by content. With a ``ground`` (:func:`bake_ground`) its reflection is part
    of ``A_l - S`` and so scales with ``leaf_albedo_scale``.
    """
    kl, kb = float(leaf_albedo_scale), float(bark_albedo_scale)
    bark = tuple(float(x) for x in bark_albedo)
    base = dict(rays=rays, seed=seed, progress=progress, ground=ground, ground_albedo=ground_albedo)
    if kl == 1.0 and kb == 1.0:
        return cached_ao(asset, textures, bark_albedo=bark, bounces=bounces, **base)
    if bounces != 2:
        scaled = tuple(min(kb * b, 0.999) for b in bark)
        return cached_ao(asset, textures, bark_albedo=scaled, bounces=bounces, leaf_albedo_scale=kl, **base)
    s = cached_ao(asset, textures, bark_albedo=bark, bounces=1, **base)
    a_l = cached_ao(asset, textures, bark_albedo=(0.0, 0.0, 0.0), bounces=2, **base)
    a = cached_ao(asset, textures, bark_albedo=bark, bounces=2, **base)
    return {k: np.maximum(s[k] + kl * (a_l[k] - s[k]) + kb * (a[k] - a_l[k]), 0.0).astype(np.float32) for k in a}
