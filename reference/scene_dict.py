"""A :class:`scenes.scene.Scene` as a Mitsuba 3 scene dictionary.

The very same geometry (the :mod:`scenes.assets` meshes, instanced as on the real-time side),
camera, textures and lights:

* leaves: one ``mi.Mesh`` per tree with a ``mask`` BSDF (opacity = the albedo alpha) around
  ``canopy_leaf_diffuse`` (:mod:`reference.bsdfs.leaf_diffuse`), in one of two leaf models
  (:func:`leaf_bsdf`): ``"lambert"``, two-sided Lambertian reflection with the albedo map plus
  Lambertian transmission with the translucency map (the Lambertian shader,
  ``RenderOptions(leaf_shader="lambert")``), or ``"thesis"``, the same with the back albedo map on
  the back face and a rough dielectric (Cook-Torrance) specular layer on the front (the thesis shader,
  ``RenderOptions(leaf_shader="thesis")``);
* branches: one ``mi.Mesh`` per tree, ``twosided`` around ``normalmap`` around ``diffuse``: the bark
  albedo map as the diffuse reflectance and the bark normal map as the shading normal, both tiled
  ``repeat`` times per uv unit as on the real-time side (:func:`bark_bsdf`); no parallax (see there);
* several placements of one tree: a ``shapegroup`` and one ``instance`` per placement;
* ground (:mod:`scenes.ground`): the very same world-space grid mesh as a diffuse surface with the
  ground texture set's albedo and normal maps (:func:`bark_bsdf`: the same normal-mapped Lambert as the
  real-time side's), so that light bounced off the ground reaches the crown in the ground truth;
* camera: ``perspective`` with the vertical field of view (``orthographic`` for a camera with
  ``ortho_size``), a ``box`` reconstruction filter;
* sun: ``directional`` with the same irradiance; sky: ``constant`` radiance, hidden where directly
  seen so that the film's alpha is the coverage, then composited back (:mod:`reference.render`).

Texture arrays are reordered so that row 0 is v = 0 (:func:`scenes.textures.uv_rows`), matching the
mesh's OpenGL-style UVs, exactly as the GL side uploads them.
"""

from __future__ import annotations

import numpy as np

from scenes.assets import scene_assets
from scenes.bark import BarkTextureSet
from scenes.mesh import Mesh
from scenes.scene import Scene
from scenes.textures import LeafTextureSet, texture_set_for, uv_rows

__all__ = ["mitsuba_scene_dict", "mitsuba_mesh", "leaf_bsdf", "bark_bsdf", "encode_normal_map", "LEAF_MODELS"]


def _bitmap(image: np.ndarray, *, repeat: int | None = None) -> dict:
    """A bilinear ``bitmap`` of ``image`` (linear values, no sRGB decoding), rows reordered so that row 0
    is v = 0; ``repeat``: tiled that many times per uv unit (``wrap_mode = repeat``), else clamped."""
    import mitsuba as mi

    data = uv_rows(np.asarray(image, dtype=np.float32))
    d = {"type": "bitmap", "bitmap": mi.Bitmap(data), "raw": True, "filter_type": "bilinear",
         "wrap_mode": "clamp" if repeat is None else "repeat"}
    if repeat is not None and repeat != 1:
        d["to_uv"] = mi.ScalarTransform4f().scale([float(repeat), float(repeat), 1.0])
    return d


def encode_normal_map(normal: np.ndarray) -> np.ndarray:
    """Signed tangent-space normals (H x W x 3) in the [0, 1] encoding of Mitsuba's ``normalmap`` BSDF,
    ``c = (n + 1) / 2`` per component (it decodes ``n = 2 c - 1`` and normalises)."""
    return (0.5 * (np.asarray(normal, np.float32) + 1.0)).astype(np.float32)


