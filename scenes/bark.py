"""Bark texture sets for branches: albedo, tangent-space normal map and a height map for parallax mapping.

The thesis renders branches with normal and parallax mapping (Kusternig 2009, section 3.3.1: "most
types of tree bark show considerable height differences ... which makes this technique very useful");
its branch textures came from photographs through depth-from-image tools. Here they are procedural,
deterministic from a seed, or loaded from files.

Maps (attributes of :class:`BarkTextureSet`)
--------------------------------------------
* ``albedo``: H x W x 3, linear diffuse reflectance in [0, 1].
* ``normal``: H x W x 3, tangent-space unit normal, raw signed components: x along +u (around the
  branch), y along +v (along the branch, up the image), z out of the bark.
* ``height``: H x W in [0, 1]: 1 = the outermost bark surface (ridge tops), 0 = the bottom of the
  deepest furrow. The surface lies ``(1 - height) * depth_mm`` millimetres below the outer surface.
* ``depth_mm``: the height range in mm; ``tile_mm``: the side of the (square) tile in mm, so the
  parallax scale in texture-coordinate units is ``parallax_scale = depth_mm / tile_mm``. A renderer
  that stretches a tile over a different length should scale the parallax offset by the same factor
  (the normal map is made for the nominal tile).

Texture space: row 0 at the top (v = 1), as for the leaf sets (:func:`scenes.textures.uv_rows`). Every
map tiles in both u (the texture wraps around the branch cylinder) and v (it repeats along the
branch): the last column continues into the first and the last row into the first.

The normal map is the geometric normal of the height field ``height * depth_mm`` over texels of
``tile_mm / W`` mm (periodic central differences, no exaggeration), see
:func:`scenes.textures.normals_from_height`: the height-to-normal scale is ``W / tile_mm`` texel/mm.

Files
-----
``bark_albedo.exr`` (RGB, linear; or ``bark_albedo.png``, sRGB), ``bark_normal.exr`` (RGB, signed),
``bark_height.exr`` (channel Y, [0, 1]) and an optional ``bark.json`` sidecar with
``{"depth_mm": ..., "tile_mm": ..., "species": ...}``. When ``bark.json`` is missing, the depth and
tile size come from :func:`load_bark_textures`'s arguments (defaults: 10 mm and 150 mm, the oak set's).
``preview_bark_*.png`` files are for looking at and never read. A NaN or infinite texel, mismatched
sizes, albedo or height outside [0, 1], or a non-unit normal is a :class:`~scenes.errors.CanopyError`
naming the file.

Scenes name their set with :class:`scenes.scene.BarkTextureSpec` (procedural species, seed and
resolution, or a folder), materialised through the asset cache by :func:`bark_textures_for`.

Species (:data:`BARK_SPECIES`): ``oak`` (deeply furrowed: long vertical ridges broken into plates,
fibrous, lichen on the ridges; 10 mm deep over a 150 mm tile) and ``beech`` (smooth grey bark with
fine horizontal wrinkles and mottling; 1 mm deep over a 100 mm tile).
"""

from __future__ import annotations

import hashlib
import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.atomic import write_text
from scenes.errors import CanopyError
from scenes.imageio import read_exr, read_image, write_exr, write_png
from scenes.procedural import check_finite, noise, normals_from_height, smoothstep, voronoi_edges

__all__ = ["BarkTextureSet", "generate_bark_textures", "load_bark_textures", "save_bark_textures",
           "bark_textures_for", "with_mean_albedo", "BARK_SPECIES", "BARK_GENERATOR_VERSION"]

BARK_GENERATOR_VERSION = 1
BARK_SPECIES = ("oak", "beech")
_DEFAULT_DEPTH_MM = 10.0
_DEFAULT_TILE_MM = 150.0
_NORMAL_TOLERANCE = 0.01


