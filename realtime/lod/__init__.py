"""Levels of detail for forests (thesis section 7.2): simplified tree levels (:mod:`.simplify`) and the
per-instance, per-frame choice between them (:mod:`.select`); the far level's impostors (:mod:`.impostor`)."""

from realtime.lod.impostor import ImpostorAtlas, ImpostorSpec, bake_impostor
from realtime.lod.runtime import LOD_SCALE_RANGE, AssetLods, LodSettings, check_lod_options, level_ao
from realtime.lod.select import LodSelection, LodSelector, fade_weights, projected_size_px, select_levels
from realtime.lod.simplify import DEFAULT_LODS, LodLevel, LodSpec, leaf_area, leaf_ranks, lod_chain, simplify_tree

__all__ = ["ImpostorAtlas", "ImpostorSpec", "bake_impostor", "AssetLods", "LodSettings", "LOD_SCALE_RANGE", "check_lod_options", "level_ao", "DEFAULT_LODS", "LodLevel", "LodSpec", "LodSelection", "LodSelector", "fade_weights", "leaf_area",
           "leaf_ranks", "lod_chain", "projected_size_px", "select_levels", "simplify_tree"]