def bark_bsdf(bark: BarkTextureSet, *, repeat: int = 1):
    """The bark material: ``twosided`` around ``normalmap`` (the bark normal map) around ``diffuse`` (the
    bark albedo map), both bitmaps bilinear, tiled ``repeat`` times per uv unit.

    Conventions, as on the real-time side (``realtime/bark.frag.glsl``): the normal map is expressed in
    the shading frame (s, t, n) that Mitsuba builds at a mesh hit, s = dp/du made perpendicular to the
    interpolated normal n and t = n x s: the real-time (T, B, N) of a mesh with tangent handedness
    w = +1, as every generated branch has (a mirrored uv mapping, w = -1, would read the map's y
    mirrored here). ``twosided`` mirrors the local frame for the inside of a branch tube, as the shader
    does. Mitsuba's ``normalmap`` drops light arriving from behind the geometric surface (as the shader
    does), and in 3.9.1 it also multiplies the nested BSDF by the bump-terminator shadowing function of
    Conty Estevez et al. 2019 of the light direction (a few per cent, up to a third for grazing sun on
    steep bark; tests/test_reference_bark.py measures it) and re-orients a mapped normal that faces away
    from the viewer: the thesis's shader has neither, so both are part of the measured real-time error.

    Parallax mapping (thesis section 3.3.1) is a real-time approximation of displacement, an apparent
    shift of the texture lookup with the viewing angle; the reference draws the flat branch surface
    with the normal map and no displacement, so the parallax shift is part of the measured real-time
    error, not something the reference models.
    """
    import mitsuba as mi

    return mi.load_dict({"type": "twosided", "bsdf": {
        "type": "normalmap",
        "normalmap": _bitmap(encode_normal_map(bark.normal), repeat=repeat),
        "bsdf": {"type": "diffuse", "reflectance": _bitmap(bark.albedo, repeat=repeat)}}})


LEAF_MODELS = ("lambert", "thesis")


def leaf_bsdf(textures: LeafTextureSet, *, translucency: bool = True, model: str = "lambert", material=None):
    """The leaf material: an opacity mask (the albedo alpha) around ``canopy_leaf_diffuse``.

    ``model = "lambert"``: two-sided Lambertian reflection with the front albedo map on both faces plus
    Lambertian transmission with the translucency map: the physics of ``leaf_lambert.frag.glsl``.

    ``model = "thesis"``: the reference for ``leaf_hl2.frag.glsl`` (thesis sections 3.3 and 3.3.3): the
    front albedo map on the front face and the back albedo map on the back face (the same front and
    back reflectance as the real-time shader), Lambertian transmission with the translucency map, and
    on the front a Cook-Torrance layer with the Beckmann roughness and ior of ``material`` (a
    :class:`scenes.leaf_material.LeafMaterial`; the real-time shader's D, F and G, added to the diffuse
    reflection without a (1 - F) factor, as the shader does). The transmission total is the
    translucency map, exactly what the real-time leaf transmits with ``translucency_model =
    "lambertian"`` (T/pi E |cos|, integrating to T). The HL2 map transmits its own total instead,
    pi * c (times the 510 nm tint): for the bundled flat broadleaf pi c = 0.051 (510 nm bake) or
    (0.037, 0.105, 0.004) (rgb bake) against a translucency-map mean of (0.050, 0.107, 0.017) --
    comparing those two is the leaf study's business, not this reference's. The transmittance is the
    front map for light from either side (one reciprocal transmittance; the bundled sets' back map is
    the same). Neither model normal-maps the leaves (the reference leaf is flat)."""
    import mitsuba as mi

    if model not in LEAF_MODELS:
        from scenes.errors import CanopyError

        raise CanopyError(f"leaf model '{model}': use {' or '.join(repr(m) for m in LEAF_MODELS)}")
    bsdf = {"type": "canopy_leaf_diffuse",
            "reflectance": _bitmap(textures.albedo[..., :3]),
            "transmittance": _bitmap(textures.translucency if translucency else np.zeros_like(textures.translucency))}
    if model == "thesis":
        from scenes.leaf_material import species_material

        material = material or species_material("broadleaf")
        bsdf.update(back_reflectance=_bitmap(np.asarray(textures.back_albedo)[..., :3]),
                    alpha=float(material.roughness), int_ior=float(material.ior), ext_ior=1.0)
    return mi.load_dict({"type": "mask", "opacity": _bitmap(textures.alpha), "bsdf": bsdf})


