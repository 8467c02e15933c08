"""The Mitsuba variant for the reference: :mod:`scenes.mitsuba_variant`'s detection, plus the
reference's Python plugins (:mod:`reference.bsdfs`) registered on activation."""

from __future__ import annotations

from scenes.mitsuba_variant import (ENV_VARIANT, VARIANT_ORDER, Detection, ProbeResult, active_variant, cache_dir,
                                    choose_variant, configure_llvm, detect, find_libllvm, probe_variant)
from scenes.mitsuba_variant import activate_variant

__all__ = ["VARIANT_ORDER", "ENV_VARIANT", "ProbeResult", "Detection", "find_libllvm", "configure_llvm",
           "cache_dir", "probe_variant", "detect", "choose_variant", "activate", "active_variant"]


def activate(variant: str | None = None) -> str:
    """:func:`scenes.mitsuba_variant.activate_variant`, then register Canopy's BSDF plugins for that
    variant: what every reference render calls."""
    chosen = activate_variant(variant)
    from reference.bsdfs import register_plugins

    register_plugins()
    return chosen
