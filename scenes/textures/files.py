"""Leaf texture sets on disk, and materialising a scene's texture-set spec (file names: :mod:`scenes.textures`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenes.errors import CanopyError
from scenes.imageio import read_exr, read_image, write_exr, write_png
from scenes.procedural import check_finite
from scenes.textures.generate import GENERATOR_VERSION, generate_leaf_textures
from scenes.textures.texture_set import MAP_NAMES, LeafTextureSet, ProceduralLeaf

__all__ = ["load_leaf_textures", "save_leaf_textures", "texture_set_for"]

_FILES = {"albedo": ("albedo.exr", "albedo.png"), "normal": ("normal.exr",), "thickness": ("thickness.exr",),
          "translucency": ("translucency.exr", "translucency.png"),
          "back_albedo": ("back_albedo.exr", "back_albedo.png"), "back_normal": ("back_normal.exr",),
          "back_translucency": ("back_translucency.exr", "back_translucency.png")}
_CHANNELS = {"albedo": (3, 4), "normal": (3,), "translucency": (3,), "back_albedo": (3, 4), "back_normal": (3,),
             "back_translucency": (3,)}


def load_leaf_textures(directory: str | Path) -> LeafTextureSet:
    """Read a texture set from a folder (file names in the module docstring; back files optional)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CanopyError(f"{directory}: leaf texture folder not found; fix leaf_textures.directory or set procedural = true")
    maps: dict[str, np.ndarray] = {}
    labels: dict[str, str] = {}
    for key, names in _FILES.items():
        path = next((directory / n for n in names if (directory / n).is_file()), None)
        if path is None:
            if key.startswith("back_"):
                continue
            raise CanopyError(f"{directory / names[0]}: missing leaf texture '{key}'; add it or set procedural = true")
        img = read_exr(path, channels=("Y",))[..., 0] if key == "thickness" else read_image(path)
        check_finite(img, str(path))
        if key in _CHANNELS and img.shape[-1] not in _CHANNELS[key]:
            raise CanopyError(f"{path}: {img.shape[-1]} channel(s); the {key} map needs "
                              f"{' or '.join(map(str, _CHANNELS[key]))} (RGB{'A' if 4 in _CHANNELS[key] else ''})")
        maps[key] = img
        labels[key] = str(path)
    albedo = maps["albedo"]
    if albedo.shape[-1] == 3:
        albedo = np.concatenate([albedo, np.ones_like(albedo[..., :1])], axis=-1)
    back_albedo = maps.get("back_albedo")
    if back_albedo is not None:
        if back_albedo.shape[:2] != albedo.shape[:2]:
            raise CanopyError(f"{labels['back_albedo']}: size {back_albedo.shape[1]}x{back_albedo.shape[0]} differs "
                              f"from {labels['albedo']} ({albedo.shape[1]}x{albedo.shape[0]}); one size for all maps")
        back_albedo = np.concatenate([back_albedo[..., :3], albedo[..., 3:4]], axis=-1)
    ts = LeafTextureSet(albedo=albedo, normal=maps["normal"], thickness=maps["thickness"],
                        translucency=maps["translucency"], name=directory.name, back_albedo=back_albedo,
                        back_normal=maps.get("back_normal"), back_translucency=maps.get("back_translucency"))
    for key in ("albedo", "normal", "translucency"):
        labels.setdefault("back_" + key, f"back {key} (copied from {labels[key]})")
    return ts.validate(str(directory), labels)


def save_leaf_textures(textures: LeafTextureSet, directory: str | Path, *, previews: bool = True,
                       back: bool = True) -> Path:
    """Write the set as EXR files (and sRGB PNG previews) that :func:`load_leaf_textures` reads back.

    ``back = False`` leaves the back files out (the loaded set's back side then copies the front).
    """
    directory = Path(directory)
    sides = [("", textures.front)] + ([("back_", textures.back)] if back else [])
    for prefix, side in sides:
        write_exr(directory / f"{prefix}albedo.exr", side.albedo)
        write_exr(directory / f"{prefix}normal.exr", side.normal)
        write_exr(directory / f"{prefix}translucency.exr", side.translucency)
    write_exr(directory / "thickness.exr", textures.thickness, channels=("Y",))
    if previews:
        for prefix, side in sides:
            write_png(directory / f"preview_{prefix}albedo.png", side.albedo)
            write_png(directory / f"preview_{prefix}normal.png", 0.5 * side.normal + 0.5, encode_srgb=False)
            write_png(directory / f"preview_{prefix}translucency.png", np.clip(side.translucency * 5, 0, 1))
        write_png(directory / "preview_thickness.png", textures.thickness / 0.4, encode_srgb=False)
    return directory


def texture_set_for(spec, base_dir: str | Path = ".", *, cache: bool = True) -> LeafTextureSet:
    """Materialise a :class:`scenes.scene.TextureSetSpec`.

    Procedural sets go through the asset cache (:mod:`scenes.cache`), keyed by the generator version,
    species, seed and resolution; a corrupt entry is detected by its checksum and regenerated.
    """
    if spec.procedural:
        def build() -> dict:
            ts = generate_leaf_textures(seed=spec.seed, resolution=spec.resolution, species=spec.species)
            out = {k: getattr(ts, k) for k in MAP_NAMES}
            out["size_mm"] = np.asarray(ts.size_mm if ts.size_mm is not None else (np.nan, np.nan), np.float64)
            return out

        if not cache:
            arrays = build()
        else:
            from scenes.cache import cache_key, cached_arrays

            key = cache_key("leaf-textures", GENERATOR_VERSION, spec.species, spec.seed, spec.resolution)
            arrays, _ = cached_arrays("textures", f"{spec.species}-{spec.resolution}-{key}", build,
                                      version=GENERATOR_VERSION, required=(*MAP_NAMES, "size_mm"))
        size = tuple(float(x) for x in arrays["size_mm"])
        origin = ProceduralLeaf(spec.species, int(spec.seed), int(spec.resolution))
        return LeafTextureSet(**{k: np.asarray(arrays[k]) for k in MAP_NAMES},
                              name=origin.name, procedural=origin,
                              size_mm=None if np.isnan(size[0]) else size)
    if not spec.directory:
        raise CanopyError("leaf_textures: procedural = false needs directory = 'path/to/set'")
    path = Path(spec.directory)
    if not path.is_absolute():
        path = Path(base_dir) / path
    return load_leaf_textures(path)