def _projection(cam) -> dict:
    """The sensor type and placement: ``perspective`` with the vertical field of view, or
    ``orthographic`` (Mitsuba's film spans x in [-1, 1], y in [-1/aspect, 1/aspect] in camera space,
    so the window is scaled to ``cam.ortho_size``)."""
    import mitsuba as mi

    look = mi.ScalarTransform4f().look_at(origin=list(cam.position), target=list(cam.target), up=list(cam.up))
    if cam.ortho_size is None:
        return {"type": "perspective", "fov": float(cam.fov_y_deg), "fov_axis": "y", "to_world": look}
    w, h = (float(v) for v in cam.ortho_size)
    return {"type": "orthographic",
            "to_world": look @ mi.ScalarTransform4f().scale([0.5 * w, 0.5 * h * cam.aspect, 1.0])}


def mitsuba_mesh(mesh: Mesh, bsdf, *, name: str = "mesh"):
    """``mesh`` as an ``mi.Mesh`` (positions, normals, UVs; no flips) carrying ``bsdf``."""
    import mitsuba as mi

    props = mi.Properties()
    props["bsdf"] = bsdf
    m = mi.Mesh(name, mesh.vertex_count, mesh.triangle_count, props=props, has_vertex_normals=True,
                has_vertex_texcoords=True)
    params = mi.traverse(m)
    # the buffers' own array types (dynamic Dr.Jit arrays on llvm/cuda, dr.scalar.ArrayX* on scalar)
    for key, values in (("vertex_positions", mesh.positions), ("vertex_normals", mesh.normals),
                        ("vertex_texcoords", mesh.uvs), ("faces", mesh.indices)):
        params[key] = type(params[key])(values.ravel())
    params.update()
    return m


def envmap_bitmap(scene: Scene, *, width: int = 2048):
    """The scene's Preetham sky baked into a lat-long bitmap (cached), in Mitsuba's envmap layout."""
    import mitsuba as mi

    from scenes.cache import cache_key, cached_arrays
    from scenes.sky import bake_envmap

    sun = tuple(float(x) for x in scene.sun.unit_direction())
    key = cache_key("preetham-envmap", sun, scene.sky.turbidity, width)
    arrays, _ = cached_arrays("envmaps", key, lambda: {"rgb": bake_envmap(sun, scene.sky.turbidity, width=width)})
    return mi.Bitmap(np.ascontiguousarray(arrays["rgb"], dtype=np.float32) * np.float32(scene.sky.scale))


def sky_emitters(scene: Scene) -> dict:
    """The sky as Mitsuba emitters: ``constant``, the Preetham ``envmap`` (the sun stays the separate
    ``directional`` emitter), or Mitsuba's own Hosek-Wilkie ``sunsky`` (which brings its own sun)."""
    model = scene.sky.model
    if model == "constant":
        return {"sky": {"type": "constant", "radiance": {"type": "rgb", "value": [float(x) for x in scene.sky.radiance]}}}
    if model == "preetham":
        return {"sky": {"type": "envmap", "bitmap": envmap_bitmap(scene)}}
    import mitsuba as mi

    from scenes.sky import mitsuba_sunsky_dict

    d = mitsuba_sunsky_dict(tuple(scene.sun.unit_direction()), scene.sky.turbidity, transform=mi.ScalarTransform4f)
    for k in ("sun_scale", "sky_scale"):
        if k in d:
            d[k] = float(d[k]) * scene.sky.scale
    return {"sky": d, "__no_sun__": True}


