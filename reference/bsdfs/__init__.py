"""Canopy's Mitsuba 3 BSDF plugins, written in Python.

Call :func:`register_plugins` after ``mi.set_variant(...)``: it registers every Canopy plugin for
the *currently set* variant (Mitsuba keeps one plugin registry per variant), once per variant.

Plugins:

- ``canopy_leaf_diffuse`` (:mod:`reference.bsdfs.leaf_diffuse`): two-sided Lambertian reflection
  plus Lambertian transmission (Kusternig 2009, s. 3.3), optionally with a Cook-Torrance (Beckmann,
  dielectric Fresnel, V-cavity masking) specular layer on the front (s. 3.3.3). Parameters
  ``reflectance`` (default 0.5), ``back_reflectance`` (default: ``reflectance``) and ``transmittance``
  (default 0.0), linear-RGB textures; ``alpha`` (Beckmann RMS slope, default 0.3), ``int_ior`` and
  ``ext_ior`` (default 1.0 each: no specular layer).
"""

from __future__ import annotations

import mitsuba as mi

from reference.bsdfs.leaf_diffuse import PLUGIN_NAME as LEAF_DIFFUSE, leaf_diffuse_class

__all__ = ["LEAF_DIFFUSE", "PLUGIN_NAMES", "register_plugins", "registered_variants", "leaf_diffuse_class"]

PLUGIN_NAMES = (LEAF_DIFFUSE,)

_registered: set[str] = set()


def register_plugins() -> str:
    """Register all Canopy BSDF plugins for the current Mitsuba variant; idempotent. Returns the variant."""
    variant = mi.variant()
    if variant is None:
        raise RuntimeError("register_plugins: no Mitsuba variant is set (call mi.set_variant first)")
    if variant not in _registered:
        cls = leaf_diffuse_class(variant)
        mi.register_bsdf(LEAF_DIFFUSE, lambda props: cls(props))
        _registered.add(variant)
    return variant


def registered_variants() -> frozenset[str]:
    """The variants for which :func:`register_plugins` has run in this process."""
    return frozenset(_registered)
