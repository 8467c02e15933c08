"""One leaf as a real volume in Mitsuba 3: a closed, displaced mesh with a dielectric boundary around
a homogeneous scattering medium (Kusternig 2009, section 3.5.2-3.5.3 after Habel et al. 2007: "a leaf
is assumed to consist of only one layer of homogeneous material"), path traced with ``volpath`` /
``volpathmis``. It is the ground truth the real-time HL2 leaf (:mod:`realtime.translucency.bake`) is
compared against: the thesis's own model, solved without the diffusion approximation and with the
veins, risps and thickness variation as *geometry* instead of a normal and a thickness map.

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

   * a procedural set (:func:`scenes.textures.generate_leaf_textures`, recognised by its name
     ``species-sSEED-rRES`` *and* by :func:`scenes.textures.leaf_geometry` reproducing its thickness
     map to 1e-5 mm): that geometry's exact ``front_height`` / ``back_height`` (their sum is the
     thickness map);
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

from __future__ import annotations

import re

import numpy as np

from scenes.errors import CanopyError
from scenes.leaf_material import LeafMaterial, leaf_material
from scenes.mesh import Mesh
from scenes.scene import LeafQuad
from scenes.textures import LeafGeometry, LeafTextureSet, leaf_geometry

__all__ = ["volume_leaf_mesh", "volume_leaf_heights", "volume_leaf_shapes", "volume_leaf_medium",
           "render_volume_leaf", "render_volume_leaf_scene_dict", "volume_integrator", "height_from_normals",
           "leaf_size_mm",
           "DEFAULT_GRID", "DEFAULT_SIZE_MM", "DEFAULT_TILE_MM", "MIN_THICKNESS_MM", "CAMERAS", "ESTIMATORS"]

DEFAULT_GRID = 256
#: (width, length) used when a texture set does not know its size (a loaded set): the default leaf
#: quad of :class:`scenes.scene.LeafQuad`, as the HL2 bake (``realtime.translucency.bake.texel_size_mm``)
DEFAULT_SIZE_MM = (1000.0 * LeafQuad().width, 1000.0 * LeafQuad().length)
#: the thinnest the volume gets at a grid corner (mm): far above the ray-offset epsilon (<= 6 um)
MIN_THICKNESS_MM = 0.02
CAMERAS = ("orthographic-front", "orthographic-back")
#: path-tracing estimators of :func:`render_volume_leaf`
ESTIMATORS = ("volpath", "boundary-nee")
#: tile size of :func:`render_volume_leaf` (mm): every tile is rendered moved to the origin, so the
#: ray-offset epsilon stays <= (1 + 8 mm) 8.94e-5 = 0.8 um (module docstring, "Ray-offset bias")
DEFAULT_TILE_MM = 16.0
_CAMERA_DISTANCE_MM = 10.0
_PROCEDURAL_NAME = re.compile(r"^(?P<species>[a-z]+)-s(?P<seed>\d+)-r(?P<res>\d+)$")


# ----------------------------------------------------------------------------------------------------
# heights


def leaf_size_mm(textures: LeafTextureSet) -> tuple[float, float]:
    """``textures.size_mm`` or :data:`DEFAULT_SIZE_MM`."""
    size = getattr(textures, "size_mm", None)
    if size is None:
        return DEFAULT_SIZE_MM
    w, h = (float(x) for x in size)
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise CanopyError(f"texture set '{textures.name}': size_mm = {size} must be two positive millimetre values")
    return w, h


def height_from_normals(normal: np.ndarray, texel_mm: tuple[float, float],
                        weight: np.ndarray | None = None) -> np.ndarray:
    """Height (mm, H x W) whose central-difference normals best match ``normal`` (H x W x 3, tangent
    space: x = +u = columns, y = +v = up the image) in least squares (Frankot & Chellappa 1988, solved
    in Fourier space with the central-difference operator, slopes padded flat by a quarter of the size
    so the periodic solve does not wrap round). Mean 0 over ``weight > 0`` (all texels if None)."""
    n = np.asarray(normal, dtype=np.float64)
    du, dv = float(texel_mm[0]), float(texel_mm[1])
    nz = np.maximum(n[..., 2], 1e-3)
    p = -n[..., 0] / nz  # dH/dx
    q = -n[..., 1] / nz  # dH/dy (y up = rows decreasing)
    h, w = p.shape
    ph, pw = max(h // 4, 1), max(w // 4, 1)
    p = np.pad(p, ((ph, ph), (pw, pw)))
    q = np.pad(q, ((ph, ph), (pw, pw)))
    H, W = p.shape
    Dx = 1j * np.sin(2.0 * np.pi * np.fft.fftfreq(W))[None, :] / du
    Dy = -1j * np.sin(2.0 * np.pi * np.fft.fftfreq(H))[:, None] / dv
    denom = np.abs(Dx) ** 2 + np.abs(Dy) ** 2
    num = np.conj(Dx) * np.fft.fft2(p) + np.conj(Dy) * np.fft.fft2(q)
    ok = denom > 1e-12
    height = np.real(np.fft.ifft2(np.where(ok, num / np.where(ok, denom, 1.0), 0.0)))[ph:ph + h, pw:pw + w]
    sel = np.ones_like(height, bool) if weight is None else np.asarray(weight) > 0
    return height - (height[sel].mean() if sel.any() else height.mean())


def _procedural_geometry(textures: LeafTextureSet) -> LeafGeometry | None:
    """The exact :class:`LeafGeometry` of a procedural set, or None when ``textures`` is not one."""
    m = _PROCEDURAL_NAME.match(getattr(textures, "name", "") or "")
    if m is None:
        return None
    species, seed, res = m["species"], int(m["seed"]), int(m["res"])
    if res != textures.resolution[0] or res != textures.resolution[1]:
        return None
    try:
        geo = leaf_geometry(seed=seed, resolution=res, species=species)
    except CanopyError:
        return None
    if geo.thickness.shape != textures.thickness.shape or not np.allclose(geo.thickness, textures.thickness,
                                                                          atol=1e-5, rtol=0.0):
        return None
    return geo


def volume_leaf_heights(textures: LeafTextureSet, heights="auto") -> tuple[np.ndarray, np.ndarray, str]:
    """``(front_height, back_height, source)`` in mm (H x W, float64): the surfaces of the volume at
    texture resolution (module docstring, "Heights"); ``source`` says which rule gave them
    (``"procedural"``, ``"normal map"``, ``"symmetric"``, ``"given"``)."""
    thick = np.asarray(textures.thickness, dtype=np.float64)
    if isinstance(heights, LeafGeometry):
        f, b, source = heights.front_height, heights.back_height, "given"
    elif isinstance(heights, (tuple, list)) and len(heights) == 2:
        f, b, source = heights[0], heights[1], "given"
    elif heights == "symmetric":
        f, b, source = 0.5 * thick, 0.5 * thick, "symmetric"
    elif heights in ("auto", "normal map"):
        geo = _procedural_geometry(textures) if heights == "auto" else None
        if geo is not None:
            f, b, source = geo.front_height, geo.back_height, "procedural"
        else:
            w, length = leaf_size_mm(textures)
            rows, cols = textures.resolution
            f = height_from_normals(textures.normal, (w / cols, length / rows), weight=textures.alpha >= 0.5)
            b, source = thick - f, "normal map"
    else:
        raise CanopyError(f"volume leaf heights={heights!r} is unknown; use 'auto', 'normal map', 'symmetric', "
                          f"a LeafGeometry or a (front_height, back_height) pair in mm")
    f = np.asarray(f, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if f.shape != thick.shape or b.shape != thick.shape:
        raise CanopyError(f"volume leaf heights: shapes {f.shape} / {b.shape} differ from the thickness map's "
                          f"{thick.shape}; give H x W arrays in mm")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(b))):
        raise CanopyError("volume leaf heights hold NaN or infinite values; give finite millimetres")
    return f, b, source


# ----------------------------------------------------------------------------------------------------
# mesh


def _grid_shape(grid) -> tuple[int, int]:
    if np.ndim(grid) == 0:
        rows = cols = int(grid)
    else:
        rows, cols = (int(x) for x in grid)
    if rows < 1 or cols < 1 or rows > 8192 or cols > 8192:
        raise CanopyError(f"volume leaf grid {grid!r} must be 1..8192 cells per side (default {DEFAULT_GRID})")
    return rows, cols


def _box_matrix(n_src: int, n_dst: int) -> np.ndarray:
    """(n_dst, n_src) area weights: destination cell i averages the source interval it covers."""
    edges_dst = np.arange(n_dst + 1) * (n_src / n_dst)
    lo = np.maximum(edges_dst[:-1, None], np.arange(n_src)[None, :])
    hi = np.minimum(edges_dst[1:, None], np.arange(n_src)[None, :] + 1.0)
    return np.clip(hi - lo, 0.0, None) / (n_src / n_dst)


def _fill_diagonals(inside: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Fill cells until no 2 x 2 block is a bare diagonal pair (non-manifold corner)."""
    inside = inside.copy()
    while True:
        a, b = inside[:-1, :-1], inside[:-1, 1:]
        c, d = inside[1:, :-1], inside[1:, 1:]
        diag1 = a & d & ~b & ~c  # [[1, 0], [0, 1]]
        diag2 = b & c & ~a & ~d  # [[0, 1], [1, 0]]
        if not (diag1.any() or diag2.any()):
            return inside
        for i, j in np.argwhere(diag1):
            if not (inside[i, j] and inside[i + 1, j + 1] and not inside[i, j + 1] and not inside[i + 1, j]):
                continue
            if alpha[i, j + 1] >= alpha[i + 1, j]:
                inside[i, j + 1] = True
            else:
                inside[i + 1, j] = True
        for i, j in np.argwhere(diag2):
            if not (inside[i, j + 1] and inside[i + 1, j] and not inside[i, j] and not inside[i + 1, j + 1]):
                continue
            if alpha[i, j] >= alpha[i + 1, j + 1]:
                inside[i, j] = True
            else:
                inside[i + 1, j + 1] = True


