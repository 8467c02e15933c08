"""Rendering the volume leaf (:mod:`reference.leaf`, "Rendering" and "Ray-offset bias"): tiled Mitsuba
``volpath`` renders, or the boundary next-event estimator of :mod:`reference.leaf_paths`.
"""

from __future__ import annotations

import numpy as np

from reference.leaf.mesh import DEFAULT_GRID, front_faces, leaf_size_mm, volume_leaf_mesh
from reference.leaf.volume import (RenderArgs, camera_distance_mm, check_render_args, medium_coefficients, scene_dict,
                                   sensor_dict)
from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.textures import LeafTextureSet

__all__ = ["render_volume_leaf", "DEFAULT_TILE_MM", "ESTIMATORS"]

#: path-tracing estimators of :func:`render_volume_leaf`
ESTIMATORS = ("volpath", "boundary-nee")
#: tile size of :func:`render_volume_leaf` (mm): every tile is rendered moved to the origin, so the
#: ray-offset epsilon stays <= (1 + 8 mm) 8.94e-5 = 0.8 um (module docstring, "Ray-offset bias")
DEFAULT_TILE_MM = 16.0


def _batched(render, batches: int, seed: int):
    """Mean and variance of the mean over ``batches`` renders ``render(seed_b)``."""
    acc = acc2 = 0.0
    for b in range(batches):
        img = np.asarray(render((int(seed) * 7919 + b) % (1 << 31)), dtype=np.float64)[..., :3]
        acc = acc + img
        acc2 = acc2 + img * img
    mean = acc / batches
    if batches > 1:
        var = np.maximum(acc2 / batches - mean * mean, 0.0) / (batches - 1)
    else:
        var = np.full_like(mean, np.nan)
    return mean, var


def _occupied_tiles(mesh: Mesh, x_edges: np.ndarray, y_edges: np.ndarray) -> np.ndarray:
    """(ny, nx) bool: tiles overlapped by the xy bounding box of some front triangle (the footprint).
    ``x_edges`` increase, ``y_edges`` decrease (tile row 0 at the top)."""
    p = mesh.positions.astype(np.float64)
    t = mesh.indices[front_faces(mesh)]
    xs, ys = p[t, 0], p[t, 1]
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    j0 = np.clip(np.searchsorted(x_edges, xs.min(1), side="right") - 1, 0, nx - 1)
    j1 = np.clip(np.searchsorted(x_edges, xs.max(1), side="left") - 1, 0, nx - 1)
    neg = -y_edges  # increasing
    i0 = np.clip(np.searchsorted(neg, -ys.max(1), side="right") - 1, 0, ny - 1)
    i1 = np.clip(np.searchsorted(neg, -ys.min(1), side="left") - 1, 0, ny - 1)
    diff = np.zeros((ny + 1, nx + 1), np.int64)
    np.add.at(diff, (i0, j0), 1)
    np.add.at(diff, (i0, j1 + 1), -1)
    np.add.at(diff, (i1 + 1, j0), -1)
    np.add.at(diff, (i1 + 1, j1 + 1), 1)
    return np.cumsum(np.cumsum(diff, 0), 1)[:ny, :nx] > 0


def render_volume_leaf(textures: LeafTextureSet, material, *, sun_direction, width: int, height: int, spp: int,
                       camera: str = "orthographic-front", grid=DEFAULT_GRID, heights="auto", mode: str = "rgb",
                       model: str = "transport", front_roughness: float | None = None,
                       back_roughness: float | None = None, background: float | None = None,
                       sun_irradiance: float = 1.0, tile_mm: float | None = DEFAULT_TILE_MM,
                       texture_layout: bool = True, seed: int = 0, batches: int = 16, max_depth: int = -1,
                       mesh: Mesh | None = None, estimator: str = "volpath") -> tuple[np.ndarray, np.ndarray]:
    """Path-traced radiance of the volume leaf per unit sun irradiance (1/sr), ``(mean, variance)``,
    both ``height x width x 3`` float64 (module docstring, "Rendering"); ``variance`` is the variance
    of each pixel's mean, from ``batches`` independent renders of ``spp // batches`` samples (``spp`` is
    rounded down to a multiple of ``batches``; ``batches = spp`` estimates it from single samples).
    ``sun_direction``: towards the sun, leaf frame (x = u, y = v, z = front normal). ``material``: a
    :class:`~scenes.leaf_material.LeafMaterial` or a species name. ``background``: constant environment
    radiance (default none: black, no sky); ``sun_irradiance`` (default 1; 0 drops the sun, e.g. for a
    furnace test) scales the result linearly. ``tile_mm``: render in tiles of about this size with the
    tile moved to the origin (module docstring, "Ray-offset bias"); None renders the whole square at
    once. ``estimator``: ``"volpath"`` (Mitsuba's ``volpath``/``volpathmis``, tiled as above) or
    ``"boundary-nee"`` (:mod:`reference.leaf_paths`: the same light transport with next-event
    estimation through the lit face, ~100 x less variance per sample, rendered untiled with its own
    small ray offsets; ``tile_mm`` is ignored, and the variance comes from the per-sample second
    moment, so ``batches`` is ignored too: ``spp - 1`` degrees of freedom). Activates a Mitsuba variant when none is active."""
    from reference.variant import activate, active_variant

    if estimator not in ESTIMATORS:
        raise CanopyError(f"volume leaf estimator '{estimator}' is unknown; use one of {', '.join(ESTIMATORS)}")
    width, height, spp = int(width), int(height), int(spp)
    args = check_render_args(material, sun_direction, width, height, spp, camera, front_roughness, back_roughness,
                             sun_irradiance)
    if active_variant() is None:
        activate()
    import mitsuba as mi

    if mesh is None:
        mesh = volume_leaf_mesh(textures, grid=grid, heights=heights)
    d = scene_dict(textures, mesh, args, width=width, height=height, spp=spp, camera=camera, mode=mode,
                   model=model, background=background, sun_irradiance=sun_irradiance, max_depth=max_depth)
    front = camera == "orthographic-front"
    w_mm, l_mm = leaf_size_mm(textures)
    if estimator == "boundary-nee":
        mean, var = _render_boundary_nee(d, mesh, args, mode=mode, model=model, front=front, size_mm=(w_mm, l_mm),
                                         pixels=(width, height), spp=spp, seed=seed, background=background,
                                         sun_irradiance=sun_irradiance, max_depth=max_depth)
    else:
        batches = max(1, min(int(batches), spp))
        mean, var = _render_tiled(mi, d, mesh, front=front, size_mm=(w_mm, l_mm), pixels=(width, height),
                                  tile_mm=tile_mm, per=spp // batches, batches=batches, seed=seed,
                                  background=background)
    # both estimators give texture layout; texture_layout=False keeps the back camera's own view
    if not texture_layout and not front:
        mean, var = mean[:, ::-1], var[:, ::-1]
    return np.ascontiguousarray(mean), np.ascontiguousarray(var)


