"""The scene description that both renderers consume, saved and loaded as TOML.

A scene is plain dataclasses: named cameras, a directional sun, a sky, leaf quads, placed trees and the
leaf and bark texture sets.
It plays the role of the thesis's "tree definition file" (Kusternig 2009, section 6.2.5): the one
human-readable file that names the geometry, the textures and the lighting constants.

Units and frames
----------------
* World: right-handed, Y up, metres.
* Colours are linear Rec. 709 / sRGB-primary RGB triples.
* ``Sun.irradiance`` is the irradiance on a surface perpendicular to the sun, W m^-2 per channel.
* ``Sky.radiance`` is a constant radiance over the whole sphere, W m^-2 sr^-1 per channel.
* ``Sun.direction`` points from the scene *towards* the sun.

Leaf quads
----------
A leaf is a planar quad. Its petiole sits at the middle of the quad's lower edge (the convention of
the whole project, also for generated trees): ``petiole`` is that point, ``axis`` the unit vector
from the petiole to the tip (the texture's +v), ``normal`` the front side. The tangent (+u) is
``cross(axis, normal)``, so (T, B, N) = (tangent, axis, normal) is right-handed and never flipped, as
section 6.2.2 assumes.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from scenes.atomic import write_text
from scenes.errors import CanopyError
from scenes.leaf_dimensions import DEFAULT_LEAF_SIZE_MM
from scenes.forest import ForestSpec
from scenes.ground import GroundSpec, GroundTextureSpec
from scenes.mesh import Mesh

__all__ = ["Camera", "Sun", "Sky", "LeafQuad", "TreeInstance", "TextureSetSpec", "BarkTextureSpec", "Scene", "load_scene", "save_scene",
           "scene_from_dict", "scene_to_dict", "leaf_quads_mesh", "FORMAT_VERSION", "GroundSpec", "GroundTextureSpec",
           "ForestSpec"]

FORMAT_VERSION = 1

Vec3 = tuple[float, float, float]


def _unit(v, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < 1e-12:
        raise CanopyError(f"{what}: zero or non-finite vector {tuple(a)}; give a non-zero direction")
    return a / n


@dataclass
class Camera:
    """A pinhole camera. ``fov_y_deg`` is the full vertical field of view. With ``ortho_size =
    (width, height)`` (world units) the camera is orthographic instead: parallel rays along the view
    axis through a window of that size centred on it (``fov_y_deg`` is then unused; pixels need not be
    square). For shading, an orthographic camera should sit far from the scene along its axis: the
    shaders take the view vector from the camera position."""

    position: Vec3 = (0.0, 0.0, 1.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y_deg: float = 40.0
    width: int = 256
    height: int = 256
    ortho_size: tuple[float, float] | None = None

    def validate(self) -> "Camera":
        if not (0.0 < self.fov_y_deg < 180.0):
            raise CanopyError(f"camera.fov_y_deg = {self.fov_y_deg}: must lie in (0, 180) degrees")
        if self.ortho_size is not None:
            try:
                size = tuple(float(v) for v in self.ortho_size)
            except (TypeError, ValueError):
                size = ()
            if len(size) != 2 or not all(math.isfinite(v) and v > 0 for v in size):
                raise CanopyError(f"camera.ortho_size = {self.ortho_size}: give (width, height), both positive")
        if self.width < 1 or self.height < 1:
            raise CanopyError(f"camera: image size {self.width}x{self.height} must be at least 1x1")
        forward = _unit(np.subtract(self.target, self.position), "camera target - position")
        up = _unit(self.up, "camera.up")
        if abs(float(forward @ up)) > 1.0 - 1e-6:
            raise CanopyError("camera.up is parallel to the view direction; choose another up vector")
        return self

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def pixel_directions(self) -> np.ndarray:
        """World-space unit directions of the rays through the pixel centres, H x W x 3, row 0 at the
        top (the pinhole both renderers use: OpenGL's perspective, Mitsuba's ``perspective``); every
        pixel the view axis for an orthographic camera."""
        if self.ortho_size is not None:
            f = _unit(np.subtract(self.target, self.position), "camera target - position")
            return np.broadcast_to(f, (self.height, self.width, 3)).copy()
        t = math.tan(math.radians(self.fov_y_deg) / 2.0)
        x = ((np.arange(self.width) + 0.5) / self.width * 2.0 - 1.0) * t * self.aspect
        y = (1.0 - (np.arange(self.height) + 0.5) / self.height * 2.0) * t
        xx, yy = np.meshgrid(x, y)
        f = _unit(np.subtract(self.target, self.position), "camera target - position")
        r = _unit(np.cross(f, _unit(self.up, "camera.up")), "camera right")
        u = np.cross(r, f)
        d = xx[..., None] * r + yy[..., None] * u + f
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


@dataclass
class Sun:
    """A directional sun: ``direction`` towards the sun, ``irradiance`` in W m^-2 per channel."""

    direction: Vec3 = (0.3, 0.8, 0.5)
    irradiance: Vec3 = (3.0, 2.85, 2.6)

    def unit_direction(self) -> np.ndarray:
        return _unit(self.direction, "sun.direction")


SKY_MODELS = ("constant", "preetham", "hosek-wilkie")


@dataclass
class Sky:
    """Sky light.

    ``model = "constant"``: the same ``radiance`` (W m^-2 sr^-1) from every direction of the sphere.
    ``model = "preetham"``: Preetham, Shirley & Smits 1999 with ``turbidity`` (thesis section 6.3.5)
    over the upper hemisphere, black below; with ``couple_sun`` the sun's irradiance comes from the
    same model (:func:`scenes.sky.sun_irradiance_rgb`) instead of ``Sun.irradiance``. ``scale``
    multiplies sky and coupled sun alike (the thesis rescales the sky to the scene's units).
    ``model = "hosek-wilkie"``: Mitsuba's own ``sunsky`` emitter, reference side only; it is offered
    as an explicit option and never substituted for Preetham.
    """

    model: str = "constant"
    radiance: Vec3 = (0.12, 0.16, 0.24)
    turbidity: float = 3.0
    couple_sun: bool = True
    scale: float = 1.0

    def validate(self) -> "Sky":
        if self.model not in SKY_MODELS:
            raise CanopyError(f"sky.model = '{self.model}' is unknown; use one of {', '.join(SKY_MODELS)}")
        if self.model != "constant" and not (1.7 <= self.turbidity <= 10.0):
            raise CanopyError(f"sky.turbidity = {self.turbidity}: the {self.model} model covers 1.7 to 10")
        if not self.scale > 0:
            raise CanopyError(f"sky.scale = {self.scale}: must be > 0")
        return self


@dataclass
class LeafQuad:
    """One leaf quad (see the module docstring for the petiole convention)."""

    petiole: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 1.0, 0.0)
    normal: Vec3 = (0.0, 0.0, 1.0)
    width: float = DEFAULT_LEAF_SIZE_MM[0] / 1000.0
    length: float = DEFAULT_LEAF_SIZE_MM[1] / 1000.0

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tangent +u, bitangent +v = axis, normal), orthonormal and right-handed."""
        n = _unit(self.normal, "leaf.normal")
        b = np.asarray(self.axis, dtype=np.float64)
        b = _unit(b - (b @ n) * n, "leaf.axis (after removing its normal component)")
        t = np.cross(b, n)
        return t, b, n


@dataclass
class TextureSetSpec:
    """Where a leaf texture set comes from.

    ``procedural = true``: generated by :func:`scenes.textures.generate_leaf_textures` from ``seed``
    at ``resolution`` x ``resolution`` (species: :data:`scenes.textures.LEAF_SPECIES`). Otherwise
    ``directory`` (relative to the scene file) holds the front side ``albedo.exr`` (RGBA),
    ``normal.exr`` (RGB, tangent space), ``translucency.exr`` (RGB), the shared ``thickness.exr``
    (Y, mm) and, optionally, ``back_albedo.exr``, ``back_normal.exr``, ``back_translucency.exr``
    (missing back maps copy the front); see :mod:`scenes.textures` for every convention.

    ``material``: a leaf material file (TOML, written by ``canopy material fit``; relative to the scene
    file) for the leaves' optics in both renderers; by default the species' bundled material
    (:func:`scenes.leaf_material.species_material`).
    """

    procedural: bool = True
    species: str = "broadleaf"
    seed: int = 1
    resolution: int = 512
    directory: str | None = None
    material: str | None = None


@dataclass
class BarkTextureSpec:
    """Where the branches' bark texture set comes from (albedo, tangent-space normal and height maps for
    normal and parallax mapping, thesis section 3.3.1; :mod:`scenes.bark`).

    ``procedural = true``: generated by :func:`scenes.bark.generate_bark_textures` for ``species``
    (:data:`scenes.bark.BARK_SPECIES`: ``oak``, ``beech``) from ``seed`` at ``resolution`` x
    ``resolution``. Otherwise ``directory`` (relative to the scene file) holds ``bark_albedo.exr``,
    ``bark_normal.exr``, ``bark_height.exr`` and optionally ``bark.json`` (:func:`scenes.bark.load_bark_textures`).
    The texture repeats around and along every branch: ``repeat`` tiles per uv unit, and a branch's
    u runs once around its circumference, v along it in the same length unit
    (:mod:`scenes.trees.generator`), so a tile is square on the bark and ``repeat`` tiles go around
    every branch (an integer: the seam at u = 1 stays continuous). Both renderers scale the texture
    coordinates by it.
    """

    procedural: bool = True
    species: str = "oak"
    seed: int = 1
    resolution: int = 512
    directory: str | None = None
    repeat: int = 1


@dataclass
class TreeInstance:
    """One placed tree: a bundled tree name (``canopy scene list``), a tree definition ``.toml`` or an
    ``.obj`` file (relative to the scene file), turned ``rotation_deg`` about +Y, scaled uniformly and
    moved to ``position``. Instances of one tree share its geometry (thesis section 6.4.1).
    ``subtree`` >= 0 keeps only that branch, its descendants and their leaves (the ``branch`` scene).
    """

    tree: str = "tree-dense-ci"
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation_deg: float = 0.0
    scale: float = 1.0
    subtree: int = -1

    def matrix(self) -> np.ndarray:
        """The 4x4 object-to-world matrix (scale, then rotation about +Y, then translation)."""
        a = math.radians(self.rotation_deg)
        c, s = math.cos(a), math.sin(a)
        m = np.eye(4)
        m[:3, :3] = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) * self.scale
        m[:3, 3] = self.position
        return m