def _vertex_normals(positions: np.ndarray, tris: np.ndarray) -> np.ndarray:
    p = positions.astype(np.float64)
    face = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])  # area-weighted
    n = np.zeros_like(p)
    for k in range(3):
        np.add.at(n, tris[:, k], face)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def volume_leaf_mesh(textures: LeafTextureSet, *, grid=DEFAULT_GRID, heights="auto",
                     alpha_threshold: float = 0.5, name: str | None = None) -> Mesh:
    """The leaf as a closed, outward-oriented triangle mesh in millimetres (module docstring, "Mesh
    construction"). ``grid``: cells per side (int) or ``(rows, columns)``; ``heights``: see
    :func:`volume_leaf_heights`. The mesh's ``normals`` are outward shading normals."""
    rows, cols = _grid_shape(grid)
    width, length = leaf_size_mm(textures)
    alpha = np.asarray(textures.alpha, dtype=np.float64)
    H, W = alpha.shape
    front, back, _ = volume_leaf_heights(textures, heights)
    Ry, Rx = _box_matrix(H, rows), _box_matrix(W, cols)

    def box(a):
        return Ry @ a @ Rx.T

    cell_alpha = box(alpha)
    mask = (alpha >= alpha_threshold).astype(np.float64)
    wsum = box(mask)
    inside = cell_alpha >= alpha_threshold
    if not inside.any():
        raise CanopyError(f"texture set '{textures.name}': no cell of the {rows}x{cols} grid has alpha >= "
                          f"{alpha_threshold}; the leaf is empty (check the alpha mask)")
    inside = _fill_diagonals(inside, cell_alpha)
    safe = np.where(wsum > 0, wsum, 1.0)
    cf = np.where(wsum > 0, box(front * mask) / safe, box(front))
    cb = np.where(wsum > 0, box(back * mask) / safe, box(back))

    # corners: the mean over the adjacent inside cells
    ins = inside.astype(np.float64)
    pad = lambda a: np.pad(a, 1)  # noqa: E731
    cnt = np.zeros((rows + 1, cols + 1))
    sf = np.zeros_like(cnt)
    sb = np.zeros_like(cnt)
    pi, pf, pb = pad(ins), pad(cf * ins), pad(cb * ins)
    for di in (0, 1):
        for dj in (0, 1):
            sl = (slice(di, di + rows + 1), slice(dj, dj + cols + 1))
            cnt += pi[sl]
            sf += pf[sl]
            sb += pb[sl]
    used = cnt > 0
    kf = np.where(used, sf / np.maximum(cnt, 1), 0.0)
    kb = np.where(used, sb / np.maximum(cnt, 1), 0.0)
    short = np.maximum(MIN_THICKNESS_MM - (kf + kb), 0.0)
    kf += 0.5 * short
    kb += 0.5 * short

    # corner (i, j): x = -w/2 + j cw, y = +l/2 - i ch
    ii, jj = np.nonzero(used)
    vid = -np.ones((rows + 1, cols + 1), np.int64)
    vid[ii, jj] = np.arange(ii.size)
    cx = -0.5 * width + jj * (width / cols)
    cy = 0.5 * length - ii * (length / rows)
    uv = np.stack([jj / cols, 1.0 - ii / rows], axis=1)
    top = np.stack([cx, cy, kf[ii, jj]], axis=1)
    bot = np.stack([cx, cy, -kb[ii, jj]], axis=1)
    nv = ii.size

    ci, cj = np.nonzero(inside)
    a, b = vid[ci, cj], vid[ci + 1, cj]            # top-left, bottom-left
    c, d = vid[ci + 1, cj + 1], vid[ci, cj + 1]    # bottom-right, top-right
    tri_top = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    tri_bot = np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]) + nv

    # boundary edges P -> Q, counter-clockwise round each inside cell (seen from +z)
    pin = np.pad(inside, 1)
    sides = (((0, -1), (0, 0), (1, 0)),    # left neighbour: top-left -> bottom-left
             ((1, 0), (1, 0), (1, 1)),     # bottom: bottom-left -> bottom-right
             ((0, 1), (1, 1), (0, 1)),     # right: bottom-right -> top-right
             ((-1, 0), (0, 1), (0, 0)))    # top: top-right -> top-left
    P, Q = [], []
    for (ni, nj), (pi_, pj), (qi, qj) in sides:
        out = ~pin[ci + 1 + ni, cj + 1 + nj]
        P.append(vid[ci[out] + pi_, cj[out] + pj])
        Q.append(vid[ci[out] + qi, cj[out] + qj])
    P, Q = np.concatenate(P), np.concatenate(Q)
    # wall quad: Pb, Qb, Qt, Pt with its own 4 vertices (flat normal)
    wall_pos = np.stack([bot[P], bot[Q], top[Q], top[P]], axis=1).reshape(-1, 3)
    wall_uv = np.stack([uv[P], uv[Q], uv[Q], uv[P]], axis=1).reshape(-1, 2)
    edge = top[Q, :2] - top[P, :2]
    wn = np.stack([edge[:, 1], -edge[:, 0], np.zeros(len(P))], axis=1)
    wn /= np.linalg.norm(wn, axis=1, keepdims=True)
    wall_nrm = np.repeat(wn, 4, axis=0)
    base = 2 * nv + 4 * np.arange(len(P))
    tri_wall = np.concatenate([np.stack([base, base + 1, base + 2], 1), np.stack([base, base + 2, base + 3], 1)])

    positions = np.concatenate([top, bot, wall_pos])
    n_top = _vertex_normals(np.concatenate([top, bot]), tri_top)[:nv]
    n_bot = _vertex_normals(np.concatenate([top, bot]), tri_bot)[nv:]
    normals = np.concatenate([n_top, n_bot, wall_nrm])
    uvs = np.concatenate([uv, uv, wall_uv])
    indices = np.concatenate([tri_top, tri_bot, tri_wall])
    return Mesh(positions=positions, normals=normals, uvs=uvs, indices=indices,
                name=name or f"{textures.name}/volume").validate()


