"""Procedural leaf texture sets: millimetre geometry, then maps (conventions: :mod:`scenes.textures`).

:func:`leaf_geometry` builds the height fields, thickness and veins of one species in millimetres;
:func:`generate_leaf_textures` derives the maps of both sides from them (normals are the geometric
normals of the height fields, Kusternig 2009, section 3.2.2).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from scenes.errors import CanopyError
from scenes.procedural import noise, normals_from_height, smoothstep, voronoi_edges
from scenes.textures.species import Grid, maple_layout, petiole_distance, pinnate_layout, rasterise, species_by_name
from scenes.textures.texture_set import LeafTextureSet, ProceduralLeaf

__all__ = ["GENERATOR_VERSION", "LeafGeometry", "leaf_geometry", "generate_leaf_textures"]

#: 2: species (maple, beech, broadleaf), back side, millimetre geometry, fine veins.
GENERATOR_VERSION = 2


@dataclass(eq=False)
class LeafGeometry:
    """The millimetre geometry a procedural set is derived from (see the module docstring).

    ``front_height`` / ``back_height``: H x W, mm, outward from each side (their sum is the unclipped
    thickness); ``thickness``: H x W, mm, inside the leaf (0 where alpha is 0); ``veins``: H x W vein
    strength in [0, 1] (1 on the midrib/primaries, 0.8 secondaries, 0.4 tertiaries, 0.15 finer);
    ``vein_mask``: veins > 0.5 inside the leaf; ``alpha``: the silhouette; ``texel_mm``: (du, dv).
    """

    front_height: np.ndarray
    back_height: np.ndarray
    thickness: np.ndarray
    veins: np.ndarray
    vein_mask: np.ndarray
    alpha: np.ndarray
    texel_mm: tuple[float, float]
    size_mm: tuple[float, float]
    margin_mm: np.ndarray = field(repr=False, default=None)     # signed distance to the outline (> 0 inside)
    petiole: np.ndarray = field(repr=False, default=None)       # petiole mask (0..1)
    noise: dict = field(repr=False, default_factory=dict)       # colour noise fields


def _seed_sequence(seed: int, species: str, *extra: int) -> np.random.SeedSequence:
    if int(seed) != seed or seed < 0:
        raise CanopyError(f"leaf texture seed {seed!r} must be a non-negative integer")
    return np.random.SeedSequence([int(seed), zlib.crc32(species.encode()), GENERATOR_VERSION, *extra])


def leaf_geometry(*, seed: int = 1, resolution: int = 1024, species: str = "broadleaf") -> LeafGeometry:
    """The height fields, thickness and vein mask behind :func:`generate_leaf_textures` (same arguments).

    The leaf's layout (outline, veins) depends on (seed, species) only; the fine noise also on the
    resolution.
    """
    sp = species_by_name(species)
    if int(resolution) != resolution or resolution < 4:
        raise CanopyError(f"leaf texture resolution {resolution} is too small; use at least 4")
    n = int(resolution)
    layout_rng = np.random.default_rng(_seed_sequence(seed, species, 0))
    noise_rng = np.random.default_rng(_seed_sequence(seed, species, 1, n))
    grid = Grid(n, *sp.size_mm)
    layout = maple_layout(sp, layout_rng) if species == "maple" else pinnate_layout(sp, layout_rng)

    # silhouette: implicit blade function -> signed distance in texels -> anti-aliased alpha
    xx = np.broadcast_to(grid.x, (n, n))
    yy = np.broadcast_to(grid.y, (n, n))
    f = layout.blade_fn(xx, yy)
    gr, gc = np.gradient(f)
    blade_px = f / np.maximum(np.sqrt(gr * gr + gc * gc), 1e-6)      # texels, > 0 inside
    pet_mm = petiole_distance(grid, layout.petiole_top, *layout.petiole_hw)
    pet_px = pet_mm / max(grid.du, grid.dv)
    signed_px = np.maximum(blade_px, pet_px)
    alpha = smoothstep(-0.75, 0.75, signed_px)
    margin_mm = blade_px * min(grid.du, grid.dv)
    petiole = smoothstep(-0.75, 0.75, pet_px) * (1.0 - smoothstep(-0.75, 0.75, blade_px))

    # veins: primaries and secondaries (strokes), tertiary and finer reticulate networks (Voronoi)
    extra = np.zeros((n, n), np.float32)
    strength = np.zeros((n, n), np.float32)
    rasterise(layout.strokes, grid, extra, strength)
    warp = 0.25 * sp.tertiary_cell_mm
    wx = noise(noise_rng, (n, n), 3.0 / grid.dv, 3.0 / grid.du) * warp
    wy = noise(noise_rng, (n, n), 3.0 / grid.dv, 3.0 / grid.du) * warp
    in_blade = smoothstep(0.0, 1.5, margin_mm)
    for cell, sigma, amp, weight in ((sp.tertiary_cell_mm, 0.12, 0.030, 0.4),
                                     (0.32 * sp.tertiary_cell_mm, 0.06, 0.012, 0.15)):
        edge, _ = voronoi_edges(xx + wx, yy + wy, (cell, cell), layout_rng,
                                 bounds=(-0.5 * grid.width, 0.0, 0.5 * grid.width, grid.length))
        sig_eff2 = sigma ** 2 + grid.blur ** 2
        prof = np.exp(-0.5 * edge * edge / sig_eff2) * (sigma / np.sqrt(sig_eff2)) * in_blade
        np.maximum(extra, amp * prof, out=extra)
        np.maximum(strength, weight * prof, out=strength)

    # surfaces (mm): mid-surface camber, lamina thickness with risps, grooves on the front
    fine = noise(noise_rng, (n, n), max(0.35 / grid.dv, 0.6), max(0.35 / grid.du, 0.6))
    camber = 0.25 * noise(noise_rng, (n, n), 12.0 / grid.dv, 12.0 / grid.du)
    risps = 0.004 * noise(noise_rng, (n, n), max(0.5 / grid.dv, 0.6), max(0.5 / grid.du, 0.6))
    thick_full = sp.lamina_mm * (1.0 + 0.035 * fine) + extra
    thick_full = np.clip(thick_full, 0.1, 0.4)
    front_h = camber + risps - sp.groove * extra
    back_h = thick_full - front_h
    thickness = np.where(alpha > 0.0, thick_full, 0.0)
    colour_noise = {"coarse": noise(noise_rng, (n, n), 8.0 / grid.dv, 8.0 / grid.du),
                    "mid": noise(noise_rng, (n, n), 2.0 / grid.dv, 2.0 / grid.du), "fine": fine}
    return LeafGeometry(front_height=front_h.astype(np.float32), back_height=back_h.astype(np.float32),
                        thickness=thickness.astype(np.float32), veins=strength.astype(np.float32),
                        vein_mask=(strength > 0.5) & (alpha > 0.5), alpha=alpha.astype(np.float32),
                        texel_mm=(grid.du, grid.dv), size_mm=sp.size_mm, margin_mm=margin_mm,
                        petiole=petiole, noise=colour_noise)


def generate_leaf_textures(*, seed: int = 1, resolution: int = 1024, species: str = "broadleaf") -> LeafTextureSet:
    """A procedural leaf of one of :data:`LEAF_SPECIES`, both sides, deterministic for (seed, resolution,
    species).

    Physically plausible magnitudes: thickness 0.1-0.4 mm, thicker along the veins (lamina 0.14-0.17 mm);
    green reflectance about 0.10-0.12 on the front and 0.16-0.18 on the paler, lower-contrast back; green
    diffuse transmittance about 0.11 (leaves transmit up to 20 %, thesis section 1.2), less through the
    thick primary veins; reflectance + transmittance below 1 everywhere. The back translucency equals the
    front's (reciprocity of diffuse transmission; the thesis notes transmittance is nearly identical for
    both sides). Normals are the geometric normals of the height fields (module docstring).
    """
    sp = species_by_name(species)
    geo = leaf_geometry(seed=seed, resolution=resolution, species=species)
    origin = ProceduralLeaf(species, int(seed), int(resolution))
    du, dv = geo.texel_mm
    normal = normals_from_height(geo.front_height, du, dv)
    back_normal = normals_from_height(geo.back_height, du, dv)

    colour_rng = np.random.default_rng(_seed_sequence(seed, species, 2))
    tint = (1.0 + colour_rng.uniform(-0.05, 0.05, 3)).astype(np.float32)
    coarse, mid, fine = (geo.noise[k][..., None] for k in ("coarse", "mid", "fine"))
    veins = geo.veins[..., None]
    pet = geo.petiole[..., None]
    margin = np.exp(-np.clip(geo.margin_mm, 0.0, None) / 0.6)[..., None] * (1.0 - pet)
    extra = (geo.thickness - sp.lamina_mm).clip(0.0, None)[..., None]

    def rgb(colour):
        return np.asarray(colour, np.float32)

    def lamina(colour, contrast):
        return rgb(colour) * tint * (1.0 + contrast * (0.10 * coarse + 0.05 * mid + 0.03 * fine))

    def mix(a, b, t):
        return a + (rgb(b) - a) * t

    yellowed = rgb([0.085, 0.115, 0.030])
    front = mix(mix(lamina(sp.front, 1.0), sp.vein_front, veins), yellowed, 0.35 * margin)
    front = mix(front, sp.petiole, pet)
    back = mix(mix(lamina(sp.back, 0.5), sp.vein_back, veins), yellowed * 1.3, 0.25 * margin)
    back = mix(back, rgb(sp.petiole) * 1.25, pet)
    # translucency: paler (less chlorophyll) in the veins, Beer-Lambert attenuated with the extra thickness
    trans = mix(lamina(sp.trans, 0.8), sp.trans_vein, veins) * np.exp(-2.5 * extra)
    trans = mix(trans, rgb(sp.petiole) * 0.4, pet)
    alpha = geo.alpha[..., None]
    albedo = np.concatenate([np.clip(front, 0.0, 1.0), alpha], axis=-1).astype(np.float32)
    back_albedo = np.concatenate([np.clip(back, 0.0, 1.0), alpha], axis=-1).astype(np.float32)
    trans = np.clip(trans, 0.0, 1.0).astype(np.float32)
    return LeafTextureSet(albedo=albedo, normal=normal, thickness=geo.thickness, translucency=trans,
                          back_albedo=back_albedo, back_normal=back_normal, back_translucency=trans.copy(),
                          name=origin.name, size_mm=sp.size_mm, procedural=origin).validate()