@dataclass(eq=False)
class BarkTextureSet:
    """One tileable bark texture set (see the module docstring)."""

    albedo: np.ndarray
    normal: np.ndarray
    height: np.ndarray
    depth_mm: float = _DEFAULT_DEPTH_MM
    tile_mm: float = _DEFAULT_TILE_MM
    name: str = "bark"

    @property
    def resolution(self) -> tuple[int, int]:
        return int(self.albedo.shape[0]), int(self.albedo.shape[1])

    @property
    def parallax_scale(self) -> float:
        """Height range in texture-coordinate units (``depth_mm / tile_mm``)."""
        return float(self.depth_mm) / float(self.tile_mm)

    @property
    def texel_mm(self) -> float:
        return float(self.tile_mm) / self.resolution[1]

    @property
    def mean_albedo(self) -> np.ndarray:
        """The albedo map's mean per channel (3,): the one value that stands for the texture where a
        single reflectance is needed (the AO bake's inter-reflection, the untextured Lambert bark)."""
        return np.asarray(self.albedo, np.float64).mean(axis=(0, 1))

    def validate(self, where: str = "bark texture set", labels: dict[str, str] | None = None) -> "BarkTextureSet":
        labels = labels or {}

        def name(key: str) -> str:
            return labels.get(key, f"bark {key} map")

        if np.ndim(self.albedo) != 3:
            raise CanopyError(f"{where}: {name('albedo')} has shape {np.shape(self.albedo)}, expected H x W x 3")
        h, w = self.albedo.shape[:2]
        expected = {"albedo": (h, w, 3), "normal": (h, w, 3), "height": (h, w)}
        for key, shape in expected.items():
            value = np.asarray(getattr(self, key))
            if value.shape != shape:
                raise CanopyError(f"{where}: {name(key)} has shape {value.shape}, expected {shape} (all maps one size)")
            check_finite(value, f"{where}: {name(key)}")
        if h < 1 or w < 1:
            raise CanopyError(f"{where}: empty bark maps")
        if self.albedo.min() < 0 or self.albedo.max() > 1:
            raise CanopyError(f"{where}: {name('albedo')} outside [0, 1]; albedo is a linear reflectance")
        if self.height.min() < -1e-6 or self.height.max() > 1 + 1e-6:
            raise CanopyError(f"{where}: {name('height')} outside [0, 1] (range {self.height.min():.3g}.."
                              f"{self.height.max():.3g}); store height / depth_mm")
        length = np.linalg.norm(self.normal, axis=-1)
        if np.any(np.abs(length - 1.0) > _NORMAL_TOLERANCE):
            raise CanopyError(f"{where}: {name('normal')} is not unit length (|n| from {length.min():.3f} to "
                              f"{length.max():.3f}); store signed components, normalised")
        if np.any(self.normal[..., 2] <= 0):
            raise CanopyError(f"{where}: {name('normal')} points into the bark (z <= 0) on some texels")
        for key in ("depth_mm", "tile_mm"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise CanopyError(f"{where}: {key} = {value!r} must be a positive number of millimetres")
        return self

    def digest(self) -> str:
        hsh = hashlib.sha256()
        for key in ("albedo", "normal", "height"):
            hsh.update(np.ascontiguousarray(getattr(self, key), dtype=np.float32).tobytes())
        hsh.update(np.array([self.depth_mm, self.tile_mm], np.float64).tobytes())
        return hsh.hexdigest()[:16]


def _rng(seed: int, species: str, *extra: int) -> np.random.Generator:
    if int(seed) != seed or seed < 0:
        raise CanopyError(f"bark texture seed {seed!r} must be a non-negative integer")
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(species.encode()),
                                                         BARK_GENERATOR_VERSION, *extra]))