def _front_faces(mesh: Mesh) -> np.ndarray:
    """Boolean per triangle: a front face (geometric normal z > 0). Back faces have z < 0 and the
    vertical walls z = 0 exactly (their corners share x, y)."""
    p = mesh.positions.astype(np.float64)
    t = mesh.indices
    nz = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])[:, 2]
    return nz > 0


# ----------------------------------------------------------------------------------------------------
# Mitsuba


def _material(material) -> LeafMaterial:
    if isinstance(material, LeafMaterial):
        return material
    if isinstance(material, str):
        return leaf_material(material)
    raise CanopyError(f"volume leaf material {material!r}: give a scenes.leaf_material.LeafMaterial or a species name")


def _sigma(material: LeafMaterial, mode: str, model: str) -> tuple[np.ndarray, np.ndarray]:
    sa, ss = material.coefficients(mode, model=model)
    sa = np.broadcast_to(np.asarray(sa, np.float64), (3,)).copy()
    ss = np.broadcast_to(np.asarray(ss, np.float64), (3,)).copy()
    return sa, ss


def _chromatic(material: LeafMaterial, mode: str, model: str) -> bool:
    sa, ss = _sigma(material, mode, model)
    st = sa + ss
    return bool(np.ptp(st) > 1e-9 * max(float(st.max()), 1e-30))


