"""The ground's AO under many instances of a tree: each instance's baked ground patch, composed.

A tree placed several times (a grove, a forest) is baked once, in object space, over a flat local patch
of ground three crown widths across (:func:`realtime.bake.cache.bake_ground`); the bake's ``ground``
term is that patch's per-vertex AO (thesis section 3.1, Fig. 3.1: the fraction of the sky each vertex
sees, plus the light the occluders reflect onto it). This module carries it onto the scene's ground:

* a world-space ground vertex ``p`` seen from instance ``M`` (object-to-world) lies at ``M^-1 p`` in the
  tree's object space, where the patch is sampled bilinearly (the instances are turned about +y and
  scaled uniformly, and AO is scale-invariant, so the patch serves every instance);
* each instance occludes ``1 - AO_i`` there, faded to nothing over the outer 30 % of the patch (the
  bake does not reach past it, and a hard edge would draw a square on the ground);
* the occluders are taken as independent, so the visibilities multiply: ``AO = prod_i (1 - o_i)``.

The product is the usual approximation for separate occluders (it neglects their overlap and the
light each neighbour reflects onto the ground); a ground point under one tree gets exactly that tree's
bake. The result is per ground vertex, so its detail follows the ground's grid.
"""

from __future__ import annotations

import numpy as np

__all__ = ["instanced_ground_ao"]

#: the outer fraction of the patch's half-width over which an instance's occlusion fades to zero
FADE = 0.3


def _patch_grid(patch_positions: np.ndarray, patch_ao: np.ndarray):
    """The patch as a rectilinear grid: ``(xs, zs, ao (nz, nx, 3))`` (:func:`scenes.ground.ground_mesh`'s
    vertex order: row = z index, column = x index)."""
    m = int(round(np.sqrt(len(patch_positions))))
    if m * m != len(patch_positions) or len(patch_ao) != len(patch_positions):
        raise ValueError(f"ground patch of {len(patch_positions)} vertices is not a square grid with one AO each")
    grid = patch_positions.reshape(m, m, 3)
    return grid[0, :, 0].astype(np.float64), grid[:, 0, 2].astype(np.float64), \
        np.asarray(patch_ao, dtype=np.float64).reshape(m, m, -1)


def instanced_ground_ao(ground_positions, patch_positions, patch_ao, instances) -> np.ndarray:
    """Per-vertex AO (N, 3) of the ground vertices ``ground_positions`` (N, 3, world metres) under the
    ``instances`` (4x4 object-to-world matrices) of one tree whose bake gave ``patch_ao`` (M, 3) at the
    object-space patch vertices ``patch_positions`` (M, 3; a square grid, :func:`scenes.ground.ground_mesh`).
    Vertices no instance's patch reaches get 1."""
    from scipy.interpolate import RegularGridInterpolator
    from scipy.spatial import cKDTree

    p = np.asarray(ground_positions, dtype=np.float64)
    xs, zs, ao = _patch_grid(np.asarray(patch_positions, dtype=np.float64), patch_ao)
    out = np.ones((len(p), ao.shape[-1]))
    mats = np.asarray(instances, dtype=np.float64).reshape(-1, 4, 4)
    if not len(mats) or not len(p):
        return out
    cx, cz = 0.5 * (xs[0] + xs[-1]), 0.5 * (zs[0] + zs[-1])
    half = 0.5 * max(xs[-1] - xs[0], zs[-1] - zs[0])
    sample = RegularGridInterpolator((zs, xs), np.clip(ao, 0.0, 1.0), bounds_error=False, fill_value=1.0)
    # which instances can reach which vertices: the patch's circumscribed circle, scaled per instance
    scale = np.linalg.norm(mats[:, :3, 0], axis=1)
    centres = np.einsum("nij,j->ni", mats, np.array([cx, 0.0, cz, 1.0]))[:, [0, 2]]
    tree = cKDTree(p[:, [0, 2]])
    log_vis = np.zeros_like(out)
    inverse = np.linalg.inv(mats)
    for k, near in enumerate(tree.query_ball_point(centres, r=np.sqrt(2.0) * half * scale)):
        if not near:
            continue
        idx = np.asarray(near)
        local = np.c_[p[idx], np.ones(len(idx))] @ inverse[k].T          # object space
        u, v = np.abs(local[:, 0] - cx) / half, np.abs(local[:, 2] - cz) / half
        edge = np.maximum(u, v)
        fade = np.clip((1.0 - edge) / FADE, 0.0, 1.0)
        occlusion = (1.0 - sample(np.c_[local[:, 2], local[:, 0]])) * fade[:, None]
        log_vis[idx] += np.log(np.clip(1.0 - occlusion, 1e-6, 1.0))
    return np.exp(log_vis)
