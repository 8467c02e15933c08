"""The ground: a terrain patch under the trees, the same mesh and texture in both renderers.

Kusternig 2009 draws "the sky, the ground, and vegetation objects" (section 6.3) and its leaves cast
"detailed shadows of each leaf onto the ground" (section 6.3.4). Here the ground is

* a square grid patch of ``size`` metres centred on ``centre`` (x, z), optionally with gentle relief:
  a seeded sum of a few plane waves, ``relief`` metres peak amplitude (:func:`ground_height`);
* a Lambertian surface whose reflectance is a tileable texture set (albedo, tangent-space normal and
  height maps, the :class:`scenes.bark.BarkTextureSet` layout so that both renderers shade it with the
  bark's normal-mapped Lambert): procedural from a seed (:data:`GROUND_SPECIES`: ``meadow`` (grass
  with patches of bare soil and leaf litter), ``forest-floor`` (litter with moss and soil)) or a
  user's folder of ``albedo.exr`` / ``.png`` and ``normal.exr`` (``height.exr`` optional);
* its mean albedo (``albedo``, linear RGB) documented below; the texture is tinted to it.

Texture coordinates are world metres over the tile size, ``u = x / tile_m``, ``v = -z / tile_m``, so
that (T, B, N) = (+x, -z, +y) is right-handed with tangent handedness w = +1 on flat ground, the frame
the bark shader and Mitsuba's ``normalmap`` both assume.

Albedo source
-------------
Measured shortwave (0.3-3 um) albedo of grass is 0.16 (long grass) to 0.26 (short grass); soils 0.05
(dark, wet) to 0.40 (light, dry); Oke 1987, Table 1.1 (also Campbell & Norman 1998, Table 11.2:
grass 0.24-0.26, soil 0.10-0.35). Those are broadband values; most of a green canopy's reflectance is
in the near infrared, and in the visible band green vegetation reflects about 4-5 % in blue and red
and 8-12 % at its 550 nm green peak (the typical green-leaf spectrum, e.g. the PROSPECT leaf model of
Jacquemoud & Baret 1990). The colours here are linear Rec. 709 reflectances in that visible range:
grass (0.050, 0.095, 0.035), soil (0.20, 0.15, 0.11), leaf litter (0.17, 0.11, 0.065), moss
(0.06, 0.10, 0.03). They are the approximate visible-band values of these sources, not a fitted
spectral measurement; a scene that needs another ground sets ``albedo`` (or brings its own maps).
:data:`GROUND_ALBEDO` gives each procedural species' default mean.

References
----------
* Kusternig 2009, diploma thesis, sections 6.3 and 6.3.4.
* T. R. Oke, *Boundary Layer Climates*, 2nd ed., Methuen 1987, Table 1.1.
* G. S. Campbell, J. M. Norman, *An Introduction to Environmental Biophysics*, 2nd ed., Springer 1998.
* S. Jacquemoud, F. Baret, "PROSPECT: a model of leaf optical properties spectra", Remote Sensing of
  Environment 34 (1990) 75-91.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError
from scenes.mesh import Mesh

__all__ = ["GroundSpec", "GroundTextureSpec", "GROUND_SPECIES", "GROUND_ALBEDO", "GROUND_GENERATOR_VERSION",
           "ground_height", "ground_normal", "ground_mesh", "generate_ground_textures", "ground_textures_for",
           "load_ground_textures", "ground_info"]

GROUND_GENERATOR_VERSION = 2
GROUND_SPECIES = ("meadow", "forest-floor")

_GRASS = (0.050, 0.095, 0.035)
_SOIL = (0.20, 0.15, 0.11)
_LITTER = (0.17, 0.11, 0.065)
_MOSS = (0.06, 0.10, 0.03)
#: (grass, soil, litter, moss) cover fractions of each procedural species
_COVER = {"meadow": (0.75, 0.10, 0.15, 0.0), "forest-floor": (0.0, 0.15, 0.65, 0.20)}
#: each species' default mean albedo (linear RGB): the cover-weighted mean of the module's colours
GROUND_ALBEDO = {name: tuple(float(sum(f * c[i] for f, c in zip(cover, (_GRASS, _SOIL, _LITTER, _MOSS))))
                             for i in range(3)) for name, cover in _COVER.items()}

Vec3 = tuple[float, float, float]


@dataclass
class GroundTextureSpec:
    """Where the ground's texture set comes from: ``procedural`` (:data:`GROUND_SPECIES` ``species``,
    ``seed``, ``resolution`` texels square) or ``directory`` (relative to the scene file) holding
    ``albedo.exr`` (or ``albedo.png``, sRGB) and ``normal.exr`` (signed tangent-space normals, +z out),
    optionally ``height.exr`` (Y in [0, 1]). ``tile_m``: metres on the ground per texture tile."""

    procedural: bool = True
    species: str = "meadow"
    seed: int = 1
    resolution: int = 512
    directory: str | None = None
    tile_m: float = 2.0


@dataclass
class GroundSpec:
    """The scene file's ``[ground]`` section (``ground = false``: no ground).

    size: side of the square patch, metres. centre: its (x, z) centre. cells: grid cells per side.
    grading: 0 for evenly spaced grid lines, else ``g`` > 0 spaces them as ``half sinh(g t) / sinh(g)``
    over t in [-1, 1], fine at the centre (under the tree: the AO and the relief are sampled where they
    vary) and coarse towards a far-away edge (the horizon of a large flat patch).
    relief: peak height of the procedural relief, metres (0 = flat); relief_scale: its wavelength,
    metres; seed: the relief's seed. albedo: the mean linear RGB reflectance the texture is tinted to
    (None: the species' :data:`GROUND_ALBEDO`, or a user folder's own colour). The texture set is
    ``[ground.texture]`` (:class:`GroundTextureSpec`).
    """

    size: float = 60.0
    centre: tuple[float, float] = (0.0, 0.0)
    cells: int = 96
    grading: float = 0.0
    relief: float = 0.0
    relief_scale: float = 20.0
    seed: int = 1
    albedo: Vec3 | None = None
    texture: GroundTextureSpec | None = None

    def __post_init__(self) -> None:
        if self.texture is None:
            self.texture = GroundTextureSpec()

    def validate(self, where: str = "ground") -> "GroundSpec":
        from scenes.limits import MAX_SEED, MAX_TEXTURE_RESOLUTION

        if not (isinstance(self.size, (int, float)) and math.isfinite(self.size) and 0 < self.size <= 1e5):
            raise CanopyError(f"{where}.size = {self.size}: give the patch side in metres, 0 < size <= 100000")
        c = tuple(self.centre)
        if len(c) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in c):
            raise CanopyError(f"{where}.centre = {self.centre!r}: give [x, z] in metres")
        if not (isinstance(self.cells, int) and 1 <= self.cells <= 1024):
            raise CanopyError(f"{where}.cells = {self.cells!r}: use a whole number from 1 to 1024")
        if not (isinstance(self.grading, (int, float)) and math.isfinite(self.grading) and 0 <= self.grading <= 10):
            raise CanopyError(f"{where}.grading = {self.grading}: use 0 (even) to 10 (strongly graded grid)")
        if not (math.isfinite(self.relief) and 0 <= self.relief <= 0.1 * self.size):
            raise CanopyError(f"{where}.relief = {self.relief}: use 0 (flat) up to a tenth of the size (gentle relief)")
        if not (math.isfinite(self.relief_scale) and self.relief_scale > 0):
            raise CanopyError(f"{where}.relief_scale = {self.relief_scale}: give a wavelength in metres > 0")
        if not 0 <= self.seed <= MAX_SEED:
            raise CanopyError(f"{where}.seed = {self.seed}; use 0..{MAX_SEED}")
        if self.albedo is not None:
            a = np.asarray(self.albedo, np.float64)
            if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a >= 1):
                raise CanopyError(f"{where}.albedo = {self.albedo}; three linear reflectances in [0, 1)")
        t = self.texture
        if t.procedural:
            if t.species not in GROUND_SPECIES:
                raise CanopyError(f"{where}.texture.species = '{t.species}' is unknown; use one of "
                                  f"{', '.join(GROUND_SPECIES)}")
            if not (isinstance(t.resolution, int) and 8 <= t.resolution <= MAX_TEXTURE_RESOLUTION):
                raise CanopyError(f"{where}.texture.resolution = {t.resolution}; use 8..{MAX_TEXTURE_RESOLUTION}")
            if not 0 <= t.seed <= MAX_SEED:
                raise CanopyError(f"{where}.texture.seed = {t.seed}; use 0..{MAX_SEED}")
        elif not t.directory:
            raise CanopyError(f"{where}.texture: procedural = false needs directory = 'path/to/maps'")
        if not (math.isfinite(t.tile_m) and t.tile_m > 0):
            raise CanopyError(f"{where}.texture.tile_m = {t.tile_m}: metres per tile, > 0")
        return self


# --------------------------------------------------------------------------------------------------
# relief

def _waves(spec: GroundSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wave vectors (k, 2) in rad/m, amplitudes (k,) and phases (k,) of the relief (seeded)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(spec.seed), 0x6E0D]))
    k = 6
    angles = rng.uniform(0.0, 2.0 * np.pi, k)
    lengths = spec.relief_scale * np.exp(rng.uniform(-0.6, 0.6, k))   # wavelengths around relief_scale
    vec = (2.0 * np.pi / lengths)[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    amp = rng.uniform(0.5, 1.0, k)
    amp *= spec.relief / amp.sum()            # |h| <= relief everywhere
    return vec, amp, rng.uniform(0.0, 2.0 * np.pi, k)


def ground_height(spec: GroundSpec, x, z) -> np.ndarray:
    """Height (metres) of the ground at world (x, z): ``sum_k a_k (sin(k . p + phi_k) - sin(k . c + phi_k))``,
    a seeded sum of six plane waves with ``sum a_k = relief`` and wavelengths around ``relief_scale``,
    zero at the patch centre c (so a tree at the centre stands at y = 0) and ``|h| <= 2 relief``."""
    x, z = np.asarray(x, np.float64), np.asarray(z, np.float64)
    if spec.relief == 0:
        return np.zeros(np.broadcast(x, z).shape)
    vec, amp, phase = _waves(spec)
    cx, cz = spec.centre
    arg = x[..., None] * vec[:, 0] + z[..., None] * vec[:, 1] + phase
    arg0 = cx * vec[:, 0] + cz * vec[:, 1] + phase
    return (amp * (np.sin(arg) - np.sin(arg0))).sum(axis=-1)


def ground_normal(spec: GroundSpec, x, z) -> np.ndarray:
    """Unit upward normal (..., 3) of :func:`ground_height` (its analytic gradient)."""
    x, z = np.asarray(x, np.float64), np.asarray(z, np.float64)
    shape = np.broadcast(x, z).shape
    if spec.relief == 0:
        return np.broadcast_to(np.array([0.0, 1.0, 0.0]), shape + (3,)).copy()
    vec, amp, phase = _waves(spec)
    c = amp * np.cos(x[..., None] * vec[:, 0] + z[..., None] * vec[:, 1] + phase)
    dhdx, dhdz = (c * vec[:, 0]).sum(axis=-1), (c * vec[:, 1]).sum(axis=-1)
    n = np.stack([-dhdx, np.ones(shape), -dhdz], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def ground_mesh(spec: GroundSpec) -> Mesh:
    """The ground patch as a grid of ``cells`` x ``cells`` quads (two triangles each), world space:
    positions on :func:`ground_height`, analytic normals, uvs ``(x, -z) / tile_m``, tangents along +x
    made perpendicular to the normal (w = +1); counter-clockwise seen from above."""
    n = int(spec.cells)
    half = 0.5 * float(spec.size)
    cx, cz = (float(v) for v in spec.centre)
    t = np.linspace(-1.0, 1.0, n + 1)
    g = float(spec.grading)
    lines = half * (np.sinh(g * t) / math.sinh(g) if g > 0 else t)
    xs, zs = cx + lines, cz + lines
    xx, zz = np.meshgrid(xs, zs)                       # row = z index, column = x index
    yy = ground_height(spec, xx, zz)
    positions = np.stack([xx, yy, zz], axis=-1).reshape(-1, 3)
    normals = ground_normal(spec, xx, zz).reshape(-1, 3)
    tile = float(spec.texture.tile_m)
    uvs = np.stack([xx / tile, -zz / tile], axis=-1).reshape(-1, 2)
    t = np.array([1.0, 0.0, 0.0]) - normals[:, :1] * normals       # +x projected onto the tangent plane
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    tangents = np.hstack([t, np.ones((len(t), 1))])
    i, j = np.meshgrid(np.arange(n), np.arange(n))              # i: x cell, j: z cell
    v00 = (j * (n + 1) + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + (n + 1), v00 + (n + 1) + 1
    # counter-clockwise seen from +y: (x, z) -> (x+1, z) -> ... with z growing towards the viewer
    indices = np.concatenate([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)])
    return Mesh(positions=positions, normals=normals, uvs=uvs, indices=indices, tangents=tangents,
                branch_id=np.full(len(positions), -1), leaf_id=np.full(len(positions), -1),
                level=np.full(len(positions), -1), name="ground").validate()


# --------------------------------------------------------------------------------------------------
# textures

def _periodic_noise(rng: np.random.Generator, n: int, sigma_texels: float) -> np.ndarray:
    """Tileable isotropic noise (:func:`scenes.procedural.noise`), correlation length ``sigma_texels``."""
    from scenes.procedural import noise

    return noise(rng, (n, n), sigma_texels, sigma_texels).astype(np.float64)


def _cover_masks(rng, n: int, texel_mm: float, cover) -> np.ndarray:
    from scenes.procedural import smoothstep

    """Soft masks (4, n, n) of grass, soil, litter and moss summing to 1, with each material's mean
    cover close to ``cover``: patches of noise thresholded at the matching quantile."""
    weights = np.zeros((4, n, n))
    remaining = np.ones((n, n))
    for m, frac in sorted(enumerate(cover), key=lambda p: p[1])[:-1]:  # all but the dominant one
        if frac <= 0:
            continue
        field = _periodic_noise(rng, n, 120.0 / texel_mm) + 0.35 * _periodic_noise(rng, n, 25.0 / texel_mm)
        cut = np.quantile(field, 1.0 - frac)
        w = smoothstep(cut - 0.15, cut + 0.15, field) * remaining
        weights[m] = w
        remaining = remaining - w
    weights[int(np.argmax(cover))] = remaining
    return weights


def generate_ground_textures(*, seed: int = 1, resolution: int = 512, species: str = "meadow",
                             tile_m: float = 2.0):
    """A procedural, tileable ground set (:class:`scenes.bark.BarkTextureSet` layout: albedo, normal,
    height; ``tile_mm = 1000 tile_m``), deterministic for (seed, resolution, species, tile_m).

    Grass is a fine anisotropic blade noise, litter overlapping leaf-sized blobs, soil a smooth crumbly
    field, moss a soft cushion noise; the cover masks mix them (:data:`GROUND_SPECIES`)."""
    from scenes.bark import BarkTextureSet
    from scenes.procedural import normals_from_height, smoothstep

    if species not in GROUND_SPECIES:
        raise CanopyError(f"unknown ground species '{species}'; known: {', '.join(GROUND_SPECIES)}")
    if int(resolution) != resolution or resolution < 8:
        raise CanopyError(f"ground texture resolution {resolution} is too small; use at least 8")
    n = int(resolution)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), n, GROUND_SPECIES.index(species), 0x6A0]))
    tile_mm = 1000.0 * float(tile_m)
    texel = tile_mm / n
    s = lambda mm: max(mm / texel, 0.6)   # noqa: E731 - correlation length in texels
    masks = _cover_masks(rng, n, texel, _COVER[species])
    blades = _periodic_noise(rng, n, s(2.0)) + 0.5 * _periodic_noise(rng, n, s(6.0))
    litter = smoothstep(0.2, 0.9, _periodic_noise(rng, n, s(18.0))) + 0.3 * _periodic_noise(rng, n, s(4.0))
    crumbs = _periodic_noise(rng, n, s(8.0)) + 0.4 * _periodic_noise(rng, n, s(1.5))
    moss = _periodic_noise(rng, n, s(10.0))
    heights = np.stack([0.55 + 0.25 * blades, 0.2 + 0.08 * crumbs, 0.45 + 0.2 * litter, 0.5 + 0.15 * moss])
    height = (masks * heights).sum(axis=0)
    height = (height - height.min()) / max(height.max() - height.min(), 1e-9)
    mottle = _periodic_noise(rng, n, s(60.0))
    colours = np.stack([np.asarray(c)[None, None, :] * (1.0 + k * f[..., None])
                        for c, k, f in ((_GRASS, 0.30, blades), (_SOIL, 0.12, crumbs), (_LITTER, 0.25, litter),
                                        (_MOSS, 0.2, moss))])
    albedo = (masks[..., None] * colours).sum(axis=0) * (1.0 + 0.08 * mottle[..., None])
    albedo = np.clip(albedo, 0.0, 0.95)
    depth_mm = 20.0
    normal = normals_from_height(height * depth_mm, texel, texel, wrap=True)
    return BarkTextureSet(albedo=albedo.astype(np.float32), normal=normal, height=height.astype(np.float32),
                          depth_mm=depth_mm, tile_mm=tile_mm,
                          name=f"ground-{species}-s{seed}-r{n}").validate("ground texture set")


def load_ground_textures(directory: str | Path, *, tile_m: float = 2.0):
    """A user's ground maps from ``directory``: ``albedo.exr`` or ``albedo.png`` (RGB), ``normal.exr``
    (signed, unit, +z out of the ground), optionally ``height.exr`` (Y in [0, 1]; flat without)."""
    from scenes.bark import BarkTextureSet
    from scenes.imageio import read_exr, read_image

    directory = Path(directory)
    if not directory.is_dir():
        raise CanopyError(f"{directory}: ground texture folder not found; give [ground.texture] directory")
    albedo_path = next((directory / nm for nm in ("albedo.exr", "albedo.png") if (directory / nm).is_file()), None)
    if albedo_path is None:
        raise CanopyError(f"{directory / 'albedo.exr'}: missing ground albedo map; add albedo.exr or albedo.png")
    if not (directory / "normal.exr").is_file():
        raise CanopyError(f"{directory / 'normal.exr'}: missing ground normal map; add it (signed, +z up)")
    albedo = read_image(albedo_path)
    normal = read_image(directory / "normal.exr")
    for what, img, path in (("albedo", albedo, albedo_path), ("normal", normal, directory / "normal.exr")):
        if img.ndim != 3 or img.shape[-1] < 3:
            raise CanopyError(f"{path}: the ground {what} map needs RGB")
    albedo, normal = albedo[..., :3], normal[..., :3]
    if (directory / "height.exr").is_file():
        height = read_exr(directory / "height.exr", channels=("Y",))[..., 0]
    else:
        height = np.zeros(albedo.shape[:2], np.float32)
    labels = {"albedo": str(albedo_path), "normal": str(directory / "normal.exr"),
              "height": str(directory / "height.exr")}
    return BarkTextureSet(albedo=np.asarray(albedo, np.float32), normal=np.asarray(normal, np.float32),
                          height=np.asarray(height, np.float32), depth_mm=20.0, tile_mm=1000.0 * float(tile_m),
                          name=f"ground-{directory.name}").validate(str(directory), labels)


def ground_textures_for(spec: GroundSpec, base_dir: str | Path = ".", *, cache: bool = True):
    """The ground's texture set (:class:`scenes.bark.BarkTextureSet` layout), tinted to the scene's
    albedo: the species' :data:`GROUND_ALBEDO` unless ``spec.albedo`` is set (a user folder keeps its
    own colour unless ``albedo`` is set). Procedural sets go through the asset cache."""
    from scenes.bark import with_mean_albedo

    t = spec.texture
    if t.procedural:
        def build() -> dict:
            ts = generate_ground_textures(seed=t.seed, resolution=t.resolution, species=t.species, tile_m=t.tile_m)
            return {"albedo": ts.albedo, "normal": ts.normal, "height": ts.height}

        if cache:
            from scenes.cache import cache_key, cached_arrays

            key = cache_key("ground-textures", GROUND_GENERATOR_VERSION, t.species, t.seed, t.resolution, t.tile_m)
            arrays, _ = cached_arrays("textures", f"ground-{t.species}-{t.resolution}-{key}", build,
                                      version=GROUND_GENERATOR_VERSION)
        else:
            arrays = build()
        from scenes.bark import BarkTextureSet

        textures = BarkTextureSet(albedo=np.asarray(arrays["albedo"]), normal=np.asarray(arrays["normal"]),
                                  height=np.asarray(arrays["height"]), depth_mm=20.0, tile_mm=1000.0 * t.tile_m,
                                  name=f"ground-{t.species}-s{t.seed}-r{t.resolution}").validate()
        target = spec.albedo if spec.albedo is not None else GROUND_ALBEDO[t.species]
    else:
        path = Path(t.directory)
        textures = load_ground_textures(path if path.is_absolute() else Path(base_dir) / path, tile_m=t.tile_m)
        target = spec.albedo
    if target is not None:
        textures = with_mean_albedo(textures, target, where="ground.albedo")
    return textures


def ground_info(spec: GroundSpec | None) -> dict | bool:
    """What ``canopy scene info --json`` reports under ``ground``: False without a ground, else its size,
    centre, relief, cells, albedo (the mean the texture is tinted to; None = a user folder's own) and
    texture set."""
    if spec is None:
        return False
    t = spec.texture
    albedo = spec.albedo if spec.albedo is not None else (GROUND_ALBEDO[t.species] if t.procedural else None)
    texture = ({"procedural": True, "species": t.species, "seed": t.seed, "resolution": t.resolution,
                "tile_m": t.tile_m} if t.procedural else {"procedural": False, "directory": t.directory,
                                                           "tile_m": t.tile_m})
    return {"size_m": float(spec.size), "centre": [float(v) for v in spec.centre], "cells": int(spec.cells),
            "grading": float(spec.grading),
            "relief_m": float(spec.relief), "albedo": None if albedo is None else [float(v) for v in albedo],
            "triangles": 2 * int(spec.cells) ** 2, "texture": texture}