def volume_leaf_medium(material, *, mode: str = "rgb", model: str = "transport"):
    """The interior ``homogeneous`` medium (loaded ``mi.Medium``): per-channel sigma_t and albedo from
    ``material.coefficients(mode, model)`` in 1/mm, ``hg`` phase with ``material.phase_g(model)``."""
    import mitsuba as mi

    mat = _material(material)
    sa, ss = _sigma(mat, mode, model)
    st = sa + ss
    albedo = np.where(st > 0, ss / np.where(st > 0, st, 1.0), 0.0)
    g = mat.phase_g(model)
    # an RGB value must lie in [0, 1] (Mitsuba reads it as a reflectance): sigma_t / max * scale
    scale = float(max(st.max(), 1e-12))
    return mi.load_dict({
        "type": "homogeneous",
        "sigma_t": {"type": "rgb", "value": [float(max(x, 1e-12 * scale) / scale) for x in st]},
        "albedo": {"type": "rgb", "value": [float(x) for x in albedo]},
        "scale": scale,
        "phase": {"type": "hg", "g": g} if g != 0.0 else {"type": "isotropic"},
    })


def _boundary_bsdf(ior: float, roughness: float) -> dict:
    from reference.slab import face_bsdf

    if roughness < 0:
        raise CanopyError(f"volume leaf roughness {roughness} must be >= 0 (Beckmann RMS slope)")
    return face_bsdf(ior, roughness)