def _oak(n: int, rng: np.random.Generator, tile: float):
    texel = tile / n
    u = (np.arange(n) + 0.5) * texel
    uu = np.broadcast_to(u[None, :], (n, n))
    vv = np.broadcast_to((tile - u)[:, None], (n, n))
    # plates: a periodic Voronoi of vertically elongated cells in warped coordinates
    nu, nv = 9, 3
    cell = (tile / nu, tile / nv)
    wu = noise(rng, (n, n), 14.0 / texel, 6.0 / texel) * 0.18 * cell[0]
    wv = noise(rng, (n, n), 10.0 / texel, 10.0 / texel) * 0.08 * cell[1]
    edge, ident = voronoi_edges(uu + wu, vv + wv, cell, rng, count=(nu, nv), metric=(1.0, nv / nu), jitter=0.8)
    furrow = 4.5 * (1.0 + 0.25 * noise(rng, (n, n), 8.0 / texel, 8.0 / texel))   # half-width in mm
    plate = smoothstep(0.0, 1.0, edge / furrow) ** 0.8
    plate_top = 0.85 + 0.15 * rng.random(nu * nv)[ident]
    # secondary splits along the ridges: a finer periodic Voronoi, shallower
    edge2, _ = voronoi_edges(uu + 0.6 * wu, vv + 0.6 * wv, (tile / 18, tile / 6), rng, count=(18, 6),
                              metric=(1.0, 6 / 18), jitter=0.8)
    split = 1.0 - 0.35 * np.exp(-0.5 * (edge2 / 1.2) ** 2)
    fibres = noise(rng, (n, n), 7.0 / texel, max(0.6 / texel, 0.6))
    rough = noise(rng, (n, n), max(0.4 / texel, 0.6), max(0.4 / texel, 0.6))
    raw = plate * plate_top * split + 0.045 * fibres * (0.4 + plate) + 0.02 * rough
    height = (raw - raw.min()) / (raw.max() - raw.min())
    # colour: grey-brown weathered ridges, darker reddish-brown furrows, lichen patches on the ridges
    patch = noise(rng, (n, n), 12.0 / texel, 12.0 / texel)
    mottle = noise(rng, (n, n), 2.5 / texel, 2.5 / texel)
    ridge_c = np.array([0.135, 0.118, 0.098]) * (1.0 + 0.12 * mottle[..., None] + 0.05 * fibres[..., None])
    furrow_c = np.array([0.060, 0.040, 0.028]) * (1.0 + 0.10 * mottle[..., None])
    t = smoothstep(0.25, 0.75, height)[..., None]
    albedo = furrow_c * (1 - t) + ridge_c * t
    lichen = (smoothstep(0.6, 1.4, patch) * smoothstep(0.55, 0.8, height))[..., None]
    albedo = albedo * (1 - 0.6 * lichen) + np.array([0.21, 0.22, 0.16]) * 0.6 * lichen
    return albedo, height


def _beech(n: int, rng: np.random.Generator, tile: float):
    texel = tile / n
    broad = noise(rng, (n, n), 20.0 / texel, 20.0 / texel)
    wrinkles = noise(rng, (n, n), max(0.5 / texel, 0.6), 6.0 / texel)   # fine horizontal folds
    band = smoothstep(-0.2, 1.2, noise(rng, (n, n), 10.0 / texel, 25.0 / texel))
    rough = noise(rng, (n, n), max(0.3 / texel, 0.6), max(0.3 / texel, 0.6))
    raw = 0.5 * broad + 0.35 * wrinkles * band + 0.08 * rough
    height = (raw - raw.min()) / (raw.max() - raw.min())
    mottle = noise(rng, (n, n), 6.0 / texel, 9.0 / texel)
    spots = smoothstep(2.0, 2.8, noise(rng, (n, n), max(0.4 / texel, 0.6), 1.5 / texel))  # lenticels
    algae = smoothstep(0.3, 1.5, noise(rng, (n, n), 15.0 / texel, 30.0 / texel))
    grey = np.array([0.29, 0.285, 0.265]) * (1.0 + 0.10 * mottle[..., None] + 0.04 * rough[..., None])
    albedo = grey * (1 - 0.45 * spots[..., None])
    albedo = albedo * (1 - 0.4 * algae[..., None]) + np.array([0.20, 0.24, 0.16]) * 0.4 * algae[..., None]
    albedo *= (0.9 + 0.1 * height)[..., None]
    return albedo, height


_SPECIES = {"oak": (_oak, 10.0, 150.0), "beech": (_beech, 1.0, 100.0)}


