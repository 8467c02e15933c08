"""Leaf texture sets: procedural and deterministic from a seed, or loaded from files.

A set holds what the thesis acquires per leaf (Kusternig 2009, section 3.2, Fig. 3.3/3.4): for each
side of the leaf (front = adaxial, the side the quad's normal points to; back = abaxial) an albedo
map with alpha, a tangent-space normal map and a translucency colour map, plus one thickness map
shared by both sides.

Maps (attributes of :class:`LeafTextureSet`)
--------------------------------------------
* ``albedo`` / ``back_albedo``: H x W x 4, linear diffuse reflectance RGB in [0, 1] plus the alpha
  mask (1 = leaf). The alpha channel is the leaf's silhouette and is the same on both sides.
* ``normal`` / ``back_normal``: H x W x 3, tangent-space unit normals stored as raw signed components
  (not remapped to [0, 1]). Front: x along +u, y along +v, z out of the front side (the quad's
  normal N). Back: x along +u, y along +v (the very same texture axes: the back face of the quad uses
  the same UVs and nothing is mirrored), z out of the *back* side (-N). A renderer shading the back
  face therefore uses ``n_world = x T + y B - z N`` with the front's tangent T and bitangent B.
* ``translucency`` / ``back_translucency``: H x W x 3, diffuse transmittance colour in [0, 1] (what
  the back-lit photograph of section 3.2.1 measures), for light leaving the front / the back side.
  Per texel, ``albedo + translucency <= 1`` on either side (no energy is created).
* ``thickness``: H x W, millimetres, 0 where alpha is 0.

``albedo``, ``normal`` and ``translucency`` are the FRONT side (the names of generator version 1);
:meth:`LeafTextureSet.side` returns either side as a :class:`LeafSide`.

Storage convention: arrays are images, row 0 at the top. Texture coordinate v grows upward, so
``v = 1`` is row 0 and ``v = 0`` the last row; the leaf's petiole sits at ``(u, v) = (0.5, 0)``, the
bottom middle of the image. Renderers flip rows when uploading (see :func:`uv_rows`).

Files
-----
A photographed or scanned set dropped into a folder, read by :func:`load_leaf_textures` and written by
:func:`save_leaf_textures`:

Required (the front side and the shared thickness):

* ``albedo.exr`` (RGBA, linear) or ``albedo.png`` (sRGB colour, linear alpha); RGB only means alpha = 1.
* ``normal.exr``: RGB = the signed x, y, z of the front normal.
* ``translucency.exr`` (RGB, linear) or ``translucency.png`` (sRGB).
* ``thickness.exr``: channel Y, millimetres.

Optional (the back side, same (u, v) texture space as the front, nothing mirrored):

* ``back_albedo.exr`` or ``back_albedo.png``: RGB; an alpha channel in it is ignored (the front's
  alpha is the silhouette of both sides).
* ``back_normal.exr``: RGB = the signed x, y, z of the back normal (axes above).
* ``back_translucency.exr`` or ``back_translucency.png``.

Every back file is optional: when one is missing, that back map is a copy of the front map (the
set then behaves as the two-sided single-map set of generator version 1). All maps must have the same
size; a NaN or infinite texel, an albedo or translucency outside [0, 1], a normal that is not unit
length, or ``albedo + translucency > 1`` is a :class:`~scenes.errors.CanopyError` naming the file.
``preview_*.png`` files are written for looking at and never read.

Procedural sets
---------------
:func:`generate_leaf_textures` makes one of :data:`LEAF_SPECIES`:

* ``maple``: a broad, five-lobed (palmate) leaf, Acer platanoides-like: five primary veins radiating
  from the top of the petiole, secondary veins towards the lobe margins, a reticulate network of
  tertiary and finer veins.
* ``beech``: an elongated ovate leaf, Fagus sylvatica-like: a midrib with 8 pairs of straight,
  parallel (pinnate) secondary veins, each ending in a small marginal tooth.
* ``broadleaf``: the generic ovate leaf of generator version 1 (same outline and vein layout:
  midrib and 7 pairs of lateral veins at 45 degrees), kept as a species of its own because it is the
  default of the ``leaf`` scene and of the tree definitions; it now has a back side and fine veins.

The generator builds the leaf's geometry in millimetres: the texture square is mapped onto the
species' nominal quad of ``size_mm = (width, length)`` (:data:`LEAF_SPECIES_SIZE_MM`; 3:4 like the
project's leaf quads), so one texel is ``width / W`` mm along u and ``length / H`` mm along v. The
front surface height ``H_front`` (mm, along +N) and the back surface height ``H_back`` (mm, along
-N, outward from the back) satisfy ``H_front + H_back = thickness``: veins are grooves on the front
and ridges on the back, thicker than the lamina. Normals are the exact geometric normals of these
height fields (section 3.2.2 derives them from the scanned surfaces), with no exaggeration:

    n = normalize(-dH/dx, -dH/dy, 1),   dH/dx = (H[r, c+1] - H[r, c-1]) / (2 * du_mm),
                                        dH/dy = (H[r-1, c] - H[r+1, c]) / (2 * dv_mm)

i.e. a height difference per texel is divided by the texel pitch: the height-to-normal scale is
``1 / du_mm`` texel/mm along u and ``1 / dv_mm`` along v (one-sided differences at the image border).
For maple and broadleaf at 1024 x 1024 (90 x 120 mm) that is 11.4 texel/mm along u and 8.5 along v;
for beech (75 x 100 mm) 13.7 and 10.2. :func:`leaf_geometry` returns these height fields, the vein
strength and mask and the texel size (for tests, parallax or thickness-based translucency).

Magnitudes: lamina 0.14-0.17 mm thick; primary veins add up to 0.2-0.25 mm (clipped to 0.4 mm),
secondaries ~0.08 mm, the reticulate tertiary and finer veins 0.03 / 0.012 mm, and "risps" (fine
Gaussian noise, ~0.5 mm correlation) a few micrometres; the front is sunk by half the extra vein
thickness, the rest protrudes on the back. Vein profiles narrower than the texel grid are widened to
a 0.5-texel Gaussian with their cross-section area kept, as a down-sampled scan would be. Colours:
front lamina green reflectance ~0.11, back (paler, lower-contrast spongy mesophyll) ~0.17, veins
lighter on both sides; green diffuse transmittance ~0.11 in the lamina, attenuated as
``exp(-2.5 / mm * extra thickness)`` on the veins; the back translucency equals the front's
(reciprocity). The layout (outline, veins) depends on (seed, species) only; the fine noise also on
the resolution.
"""

from __future__ import annotations

from scenes.procedural import normals_from_height
from scenes.textures.files import load_leaf_textures, save_leaf_textures, texture_set_for
from scenes.textures.generate import GENERATOR_VERSION, LeafGeometry, generate_leaf_textures, leaf_geometry
from scenes.textures.species import LEAF_SPECIES, LEAF_SPECIES_SIZE_MM
from scenes.textures.texture_set import LeafSide, LeafTextureSet, ProceduralLeaf, uv_rows

__all__ = ["LeafTextureSet", "LeafSide", "ProceduralLeaf", "LeafGeometry", "generate_leaf_textures", "leaf_geometry",
           "load_leaf_textures", "save_leaf_textures", "texture_set_for", "uv_rows", "LEAF_SPECIES",
           "LEAF_SPECIES_SIZE_MM", "GENERATOR_VERSION", "normals_from_height"]