def _mi_mesh(name: str, positions, normals, uvs, faces, bsdf, medium):
    import mitsuba as mi

    props = mi.Properties()
    props["bsdf"] = bsdf
    props["interior"] = medium
    m = mi.Mesh(name, int(positions.shape[0]), int(faces.shape[0]), props=props, has_vertex_normals=True,
                has_vertex_texcoords=True)
    params = mi.traverse(m)
    for key, values in (("vertex_positions", positions), ("vertex_normals", normals),
                        ("vertex_texcoords", uvs), ("faces", faces)):
        params[key] = type(params[key])(np.ascontiguousarray(values).ravel())
    params.update()
    return m


def _split(mesh: Mesh):
    """(front sub-mesh, back + walls sub-mesh) as (positions, normals, uvs, faces) tuples."""
    is_front = _front_faces(mesh)
    out = []
    for tris in (mesh.indices[is_front], mesh.indices[~is_front]):
        keep, inv = np.unique(tris.ravel(), return_inverse=True)
        out.append((mesh.positions[keep], mesh.normals[keep], mesh.uvs[keep],
                    inv.reshape(-1, 3).astype(np.uint32)))
    return out


def volume_leaf_shapes(textures: LeafTextureSet, material, *, grid=DEFAULT_GRID, heights="auto",
                       mode: str = "rgb", model: str = "transport", front_roughness: float | None = None,
                       back_roughness: float | None = None, mesh: Mesh | None = None) -> dict:
    """Mitsuba scene-dictionary entries of the volume leaf: ``{"leaf_front": mi.Mesh, "leaf_back":
    mi.Mesh}``, the front faces and the back faces plus walls, each with its dielectric BSDF and both
    with one shared interior medium (module docstring). ``front_roughness`` defaults to
    ``material.roughness``, ``back_roughness`` to the front's; 0 means a smooth ``dielectric``.
    ``mesh``: a prebuilt :func:`volume_leaf_mesh` (else built from ``textures``)."""
    import mitsuba as mi

    mat = _material(material)
    fr = float(mat.roughness if front_roughness is None else front_roughness)
    br = float(fr if back_roughness is None else back_roughness)
    if mesh is None:
        mesh = volume_leaf_mesh(textures, grid=grid, heights=heights)
    medium = volume_leaf_medium(mat, mode=mode, model=model)
    (fp, fn, fu, ff), (bp, bn, bu, bf) = _split(mesh)
    return {
        "leaf_front": _mi_mesh(f"{mesh.name}/front", fp, fn, fu, ff, mi.load_dict(_boundary_bsdf(mat.ior, fr)), medium),
        "leaf_back": _mi_mesh(f"{mesh.name}/back", bp, bn, bu, bf, mi.load_dict(_boundary_bsdf(mat.ior, br)), medium),
    }


def volume_integrator(material, *, mode: str = "rgb", model: str = "transport", max_depth: int = -1) -> dict:
    """``volpathmis`` for a chromatic medium, else ``volpath``."""
    kind = "volpathmis" if _chromatic(_material(material), mode, model) else "volpath"
    return {"type": kind, "max_depth": int(max_depth)}


