"""Leaf sizes and lamina thicknesses, in one place.

* :data:`DEFAULT_LEAF_SIZE_MM`: the default leaf quad (:class:`scenes.scene.LeafQuad`, 80 x 120 mm),
  also the size assumed for a loaded texture set that does not know its own
  (:meth:`scenes.textures.LeafTextureSet.nominal_size_mm`: the HL2 bake and the volume leaf).
* :data:`LEAF_DIMENSIONS`: per procedural species, the nominal (width, length) of its texture square
  and the thickness of its lamina between the veins. The texture generator
  (:mod:`scenes.textures`) builds the leaf to them and the species' slab material
  (:mod:`scenes.leaf_material`) takes its thickness from them, so that both describe one leaf.

Other leaf sizes are not restatements of these: the tree generator's leaves
(:class:`scenes.trees.params.LeafParams`, 70 x 100 mm) are a tree's parameter, and the animation's
``AnimationParams.leaf_size`` (65 x 90 mm) is its stand-in torsion pivot, replaced by the tree's
measured mean leaf size (:class:`realtime.animation.hierarchy.AnimationData`) when left at its default.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_LEAF_SIZE_MM", "LeafDimensions", "LEAF_DIMENSIONS"]

#: (width, length) of the default leaf quad, mm
DEFAULT_LEAF_SIZE_MM = (80.0, 120.0)


@dataclass(frozen=True)
class LeafDimensions:
    """A procedural species' leaf: ``size_mm`` (width, length) of the texture square, ``lamina_mm`` the
    lamina thickness between the veins (Kusternig 2009, section 3.2: leaves are 0.1-0.5 mm thick)."""

    size_mm: tuple[float, float]
    lamina_mm: float


#: per procedural species (:data:`scenes.textures.LEAF_SPECIES`)
LEAF_DIMENSIONS = {
    "maple": LeafDimensions((90.0, 120.0), 0.16),
    "beech": LeafDimensions((75.0, 100.0), 0.14),
    "broadleaf": LeafDimensions((90.0, 120.0), 0.17),
}