@dataclass
class Scene:
    name: str = "scene"
    description: str = ""
    #: named cameras (e.g. "front-lit", "back-lit"; "far", "near", "inside" for trees, thesis Fig. 6.10)
    cameras: dict[str, Camera] = field(default_factory=lambda: {"default": Camera()})
    default_camera: str = "default"
    sun: Sun = field(default_factory=Sun)
    sky: Sky = field(default_factory=Sky)
    leaves: list[LeafQuad] = field(default_factory=list)
    trees: list[TreeInstance] = field(default_factory=list)
    leaf_textures: TextureSetSpec = field(default_factory=TextureSetSpec)
    #: the branches' bark texture set (albedo, normal and height maps)
    bark_textures: BarkTextureSpec = field(default_factory=BarkTextureSpec)
    #: the bark's mean linear diffuse reflectance (RGB): None keeps the texture set's own colour; a value
    #: tints the albedo map to that mean (:func:`scenes.bark.with_mean_albedo`). Either way
    #: :meth:`bark_reflectance` is the map's mean, the one value that the AO bake's inter-reflection and
    #: the untextured Lambert bark (``RenderOptions(bark_shader="lambert")``) use.
    bark_albedo: Vec3 | None = None
    #: the ground under the trees (:mod:`scenes.ground`; the scene file's ``[ground]``), or None: no ground
    ground: GroundSpec | None = None
    #: the forest that generated the last ``forest.count`` entries of ``trees`` (:mod:`scenes.forest`;
    #: the scene file's ``[forest]``), or None
    forest: ForestSpec | None = None
    #: folder that relative paths in the scene are resolved against (not saved)
    base_dir: str = field(default=".", repr=False, compare=False)

    def sun_irradiance(self) -> np.ndarray:
        """The sun's irradiance on a perpendicular surface (W m^-2, RGB) that both renderers use:
        ``Sun.irradiance``, or the Preetham sun of the same turbidity when the sky is coupled."""
        if self.sky.model == "preetham" and self.sky.couple_sun:
            from scenes.sky import sun_irradiance_rgb

            d = self.sun.unit_direction()
            return self.sky.scale * np.asarray(sun_irradiance_rgb(math.acos(min(max(d[1], -1.0), 1.0)),
                                                                  self.sky.turbidity), dtype=np.float64)
        return np.asarray(self.sun.irradiance, dtype=np.float64)

    def sky_radiance(self, directions: np.ndarray) -> np.ndarray:
        """Sky radiance (W m^-2 sr^-1, RGB) for world ``directions`` (..., 3), below the horizon black
        for Preetham."""
        d = np.asarray(directions, dtype=np.float64)
        if self.sky.model == "constant":
            return np.broadcast_to(np.asarray(self.sky.radiance, dtype=np.float64), d.shape).copy()
        if self.sky.model == "preetham":
            from scenes.sky import sky_radiance_rgb

            return self.sky.scale * np.asarray(sky_radiance_rgb(d, self.sun.unit_direction(), self.sky.turbidity))
        raise CanopyError(f"sky model '{self.sky.model}' is evaluated by Mitsuba only (reference side); "
                          f"use 'preetham' or 'constant' for real-time rendering and comparisons")

    def sky_ambient(self) -> tuple[int, np.ndarray]:
        """``(model, L)`` for the real-time ambient term: model 0 = constant over the sphere with radiance
        L (irradiance pi L on any surface); model 1 = the upper hemisphere, L being the uniform radiance
        that gives the same irradiance on an upward-facing surface, so a surface with normal n receives
        pi L (1 + n_y) / 2 (exact for a uniform hemisphere)."""
        if self.sky.model == "constant":
            return 0, np.asarray(self.sky.radiance, dtype=np.float64)
        from scenes.sky import upper_hemisphere_quadrature

        dirs, weights = upper_hemisphere_quadrature()
        e_up = (self.sky_radiance(dirs) * (dirs[:, 1] * weights)[:, None]).sum(axis=0)
        return 1, e_up / math.pi

    def bark_texture_set(self):
        """The :class:`scenes.bark.BarkTextureSet` the scene's branches wear (cached; tinted to
        ``bark_albedo`` when that is set)."""
        from scenes.bark import bark_textures_for

        return bark_textures_for(self.bark_textures, self.base_dir, mean_albedo=self.bark_albedo)

    def ground_texture_set(self):
        """The ground's texture set (:func:`scenes.ground.ground_textures_for`; cached); None without a ground."""
        if self.ground is None:
            return None
        from scenes.ground import ground_textures_for

        return ground_textures_for(self.ground, self.base_dir)

    def ground_mesh(self):
        """The ground patch's :class:`scenes.mesh.Mesh` (world space), or None without a ground."""
        if self.ground is None:
            return None
        from scenes.ground import ground_mesh

        return ground_mesh(self.ground)

    def leaf_material(self):
        """The :class:`scenes.leaf_material.LeafMaterial` of the scene's leaves: the file named by
        ``[leaf_textures] material`` (relative to the scene file), else the species' own."""
        from scenes.leaf_material import load_material, species_material

        if self.leaf_textures.material is None:
            return species_material(self.leaf_textures.species)
        path = Path(self.leaf_textures.material)
        return load_material(path if path.is_absolute() else Path(self.base_dir) / path)

    def bark_reflectance(self) -> np.ndarray:
        """The bark's mean diffuse reflectance (RGB): the mean of :meth:`bark_texture_set`'s albedo map."""
        return self.bark_texture_set().mean_albedo

    def camera(self, name: str | None = None) -> Camera:
        """The camera called ``name`` (default: ``default_camera``)."""
        key = name or self.default_camera
        if key not in self.cameras:
            raise CanopyError(f"scene '{self.name}' has no camera '{key}'; it has {sorted(self.cameras)}")
        return self.cameras[key]

    def validate(self) -> "Scene":
        if not self.cameras:
            raise CanopyError(f"scene '{self.name}': no cameras; add a [cameras.NAME] table")
        for cam in self.cameras.values():
            cam.validate()
        self.camera()
        self.sky.validate()
        d = self.sun.unit_direction()
        if self.sky.model != "constant" and d[1] <= 0.0:
            raise CanopyError(f"scene '{self.name}': the sun is below the horizon (direction {tuple(self.sun.direction)}); "
                              f"the {self.sky.model} sky needs it above")
        if not self.leaves and not self.trees:
            raise CanopyError(f"scene '{self.name}': no geometry; add a [[leaves]] or a [[trees]] table")
        for i, tree in enumerate(self.trees):
            if not (tree.scale > 0):
                raise CanopyError(f"scene '{self.name}': trees[{i}].scale = {tree.scale}; must be > 0")
        for i, leaf in enumerate(self.leaves):
            if not (leaf.width > 0 and leaf.length > 0):
                raise CanopyError(f"scene '{self.name}': leaves[{i}] has size {leaf.width} x {leaf.length}; "
                                  f"both must be > 0")
            leaf.frame()
        if self.leaf_textures.material is not None and not isinstance(self.leaf_textures.material, str):
            raise CanopyError(f"scene '{self.name}': leaf_textures.material must be a file name (string), got "
                              f"{self.leaf_textures.material!r}")
        from scenes.limits import MAX_SEED, MAX_TEXTURE_RESOLUTION, check_memory

        for what, vec in (("sun.irradiance", self.sun.irradiance), ("sky.radiance", self.sky.radiance)):
            a = np.asarray(vec, np.float64)
            if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise CanopyError(f"scene '{self.name}': {what} = {tuple(vec)}; give three finite values >= 0 "
                                  f"(W m^-2{' sr^-1' if what.startswith('sky') else ''})")
        for i, tree in enumerate(self.trees):
            if not isinstance(tree.tree, str) or not tree.tree:
                raise CanopyError(f"scene '{self.name}': trees[{i}].tree = {tree.tree!r}; give a tree name or file")
            if tree.subtree < -1:
                raise CanopyError(f"scene '{self.name}': trees[{i}].subtree = {tree.subtree}; use -1 (all) or a "
                                  f"branch id >= 0")
        for what, spec in (("leaf_textures", self.leaf_textures), ("bark_textures", self.bark_textures)):
            if not 0 <= spec.seed <= MAX_SEED:
                raise CanopyError(f"scene '{self.name}': {what}.seed = {spec.seed}; use 0..{MAX_SEED}")
            if spec.procedural and spec.resolution > MAX_TEXTURE_RESOLUTION:
                raise CanopyError(f"scene '{self.name}': {what}.resolution = {spec.resolution}; use at most "
                                  f"{MAX_TEXTURE_RESOLUTION} texels")
            if spec.procedural:
                # the generators keep about 30 float32 maps per texel (both sides, intermediate fields)
                check_memory(120.0 * spec.resolution ** 2, what=f"scene '{self.name}': {what}.resolution = "
                             f"{spec.resolution}", fix="use a smaller resolution")
        if self.leaf_textures.resolution < 4:
            raise CanopyError(f"scene '{self.name}': leaf_textures.resolution must be at least 4")
        from scenes.bark import BARK_SPECIES

        bark = self.bark_textures
        if bark.procedural and bark.species not in BARK_SPECIES:
            raise CanopyError(f"scene '{self.name}': bark_textures.species = '{bark.species}' is unknown; "
                              f"use one of {', '.join(BARK_SPECIES)}")
        if bark.procedural and bark.resolution < 8:
            raise CanopyError(f"scene '{self.name}': bark_textures.resolution = {bark.resolution}; use at least 8")
        if bark.repeat < 1:
            raise CanopyError(f"scene '{self.name}': bark_textures.repeat = {bark.repeat}; use a whole number >= 1")
        if not bark.procedural and not bark.directory:
            raise CanopyError(f"scene '{self.name}': bark_textures.procedural = false needs directory = 'path/to/set'")
        if self.ground is not None:
            self.ground.validate(f"scene '{self.name}': ground")
        if self.forest is not None:
            self.forest.validate(f"scene '{self.name}': forest")
            if len(self.trees) < self.forest.count:
                raise CanopyError(f"scene '{self.name}': the forest's {self.forest.count} trees are missing; build "
                                  f"the scene with scenes.scene.add_forest")
        if self.bark_albedo is not None:
            a = np.asarray(self.bark_albedo, np.float64)
            if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a >= 1):
                raise CanopyError(f"scene '{self.name}': bark_albedo = {self.bark_albedo}; "
                                  f"three reflectances in [0, 1)")
        return self