def _check_render_args(material, sun_direction, width, height, spp, camera, front_roughness, back_roughness,
                       sun_irradiance):
    if camera not in CAMERAS:
        raise CanopyError(f"volume leaf camera '{camera}' is unknown; use one of {', '.join(CAMERAS)}")
    if int(width) < 1 or int(height) < 1 or int(spp) < 1:
        raise CanopyError(f"volume leaf render: width {width}, height {height}, spp {spp} must be positive")
    mat = _material(material)
    s = np.asarray(sun_direction, dtype=np.float64).reshape(-1)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.linalg.norm(s) == 0:
        raise CanopyError(f"sun_direction {sun_direction!r} must be a finite non-zero 3-vector (towards the sun)")
    s = s / np.linalg.norm(s)
    fr = float(mat.roughness if front_roughness is None else front_roughness)
    br = float(fr if back_roughness is None else back_roughness)
    lit_roughness = fr if s[2] > 0 else br
    if lit_roughness == 0.0 and abs(s[2]) > 0 and sun_irradiance != 0:
        raise CanopyError(f"the sun lights the {'front' if s[2] > 0 else 'back'} face, which is a smooth dielectric "
                          f"(roughness 0): a directional sun cannot be reached through it; give that face a roughness")
    return mat, s, fr, br


def _sensor_dict(extent_mm, pixels, *, front: bool, distance_mm: float, spp: int) -> dict:
    """An orthographic camera centred on the z axis covering ``extent_mm = (x, y)`` with ``pixels``."""
    import mitsuba as mi

    w_px, h_px = int(pixels[0]), int(pixels[1])
    aspect = w_px / h_px
    # Mitsuba's orthographic film spans x in [-1, 1], y in [-1/aspect, 1/aspect] in camera space
    to_world = mi.ScalarTransform4f().look_at(origin=[0.0, 0.0, distance_mm if front else -distance_mm],
                                               target=[0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0]) @ \
        mi.ScalarTransform4f().scale([0.5 * float(extent_mm[0]), 0.5 * float(extent_mm[1]) * aspect, 1.0])
    return {
        "type": "orthographic",
        "near_clip": 1e-3,
        "far_clip": 2.0 * distance_mm + 10.0,
        "to_world": to_world,
        "film": {"type": "hdrfilm", "width": w_px, "height": h_px, "pixel_format": "rgb",
                 "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": int(spp)},
    }


def render_volume_leaf_scene_dict(textures: LeafTextureSet, material, *, sun_direction, width: int, height: int,
                                  spp: int, camera: str = "orthographic-front", grid=DEFAULT_GRID,
                                  heights="auto", mode: str = "rgb", model: str = "transport",
                                  front_roughness: float | None = None, back_roughness: float | None = None,
                                  background: float | None = None, sun_irradiance: float = 1.0,
                                  max_depth: int = -1, mesh: Mesh | None = None) -> dict:
    """The scene of :func:`render_volume_leaf` (same arguments), untiled: the camera covers the whole
    texture square."""
    mat, s, fr, br = _check_render_args(material, sun_direction, width, height, spp, camera, front_roughness,
                                        back_roughness, sun_irradiance)
    w_mm, l_mm = leaf_size_mm(textures)
    if mesh is None:
        mesh = volume_leaf_mesh(textures, grid=grid, heights=heights)
    dist = float(np.abs(mesh.positions[:, 2]).max()) + _CAMERA_DISTANCE_MM
    d = {
        "type": "scene",
        "integrator": volume_integrator(mat, mode=mode, model=model, max_depth=max_depth),
        "sensor": _sensor_dict((w_mm, l_mm), (width, height), front=camera == "orthographic-front",
                               distance_mm=dist, spp=spp),
    }
    if sun_irradiance != 0:
        d["sun"] = {"type": "directional", "direction": [float(-x) for x in s],
                    "irradiance": {"type": "rgb", "value": [float(sun_irradiance)] * 3}}
    if background is not None:
        d["background"] = {"type": "constant", "radiance": {"type": "rgb", "value": [float(background)] * 3}}
    d.update(volume_leaf_shapes(textures, mat, grid=grid, heights=heights, mode=mode, model=model,
                                front_roughness=fr, back_roughness=br, mesh=mesh))
    return d