def generate_bark_textures(*, seed: int = 1, resolution: int = 1024, species: str = "oak") -> BarkTextureSet:
    """A procedural, tileable bark set of :data:`BARK_SPECIES`, deterministic for (seed, resolution, species)."""
    if species not in _SPECIES:
        raise CanopyError(f"unknown bark species '{species}'; known: {', '.join(BARK_SPECIES)}")
    if int(resolution) != resolution or resolution < 8:
        raise CanopyError(f"bark texture resolution {resolution} is too small; use at least 8")
    n = int(resolution)
    make, depth, tile = _SPECIES[species]
    albedo, height = make(n, _rng(seed, species, n), tile)
    normal = normals_from_height(height * depth, tile / n, tile / n, wrap=True)
    return BarkTextureSet(albedo=np.clip(albedo, 0.0, 1.0).astype(np.float32), normal=normal,
                          height=height.astype(np.float32), depth_mm=depth, tile_mm=tile,
                          name=f"bark-{species}-s{seed}-r{n}").validate()


_FILES = {"albedo": ("bark_albedo.exr", "bark_albedo.png"), "normal": ("bark_normal.exr",),
          "height": ("bark_height.exr",)}


def save_bark_textures(textures: BarkTextureSet, directory: str | Path, *, previews: bool = True) -> Path:
    """Write the set as EXR files plus ``bark.json`` (and PNG previews) that :func:`load_bark_textures` reads."""
    directory = Path(directory)
    write_exr(directory / "bark_albedo.exr", textures.albedo)
    write_exr(directory / "bark_normal.exr", textures.normal)
    write_exr(directory / "bark_height.exr", textures.height, channels=("Y",))
    write_text(directory / "bark.json", json.dumps({"depth_mm": float(textures.depth_mm),
                                                    "tile_mm": float(textures.tile_mm),
                                                    "name": textures.name}, indent=2) + "\n")
    if previews:
        write_png(directory / "preview_bark_albedo.png", textures.albedo)
        write_png(directory / "preview_bark_normal.png", 0.5 * textures.normal + 0.5, encode_srgb=False)
        write_png(directory / "preview_bark_height.png", textures.height, encode_srgb=False)
    return directory