def mitsuba_scene_dict(scene: Scene, *, camera: str | None = None, textures: LeafTextureSet | None = None,
                       max_depth: int = 8, translucency: bool = True, sky: bool = True,
                       bark_textures: BarkTextureSet | None = None, leaf_model: str = "lambert",
                       ground: bool = True, ground_textures: BarkTextureSet | None = None) -> dict:
    """The Mitsuba scene. ``max_depth = 2`` gives direct lighting only; ``sky = False`` drops the sky;
    ``ground = False`` leaves the scene's ground out (the before/after measurements), ``ground_textures``
    replaces its texture set;
    ``textures`` / ``bark_textures`` replace the scene's leaf / bark texture sets; ``leaf_model``:
    :func:`leaf_bsdf`'s ``"lambert"`` or ``"thesis"`` (the scene's leaf material,
    :meth:`scenes.scene.Scene.leaf_material`)."""
    import mitsuba as mi

    cam = scene.camera(camera)
    textures = textures or texture_set_for(scene.leaf_textures, scene.base_dir)
    sun = scene.sun.unit_direction()
    leaf_material = leaf_bsdf(textures, translucency=translucency, model=leaf_model,
                              material=scene.leaf_material())
    bark_material = None  # built for the first tree with branches
    d: dict = {
        "type": "scene",
        # volpath, not path: Mitsuba's path integrator treats the mask BSDF as opaque for shadow
        # rays, so whole leaf quads (transparent texels included) would cast square shadows; volpath
        # traces shadow rays through null interactions (tests/test_reference_shadows.py).
        # Directly visible emitters are hidden so that alpha is the coverage (the mask BSDF's
        # transparent texels let rays through); reference.render composites the constant sky back
        # exactly: L = L_hidden + (1 - alpha) * L_sky.
        "integrator": {"type": "volpath", "max_depth": max_depth, "hide_emitters": True},
        "sensor": {
            **_projection(cam),
            "near_clip": 1e-3,
            "film": {"type": "hdrfilm", "width": int(cam.width), "height": int(cam.height),
                     "pixel_format": "rgba", "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": 16},
        },
        "sun": {"type": "directional", "direction": [float(-x) for x in sun],
                "irradiance": {"type": "rgb", "value": [float(x) for x in scene.sun_irradiance()]}},
    }
    if sky:
        d.update(sky_emitters(scene))
    if d.pop("__no_sun__", False):
        d.pop("sun")  # sunsky has its own sun
        d["integrator"]["hide_emitters"] = False  # no closed form to composite it back
    if ground and scene.ground is not None:
        d["ground"] = mitsuba_mesh(scene.ground_mesh(), bark_bsdf(ground_textures or scene.ground_texture_set()),
                                   name="ground")
    for i, asset in enumerate(scene_assets(scene)):
        shapes = {}
        if asset.branches.triangle_count:
            if bark_material is None:
                bark_material = bark_bsdf(bark_textures or scene.bark_texture_set(), repeat=scene.bark_textures.repeat)
            shapes["branches"] = mitsuba_mesh(asset.branches, bark_material, name=f"{asset.name}/branches")
        if asset.leaves.triangle_count:
            shapes["leaves"] = mitsuba_mesh(asset.leaves, leaf_material, name=f"{asset.name}/leaves")
        if len(asset.instances) == 1 and np.allclose(asset.instances[0], np.eye(4)):
            d.update({f"tree{i}_{k}": v for k, v in shapes.items()})
            continue
        group = f"tree{i}"
        d[group] = {"type": "shapegroup", **shapes}
        for j, m in enumerate(asset.instances):
            d[f"{group}_instance{j}"] = {"type": "instance", "shapegroup": {"type": "ref", "id": group},
                                         "to_world": mi.ScalarTransform4f(m.tolist())}
    return d