def _batched(render, batches: int, seed: int):
    """Mean and variance of the mean over ``batches`` renders ``render(seed_b)``."""
    acc = acc2 = 0.0
    for b in range(batches):
        img = np.asarray(render((int(seed) * 7919 + b) % (1 << 31)), dtype=np.float64)[..., :3]
        acc = acc + img
        acc2 = acc2 + img * img
    mean = acc / batches
    if batches > 1:
        var = np.maximum(acc2 / batches - mean * mean, 0.0) / (batches - 1)
    else:
        var = np.full_like(mean, np.nan)
    return mean, var


def _occupied_tiles(mesh: Mesh, x_edges: np.ndarray, y_edges: np.ndarray) -> np.ndarray:
    """(ny, nx) bool: tiles overlapped by the xy bounding box of some front triangle (the footprint).
    ``x_edges`` increase, ``y_edges`` decrease (tile row 0 at the top)."""
    p = mesh.positions.astype(np.float64)
    t = mesh.indices[_front_faces(mesh)]
    xs, ys = p[t, 0], p[t, 1]
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    j0 = np.clip(np.searchsorted(x_edges, xs.min(1), side="right") - 1, 0, nx - 1)
    j1 = np.clip(np.searchsorted(x_edges, xs.max(1), side="left") - 1, 0, nx - 1)
    neg = -y_edges  # increasing
    i0 = np.clip(np.searchsorted(neg, -ys.max(1), side="right") - 1, 0, ny - 1)
    i1 = np.clip(np.searchsorted(neg, -ys.min(1), side="left") - 1, 0, ny - 1)
    diff = np.zeros((ny + 1, nx + 1), np.int64)
    np.add.at(diff, (i0, j0), 1)
    np.add.at(diff, (i0, j1 + 1), -1)
    np.add.at(diff, (i1 + 1, j0), -1)
    np.add.at(diff, (i1 + 1, j1 + 1), 1)
    return np.cumsum(np.cumsum(diff, 0), 1)[:ny, :nx] > 0