def load_bark_textures(directory: str | Path, *, depth_mm: float | None = None,
                       tile_mm: float | None = None) -> BarkTextureSet:
    """Read a bark set from a folder (file names in the module docstring).

    ``depth_mm`` / ``tile_mm`` override ``bark.json``; without either, the defaults (10 mm, 150 mm) apply.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise CanopyError(f"{directory}: bark texture folder not found")
    maps, labels = {}, {}
    for key, names in _FILES.items():
        path = next((directory / nm for nm in names if (directory / nm).is_file()), None)
        if path is None:
            raise CanopyError(f"{directory / names[0]}: missing bark texture '{key}'; add it")
        img = read_exr(path, channels=("Y",))[..., 0] if key == "height" else read_image(path)
        check_finite(img, str(path))
        if key != "height":
            if img.shape[-1] < 3:
                raise CanopyError(f"{path}: {img.shape[-1]} channel(s); the bark {key} map needs RGB")
            img = img[..., :3]
        maps[key], labels[key] = img, str(path)
    meta = {}
    sidecar = directory / "bark.json"
    if sidecar.is_file():
        try:
            meta = json.loads(sidecar.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise CanopyError(f"{sidecar}: unreadable ({exc}); write {{\"depth_mm\": 10, \"tile_mm\": 150}}") from exc
        if not isinstance(meta, dict):
            raise CanopyError(f"{sidecar}: expected an object with depth_mm and tile_mm")
    depth = depth_mm if depth_mm is not None else meta.get("depth_mm", _DEFAULT_DEPTH_MM)
    tile = tile_mm if tile_mm is not None else meta.get("tile_mm", _DEFAULT_TILE_MM)
    ts = BarkTextureSet(albedo=maps["albedo"], normal=maps["normal"], height=maps["height"], depth_mm=depth,
                        tile_mm=tile, name=str(meta.get("name", directory.name)))
    return ts.validate(str(directory), labels)


def with_mean_albedo(textures: BarkTextureSet, mean_albedo, *, where: str = "bark_albedo") -> BarkTextureSet:
    """The set with its albedo map scaled per channel so that its mean is ``mean_albedo`` (RGB, linear):
    the texture's pattern with the scene's bark colour. A channel whose texture mean is 0 cannot be
    scaled; a scaled texel above 1 is not a reflectance: both are :class:`~scenes.errors.CanopyError`."""
    target = np.broadcast_to(np.asarray(mean_albedo, np.float64), (3,))
    if not np.all(np.isfinite(target)) or np.any(target < 0) or np.any(target >= 1):
        raise CanopyError(f"{where} = {tuple(target)}: each channel must lie in [0, 1)")
    mean = textures.mean_albedo
    if np.any((mean <= 0) & (target > 0)):
        raise CanopyError(f"{where}: the bark albedo map '{textures.name}' is black in a channel; it cannot be "
                          f"tinted to {tuple(target)}")
    scale = np.where(mean > 0, target / np.where(mean > 0, mean, 1.0), 0.0)
    albedo = np.asarray(textures.albedo, np.float64) * scale
    if albedo.max() > 1.0:
        raise CanopyError(f"{where} = {tuple(target)} scales the bark albedo map '{textures.name}' above 1 "
                          f"(brightest texel {albedo.max():.3g}); choose a darker bark_albedo")
    return BarkTextureSet(albedo=albedo.astype(np.float32), normal=textures.normal, height=textures.height,
                          depth_mm=textures.depth_mm, tile_mm=textures.tile_mm,
                          name=f"{textures.name}-tint{target[0]:.3g},{target[1]:.3g},{target[2]:.3g}").validate(where)


def bark_textures_for(spec, base_dir: str | Path = ".", *, mean_albedo=None, cache: bool = True) -> BarkTextureSet:
    """Materialise a :class:`scenes.scene.BarkTextureSpec`: a procedural species through the asset cache
    (:mod:`scenes.cache`, keyed by the generator version, species, seed and resolution), or the folder
    ``spec.directory`` (relative to ``base_dir``) read by :func:`load_bark_textures`. ``mean_albedo``
    (the scene's ``bark_albedo``, or None to keep the texture's own colour) tints the albedo map
    (:func:`with_mean_albedo`)."""
    if spec.procedural:
        if spec.species not in _SPECIES:
            raise CanopyError(f"bark_textures.species = '{spec.species}' is unknown; known: {', '.join(BARK_SPECIES)}")

        def build() -> dict:
            ts = generate_bark_textures(seed=spec.seed, resolution=spec.resolution, species=spec.species)
            return {"albedo": ts.albedo, "normal": ts.normal, "height": ts.height,
                    "depth_tile_mm": np.array([ts.depth_mm, ts.tile_mm], np.float64)}

        if cache:
            from scenes.cache import cache_key, cached_arrays

            key = cache_key("bark-textures", BARK_GENERATOR_VERSION, spec.species, spec.seed, spec.resolution)
            arrays, _ = cached_arrays("textures", f"bark-{spec.species}-{spec.resolution}-{key}", build,
                                      version=BARK_GENERATOR_VERSION)
        else:
            arrays = build()
        depth, tile = (float(x) for x in arrays["depth_tile_mm"])
        textures = BarkTextureSet(albedo=np.asarray(arrays["albedo"]), normal=np.asarray(arrays["normal"]),
                                  height=np.asarray(arrays["height"]), depth_mm=depth, tile_mm=tile,
                                  name=f"bark-{spec.species}-s{spec.seed}-r{spec.resolution}").validate()
    else:
        if not spec.directory:
            raise CanopyError("bark_textures: procedural = false needs directory = 'path/to/set'")
        path = Path(spec.directory)
        if not path.is_absolute():
            path = Path(base_dir) / path
        textures = load_bark_textures(path)
    if mean_albedo is not None:
        textures = with_mean_albedo(textures, mean_albedo)
    return textures
