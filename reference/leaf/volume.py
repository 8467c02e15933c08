"""The volume leaf in Mitsuba 3 (:mod:`reference.leaf`, "Boundary and medium", "Rendering"): the
interior medium, the two dielectric boundary shapes, the integrator, the orthographic cameras and the
scene dictionary of one render.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference.leaf.mesh import DEFAULT_GRID, front_faces, leaf_size_mm, volume_leaf_mesh
from scenes.errors import CanopyError
from scenes.leaf_material import LeafMaterial, as_leaf_material
from scenes.mesh import Mesh
from scenes.textures import LeafTextureSet

__all__ = ["volume_leaf_shapes", "volume_leaf_medium", "volume_integrator", "render_volume_leaf_scene_dict",
           "medium_coefficients", "RenderArgs", "check_render_args", "camera_distance_mm", "sensor_dict",
           "scene_dict", "CAMERAS"]

CAMERAS = ("orthographic-front", "orthographic-back")
_CAMERA_DISTANCE_MM = 10.0


def medium_coefficients(material: LeafMaterial, mode: str, model: str) -> tuple[np.ndarray, np.ndarray]:
    sa, ss = material.coefficients(mode, model=model)
    sa = np.broadcast_to(np.asarray(sa, np.float64), (3,)).copy()
    ss = np.broadcast_to(np.asarray(ss, np.float64), (3,)).copy()
    return sa, ss


def _chromatic(material: LeafMaterial, mode: str, model: str) -> bool:
    sa, ss = medium_coefficients(material, mode, model)
    st = sa + ss
    return bool(np.ptp(st) > 1e-9 * max(float(st.max()), 1e-30))


def volume_leaf_medium(material, *, mode: str = "rgb", model: str = "transport"):
    """The interior ``homogeneous`` medium (loaded ``mi.Medium``): per-channel sigma_t and albedo from
    ``material.coefficients(mode, model)`` in 1/mm, ``hg`` phase with ``material.phase_g(model)``."""
    import mitsuba as mi

    mat = as_leaf_material(material, what="volume leaf material")
    sa, ss = medium_coefficients(mat, mode, model)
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
    is_front = front_faces(mesh)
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

    mat = as_leaf_material(material, what="volume leaf material")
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
    mat = as_leaf_material(material, what="volume leaf material")
    kind = "volpathmis" if _chromatic(mat, mode, model) else "volpath"
    return {"type": kind, "max_depth": int(max_depth)}


@dataclass(frozen=True)
class RenderArgs:
    """The checked lighting arguments of a volume-leaf render (:func:`check_render_args`)."""

    material: LeafMaterial
    sun: np.ndarray              # unit, towards the sun, leaf frame
    front_roughness: float
    back_roughness: float

    @property
    def lit_roughness(self) -> float:
        """The roughness of the face the sun lights."""
        return self.front_roughness if self.sun[2] > 0 else self.back_roughness


def check_render_args(material, sun_direction, width, height, spp, camera, front_roughness, back_roughness,
                      sun_irradiance) -> RenderArgs:
    """Raise :class:`CanopyError` for a bad camera, size, sun or a smooth face on the sun's side."""
    if camera not in CAMERAS:
        raise CanopyError(f"volume leaf camera '{camera}' is unknown; use one of {', '.join(CAMERAS)}")
    if int(width) < 1 or int(height) < 1 or int(spp) < 1:
        raise CanopyError(f"volume leaf render: width {width}, height {height}, spp {spp} must be positive")
    mat = as_leaf_material(material, what="volume leaf material")
    s = np.asarray(sun_direction, dtype=np.float64).reshape(-1)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.linalg.norm(s) == 0:
        raise CanopyError(f"sun_direction {sun_direction!r} must be a finite non-zero 3-vector (towards the sun)")
    s = s / np.linalg.norm(s)
    fr = float(mat.roughness if front_roughness is None else front_roughness)
    br = float(fr if back_roughness is None else back_roughness)
    args = RenderArgs(mat, s, fr, br)
    if args.lit_roughness == 0.0 and abs(s[2]) > 0 and sun_irradiance != 0:
        raise CanopyError(f"the sun lights the {'front' if s[2] > 0 else 'back'} face, which is a smooth dielectric "
                          f"(roughness 0): a directional sun cannot be reached through it; give that face a roughness")
    return args


def camera_distance_mm(mesh: Mesh) -> float:
    """How far the orthographic cameras stand from the leaf's mid-plane: beyond its thickest point."""
    return float(np.abs(mesh.positions[:, 2]).max()) + _CAMERA_DISTANCE_MM


def sensor_dict(extent_mm, pixels, *, front: bool, distance_mm: float, spp: int) -> dict:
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
    """The scene of :func:`reference.leaf.render_volume_leaf` (same arguments), untiled: the camera
    covers the whole texture square."""
    args = check_render_args(material, sun_direction, width, height, spp, camera, front_roughness,
                             back_roughness, sun_irradiance)
    if mesh is None:
        mesh = volume_leaf_mesh(textures, grid=grid, heights=heights)
    return scene_dict(textures, mesh, args, width=width, height=height, spp=spp, camera=camera, mode=mode,
                      model=model, background=background, sun_irradiance=sun_irradiance, max_depth=max_depth)


def scene_dict(textures: LeafTextureSet, mesh: Mesh, args: RenderArgs, *, width: int, height: int, spp: int,
               camera: str, mode: str, model: str, background: float | None, sun_irradiance: float,
               max_depth: int) -> dict:
    """:func:`render_volume_leaf_scene_dict` for checked arguments and a built mesh."""
    w_mm, l_mm = leaf_size_mm(textures)
    d = {
        "type": "scene",
        "integrator": volume_integrator(args.material, mode=mode, model=model, max_depth=max_depth),
        "sensor": sensor_dict((w_mm, l_mm), (width, height), front=camera == "orthographic-front",
                              distance_mm=camera_distance_mm(mesh), spp=spp),
    }
    if sun_irradiance != 0:
        d["sun"] = {"type": "directional", "direction": [float(-x) for x in args.sun],
                    "irradiance": {"type": "rgb", "value": [float(sun_irradiance)] * 3}}
    if background is not None:
        d["background"] = {"type": "constant", "radiance": {"type": "rgb", "value": [float(background)] * 3}}
    d.update(volume_leaf_shapes(textures, args.material, mode=mode, model=model,
                                front_roughness=args.front_roughness, back_roughness=args.back_roughness, mesh=mesh))
    return d