def render_volume_leaf(textures: LeafTextureSet, material, *, sun_direction, width: int, height: int, spp: int,
                       camera: str = "orthographic-front", grid=DEFAULT_GRID, heights="auto", mode: str = "rgb",
                       model: str = "transport", front_roughness: float | None = None,
                       back_roughness: float | None = None, background: float | None = None,
                       sun_irradiance: float = 1.0, tile_mm: float | None = DEFAULT_TILE_MM,
                       texture_layout: bool = True, seed: int = 0, batches: int = 16, max_depth: int = -1,
                       mesh: Mesh | None = None, estimator: str = "volpath") -> tuple[np.ndarray, np.ndarray]:
    """Path-traced radiance of the volume leaf per unit sun irradiance (1/sr), ``(mean, variance)``,
    both ``height x width x 3`` float64 (module docstring, "Rendering"); ``variance`` is the variance
    of each pixel's mean, from ``batches`` independent renders of ``spp // batches`` samples (``spp`` is
    rounded down to a multiple of ``batches``; ``batches = spp`` estimates it from single samples).
    ``sun_direction``: towards the sun, leaf frame (x = u, y = v, z = front normal). ``material``: a
    :class:`~scenes.leaf_material.LeafMaterial` or a species name. ``background``: constant environment
    radiance (default none: black, no sky); ``sun_irradiance`` (default 1; 0 drops the sun, e.g. for a
    furnace test) scales the result linearly. ``tile_mm``: render in tiles of about this size with the
    tile moved to the origin (module docstring, "Ray-offset bias"); None renders the whole square at
    once. ``estimator``: ``"volpath"`` (Mitsuba's ``volpath``/``volpathmis``, tiled as above) or
    ``"boundary-nee"`` (:mod:`reference.leaf_paths`: the same light transport with next-event
    estimation through the lit face, ~100 x less variance per sample, rendered untiled with its own
    small ray offsets; ``tile_mm`` is ignored, and the variance comes from the per-sample second
    moment, so ``batches`` is ignored too: ``spp - 1`` degrees of freedom). Activates a Mitsuba variant when none is active."""
    from reference.variant import activate, active_variant

    if active_variant() is None:
        activate()
    import mitsuba as mi

    if mesh is None:
        mesh = volume_leaf_mesh(textures, grid=grid, heights=heights)
    width, height, spp = int(width), int(height), int(spp)
    d = render_volume_leaf_scene_dict(
        textures, material, sun_direction=sun_direction, width=width, height=height, spp=spp, camera=camera,
        grid=grid, heights=heights, mode=mode, model=model, front_roughness=front_roughness,
        back_roughness=back_roughness, background=background, sun_irradiance=sun_irradiance,
        max_depth=max_depth, mesh=mesh)
    batches = max(1, min(int(batches), spp))
    per = spp // batches
    front = camera == "orthographic-front"
    w_mm, l_mm = leaf_size_mm(textures)
    if estimator not in ESTIMATORS:
        raise CanopyError(f"volume leaf estimator '{estimator}' is unknown; use one of {', '.join(ESTIMATORS)}")
    if estimator == "boundary-nee":
        from reference.leaf_paths import render_boundary_nee

        mat, s, fr, br = _check_render_args(material, sun_direction, width, height, spp, camera, front_roughness,
                                            back_roughness, sun_irradiance)
        sa, ss = _sigma(mat, mode, model)
        st = sa + ss
        # the integrator adds the background where a path escapes; as an emitter it would also be
        # sampled by the next-event estimation outside the leaf and count twice
        d.pop("background", None)
        scene = mi.load_dict(d)
        dist = float(np.abs(mesh.positions[:, 2]).max()) + _CAMERA_DISTANCE_MM
        mean, var = render_boundary_nee(
            scene, sun_direction=s, sun_irradiance=sun_irradiance, sigma_t=st,
            albedo=np.where(st > 0, ss / np.where(st > 0, st, 1.0), 0.0), g=mat.phase_g(model), ior=float(mat.ior),
            roughness=fr if s[2] > 0 else br, front=front, rect_mm=(-0.5 * w_mm, 0.5 * w_mm, -0.5 * l_mm, 0.5 * l_mm),
            pixels=(width, height), distance_mm=dist, spp=spp, seed=seed, background=background,
            max_depth=max_depth)
        if not texture_layout and not front:
            mean, var = mean[:, ::-1], var[:, ::-1]
        return np.ascontiguousarray(mean), np.ascontiguousarray(var)
    px_w, px_h = w_mm / width, l_mm / height
    tw = width if tile_mm is None else max(1, min(width, int(round(float(tile_mm) / px_w))))
    th = height if tile_mm is None else max(1, min(height, int(round(float(tile_mm) / px_h))))
    if tw == width and th == height:
        scene = mi.load_dict(d)
        mean, var = _batched(lambda sd: mi.render(scene, spp=per, seed=sd), batches, seed)
        if texture_layout and not front:
            mean, var = mean[:, ::-1], var[:, ::-1]
        return np.ascontiguousarray(mean), np.ascontiguousarray(var)

    nx, ny = -(-width // tw), -(-height // th)
    x_edges = -0.5 * w_mm + np.arange(nx + 1) * tw * px_w
    y_edges = 0.5 * l_mm - np.arange(ny + 1) * th * px_h
    occupied = _occupied_tiles(mesh, x_edges, y_edges)
    bg = 0.0 if background is None else float(background)
    mean = np.full((ny * th, nx * tw, 3), bg)
    var = np.zeros_like(mean)
    d["sensor"] = _sensor_dict((tw * px_w, th * px_h), (tw, th), front=front,
                               distance_mm=float(np.abs(mesh.positions[:, 2]).max()) + _CAMERA_DISTANCE_MM, spp=per)
    scene = mi.load_dict(d)
    sensor = scene.sensors()[0]
    params = mi.traverse(scene)
    keys = [k for k in ("leaf_front.vertex_positions", "leaf_back.vertex_positions")]
    base = {k: np.asarray(params[k], dtype=np.float64).reshape(-1, 3) for k in keys}
    for i, j in np.argwhere(occupied):
        centre = np.array([0.5 * (x_edges[j] + x_edges[j + 1]), 0.5 * (y_edges[i] + y_edges[i + 1]), 0.0])
        for k in keys:
            params[k] = type(params[k])((base[k] - centre).astype(np.float32).ravel())
        params.update()
        m, v = _batched(lambda sd: mi.render(scene, sensor=sensor, spp=per, seed=sd), batches,
                        seed * 1000003 + int(i) * nx + int(j))
        if not front:  # the back camera sees +x on its left: back to texture layout
            m, v = m[:, ::-1], v[:, ::-1]
        mean[i * th:(i + 1) * th, j * tw:(j + 1) * tw] = m
        var[i * th:(i + 1) * th, j * tw:(j + 1) * tw] = v
    mean, var = mean[:height, :width], var[:height, :width]
    if not texture_layout and not front:
        mean, var = mean[:, ::-1], var[:, ::-1]
    return np.ascontiguousarray(mean), np.ascontiguousarray(var)
