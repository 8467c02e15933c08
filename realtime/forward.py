"""The forward renderer: draws a scene's trees and leaves offscreen into linear float32 HDR.

Two passes per tree, each instanced over the tree's placements (thesis section 6.4.1):

* branches, ``bark.frag.glsl``: the thesis's bark (section 3.3.1): albedo texture, tangent-space normal
  mapping and parallax mapping with offset limiting, Lambertian under the shadow-mapped sun and the
  AO-scaled sky (:mod:`realtime.bark_shading` is its NumPy twin); the texture set is the scene's
  (:meth:`scenes.scene.Scene.bark_texture_set`), repeating, mipmapped;
* leaves, ``leaf_lambert.frag.glsl`` (the default): alpha test then Lambert reflection plus Lambertian
  translucency (thesis section 3.3), or ``leaf_hl2.frag.glsl`` (``leaf_shader="thesis"``): normal
  mapping, front-side Cook-Torrance and the HL2 translucency map (thesis sections 3.3.2-3.3.3,
  :mod:`realtime.leaf_shading`).

Before them, the shadow pass (:mod:`realtime.shadow`) renders the sun's shadow map; both shaders
scale the sun's irradiance by the filtered visibility.

After them, the scene's ground (:mod:`scenes.ground`, :mod:`realtime.ground_draw`): the bark program with
the ground's texture set, receiving the shadow map (the leaves' shadows on the ground, thesis section
6.3.4) and the tree bake's ground AO. The thesis leaf shader adds the sky's reflection in its
Cook-Torrance layer (:mod:`realtime.bake.sky_specular`, ``lib/sky_specular.glsl``).

Both share ``forward.vert.glsl``. Output pixels average ``supersample`` x ``supersample`` sub-pixels
(a box filter, like the reference's ``box`` reconstruction filter), so that edge coverage is an area
integral on both sides rather than a point sample. Row 0 of the result is the top of the image.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from realtime.bark_shading import BARK_MODES
from realtime.camera import view_projection
from realtime.context import get_context
from realtime.glsl import load_glsl
from realtime.mipmaps import box_mip_chain, coverage_preserving_alpha
from realtime.shadow import ShadowPass, ShadowSettings
from scenes.assets import TreeAsset, scene_assets
from scenes.bark import BarkTextureSet
from scenes.errors import CanopyError
from scenes.mesh import compute_tangents
from scenes.scene import Scene
from scenes.textures import LeafTextureSet, texture_set_for, uv_rows

__all__ = ["RenderOptions", "SceneRenderer", "MeshDraw", "AnimatedMesh", "VERTEX_LAYOUT", "vertex_format", "vertex_bytes",
           "make_texture", "render_scene"]

_HERE = Path(__file__).parent
MAX_FRAMEBUFFER = 8192
#: the uniform-block binding point of ``lib/frame.glsl`` (per-frame camera and sun data)
FRAME_BLOCK_BINDING = 0


@dataclass
class RenderOptions:
    """Switches of the forward passes.

    supersample: sub-pixels per pixel along each axis (box-filtered down).
    alpha_cutoff: the alpha test threshold.
    translucency: False switches the transmitted term off (a deliberately wrong render for tests).
    flip_v: True mirrors the leaf texture coordinates along v (tip and petiole swapped): the UV-flip
        error that thesis section 6.2.2 guards against, another deliberately wrong render.
    draw_branches, draw_leaves: pass toggles.
    shadows: shadow-map settings (default :class:`~realtime.shadow.ShadowSettings`: 2048 texels,
        12-tap Poisson PCF); ``ShadowSettings(filter="off")`` switches the shadow pass off.
    sky: False leaves the sky out (sun only: the background and the sky term are black).
    ao: scale the sky term by the per-vertex translucent multi-bounce AO (thesis section 3.4;
        :mod:`realtime.bake.ao`, baked once and cached); False is the constant-ambient baseline of
        thesis Fig. 3.8. ``ao_rays`` and ``ao_bounces`` are the bake's settings.
    shading: "full", or "unshaded" (textures times the sky term, no per-pixel lighting or shadow
        lookups: the benchmark baseline of thesis Table 6.1).
    frustum_culling: skip tree instances whose bounding sphere lies outside the view frustum in the
        colour pass (the thesis drew all trees, section 6.3.7; the shadow pass always draws all).
    animation: a :class:`realtime.animation.AnimationParams` (wind, amplitudes, ...) to animate the
        trees (thesis chapter 5), or None for static trees; the frame time is set with
        :meth:`SceneRenderer.set_time`. ``animation_mode``: "feedback" (animate once per frame and
        reuse in every pass) or "per-pass" (:mod:`realtime.animation.runtime`).
    leaf_shader: "lambert" (``leaf_lambert.frag.glsl``, the Lambertian leaf; the quick suite's leaf
        experiments use it) or "thesis" (``leaf_hl2.frag.glsl``: normal mapping, front-side Cook-Torrance,
        HL2 translucency; :mod:`realtime.leaf_shading`; the tree experiments use it with Lambertian
        translucency against the reference's ``leaf_model="thesis"``). The thesis shader's settings:
        ``leaf_material`` (a :class:`scenes.leaf_material.LeafMaterial` or species name; None: the
        scene's texture species, else broadleaf) for roughness, ior and the HL2 bake; ``hl2_mode`` "510nm" or "rgb";
        ``translucency_model`` "hl2" or "lambertian" (the thesis's baseline, Fig. 3.10).
    bark_shader: "parallax" (``bark.frag.glsl`` with albedo texture, normal mapping and parallax mapping
        with offset limiting: thesis section 3.3.1, the default), "normal" (no parallax) or "lambert"
        (the plain Lambert bark: the albedo map's mean, geometric normals, no texture lookups);
        :mod:`realtime.bark_shading`.
    params: the continuous knobs of the approximations, a :class:`realtime.params.ShadingParams`
        (None: the defaults, the thesis's model). When given, its shadow bias and filter radius replace
        those of ``shadows``. :meth:`SceneRenderer.set_params` changes them on a live renderer.
    feedback_buffers: 1, or 2 to ping-pong the transform-feedback output between two buffers per mesh,
        frame by frame (the frame in flight keeps reading the other; issue 17's feedback-pass study).
    lod: a :class:`realtime.lod.LodSettings` to draw every generated tree's instances at levels of
        detail chosen per instance and frame (thesis section 7.2; :meth:`SceneRenderer.select_lod`), with
        a dithered cross-fade and a coarser shadow level; None draws the full trees.
    ground: draw the scene's ground (:mod:`scenes.ground`; scenes without one have none to draw); False
        also bakes the trees' AO without it (the before/after measurements).
    sky_specular: the thesis leaf shader's Cook-Torrance layer also reflects the sky (the prefiltered
        environment of :mod:`realtime.bake.sky_specular`); False: the sun only.
    """

    supersample: int = 4
    alpha_cutoff: float = 0.5
    translucency: bool = True
    flip_v: bool = False
    draw_branches: bool = True
    draw_leaves: bool = True
    shadows: ShadowSettings | None = None
    sky: bool = True
    ao: bool = True
    ao_rays: int = 128
    ao_bounces: int = 2
    shading: str = "full"
    frustum_culling: bool = True
    animation: object | None = None
    animation_mode: str = "feedback"
    leaf_shader: str = "lambert"
    leaf_material: object | None = None
    hl2_mode: str = "510nm"
    translucency_model: str = "hl2"
    bark_shader: str = "parallax"
    params: object | None = None
    feedback_buffers: int = 1
    lod: object | None = None
    ground: bool = True
    sky_specular: bool = True

    def validate(self) -> "RenderOptions":
        """Raise :class:`CanopyError` for an unknown mode or a wrong type; returns ``self``."""
        from realtime.leaf_shading import TRANSLUCENCY_MODELS
        from realtime.params import ShadingParams

        if int(self.supersample) < 1:
            raise CanopyError(f"supersample = {self.supersample}: must be >= 1")
        if self.bark_shader not in BARK_MODES:
            raise CanopyError(f"bark_shader '{self.bark_shader}': use {', '.join(repr(m) for m in BARK_MODES)}")
        if self.params is not None and not isinstance(self.params, ShadingParams):
            raise CanopyError(f"RenderOptions.params: a realtime.params.ShadingParams, not {type(self.params).__name__}")
        if self.shading not in ("full", "unshaded"):
            raise CanopyError(f"shading '{self.shading}': use 'full' or 'unshaded'")
        if self.animation is not None and self.animation_mode not in ("feedback", "per-pass"):
            raise CanopyError(f"animation_mode '{self.animation_mode}': use 'feedback' or 'per-pass'")
        if self.leaf_shader not in ("lambert", "thesis"):
            raise CanopyError(f"leaf_shader '{self.leaf_shader}': use 'lambert' or 'thesis'")
        if self.leaf_shader == "thesis":
            if self.translucency_model not in TRANSLUCENCY_MODELS:
                raise CanopyError(f"translucency_model '{self.translucency_model}': use 'hl2' or 'lambertian'")
            if self.hl2_mode not in ("510nm", "rgb"):
                raise CanopyError(f"hl2_mode '{self.hl2_mode}': use '510nm' or 'rgb'")
        if int(self.feedback_buffers) not in (1, 2):
            raise CanopyError(f"feedback_buffers = {self.feedback_buffers}: use 1, or 2 (ping-pong)")
        if self.lod is not None:
            from realtime.lod import LodSettings

            if not isinstance(self.lod, LodSettings):
                raise CanopyError(f"RenderOptions.lod: a realtime.lod.LodSettings, not {type(self.lod).__name__}")
            self.lod.validate()
        return self


#: the static vertex buffer of every mesh, in buffer order: (attribute, float components)
VERTEX_LAYOUT = (("in_position", 3), ("in_normal", 3), ("in_uv", 2), ("in_ao_front", 3), ("in_ao_back", 3))


def vertex_format(*names: str) -> tuple[str, ...]:
    """A moderngl buffer format for the attributes ``names`` of :data:`VERTEX_LAYOUT` (all when none
    are named), the others skipped, followed by the attribute names: ``("24x 2f 3f 3f", "in_uv", ...)``."""
    names = names or tuple(n for n, _ in VERTEX_LAYOUT)
    parts, skip = [], 0
    for name, size in VERTEX_LAYOUT:
        if name in names:
            if skip:
                parts.append(f"{skip}x")
                skip = 0
            parts.append(f"{size}f")
        else:
            skip += 4 * size
    if skip:
        parts.append(f"{skip}x")
    return (" ".join(parts), *[n for n, _ in VERTEX_LAYOUT if n in names])


def vertex_bytes(positions, normals, uvs, ao_front, ao_back) -> bytes:
    """The static vertex buffer's contents, columns in :data:`VERTEX_LAYOUT` order."""
    columns = (positions, normals, uvs, ao_front, ao_back)
    for (name, size), col in zip(VERTEX_LAYOUT, columns):
        if np.shape(col)[1] != size:
            raise CanopyError(f"vertex attribute {name}: {np.shape(col)[1]} components, the layout has {size}")
    return np.hstack(columns).astype(np.float32).tobytes()


@dataclass(frozen=True)
class AnimatedMesh:
    """The transform-feedback state of one animated mesh."""

    animation: object        # realtime.animation.runtime.TreeAnimation
    attributes: object       # buffer: tangent 4, branch 1, weights 4 per vertex
    output: object           # buffer: this frame's position 3, normal 3, tangent 4 per vertex
    vertex_count: int
    spare: object | None = None   # the second buffer of ping-pong feedback (RenderOptions.feedback_buffers = 2)

    def current(self, parity: int):
        """The buffer the frame of ``parity`` (0 or 1) animates into and draws from."""
        return self.spare if parity and self.spare is not None else self.output


@dataclass(frozen=True)
class MeshDraw:
    """One instanced draw: a mesh's GPU buffers, its instances and what it was made from."""

    vbo: object              # the static vertex buffer (:data:`VERTEX_LAYOUT`)
    ibo: object
    instances: object        # buffer of the asset's instance matrices
    instance_count: int
    is_leaf: bool
    asset_index: int
    asset: TreeAsset
    mesh: object             # the scenes.mesh.Mesh drawn (with tangents)
    uvs: np.ndarray          # the uvs uploaded (flipped with ``flip_v``)
    level: int = 0           # level of detail (0: the full mesh)
    vertex_map: np.ndarray | None = None   # a level's vertices as indices into the full mesh's (None: L0)


#: texture units of the bark maps (leaf maps: 0, 1 and 8-15; shadow map: 2-4; animation: 5-7; the ground
#: draws its maps on these units too)
BARK_UNITS = {"u_bark_albedo_map": 16, "u_bark_normal": 17, "u_bark_height": 18}
#: texture unit of the prefiltered sky of the leaf's specular term (lib/sky_specular.glsl)
SKY_SPECULAR_UNIT = 19


def make_texture(ctx, image: np.ndarray, *, alpha_cutoff: float | None = None, repeat: bool = False):
    """A trilinear-filtered float texture; with ``alpha_cutoff``, mipmaps keep the alpha-test coverage
    (:mod:`realtime.mipmaps`); ``repeat`` tiles it (bark), else texture coordinates clamp (leaves)."""
    import moderngl

    data = uv_rows(np.asarray(image, dtype=np.float32))
    if data.ndim == 2:
        data = data[..., None]
    h, w, c = data.shape
    levels = box_mip_chain(data)
    if alpha_cutoff is not None and c == 4:
        levels = coverage_preserving_alpha(levels, cutoff=alpha_cutoff)
    tex = ctx.texture((w, h), c, levels[0].tobytes(), dtype="f4")
    tex.build_mipmaps()  # allocates the chain; the levels are then replaced by ours
    for k, level in enumerate(levels[1:], start=1):
        tex.write(np.ascontiguousarray(level).tobytes(), level=k)
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = bool(repeat)
    return tex


def _leaf_means(textures: LeafTextureSet, alpha_cutoff: float) -> dict[str, tuple[float, float, float]]:
    """Mean reflectance and transmittance of each leaf side over the texels the alpha test keeps: the
    means the levels of detail's contrast correction pulls towards (``lib/lod_dither.glsl``)."""
    inside = np.asarray(textures.albedo)[..., 3] >= alpha_cutoff
    if not inside.any():
        inside = np.ones(inside.shape, bool)

    def mean(image) -> tuple[float, float, float]:
        return tuple(float(x) for x in np.asarray(image, np.float64)[..., :3][inside].mean(axis=0))

    return {"u_leaf_mean_albedo": mean(textures.albedo), "u_leaf_mean_translucency": mean(textures.translucency),
            "u_leaf_mean_back_albedo": mean(textures.back_albedo),
            "u_leaf_mean_back_translucency": mean(textures.back_translucency)}


def _world_points(assets: list[TreeAsset]) -> np.ndarray:
    """Corners of every instance's world-space bounding box, (M, 3)."""
    return np.vstack([a.instance_corners().reshape(-1, 3) for a in assets])


def _near_far(corners: np.ndarray, eye: np.ndarray) -> tuple[float, float]:
    """Clip planes from the instances' world bounds (``corners``: (instances, 8, 3)): ``far`` past the
    farthest corner; ``near`` as far out as possible for depth precision (24-bit depth: thin twigs would
    z-fight with a tiny near plane), 0.9 x the distance to the nearest box when the camera is outside
    all of them, else 1 cm."""
    far = max(float(np.linalg.norm(corners - eye, axis=2).max()) * 1.05, 1e-3)
    gap = np.maximum(np.maximum(corners.min(axis=1) - eye, eye - corners.max(axis=1)), 0.0)
    dist = np.linalg.norm(gap, axis=1)
    near = 0.01 if np.any(dist == 0.0) else max(0.9 * float(dist.min()), 0.01)
    return min(near, 0.5 * far), far


class SceneRenderer:
    """A scene resident on the GPU: programs, textures, one vertex/index buffer per mesh, instance
    buffers and the shadow pass. Frame code calls :meth:`render_shadows`, then :meth:`draw` into its
    own framebuffer; :func:`render_scene` is the one-shot wrapper."""

    def __init__(self, scene: Scene, *, textures: LeafTextureSet | None = None,
                 bark_textures: BarkTextureSet | None = None, options: RenderOptions | None = None, ctx=None,
                 ground_textures: BarkTextureSet | None = None):
        self.scene = scene
        self.options = options = (options or RenderOptions()).validate()
        self.ctx = ctx = ctx or get_context()
        self.assets = scene_assets(scene)
        textures = textures or texture_set_for(scene.leaf_textures, scene.base_dir)
        self.textures = textures
        #: the branches' bark set; its albedo mean is the bark reflectance of the AO bake and of "lambert"
        self.bark = (bark_textures or scene.bark_texture_set()).validate()
        self.bark_reflectance = tuple(float(x) for x in self.bark.mean_albedo)
        self._resources: list = []
        self._vaos: dict = {}
        self.animated: dict[int, AnimatedMesh] = {}  # mesh index -> its transform-feedback state
        self._ao_cache: dict = {}
        from realtime.params import ShadingParams

        self.params = options.params if options.params is not None else ShadingParams()
        defines = {"UNSHADED": 1} if options.shading == "unshaded" else {}
        self.per_pass = options.animation is not None and options.animation_mode == "per-pass"
        self.vertex_defines = {"ANIMATE": 1} if self.per_pass else {}
        self.time = 0.0
        vert = load_glsl(_HERE / "forward.vert.glsl", **self.vertex_defines)
        self.thesis = options.leaf_shader == "thesis"
        leaf_frag = "leaf_hl2.frag.glsl" if self.thesis else "leaf_lambert.frag.glsl"
        self.leaf_prog = self._keep(ctx.program(vertex_shader=vert, fragment_shader=load_glsl(
            _HERE / leaf_frag, **defines)))
        self.bark_prog = self._keep(ctx.program(vertex_shader=vert, fragment_shader=load_glsl(
            _HERE / "bark.frag.glsl", **defines)))
        from realtime.uniforms import UniformWriter

        self._writers = {self.leaf_prog.glo: UniformWriter(self.leaf_prog), self.bark_prog.glo: UniformWriter(self.bark_prog)}
        self._leaf_means = _leaf_means(textures, options.alpha_cutoff)
        #: lib/frame.glsl's block: camera position, sun direction, sun irradiance (3 x vec4, std140)
        self.frame_block = self._keep(ctx.buffer(reserve=48))
        self._frame_bytes = None
        for prog in (self.leaf_prog, self.bark_prog):
            self.use_frame_block(prog)
        self._lighting_key = None
        self._lighting: dict = {}
        self._vp_key = None
        self._vp = None
        self.albedo = self._keep(make_texture(ctx, textures.albedo, alpha_cutoff=options.alpha_cutoff))
        self.translucency = self._keep(make_texture(ctx, textures.translucency))
        self.bark_maps = {unit: self._keep(make_texture(ctx, image, repeat=True)) for unit, image in zip(
            BARK_UNITS.values(), (self.bark.albedo, self.bark.normal, self.bark.height))}
        self.thesis_textures: dict[int, object] = {}
        self.tangent_buffers: dict[int, object] = {}   # mesh index -> tangent vbo (thesis shader, static leaves)
        if self.thesis:
            self._thesis_setup(textures)
        self.shadow = ShadowPass(ctx, self._shadow_settings(), vertex_defines=self.vertex_defines)
        self.shadow_camera = None   # the camera of the last begin_frame: the cascades are fitted to it
        self.world_points = _world_points(self.assets)
        self._corners = np.concatenate([a.instance_corners() for a in self.assets])
        self.ground = None
        if options.ground and scene.ground is not None:
            from realtime.ground_draw import GroundDraw

            gtex = (ground_textures or scene.ground_texture_set()).validate("ground texture set")
            mesh = scene.ground_mesh()
            self.ground = GroundDraw(ctx, mesh, gtex, self._ground_ao(mesh), keep=self._keep)
            self._corners = np.concatenate([self._corners, self.ground.corners])
        if options.animation is not None:
            # bent trees leave their rest-pose bounds: grow the shadow fit and the culling spheres by
            # a margin larger than the tip deflections the animation allows in practice
            c = self.world_points.mean(axis=0)
            self.world_points = c + 1.15 * (self.world_points - c)
        bound_margin = 1.15 if options.animation is not None else 1.0
        self.meshes: list[MeshDraw] = []
        self.instance_data = []   # per asset: (matrices N x 4 x 4, object-space sphere centre, radius)
        self._world_spheres: dict[int, tuple[np.ndarray, np.ndarray]] = {}   # per asset: centres, radii (_visible)
        self.visible_buffers = []  # per asset: instance buffer the culled colour pass fills each frame
        self.drawn_instances = 0
        self.animations: dict[int, object] = {}
        #: per asset index with levels of detail: its realtime.lod.AssetLods
        self.lods: dict[int, object] = {}
        # (asset, level) -> (view, view dither, shadow, shadow dither) buffers
        self._lod_buffers: dict[tuple[int, int], tuple] = {}
        self._lod_counts: dict[tuple[int, int], tuple[int, int]] = {}   # (asset, level) -> (view, shadow) instances
        self._lod_selected = False
        self._shadow_selection: dict[tuple[int, int], tuple] = {}   # (asset, level) -> this frame's shadow casters
        self._shadow_culled = False   # the shadow buffers hold one cascade's casters, not the frame's
        self._cascade_counts: list[dict] = []   # per cascade of the last shadow pass: (asset, level) -> casters
        self._parity = 0   # which feedback buffer of a ping-pong pair the current frame uses
        self._instances_f32: list[np.ndarray] = []   # per asset: (N, 4, 4) float32 column-major instance matrices
        for a_index, asset in enumerate(self.assets):
            if options.animation is not None and asset.branches.triangle_count:
                from realtime.animation.runtime import TreeAnimation

                self.animations[a_index] = TreeAnimation(ctx, asset, options.animation)
            matrices = np.stack(asset.instances).astype(np.float64)
            lo, hi = asset.bbox()
            centre = 0.5 * (lo + hi)
            self.instance_data.append((matrices, centre, bound_margin * float(np.linalg.norm(hi - centre))))
            self._instances_f32.append(np.ascontiguousarray(matrices.transpose(0, 2, 1)).astype(np.float32))
            inst = self._keep(ctx.buffer(self._instances_f32[-1].tobytes()))
            self.visible_buffers.append(self._keep(ctx.buffer(reserve=inst.size)))
            levels = [(0, asset.branches, asset.leaves, None, None)]
            if options.lod is not None and asset.leaves.leaf_id is not None and asset.truth is not None:
                from realtime.lod import AssetLods

                lods = self.lods[a_index] = AssetLods(asset, matrices, options.lod, bound_margin=bound_margin)
                levels = [(k, lvl.asset.branches, lvl.asset.leaves, lvl.branch_vertices, lvl.leaf_vertices)
                          for k, lvl in enumerate(lods.levels)]
                n = len(asset.instances)
                for k in range(lods.n_levels):
                    self._lod_buffers[(a_index, k)] = (self._keep(ctx.buffer(reserve=n * 64)),
                                                       self._keep(ctx.buffer(reserve=n * 4)),
                                                       self._keep(ctx.buffer(reserve=n * 64)),
                                                       self._keep(ctx.buffer(reserve=n * 4)))
                    self._lod_counts[(a_index, k)] = (0, 0)
            full = {False: asset.branches, True: asset.leaves}
            for level, branches, leaves, b_map, l_map in levels:
                for mesh, is_leaf, on, vmap in ((branches, False, options.draw_branches, b_map),
                                                (leaves, True, options.draw_leaves, l_map)):
                    if mesh.triangle_count == 0 or not on:
                        continue
                    self._add_mesh(a_index, asset, mesh, is_leaf, level, vmap, full[is_leaf], inst)
        #: the far level's impostors (realtime.impostor_draw.ImpostorDraws), or None
        self.impostors = None
        if any(lods.impostor_level is not None for lods in self.lods.values()):
            self._setup_impostors()

    def _add_mesh(self, a_index: int, asset, mesh, is_leaf: bool, level: int, vertex_map, full_mesh, inst) -> None:
        """Upload one mesh (a level of ``asset``'s branches or leaves; ``vertex_map``: its vertices in
        ``full_mesh``, None for the full mesh) with the AO and animation data of the full mesh's vertices."""
        ctx, options = self.ctx, self.options
        if mesh.tangents is None:   # OBJ imports carry no tangents: derive them (the cached asset stays)
            mesh = replace(mesh, tangents=compute_tangents(mesh))
        uvs = mesh.uvs.copy()
        if options.flip_v and is_leaf:
            uvs[:, 1] = 1.0 - uvs[:, 1]
        ao_front, ao_back = self._mesh_ao(asset, is_leaf, full_mesh.vertex_count, vertex_map)
        vbo = self._keep(ctx.buffer(vertex_bytes(mesh.positions, mesh.normals, uvs, ao_front, ao_back)))
        ibo = self._keep(ctx.buffer(mesh.indices.astype(np.uint32).tobytes()))
        if level or a_index in self.lods:
            inst = self._lod_buffers[(a_index, level)][0]
        self.meshes.append(MeshDraw(vbo, ibo, inst, len(asset.instances), is_leaf, a_index, asset, mesh, uvs,
                                    level=level, vertex_map=vertex_map))
        if self.thesis or not is_leaf:   # the bark shader and the thesis leaf shader read tangents
            self.tangent_buffers[len(self.meshes) - 1] = self._keep(ctx.buffer(
                np.asarray(mesh.tangents, np.float32).tobytes()))
        if a_index in self.animations:
            anim = self.animations[a_index]
            if vertex_map is None:
                attributes = anim.attributes(mesh, is_leaf)
            else:   # the full mesh's animation data of the kept vertices: the level moves as L0 does
                source = full_mesh if full_mesh.tangents is not None else replace(
                    full_mesh, tangents=compute_tangents(full_mesh))
                attributes = anim.attributes(source, is_leaf)[vertex_map]
            attrs = self._keep(ctx.buffer(np.ascontiguousarray(attributes, np.float32).tobytes()))
            out = self._keep(ctx.buffer(reserve=mesh.vertex_count * 10 * 4))
            spare = self._keep(ctx.buffer(reserve=mesh.vertex_count * 10 * 4)) \
                if int(options.feedback_buffers) == 2 and not self.per_pass else None
            self.animated[len(self.meshes) - 1] = AnimatedMesh(anim, attrs, out, mesh.vertex_count, spare)

    def _setup_impostors(self) -> None:
        """Bake every level-of-detail asset's impostor with this renderer's own full-detail meshes,
        maps and AO (:func:`realtime.lod.impostor.bake_impostor`) and set up their draws."""
        from realtime.impostor_draw import ImpostorDraws

        spec = self.options.lod.impostor
        atlases = self._bake_impostors()
        self.impostors = ImpostorDraws(self.ctx, atlases, card=int(spec.card_grid),
                                       animations={a: self.animations[a] for a in atlases if a in self.animations},
                                       unshaded=self.options.shading == "unshaded", keep=self._keep)
        for prog in self.impostors.programs.values():
            self.use_frame_block(prog)

    def _bake_impostors(self) -> dict:
        """Asset index -> its :class:`realtime.lod.ImpostorAtlas`, baked now over the asset's bounding
        sphere from the current meshes, maps and AO vertex colours."""
        from realtime.lod.impostor import bake_impostor

        atlases = {}
        for a_index, lods in self.lods.items():
            if lods.impostor_level is None:
                continue
            lo, hi = self.assets[a_index].bbox()
            centre = 0.5 * (lo + hi)
            atlases[a_index] = bake_impostor(self, a_index, self.options.lod.impostor, centre=centre,
                                             radius=float(np.linalg.norm(hi - centre)))
        return atlases

    def _impostor_draws(self, *, shadow: bool) -> list[tuple]:
        """``(asset index, instance buffer, dither buffer or None, count)`` of the impostor level this
        frame: the view's selection, or (``shadow``) the shadow pass's."""
        out = []
        for a_index, lods in self.lods.items():
            k = lods.impostor_level
            if k is None:
                continue
            view, dither, shadow_inst, shadow_dither = self._lod_buffers[(a_index, k)]
            n_view, n_shadow = self._lod_counts[(a_index, k)]
            out.append((a_index, shadow_inst, shadow_dither, n_shadow) if shadow else (a_index, view, dither, n_view))
        return out

    def draw_impostor_depth(self, camera, *, view_proj: bytes, forward) -> None:
        """The impostors into the depth-first pass (``realtime/pipeline``; linear depth along ``forward``)."""
        if self.impostors is not None:
            self.impostors.draw("depth", self._impostor_draws(shadow=False), view_proj=view_proj, time=self.time,
                                eye=camera.position, uniforms={"u_camera_forward": tuple(float(x) for x in forward)})

    def _mesh_ao(self, asset, is_leaf: bool, n_full: int, vertex_map) -> tuple[np.ndarray, np.ndarray]:
        """The full mesh's AO (:meth:`_ao`), restricted to a level's vertices when ``vertex_map`` is given."""
        front, back = self._ao(asset, self.textures, is_leaf, n_full)
        if vertex_map is None:
            return front, back
        return front[vertex_map], back[vertex_map]

    def _thesis_setup(self, textures: LeafTextureSet) -> None:
        """Material uniforms and the extra textures of ``leaf_hl2.frag.glsl`` on units 8-15."""
        import moderngl

        from realtime import leaf_shading
        from scenes.leaf_material import leaf_material

        opt = self.options
        mat = opt.leaf_material
        if mat is None:
            mat = self.scene.leaf_material()
        self.material = leaf_material(mat) if isinstance(mat, str) else mat
        maps = leaf_shading.hl2_maps(textures, self._hl2_material(), opt.hl2_mode)
        ctx = self.ctx

        def array(layers):
            data = np.stack([uv_rows(np.asarray(a, np.float32)) for a in layers])
            _, h, w, c = data.shape
            tex = ctx.texture_array((w, h, len(layers)), c, np.ascontiguousarray(data).tobytes(), dtype="f4")
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            return tex

        units = {8: ("u_normal", make_texture(ctx, textures.normal)),
                 9: ("u_back_albedo", make_texture(ctx, np.asarray(textures.back_albedo)[..., :3])),
                 10: ("u_back_normal", make_texture(ctx, textures.back_normal)),
                 11: ("u_back_translucency", make_texture(ctx, textures.back_translucency)),
                 12: ("u_hl2_front_lit", array(maps["front_lit"])),
                 13: ("u_hl2_back_lit", array(maps["back_lit"])),
                 14: ("u_hl2_tint_front", make_texture(ctx, maps["tint_front"])),
                 15: ("u_hl2_tint_back", make_texture(ctx, maps["tint_back"]))}
        self.thesis_uniforms = {name: unit for unit, (name, _) in units.items()}
        self.thesis_uniforms.update(u_ior=float(self.material.ior),
                                    u_translucency_model=leaf_shading.TRANSLUCENCY_MODELS[opt.translucency_model])
        self.thesis_textures = {unit: self._keep(tex) for unit, (_, tex) in units.items()}
        self.sky_specular = None     # (prefiltered, table) the shader reads
        self._sky_specular_key = None
        if opt.sky_specular and opt.sky and self.scene.sky.model in ("constant", "preetham"):
            self._update_sky_specular()

    def _sky_specular_roughness(self) -> float:
        return float(min(max(self.material.roughness * self.params.roughness_scale, 1e-3), 1.0))

    def _update_sky_specular(self) -> None:
        """(Re)bake and upload the prefiltered sky when the sun, the sky or the roughness changed
        (:func:`realtime.bake.sky_specular.sky_specular_maps`, cached by content)."""
        import moderngl

        from realtime.bake.sky_specular import sky_specular_maps

        sky = self.scene.sky
        m, ior = self._sky_specular_roughness(), float(self.material.ior)
        key = (tuple(float(x) for x in self.scene.sun.unit_direction()), sky.model, float(sky.turbidity),
               float(sky.scale), tuple(sky.radiance), m, ior)
        if key == self._sky_specular_key:
            return
        prefiltered, table = sky_specular_maps(self.scene, m, ior)
        h, w = prefiltered.shape[:2]
        data = np.ascontiguousarray(prefiltered, np.float32).tobytes()   # row 0 = zenith, uploaded first
        tex = self.thesis_textures.get(SKY_SPECULAR_UNIT)
        if tex is None:
            tex = self._keep(self.ctx.texture((w, h), 3, data, dtype="f4"))
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x, tex.repeat_y = True, False
            self.thesis_textures[SKY_SPECULAR_UNIT] = tex
        else:
            tex.write(data)
        self.sky_specular = (prefiltered, table)
        self._sky_specular_key = key
        self.thesis_uniforms.update(u_sky_specular=SKY_SPECULAR_UNIT, u_sky_specular_enabled=1,
                                    u_spec_albedo=tuple(float(x) for x in table))

    def _hl2_material(self):
        """The leaf material of the HL2 bake: sigma_a and sigma_s scaled by ``hl2_sigma_scale`` (the bake
        is cached by content, :func:`realtime.leaf_shading.hl2_maps`)."""
        k = float(self.params.hl2_sigma_scale)
        m = self.material
        if k == 1.0:
            return m
        return replace(m, sigma_a_510=m.sigma_a_510 * k, sigma_s_510=m.sigma_s_510 * k,
                        sigma_a_rgb=tuple(x * k for x in m.sigma_a_rgb), sigma_s_rgb=tuple(x * k for x in m.sigma_s_rgb))

    def _shadow_settings(self) -> ShadowSettings:
        """``options.shadows`` (default :class:`ShadowSettings`), its "auto" cascades resolved for the
        scene (:func:`realtime.shadow.cascades_for`: a forest gets cascades, one tree the single map), with
        the bias and the filter radius of ``options.params`` when that is given."""
        from realtime.shadow import cascades_for

        base = self.options.shadows or ShadowSettings()
        base = replace(base, cascades=cascades_for(self.scene, base))
        if self.options.params is None:
            return base
        p = self.params
        return replace(base, bias_constant=p.shadow_bias_constant, bias_slope=p.shadow_bias_slope,
                        poisson_radius=p.shadow_filter_radius)

    def param_uniforms(self) -> dict:
        """The uniforms of :class:`realtime.params.ShadingParams` (``lib/ambient.glsl`` and the leaf shaders)."""
        p = self.params
        out = {"u_ao_strength": float(p.ao_strength), "u_sky_scale": float(p.sky_scale),
               "u_indirect_sun": float(p.indirect_sun), "u_translucency_scale": p.translucency_rgb()}
        if self.thesis:
            out["u_roughness"] = float(min(max(self.material.roughness * p.roughness_scale, 1e-3), 1.0))
        return out

    def set_params(self, params) -> set[str]:
        """Switch to new :class:`realtime.params.ShadingParams` on the live renderer (the tuner and the
        viewer do, between frames): uniforms at the next :meth:`draw`, the shadow bias and radius at the
        next :meth:`render_shadows`; the AO vertex colours (and the impostors baked from them) are
        re-written when a bounce albedo changed and the HL2 maps re-uploaded when the sigma scale did
        (both bakes cached by content). Returns the bakes that changed ("ao", "hl2")."""
        from realtime.params import ShadingParams, rebake_kinds

        if not isinstance(params, ShadingParams):
            raise CanopyError(f"set_params: a realtime.params.ShadingParams, not {type(params).__name__}")
        changed = rebake_kinds(self.params, params)
        self.params = params
        self.options.params = params
        self.shadow.settings = self._shadow_settings().validate()
        if "ao" in changed and self.options.ao:
            for d in self.meshes:
                n_full = (d.asset.leaves if d.is_leaf else d.asset.branches).vertex_count
                ao_front, ao_back = self._mesh_ao(d.asset, d.is_leaf, n_full, d.vertex_map)
                d.vbo.write(vertex_bytes(d.mesh.positions, d.mesh.normals, d.uvs, ao_front, ao_back))
            if self.ground is not None:
                self.ground.set_ao(self._ground_ao(self.ground.mesh))
            if self.impostors is not None:   # the far level carries the baked AO and its bounce colours
                self.impostors.update(self._bake_impostors())
        if self.thesis and self.sky_specular is not None:
            self._update_sky_specular()
        if "hl2" in changed and self.thesis:
            from realtime import leaf_shading

            maps = leaf_shading.hl2_maps(self.textures, self._hl2_material(), self.options.hl2_mode)
            for unit, key in ((12, "front_lit"), (13, "back_lit")):
                data = np.stack([uv_rows(np.asarray(a, np.float32)) for a in maps[key]])
                self.thesis_textures[unit].write(np.ascontiguousarray(data).tobytes())
                self.thesis_textures[unit].build_mipmaps()
        return changed

    def _ao(self, asset, textures, is_leaf: bool, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-vertex AO of the two hemispheres (+n, -n); ones when AO is off. The bounce albedos are the
        bake's times ``params.ao_leaf_albedo_scale`` / ``ao_bark_albedo_scale``
        (:func:`realtime.bake.cache.ao_for_params`)."""
        if not self.options.ao:
            return np.ones((n, 3), np.float32), np.ones((n, 3), np.float32)
        ao = self._ao_bake(asset, textures)
        if is_leaf:
            return ao["leaves_front"], ao["leaves_back"]
        return ao["branches"], ao["branches"]

    def _ao_bake(self, asset, textures) -> dict:
        """The asset's AO bake (:func:`realtime.bake.cache.ao_for_params`) with the scene's ground as a
        reflecting occluder (:func:`realtime.bake.cache.bake_ground`) unless ``options.ground`` is off."""
        from realtime.bake.cache import ao_for_params, bake_ground

        scales = (float(self.params.ao_leaf_albedo_scale), float(self.params.ao_bark_albedo_scale))
        key = (id(asset), scales)
        if key not in self._ao_cache:
            ground, ground_albedo = bake_ground(self.scene, asset) if self.options.ground else (None, None)
            self._ao_cache[key] = ao_for_params(asset, textures, bark_albedo=self.bark_reflectance,
                                                rays=self.options.ao_rays, bounces=self.options.ao_bounces,
                                                leaf_albedo_scale=scales[0], bark_albedo_scale=scales[1],
                                                ground=ground, ground_albedo=ground_albedo)
        return self._ao_cache[key]

    def _ground_ao(self, ground) -> np.ndarray | None:
        """The AO of the vertices of the ground mesh ``ground``: the tree bake's ground term when the scene
        is one tree placed at the origin (its bake's ground is the scene's,
        :func:`realtime.bake.cache.bake_ground`); for trees
        placed several times (groves, forests), each tree's baked ground patch carried to every instance
        and composed (:func:`realtime.bake.ground_ao.instanced_ground_ao`); None (1) without AO."""
        if not self.options.ao:
            return None
        n = ground.vertex_count
        trees = [a for a in self.assets if a.instances and a.branches.triangle_count + a.leaves.triangle_count]
        if len(trees) == 1 and len(trees[0].instances) == 1 and np.allclose(trees[0].instances[0], np.eye(4)):
            ao = self._ao_bake(trees[0], self.textures).get("ground")
            return ao if ao is not None and len(ao) == n else None
        from realtime.bake.cache import bake_ground
        from realtime.bake.ground_ao import instanced_ground_ao

        ao = np.ones((n, 3))
        for a in trees:
            patch_ao = self._ao_bake(a, self.textures).get("ground")
            patch, _ = bake_ground(self.scene, a)
            if patch_ao is None or patch is None:
                continue
            ao *= instanced_ground_ao(ground.positions, patch.positions, patch_ao, a.instances)
        return ao.astype(np.float32)

    def _keep(self, resource):
        self._resources.append(resource)
        return resource

    def vao(self, prog, k: int, *, culled: bool = False, shadow: bool = False):
        """Mesh ``k``'s vertex array for ``prog`` (cached): its instances, or the frustum-culled ones
        (``culled``); a level-of-detail mesh draws this frame's selection for the view, or with
        ``shadow`` for the shadow pass (:meth:`select_lod`)."""
        d = self.meshes[k]
        lod = (d.asset_index, d.level) in self._lod_buffers
        a = self.animated.get(k)
        parity = self._parity if a is not None and a.spare is not None else 0
        key = (prog.glo, k, culled and not lod, shadow and lod, parity)
        if key not in self._vaos:
            inst = self.visible_buffers[d.asset_index] if culled and not lod else d.instances
            extra = []
            if lod:
                view, dither, shadow_inst, shadow_dither = self._lod_buffers[(d.asset_index, d.level)]
                inst = shadow_inst if shadow else view
                extra = [(shadow_dither if shadow else dither, "1f/i", "in_lod_dither")]
            content = [(d.vbo, *vertex_format()), (inst, "16f/i", "in_model"), *extra]
            if k in self.tangent_buffers and k not in self.animated:
                content.append((self.tangent_buffers[k], "4f", "in_tangent"))
            if k in self.animated:
                a = self.animated[k]
                if self.per_pass:
                    content.append((a.attributes, "4f 1f 4f", "in_tangent", "in_branch", "in_weights"))
                else:  # positions and normals (and tangents) from this frame's transform feedback
                    out = a.current(parity)
                    moved = (out, "3f 3f 4f", "in_position", "in_normal", "in_tangent") \
                        if self.thesis or not d.is_leaf else (out, "3f 3f 16x", "in_position", "in_normal")
                    content = [moved, (d.vbo, *vertex_format("in_uv", "in_ao_front", "in_ao_back")),
                               (inst, "16f/i", "in_model"), *extra]
            self._vaos[key] = self._keep(self.ctx.vertex_array(prog, content, d.ibo, skip_errors=True))
        vao = self._vaos[key]
        if self.per_pass and k in self.animated:
            self.animated[k].animation.bind(prog, leaves=d.is_leaf, time=self.time)
        return vao

    def set_animation(self, params) -> None:
        """New animation parameters (the viewer edits them live); takes effect at the next
        :meth:`set_time`. Only for renderers built with an animation."""
        for anim in self.animations.values():
            anim.set_params(params)

    def set_time(self, seconds: float) -> None:
        """The animation time of the next frame; in feedback mode the vertices are animated now, once,
        for all passes (thesis section 6.4.1)."""
        import moderngl

        self.time = float(seconds)
        if self.per_pass or not self.animated:
            return
        self._parity = 1 - self._parity   # ping-pong: this frame's buffers (no effect with one buffer)
        for k, a in self.animated.items():
            d = self.meshes[k]
            if self._lod_selected and (d.asset_index, d.level) in self._lod_counts \
                    and not any(self._lod_counts[(d.asset_index, d.level)]):
                continue   # a level no instance draws this frame: nothing to animate
            fb = a.animation.feedback()
            key = ("feedback", k)
            if key not in self._vaos:
                self._vaos[key] = self._keep(self.ctx.vertex_array(fb.program, [
                    (d.vbo, *vertex_format("in_position", "in_normal")), (d.vbo, *vertex_format("in_uv")),
                    (a.attributes, "4f 1f 4f", "in_tangent", "in_branch", "in_weights")], skip_errors=True))
            a.animation.bind(fb.program, leaves=d.is_leaf, time=self.time)
            fb.use_target()
            self._vaos[key].transform(a.current(self._parity), mode=moderngl.POINTS, vertices=a.vertex_count)

    def _lod_flatten(self, d) -> float:
        """``1 - contrast`` of mesh ``d``'s level (:attr:`realtime.lod.LodLevel.contrast`); 0 without levels."""
        lods = self.lods.get(d.asset_index)
        if lods is None or d.level == 0 or not self.options.lod.contrast_correction:
            return 0.0
        return float(1.0 - lods.levels[d.level].contrast)

    def _count(self, d, *, shadow: bool) -> int:
        c = self._lod_counts.get((d.asset_index, d.level))
        return d.instance_count if c is None else c[1 if shadow else 0]

    def instances(self, k: int, *, shadow: bool = False, cascade: int | None = None) -> tuple[object, int]:
        """Mesh ``k``'s instance-matrix buffer and instance count for this frame: all instances, or a
        level of detail's selection for the view or (``shadow``) the shadow pass (no frustum culling
        of trees without levels); with ``cascade``, the count that cascade of the last shadow pass drew
        (:meth:`_shadow_draws`; the buffer then holds the last cascade's casters)."""
        d = self.meshes[k]
        buffers = self._lod_buffers.get((d.asset_index, d.level))
        buf = d.instances if buffers is None else buffers[2 if shadow else 0]
        if shadow and cascade is not None and cascade < len(self._cascade_counts):
            return buf, self._cascade_counts[cascade].get((d.asset_index, d.level), d.instance_count)
        return buf, self._count(d, shadow=shadow)

    def draw_calls(self, *, shadow: bool = False):
        """``(make_vao(program), instances, is_leaf)`` for every mesh with instances to draw, as the
        shadow pass (``shadow=True``: the levels of detail's shadow selection) and the depth-first pass
        take them."""
        return [((lambda prog, k=k: self.vao(prog, k, shadow=shadow)), self._count(d, shadow=shadow), d.is_leaf)
                for k, d in enumerate(self.meshes) if self._count(d, shadow=shadow)]

    def use_frame_block(self, program) -> None:
        """Point ``program``'s ``FrameData`` block (``lib/frame.glsl``) at :data:`FRAME_BLOCK_BINDING`."""
        if "FrameData" in program:
            program["FrameData"].binding = FRAME_BLOCK_BINDING

    def write_frame_block(self, camera) -> None:
        """This frame's camera and sun into the ``FrameData`` block (written only when they changed) and
        the block bound for the passes that read it."""
        light = self.lighting()
        data = np.zeros(12, np.float32)
        data[0:3], data[4:7], data[8:11] = camera.position, light["sun_dir"], light["sun_irradiance"]
        raw = data.tobytes()
        if raw != self._frame_bytes:
            self.frame_block.write(raw)
            self._frame_bytes = raw
        self.frame_block.bind_to_uniform_block(FRAME_BLOCK_BINDING)

    def begin_frame(self, camera, *, height_px: int) -> None:
        """Per-frame set-up, once before the frame's passes: the ``FrameData`` block
        (:meth:`write_frame_block`) and the levels of detail (:meth:`select_lod`) for an image
        ``height_px`` high."""
        self.write_frame_block(camera)
        self.shadow_camera = camera
        self.select_lod(camera, height_px=height_px)

    def select_lod(self, camera, *, height_px: int) -> None:
        """Choose this frame's level per tree instance (:class:`realtime.lod.AssetLods`) from ``camera``
        for an image ``height_px`` high, and write each level's instances (view: frustum-culled, with
        their dither values; shadow: every instance, ``shadow_offset`` levels coarser, cross-faded the
        same way; the cascades of a forest cull them per cascade, :meth:`render_shadows`). Call before the
        frame's :meth:`set_time`, :meth:`render_shadows` and :meth:`draw`; without levels, nothing."""
        if not self.lods:
            return
        vp = self.view_projection(camera)[0] if self.options.frustum_culling else None
        for a_index, lods in self.lods.items():
            visible = self._visible(a_index, vp) if vp is not None else None
            mats = self._instances_f32[a_index]
            for k, (idx, dither) in enumerate(lods.frame(camera, height_px=height_px, visible=visible)):
                view, dither_buf, _, _ = self._lod_buffers[(a_index, k)]
                if len(idx):
                    view.write(mats[idx].tobytes())
                    dither_buf.write(dither.tobytes())
                self._lod_counts[(a_index, k)] = (len(idx), 0)
            for k, (idx, dither) in enumerate(lods.shadow()):
                self._shadow_selection[(a_index, k)] = (idx, dither)
                self._write_shadow_instances(a_index, k, idx, dither)
        self._shadow_culled = False
        self._lod_selected = True

    def _write_shadow_instances(self, a_index: int, k: int, idx: np.ndarray, dither: np.ndarray) -> None:
        """Level ``k`` of asset ``a_index`` casts the instances ``idx`` (with their dither values) in the
        shadow pass."""
        _, _, shadow_buf, shadow_dither = self._lod_buffers[(a_index, k)]
        if len(idx):
            shadow_buf.write(self._instances_f32[a_index][idx].tobytes())
            shadow_dither.write(dither.tobytes())
        self._lod_counts[(a_index, k)] = (self._lod_counts[(a_index, k)][0], len(idx))

    def _shadow_draws(self, cascade: int | None, view_proj: np.ndarray | None) -> list:
        """The shadow pass's draws (:meth:`draw_calls`) for one cascade of the map (``view_proj``: its
        light matrix), its casters culled to the instances whose bounding sphere reaches into the
        cascade's tile (sun-space x and y; every depth towards the sun is kept); ``cascade`` None: the
        single map, every caster. Culling covers the assets with levels of detail (the forests the
        cascades are for); the others are drawn whole."""
        if self.lods and (cascade is not None or self._shadow_culled):
            for a_index, lods in self.lods.items():
                centres, radii = lods.selector.centres, lods.selector.radii
                inside = None
                if cascade is not None:
                    m = np.asarray(view_proj, np.float64)
                    clip = centres @ m[:2, :3].T + m[:2, 3]
                    reach = radii[:, None] * np.linalg.norm(m[:2, :3], axis=1)[None, :]
                    inside = np.all(np.abs(clip) <= 1.0 + reach, axis=1)
                for k in range(lods.n_levels):
                    idx, dither = self._shadow_selection[(a_index, k)]
                    if inside is not None:
                        keep = inside[idx]
                        idx, dither = idx[keep], dither[keep]
                    self._write_shadow_instances(a_index, k, idx, dither)
            self._shadow_culled = cascade is not None
            if cascade is not None:
                del self._cascade_counts[cascade:]
                self._cascade_counts.append({key: c[1] for key, c in self._lod_counts.items()})
        if cascade is None:
            self._cascade_counts.clear()
        return self.draw_calls(shadow=True)

    @property
    def drawn_triangles(self) -> int:
        """Triangles of the colour pass's meshes times the instances each draws (the last selection)."""
        cards = sum(n for *_, n in self._impostor_draws(shadow=False)) if self.impostors is not None else 0
        return int(sum(d.mesh.triangle_count * self._count(d, shadow=False) for d in self.meshes)
                   + cards * (self.impostors.card_triangles if self.impostors is not None else 0))

    def near_far(self, camera) -> tuple[float, float]:
        return _near_far(self._corners, np.asarray(camera.position, dtype=np.float64))

    def render_shadows(self) -> None:
        import moderngl

        self.ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.albedo.use(0)
        if self.lods and not self._lod_selected:
            raise CanopyError("levels of detail: call SceneRenderer.select_lod(camera, height_px=...) before the frame")
        sun = np.asarray(self.lighting()["sun_dir"])
        extra = []
        if self.impostors is not None:   # the impostor level's casters: cards facing the sun
            extra.append(lambda view_proj: self.impostors.draw(
                "shadow", self._impostor_draws(shadow=True), view_proj=view_proj, time=self.time, view_dir=sun))
        cam = self.shadow_camera   # cascades: fitted to the frame's camera and clip planes (begin_frame)
        near, far = self.view_projection(cam)[1:] if cam is not None else (None, None)
        self.shadow.render(self._shadow_draws, self.shadow_points(), sun,
                           alpha_cutoff=self.options.alpha_cutoff, extra=extra, camera=cam, near=near, far=far)

    def lighting(self) -> dict:
        """The sun and sky terms every pass uses, computed when the scene's sun or sky changed (the
        viewer edits them live) and kept otherwise: ``sun_dir`` (unit, towards the sun),
        ``sun_irradiance`` (W m^-2 RGB, :meth:`scenes.scene.Scene.sun_irradiance`) and ``sky_ambient``
        (:meth:`scenes.scene.Scene.sky_ambient`, a hemisphere quadrature for Preetham skies)."""
        key = (repr(self.scene.sun), repr(self.scene.sky), bool(self.options.sky))
        if key != self._lighting_key:
            model, L = self.scene.sky_ambient()
            self._lighting = {"sun_dir": tuple(float(x) for x in self.scene.sun.unit_direction()),
                              "sun_irradiance": tuple(float(x) for x in self.scene.sun_irradiance()),
                              "sky_ambient": (model, tuple(float(x) for x in L) if self.options.sky else (0.0, 0.0, 0.0))}
            self._lighting_key = key
        return self._lighting

    def view_projection(self, camera) -> tuple[np.ndarray, float, float]:
        """``(view_proj 4x4, near, far)`` of ``camera`` over the scene's bounds, computed once per camera."""
        key = (tuple(camera.position), tuple(camera.target), tuple(camera.up), camera.fov_y_deg, camera.width,
               camera.height)
        if key != self._vp_key:
            near, far = self.near_far(camera)
            self._vp = (view_projection(camera, near=near, far=far), near, far)
            self._vp_key = key
        return self._vp

    def shadow_points(self) -> np.ndarray:
        """The points the shadow map is fitted to: the trees' bounds and, with a ground, their shadows on
        it (each corner moved along the sun down to the ground's lowest point), so that the ground where
        the leaves' shadows fall lies inside the map (thesis section 6.3.4)."""
        pts = self.world_points
        if self.ground is None:
            return pts
        s = self.scene.sun.unit_direction()
        if s[1] <= 1e-3:
            return pts
        floor = float(self.ground.corners[0, :, 1].min())
        return np.vstack([pts, pts - np.outer((pts[:, 1] - floor) / s[1], s)])

    def sky_ambient(self) -> tuple[int, tuple[float, float, float]]:
        """The ambient sky uniforms of ``lib/sky.glsl`` (zero when the sky is switched off)."""
        return self.lighting()["sky_ambient"]

    def background(self) -> tuple[float, float, float]:
        """The clear colour: the constant sky, else black (other skies are drawn or composited)."""
        if self.options.sky and self.scene.sky.model == "constant":
            return tuple(float(x) for x in self.scene.sky.radiance)
        return (0.0, 0.0, 0.0)

    def _visible(self, a_index: int, view_proj: np.ndarray) -> np.ndarray:
        """Indices of the asset's instances whose world bounding sphere touches the frustum (planes
        from the rows of the clip matrix, Gribb & Hartmann 2001)."""
        spheres = self._world_spheres.get(a_index)
        if spheres is None:   # the instances do not move: their world spheres once
            matrices, centre, radius = self.instance_data[a_index]
            spheres = self._world_spheres[a_index] = (matrices[:, :3, :3] @ centre + matrices[:, :3, 3],
                                                      radius * np.linalg.norm(matrices[:, :3, 0], axis=1))
        centres, radii = spheres
        m = view_proj
        planes = np.stack([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2], m[3] - m[2]])
        planes /= np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
        dist = centres @ planes[:, :3].T + planes[:, 3]
        return np.flatnonzero(np.all(dist >= -radii[:, None], axis=1))

    def draw(self, camera, *, shadows: bool = True, window: tuple[float, float, float, float] | None = None,
             depth_prepassed: bool = False) -> None:
        """The colour pass of branches and leaves into the bound framebuffer (depth test on).
        ``shadows = False`` ignores the shadow map (for frames that skip the shadow pass);
        ``depth_prepassed``: the bound depth buffer already holds the trees' depth (the pipeline's
        depth-first pass, depth test ``<=``), so the trees and impostors draw with depth writes off: their
        shaders discard (alpha test, dither), and a shader that may discard while it writes depth loses the
        early depth test, shading every hidden layer of leaves; the ground, which that pass does not draw,
        writes its depth as before;
        ``window = (x0, y0, x1, y1)`` renders only that part of the view, in normalised device
        coordinates, stretched over the framebuffer (tiled rendering, thesis section 6.3.7)."""
        import moderngl

        scene, options = self.scene, self.options
        vp = self.view_projection(camera)[0]
        if window is not None:
            x0, y0, x1, y1 = window
            crop = np.eye(4)
            crop[0, 0], crop[0, 3] = 2.0 / (x1 - x0), -(x1 + x0) / (x1 - x0)
            crop[1, 1], crop[1, 3] = 2.0 / (y1 - y0), -(y1 + y0) / (y1 - y0)
            vp = crop @ vp
        view_proj = vp.T.astype(np.float32).tobytes()
        light = self.lighting()
        model, L = light["sky_ambient"]
        self.write_frame_block(camera)   # camera, sun: lib/frame.glsl (a no-op when begin_frame wrote them)
        uniforms = {"u_sky_model": model,
                    "u_sky_radiance": L, "u_alpha_cutoff": float(options.alpha_cutoff),
                    "u_translucency_enabled": int(bool(options.translucency)), "u_albedo": 0, "u_translucency": 1,
                    "u_bark_albedo": self.bark_reflectance, "u_parallax_scale": float(self.bark.parallax_scale),
                    "u_bark_repeat": float(scene.bark_textures.repeat),
                    "u_bark_mode": BARK_MODES[options.bark_shader], **BARK_UNITS}
        if self.thesis:
            if self.sky_specular is not None:
                self._update_sky_specular()     # the viewer moves the sun
            uniforms.update(self.thesis_uniforms)
        uniforms.update(self.param_uniforms())
        uniforms.update(self._leaf_means)
        for prog in (self.leaf_prog, self.bark_prog):
            w = self._writers[prog.glo]
            w.write("u_view_proj", view_proj)
            w.update(uniforms)
            if w.has("u_shadow_filter"):
                self.shadow.bind(prog, writer=w)
                if not shadows:
                    w.set("u_shadow_filter", 0)
        self.albedo.use(0)
        self.translucency.use(1)
        for unit, tex in self.thesis_textures.items():
            tex.use(unit)
        for unit, tex in self.bark_maps.items():
            tex.use(unit)
        self.ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        if self.lods and not self._lod_selected:
            raise CanopyError("levels of detail: call SceneRenderer.select_lod(camera, height_px=...) before the frame")
        visible = {}
        if options.frustum_culling:
            for a_index, (matrices, _, _) in enumerate(self.instance_data):
                if a_index in self.lods:   # select_lod culled them
                    continue
                idx = self._visible(a_index, vp)
                visible[a_index] = len(idx)
                if len(idx) and len(idx) < len(matrices):
                    self.visible_buffers[a_index].write(self._instances_f32[a_index][idx].tobytes())
        fbo = self.ctx.fbo
        if depth_prepassed:
            fbo.depth_mask = False
        try:
            for k, d in enumerate(self.meshes):
                prog = self.leaf_prog if d.is_leaf else self.bark_prog
                lod = (d.asset_index, d.level) in self._lod_counts
                count = self._count(d, shadow=False) if lod else visible.get(d.asset_index, d.instance_count)
                if count == 0:
                    continue
                if d.is_leaf:   # the level's contrast correction (lib/lod_dither.glsl; 0 for the full leaves)
                    self._writers[prog.glo].set("u_lod_flatten", self._lod_flatten(d))
                vao = self.vao(prog, k, culled=not lod and count < d.instance_count)
                vao.render(moderngl.TRIANGLES, instances=count)
            if self.impostors is not None:
                w = self.impostors.writers["color"]
                self.shadow.bind(self.impostors.program("color"), writer=w)
                if not shadows:
                    w.set("u_shadow_filter", 0)
                # the leaf programs' uniforms of this frame (sky, translucency switch, shading parameters); the
                # names the impostor program lacks are skipped
                self.impostors.draw("color", self._impostor_draws(shadow=False), view_proj=view_proj, time=self.time,
                                    eye=camera.position, uniforms=uniforms)
        finally:
            if depth_prepassed:
                fbo.depth_mask = True
        if self.ground is not None:     # last: it rebinds the bark units and the bark's colour uniforms
            self.ground.draw(self.bark_prog, BARK_UNITS, writer=self._writers[self.bark_prog.glo])
        self.drawn_instances = sum(visible.get(a, len(m)) for a, (m, _, _) in enumerate(self.instance_data)
                                   if a not in self.lods) + sum(
            len(lods.selection.levels) if lods.selection is not None else 0 for lods in self.lods.values())

    def release(self) -> None:
        for anim in self.animations.values():
            anim.release()
        self.shadow.release()
        for r in reversed(self._resources):
            r.release()
        self._resources.clear()
        self._vaos.clear()


def render_scene(scene: Scene, *, camera: str | None = None, textures: LeafTextureSet | None = None,
                 bark_textures: BarkTextureSet | None = None, options: RenderOptions | None = None,
                 ground_textures: BarkTextureSet | None = None) -> np.ndarray:
    """Render ``scene`` from ``camera``; returns H x W x 4 float32 (linear RGB radiance W m^-2 sr^-1,
    coverage alpha: 1 where geometry covers the pixel, 0 where the sky shows). Row 0 is the top.
    ``textures`` / ``bark_textures`` / ``ground_textures`` replace the scene's leaf / bark / ground texture
    sets."""
    options = (options or RenderOptions()).validate()
    cam = scene.camera(camera)
    s = int(options.supersample)
    width, height = cam.width * s, cam.height * s
    if max(width, height) > MAX_FRAMEBUFFER:
        raise CanopyError(f"{width}x{height} exceeds the {MAX_FRAMEBUFFER} framebuffer limit; lower supersample "
                          f"or render in tiles")
    renderer = SceneRenderer(scene, textures=textures, bark_textures=bark_textures, options=options,
                             ground_textures=ground_textures)
    ctx = renderer.ctx
    color = depth = fbo = None
    try:
        color = ctx.texture((width, height), 4, dtype="f4")
        depth = ctx.depth_renderbuffer((width, height))
        fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        renderer.begin_frame(cam, height_px=cam.height)   # output pixels: supersampling does not change the level
        if options.animation is not None:
            renderer.set_time(float(getattr(options.animation, "time", 0.0)))
        renderer.render_shadows()
        fbo.use()
        ctx.viewport = (0, 0, width, height)
        fbo.clear(*renderer.background(), 0.0, depth=1.0)
        renderer.draw(cam)
        raw = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype=np.float32).reshape(height, width, 4)
        sky_model = scene.sky.model
    finally:
        for r in (fbo, depth, color):
            if r is not None:
                r.release()
        renderer.release()
    image = raw[::-1]
    if s > 1:
        image = image.reshape(cam.height, s, cam.width, s, 4).mean(axis=(1, 3))
    if options.sky and sky_model != "constant":
        # the directly seen sky, composited exactly as the reference does (reference.render)
        image = image.copy()
        image[..., :3] += (1.0 - image[..., 3:4]) * scene.sky_radiance(cam.pixel_directions()).astype(np.float32)
    return np.ascontiguousarray(image, dtype=np.float32)