def _render_boundary_nee(d: dict, mesh: Mesh, args: RenderArgs, *, mode, model, front, size_mm, pixels, spp, seed,
                         background, sun_irradiance, max_depth):
    """:func:`reference.leaf_paths.render_boundary_nee` on the scene ``d``; texture layout."""
    import mitsuba as mi

    from reference.leaf_paths import render_boundary_nee

    mat = args.material
    sa, ss = medium_coefficients(mat, mode, model)
    st = sa + ss
    w_mm, l_mm = size_mm
    # the integrator adds the background where a path escapes; as an emitter it would also be
    # sampled by the next-event estimation outside the leaf and count twice
    d.pop("background", None)
    scene = mi.load_dict(d)
    return render_boundary_nee(
        scene, sun_direction=args.sun, sun_irradiance=sun_irradiance, sigma_t=st,
        albedo=np.where(st > 0, ss / np.where(st > 0, st, 1.0), 0.0), g=mat.phase_g(model), ior=float(mat.ior),
        roughness=args.lit_roughness, front=front, rect_mm=(-0.5 * w_mm, 0.5 * w_mm, -0.5 * l_mm, 0.5 * l_mm),
        pixels=pixels, distance_mm=camera_distance_mm(mesh), spp=spp, seed=seed, background=background,
        max_depth=max_depth)


def _render_tiled(mi, d: dict, mesh: Mesh, *, front, size_mm, pixels, tile_mm, per, batches, seed, background):
    """Mitsuba's volpath over tiles moved to the origin (module docstring, "Ray-offset bias"), or the whole
    square at once when one tile covers it; texture layout."""
    w_mm, l_mm = size_mm
    width, height = pixels
    px_w, px_h = w_mm / width, l_mm / height
    tw = width if tile_mm is None else max(1, min(width, int(round(float(tile_mm) / px_w))))
    th = height if tile_mm is None else max(1, min(height, int(round(float(tile_mm) / px_h))))
    if tw == width and th == height:
        scene = mi.load_dict(d)
        mean, var = _batched(lambda sd: mi.render(scene, spp=per, seed=sd), batches, seed)
        if not front:  # the back camera sees +x on its left: back to texture layout
            mean, var = mean[:, ::-1], var[:, ::-1]
        return mean, var

    nx, ny = -(-width // tw), -(-height // th)
    x_edges = -0.5 * w_mm + np.arange(nx + 1) * tw * px_w
    y_edges = 0.5 * l_mm - np.arange(ny + 1) * th * px_h
    occupied = _occupied_tiles(mesh, x_edges, y_edges)
    bg = 0.0 if background is None else float(background)
    mean = np.full((ny * th, nx * tw, 3), bg)
    var = np.zeros_like(mean)
    d["sensor"] = sensor_dict((tw * px_w, th * px_h), (tw, th), front=front, distance_mm=camera_distance_mm(mesh),
                              spp=per)
    scene = mi.load_dict(d)
    sensor = scene.sensors()[0]
    params = mi.traverse(scene)
    keys = ["leaf_front.vertex_positions", "leaf_back.vertex_positions"]
    base = {k: np.asarray(params[k], dtype=np.float64).reshape(-1, 3) for k in keys}
    for i, j in np.argwhere(occupied):
        centre = np.array([0.5 * (x_edges[j] + x_edges[j + 1]), 0.5 * (y_edges[i] + y_edges[i + 1]), 0.0])
        for k in keys:
            params[k] = type(params[k])((base[k] - centre).astype(np.float32).ravel())
        params.update()
        m, v = _batched(lambda sd: mi.render(scene, sensor=sensor, spp=per, seed=sd), batches,
                        seed * 1000003 + int(i) * nx + int(j))
        if not front:  # the back camera sees +x on its left: back to texture layout
            m, v = m[:, ::-1], v[:, ::-1]
        mean[i * th:(i + 1) * th, j * tw:(j + 1) * tw] = m
        var[i * th:(i + 1) * th, j * tw:(j + 1) * tw] = v
    return mean[:height, :width], var[:height, :width]