# --------------------------------------------------------------------------------------------------
# geometry

def leaf_quads_mesh(leaves: list[LeafQuad], *, name: str = "leaves") -> Mesh:
    """Two triangles per leaf, UV (0,0) at the lower-left corner, the petiole at (0.5, 0).

    Tangents come straight from the quad's frame (w = +1: no flipped UVs).
    """
    positions, normals, uvs, tangents, indices, leaf_id = [], [], [], [], [], []
    corner_uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for i, leaf in enumerate(leaves):
        t, b, n = leaf.frame()
        p0 = np.asarray(leaf.petiole, dtype=np.float64)
        for u, v in corner_uv:
            positions.append(p0 + (u - 0.5) * leaf.width * t + v * leaf.length * b)
            normals.append(n)
            uvs.append((u, v))
            tangents.append((*t, 1.0))
            leaf_id.append(i)
        base = 4 * i
        indices += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Mesh(positions=np.array(positions), normals=np.array(normals), uvs=np.array(uvs),
                indices=np.array(indices), tangents=np.array(tangents), leaf_id=np.array(leaf_id),
                branch_id=np.full(len(leaf_id), -1), level=np.full(len(leaf_id), -1), name=name).validate()


# --------------------------------------------------------------------------------------------------
# TOML

def _vec3(value: Any, where: str) -> Vec3:
    try:
        a = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise CanopyError(f"{where}: expected three numbers, got {value!r}") from None
    if len(a) != 3 or not all(math.isfinite(x) for x in a):
        raise CanopyError(f"{where}: expected three finite numbers, got {value!r}")
    return a  # type: ignore[return-value]


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise CanopyError(f"{where}: expected a table, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise CanopyError(f"{where}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        default = getattr(cls(), key)
        if isinstance(default, str) or (default is None and str(known[key].type).startswith("str")):
            if not isinstance(value, str):
                raise CanopyError(f"{where}.{key}: expected a string, got {value!r}")
            kwargs[key] = value
        elif isinstance(default, tuple):
            kwargs[key] = _vec3(value, f"{where}.{key}")
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise CanopyError(f"{where}.{key}: expected true or false, got {value!r}")
            kwargs[key] = value
        elif isinstance(default, int) and not isinstance(default, bool):
            if not isinstance(value, int) or isinstance(value, bool):
                raise CanopyError(f"{where}.{key}: expected an integer, got {value!r}")
            kwargs[key] = value
        elif isinstance(default, float):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise CanopyError(f"{where}.{key}: expected a finite number, got {value!r}")
            kwargs[key] = float(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def scene_from_dict(data: dict, *, where: str = "scene", base_dir: str = ".") -> Scene:
    data = dict(data)
    version = data.pop("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise CanopyError(f"{where}: format_version {version} is not supported (this Canopy reads {FORMAT_VERSION})")
    header = dict(data.pop("scene", {}))
    if not isinstance(header, dict):
        raise CanopyError(f"{where}: [scene] must be a table")
    unknown = sorted(set(header) - {"name", "description", "default_camera", "bark_albedo"})
    if unknown:
        raise CanopyError(f"{where}: unknown key(s) {unknown} in [scene]; known: "
                          f"['bark_albedo', 'default_camera', 'description', 'name']")
    bark_albedo = (_vec3(header["bark_albedo"], f"{where} [scene].bark_albedo") if "bark_albedo" in header
                   else None)
    cameras_raw = data.pop("cameras", {"default": {}})
    if not isinstance(cameras_raw, dict) or not cameras_raw:
        raise CanopyError(f"{where}: [cameras.NAME] tables are required (at least one camera)")
    cameras = {str(k): _build(Camera, v, f"{where} [cameras.{k}]") for k, v in cameras_raw.items()}
    default_camera = str(header.get("default_camera", next(iter(cameras))))
    leaves_raw = data.pop("leaves", [])
    if not isinstance(leaves_raw, list):
        raise CanopyError(f"{where}: 'leaves' must be an array of tables ([[leaves]])")
    trees_raw = data.pop("trees", [])
    if not isinstance(trees_raw, list):
        raise CanopyError(f"{where}: 'trees' must be an array of tables ([[trees]])")
    ground_raw = data.pop("ground", None)
    forest_raw = data.pop("forest", None)
    sections = {"sun": Sun, "sky": Sky, "leaf_textures": TextureSetSpec, "bark_textures": BarkTextureSpec}
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise CanopyError(f"{where}: unknown section(s) {unknown}; known: "
                          f"{sorted(sections) + ['cameras', 'forest', 'ground', 'leaves', 'scene', 'trees']}")
    parts = {key: _build(cls, data.get(key, {}), f"{where} [{key}]") for key, cls in sections.items()}
    leaves = [_build(LeafQuad, leaf, f"{where} [[leaves]] #{i}") for i, leaf in enumerate(leaves_raw)]
    trees = [_build(TreeInstance, t, f"{where} [[trees]] #{i}") for i, t in enumerate(trees_raw)]
    forest = None
    if forest_raw is not None:
        if not isinstance(forest_raw, dict):
            raise CanopyError(f"{where}: [forest] must be a table (count, density, min_spacing, species, seed, ...)")
        forest = _build(ForestSpec, forest_raw, f"{where} [forest]").validate(f"{where} [forest]")
    if ground_raw is None:
        ground = default_forest_ground(forest) if forest is not None else None
    else:
        ground = _ground(ground_raw, f"{where} [ground]")
    scene = Scene(name=str(header.get("name", "scene")), description=str(header.get("description", "")),
                  cameras=cameras, default_camera=default_camera, leaves=leaves, trees=trees, base_dir=base_dir,
                  bark_albedo=bark_albedo, ground=ground, **parts)
    if forest is not None:
        add_forest(scene, forest)
    return scene.validate()


def _ground(value: Any, where: str) -> GroundSpec | None:
    """``ground = false`` (none), ``ground = true`` (the default patch) or a ``[ground]`` table with an
    optional ``[ground.texture]``."""
    if isinstance(value, bool):
        return GroundSpec().validate(where) if value else None
    if not isinstance(value, dict):
        raise CanopyError(f"{where}: give ground = false, ground = true or a [ground] table")
    value = dict(value)
    texture = value.pop("texture", {})
    centre = value.pop("centre", None)
    albedo = value.pop("albedo", None)
    spec = _build(GroundSpec, value, where)
    spec.texture = _build(GroundTextureSpec, texture, f"{where}.texture")
    if centre is not None:
        try:
            c = tuple(float(v) for v in centre)
        except (TypeError, ValueError):
            c = ()
        if len(c) != 2:
            raise CanopyError(f"{where}.centre = {centre!r}: give [x, z] in metres")
        spec.centre = c
    if albedo is not None:
        spec.albedo = _vec3(albedo, f"{where}.albedo")
    return spec.validate(where)


def default_forest_ground(forest: ForestSpec) -> GroundSpec:
    """The ground of a forest without a ``[ground]`` table: forest floor over 1.8 x the forest's side (the
    fly-through starts a quarter side outside) plus 4 km (its edge within a few tenths of a degree of the
    horizon from the path and the overview), a grid graded from about 1.5 m cells at the centre (3-4 m at
    the edge of forest-1000) to coarse ones far out, and 0.3 m of relief at a 30 m wavelength."""
    size = 1.8 * forest.side + 4000.0
    return GroundSpec(size=size, cells=256, grading=4.6, relief=0.3, relief_scale=30.0,
                      seed=forest.seed, texture=GroundTextureSpec(species="forest-floor", seed=forest.seed))


def add_forest(scene: Scene, forest: ForestSpec) -> Scene:
    """Append the forest's trees (:func:`scenes.forest.forest_placements`, standing on ``scene.ground``) to
    ``scene.trees`` and record ``forest``; adds the cameras ``overview``, ``fly-start`` and ``fly-inside``
    (the first and middle key of :func:`scenes.forest.fly_path`) where the scene lacks them."""
    from scenes.forest import fly_path, forest_placements

    scene.trees.extend(TreeInstance(**p) for p in forest_placements(forest, ground=scene.ground))
    scene.forest = forest
    keys = fly_path(forest, ground=scene.ground)
    side = forest.side
    width, height = (next(iter(scene.cameras.values())).width, next(iter(scene.cameras.values())).height) \
        if scene.cameras else (512, 512)
    cams = {"overview": Camera(position=(0.0, 0.55 * side, 0.95 * side), target=(0.0, 0.0, 0.0), fov_y_deg=50.0,
                               width=width, height=height)}
    for name, key in (("fly-start", keys[0]), ("fly-inside", keys[len(keys) // 2])):
        cams[name] = Camera(position=tuple(key["position"]), target=tuple(key["target"]), fov_y_deg=key["fov_y_deg"],
                            width=width, height=height)
    for name, cam in cams.items():
        scene.cameras.setdefault(name, cam)
    return scene


def scene_to_dict(scene: Scene) -> dict:
    def tidy(d: dict) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else tidy(v) if isinstance(v, dict) else v)
                for k, v in d.items() if v is not None}

    def clean(obj) -> dict:
        return tidy(asdict(obj))

    header = {"name": scene.name, "description": scene.description, "default_camera": scene.default_camera}
    explicit = scene.trees[:len(scene.trees) - scene.forest.count] if scene.forest is not None else scene.trees
    extra: dict = {"ground": False}
    if scene.ground is not None:
        g = clean(scene.ground)
        g["centre"] = list(scene.ground.centre)
        extra["ground"] = g
    if scene.forest is not None:
        extra["forest"] = clean(scene.forest)
    if scene.bark_albedo is not None:
        header["bark_albedo"] = list(scene.bark_albedo)
    return {
        "format_version": FORMAT_VERSION,
        "scene": header,
        "cameras": {name: clean(cam) for name, cam in scene.cameras.items()},
        "sun": clean(scene.sun),
        "sky": clean(scene.sky),
        "leaf_textures": clean(scene.leaf_textures),
        "bark_textures": clean(scene.bark_textures),
        "leaves": [clean(leaf) for leaf in scene.leaves],
        "trees": [clean(tree) for tree in explicit],
        **extra,
    }


def save_scene(scene: Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` as TOML (atomically)."""
    import tomli_w

    return write_text(path, tomli_w.dumps(scene_to_dict(scene)))


def load_scene(path: str | os.PathLike) -> Scene:
    """Read a scene TOML file; errors name the file, the key and the fix."""
    from scenes.tomlfile import read_toml

    path = Path(path)
    data = read_toml(path, missing="no such scene file; pass a scene name (see 'canopy scene list') or a .toml path")
    return scene_from_dict(data, where=str(path), base_dir=str(path.parent))
