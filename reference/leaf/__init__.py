"""One leaf as a real volume in Mitsuba 3: a closed, displaced mesh with a dielectric boundary around
a homogeneous scattering medium (Kusternig 2009, section 3.5.2-3.5.3 after Habel et al. 2007: "a leaf
is assumed to consist of only one layer of homogeneous material"), path traced with ``volpath`` /
``volpathmis``. It is the ground truth the real-time HL2 leaf (:mod:`realtime.translucency.bake`) is
compared against: the thesis's own model, solved without the diffusion approximation and with the
veins, risps and thickness variation as *geometry* instead of a normal and a thickness map.

Code: :mod:`reference.leaf.mesh` (the NumPy heights and mesh), :mod:`reference.leaf.volume` (the
Mitsuba medium, boundary shapes, cameras and scene dictionary), :mod:`reference.leaf.render` (tiled
rendering and the boundary next-event estimator).

Frame and units
---------------
Millimetres, the leaf in the xy-plane centred at the origin: x along +u, y along +v (the image's
row 0, ``v = 1``, is at ``y = +length/2``), z along the front normal N. The texture square covers
``|x| <= width/2``, ``|y| <= length/2`` with ``(width, length) = textures.size_mm``
(:data:`DEFAULT_SIZE_MM` when the set does not know it).

Ray-offset bias, and why renders are tiled
------------------------------------------
Mitsuba 3.9.1 offsets every ray spawned at a surface by ``(1 + max_i |p_i|) 8.94e-5`` scene units
(research notes), whatever the unit: 0.09 um at the origin but 5 um at the tip of a 120 mm leaf, 3 %
of the 0.17 mm lamina. Each refraction into the leaf and each internal reflection then starts that
much inside, and the slab acts thinner. Measured with the flat-leaf reciprocity set-up of the tests
(broadleaf 510 nm transport coefficients, smooth faces; common random numbers, relative to the
measurement at the origin): ``max|p| = 4 / 8 / 16 / 30 / 55 mm`` gives total transmittance
``+0.6 / +1.2 / +2.6 / +5.0 / +9.1 %`` and reflectance ``-0.3 / -0.6 / -1.2 / -2.2 / -4.1 %``.
:func:`render_volume_leaf` therefore renders in tiles of about ``tile_mm`` (default
:data:`DEFAULT_TILE_MM` = 16 mm, i.e. ``max|p| <= 8 mm``: about +1.2 % T, -0.6 % R): for each tile the
mesh is moved so that the tile's centre is at the origin, and an orthographic camera covering just
that tile renders it (light spreads well under a millimetre sideways in a leaf, so paths stay near
the origin). ``tile_mm = 8`` halves the bias at about 3x the time; ``tile_mm = None`` renders the
whole square at once (fast, biased as above towards the leaf's tip).

Mesh construction (:func:`volume_leaf_mesh`)
--------------------------------------------
1. **Grid.** The texture square is cut into ``grid`` cells (default 256 x 256, a parameter; an int or
   ``(rows, columns)``). Every map is box-filtered onto the cells with exact area weights (a cell of a
   1024-texel map is the mean of its 4 x 4 texels; any ratio works).
2. **Outline.** A cell is *inside* when its box-filtered alpha is >= 0.5. Two inside cells that touch
   only at a corner (a 2 x 2 block ``[[1, 0], [0, 1]]``) would make a non-manifold edge; the outside
   cell of such a block with the larger alpha is filled until none is left (a handful along an outline).
3. **Heights.** Per inside cell the front height ``h_f`` (mm, along +N) and the back height ``h_b`` (mm,
   along -N) are the means over the cell's texels with alpha >= 0.5 (so that outline cells do not pick
   up the zero thickness outside the leaf). A grid corner takes the mean over its inside cells; the
   thickness ``h_f + h_b`` of a corner is kept >= :data:`MIN_THICKNESS_MM` (symmetrically).
   Where the heights come from (``heights=``):

   * a procedural set (:func:`scenes.textures.generate_leaf_textures`, recognised by the
     :class:`scenes.textures.ProceduralLeaf` it carries *and* by :func:`scenes.textures.leaf_geometry`
     reproducing its thickness map to 1e-5 mm): that geometry's exact ``front_height`` /
     ``back_height`` (their sum is the thickness map);
   * any other set: ``h_f`` integrated from the front normal map in least squares (Frankot &
     Chellappa 1988, with the central differences :func:`scenes.textures.normals_from_height` uses;
     mean 0 over the leaf) and ``h_b = thickness - h_f`` (the thickness map is kept exactly);
   * ``heights="symmetric"``: ``h_f = h_b = thickness / 2`` (a flat mid-plane);
   * a :class:`scenes.textures.LeafGeometry` or a ``(front_height, back_height)`` pair (mm, H x W).

4. **Triangles.** Per inside cell two front triangles at ``z = +h_f`` and two back triangles at
   ``z = -h_b`` (the diagonal from the cell's top-left to its bottom-right corner); per edge between
   an inside and an outside cell (or the border of the grid) a vertical wall quad from the back
   corner to the front corner. Front, back and wall faces are wound counter-clockwise seen from
   outside, so geometric normals point outward (Mitsuba enters a medium by the sign of
   ``dot(d, n_geometric)``). Every edge is shared by exactly two triangles (watertight by
   construction; tested). Front and back vertices carry area-weighted smooth normals of their surface;
   wall vertices are separate, with the wall's flat normal (shading only; the medium test uses the
   geometric normal). UVs are the texture coordinates of the vertex's (x, y).

At the default 256 x 256 cells a 90 x 120 mm leaf has 0.35 x 0.47 mm cells (122 k triangles for the
broadleaf): the primary veins (Gaussian cross-sections of sigma 0.75 -> 0.18 mm, up to 0.25 mm
thicker) and the camber are resolved relief; the secondaries (sigma 0.3 -> 0.1 mm, 0.08 mm) are
relief near their base and smoothed towards their tips; the tertiary veins (sigma 0.12 mm) and the
0.5 mm-correlated risps (a few um) are mostly averaged into the cell heights. ``grid = 512`` or
``grid = textures.resolution`` (every texel a cell: 2 M triangles at 1024^2 for the broadleaf)
keeps them all.

Boundary and medium (:func:`volume_leaf_shapes`)
-----------------------------------------------
* The front face: ``roughdielectric`` (Beckmann, ``alpha = material.roughness``: the thesis's
  Cook-Torrance m and Mitsuba's Beckmann alpha are the same RMS slope), ``int_ior = material.ior``,
  ``ext_ior = 1``; ``front_roughness = 0`` gives a smooth ``dielectric``.
* The back face and the walls: the same, with ``back_roughness`` (default: the front's). **Why rough
  on the back too:** the sun is a directional (delta) emitter, and a delta light cannot be reached
  through a *smooth* dielectric by a path tracer (shadow rays stop at the dielectric, and a sampled
  refraction never hits a delta direction), so a leaf lit on a smooth face renders black. The
  material's slab model has two smooth faces; ``front_roughness = back_roughness = 0`` reproduces it
  for environment lighting (the slab test), and :func:`render_volume_leaf` refuses a smooth face on
  the sun's side.
* The interior: ``homogeneous``, ``sigma_t = sigma_a + sigma_s`` and ``albedo = sigma_s / sigma_t`` per
  RGB channel in 1/mm (mm units; Mitsuba takes RGB values in [0, 1], so ``sigma_t`` is given as
  ``sigma_t / max(sigma_t)`` with ``scale = max(sigma_t)``), ``hg`` phase with ``material.phase_g(model)``
  (isotropic at g = 0). The coefficients are ``material.coefficients(mode, model="transport")`` by
  default: the set fitted to the PROSPECT targets with *exact* transport (adding-doubling) in a
  forward-peaked medium (HG g = 0.9), the one a path tracer must use (:mod:`scenes.leaf_material`);
  ``model="transport-isotropic"`` is the same fit with g = 0 (the ablation: a leaf you can see the sun
  through), ``model="multipole"`` the HL2 bake's diffusion fit (which path traced transmits about
  twice the target in green).
* Integrator: ``volpathmis`` when sigma_t differs between channels (research notes: spectral MIS
  for chromatic media), ``volpath`` for a grey medium (``mode="510nm"``); ``max_depth = -1`` (Russian
  roulette keeps it unbiased).

The front and back are two Mitsuba shapes (the front faces; the back faces plus the walls) with one
shared interior medium: together they are the closed surface, and a ray crossing either enters or
leaves the same medium.

Pigment and albedo maps: not used (the decision, in one place)
--------------------------------------------------------------
The reference volume is **homogeneous**: the albedo and translucency colour maps of the texture set do
not enter it; only the alpha mask (the outline) and the geometry (thickness, front/back heights)
do. So the reference image shows the spatial variation that *transport* produces -- thicker veins
transmitting less, risps and grooves changing the incidence angle, Fresnel and self-shadowing --
and no texel colour variation beyond that. Reasons:

* It is the thesis's model: one layer of homogeneous material (section 3.5.3), with "changing
  reflectance properties ... handled by the average translucency colour map" (3.5.2) as a *tint of
  the result* (3.5.4: the 510 nm bake "modulating it with the colour values stored in the
  translucency map"), i.e. a texture-space multiplication and not part of the transport. A
  heterogeneous ``gridvolume`` built from that map would be a model the real-time side does not
  have, and the comparison would no longer isolate the HL2/multipole approximation.
* The maps are not independent of the geometry: the procedural translucency already carries the
  veins' thickness attenuation (``exp(-2.5/mm * extra thickness)``, :mod:`scenes.textures`) that the
  volume reproduces from its thickness; modulating sigma_a by the map would count it twice.
* Inverting a texel's (albedo, translucency) into (sigma_a, sigma_s) is ill-posed for one homogeneous
  slab: it has the same reflectance from both sides, the maps have a front and a back albedo.

Consequence for the leaf error report: compare with the *untinted* per-channel bake
(``bake_hl2(mode="rgb")``, no translucency tint), or divide the tint out; the tint itself is a texture,
not a transport error.

Unscattered light: why the reference medium is forward-peaked
------------------------------------------------------------
Fitted with an isotropic phase function (``model="transport-isotropic"``), the lamina is only 2.6
optical depths thick in green: ``exp(-sigma_t d) = exp(-15.1 / mm * 0.17 mm) = 7.6 %`` of the 10.75 %
total green transmittance is *ballistic* (71 %; red 97 %), and behind rough faces it leaves as a
forward lobe around the refracted sun direction -- a leaf you could see the sun through. Measured
here with that medium (flat 0.17 mm leaf, camera along the normal, green, per unit irradiance): sun
straight behind ~0.55 /sr against ``T / pi = 0.034``. No real leaf does that: measured leaf
transmission is close to Lambertian (:mod:`scenes.leaf_material`, sources). The default transport
medium (HG g = 0.9, sigma_s ~ 93 /mm, optical depth 16) fits the same targets with an unscattered part
below 1e-6 of T in green and below 5e-4 in every channel; its slab BTDF stays within +-25 % of its
mean over view zenith 0-60 degrees (:func:`reference.slab.slab_btdf`, tests/test_slab.py).

Rendering (:func:`render_volume_leaf`)
--------------------------------------
An ``orthographic`` camera covering the texture square exactly (``width x height`` pixels: one texel per
pixel at the texture's resolution; rendered in tiles, see "Ray-offset bias"), 10 mm in front of
(``"orthographic-front"``, looking along -z) or behind (``"orthographic-back"``, looking along +z) the leaf; a ``directional`` sun of unit
irradiance (W/m^2 on a plane normal to it) arriving *from* ``sun_direction`` (leaf frame, pointing
towards the sun; ``z > 0`` lights the front); no sky (optionally a ``constant`` background radiance).
Each pixel is the radiance leaving the leaf along the camera axis per unit sun irradiance, in 1/sr:
reflected when sun and camera are on the same side, transmitted otherwise -- the quantity the HL2
map reconstructs (``E_sun max(l_z, 0) sum_i w_i c_i``, :mod:`realtime.translucency.hl2`). Images are in
texture layout for both cameras (row 0 = ``v = 1``, column 0 = ``u = 0``; the back view is mirrored
back into texture space unless ``texture_layout=False``). ``variance`` is the variance of each pixel's
mean, estimated from ``batches`` independent renders (default 16; not the ``moment`` integrator: in
3.9.1 it stores the nested integrator's channels and second moments as XYZ, from which RGB second
moments cannot be recovered).

References
----------
* Kusternig 2009, *Real-Time Rendering of Dynamic Vegetation*, sections 3.3.3, 3.5.2-3.5.4.
* Habel, Kusternig, Wimmer 2007, "Physically Based Real-Time Translucency for Leaves", EGSR.
* Frankot, Chellappa 1988, "A method for enforcing integrability in shape from shading algorithms",
  IEEE PAMI 10(4).
* Walter, Marschner, Li, Torrance 2007, "Microfacet models for refraction through rough surfaces", EGSR
  (Mitsuba's ``roughdielectric``).
"""

from reference.leaf.mesh import (DEFAULT_GRID, DEFAULT_SIZE_MM, MIN_THICKNESS_MM, height_from_normals, leaf_size_mm,
                                 volume_leaf_heights, volume_leaf_mesh)
from reference.leaf.render import DEFAULT_TILE_MM, ESTIMATORS, render_volume_leaf
from reference.leaf.volume import (CAMERAS, render_volume_leaf_scene_dict, volume_integrator, volume_leaf_medium,
                                   volume_leaf_shapes)

__all__ = ["volume_leaf_mesh", "volume_leaf_heights", "volume_leaf_shapes", "volume_leaf_medium",
           "render_volume_leaf", "render_volume_leaf_scene_dict", "volume_integrator", "height_from_normals",
           "leaf_size_mm",
           "DEFAULT_GRID", "DEFAULT_SIZE_MM", "DEFAULT_TILE_MM", "MIN_THICKNESS_MM", "CAMERAS", "ESTIMATORS"]
