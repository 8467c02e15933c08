"""The far level of detail: octahedral impostors baked by the real-time renderer itself (thesis section 7.2).

A tree's impostor is a ``G x G`` atlas of orthographic views of its full mesh (``L0``), one per
direction of an octahedral grid over the whole sphere of view directions (Praun & Hoppe 2003's
octahedral map; the impostor layout of Ryan Brucks' "Octahedral Impostors", 2018). Each view is a
``cell_px``-square cell covering the tree's bounding sphere. Four RGBA8 maps, every channel
premultiplied by coverage so that mipmapping averages what is there (and not the empty texels), store
what the leaf and bark shaders read from their meshes:

* ``albedo``: the diffuse reflectance of the surface seen (the leaf's albedo map, the bark's mean
  albedo), A: coverage;
* ``normal``: the unit normal turned towards the view, object space, ``0.5 n + 0.5``; A: the
  surface's depth along the view direction, ``0.5 + 0.5 (x - c) . d / R``;
* ``translucency``: the leaf's diffuse transmittance (0 for bark); A: the mean AO of the far side;
* ``ao``: the per-vertex multi-bounce AO of the side seen (thesis section 3.4), RGB.

At run time (``impostor.vert.glsl``, ``impostor.frag.glsl``) every instance is one camera-facing card
(a grid of ``card_grid`` x ``card_grid`` quads). The view direction picks its place on the octahedral
grid; the four surrounding views are blended bilinearly (weights continuous in the direction, so the
card does not pop as the camera moves around it), each looked up by projecting the card point along
that view's direction. The blended surface is lit with the same sun, shadow map, sky and AO terms as
the Lambertian leaf (``lib/leaf_lambert.glsl``); its coverage is turned into fragments by hashed alpha
(Wyman & McGuire 2017), so a distant crown keeps its mean coverage instead of losing it to the alpha
test, and the level-of-detail cross-fade dithers it in like any other level (``lib/lod_dither.glsl``).
With animation, the card's vertices sway with the trunk and the first-level branches
(:func:`sway_branches`; ``animation/animate.glsl``'s ``animate_branch`` on each card vertex, blended
by its distance to each branch in the card's plane), and the texels move with them, because the
lookups use the rest position.

What the far level leaves out, by design: the thesis shader's HL2 translucency map and Cook-Torrance
layer (the impostor is lit with the Lambertian leaf model's terms), the bark's normal and parallax maps
(its mean albedo, geometric normals) and leaf-scale motion (a leaf is below a texel there).

References
----------
Kusternig, A. (2009). Real-Time Rendering of Dynamic Vegetation. Diploma thesis, TU Wien, section 7.2.
Praun, E., Hoppe, H. (2003). Spherical parametrization and remeshing. ACM TOG 22(3) (the octahedral map).
Wyman, C., McGuire, M. (2017). Hashed Alpha Testing. Proc. I3D.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError

__all__ = ["ImpostorSpec", "ImpostorAtlas", "octahedral_encode", "octahedral_decode", "frame_directions",
           "frame_basis", "blend_frames", "sway_branches", "MAX_SWAY_BRANCHES", "bake_impostor"]

#: the most first-level branches a card vertex blends (the longest are kept): a uniform array's size
MAX_SWAY_BRANCHES = 32
#: how far out the card reaches, in bounding-sphere radii (perspective makes a near sphere look wider)
CARD_MARGIN = 1.05


@dataclass(frozen=True)
class ImpostorSpec:
    """``frames``: views per side of the octahedral grid (``frames^2`` views); ``cell_px``: texels per
    view side; ``card_grid``: quads per side of the run-time card (the sway's resolution);
    ``supersample``: each view is drawn ``supersample`` times larger and box-filtered down, so a texel's
    coverage is the area the tree covers in it (leaves are far below a texel at ``cell_px``)."""

    frames: int = 12
    cell_px: int = 64
    card_grid: int = 6
    supersample: int = 4

    def validate(self) -> "ImpostorSpec":
        if not 2 <= int(self.frames) <= 32:
            raise CanopyError(f"impostor frames {self.frames}: use 2 to 32 views per side of the octahedral grid")
        if not 8 <= int(self.cell_px) <= 512:
            raise CanopyError(f"impostor cell_px {self.cell_px}: use 8 to 512 texels per view")
        if int(self.frames) * int(self.cell_px) > 8192:
            raise CanopyError(f"impostor atlas {self.frames} x {self.cell_px} texels exceeds 8192; lower either")
        if not 1 <= int(self.card_grid) <= 32:
            raise CanopyError(f"impostor card_grid {self.card_grid}: use 1 to 32 quads per side")
        if not 1 <= int(self.supersample) <= 8 or int(self.supersample) * int(self.cell_px) > 4096:
            raise CanopyError(f"impostor supersample {self.supersample}: use 1 to 8, at most 4096 texels per drawn view")
        return self


def _sign_not_zero(x: np.ndarray) -> np.ndarray:
    return np.where(x >= 0.0, 1.0, -1.0)


def octahedral_encode(directions: np.ndarray) -> np.ndarray:
    """Unit directions (N, 3), +Y up, to the octahedral square [0, 1]^2 (N, 2): the upper hemisphere
    fills the inner diamond (the zenith at the centre), the lower one the four corners folded out
    (Praun & Hoppe 2003). ``impostor.vert.glsl``'s ``oct_encode`` is the same."""
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    d = d / np.abs(d).sum(axis=1, keepdims=True)
    p = d[:, [0, 2]].copy()
    low = d[:, 1] < 0.0
    folded = (1.0 - np.abs(p[:, ::-1])) * _sign_not_zero(p)
    p[low] = folded[low]
    return 0.5 * p + 0.5


def octahedral_decode(uv: np.ndarray) -> np.ndarray:
    """The inverse of :func:`octahedral_encode`: points of [0, 1]^2 (N, 2) to unit directions (N, 3)."""
    p = 2.0 * np.asarray(uv, np.float64).reshape(-1, 2) - 1.0
    y = 1.0 - np.abs(p).sum(axis=1)
    low = y < 0.0
    folded = (1.0 - np.abs(p[:, ::-1])) * _sign_not_zero(p)
    p = np.where(low[:, None], folded, p)
    d = np.stack([p[:, 0], y, p[:, 1]], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def frame_directions(frames: int) -> np.ndarray:
    """The view direction (towards the viewer, object space) of every atlas cell, (frames, frames, 3)
    indexed ``[j, i]`` (row j, column i): the octahedral grid's points ``(i, j) / (frames - 1)``."""
    g = np.arange(frames) / (frames - 1)
    u, v = np.meshgrid(g, g)
    return octahedral_decode(np.stack([u.ravel(), v.ravel()], axis=1)).reshape(frames, frames, 3)


def frame_basis(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(right, up)`` unit vectors (N, 3) of the image plane of views along ``directions`` (N, 3):
    ``right = up0 x d`` normalised, ``up = d x right``, with ``up0`` = +Y, or +Z within 0.1 degrees of
    the poles. ``impostor.vert.glsl``'s ``frame_basis`` is the same."""
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    up0 = np.where((np.abs(d[:, 1]) > 0.9999985)[:, None], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    right = np.cross(up0, d)
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    return right, np.cross(d, right)


def blend_frames(direction, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """The four atlas cells a view along ``direction`` (towards the viewer, object space) blends and
    their bilinear weights: ``(cells (4, 2) as (i, j), weights (4,))``, the weights summing to 1 and
    continuous in the direction."""
    g = octahedral_encode(np.asarray(direction, np.float64)[None])[0] * (frames - 1)
    i0 = np.clip(np.floor(g), 0, frames - 2)
    f = g - i0
    cells = np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) + i0.astype(int)
    w = np.array([(1 - f[0]) * (1 - f[1]), f[0] * (1 - f[1]), (1 - f[0]) * f[1], f[0] * f[1]])
    return cells, w


def sway_branches(data, *, limit: int = MAX_SWAY_BRANCHES) -> np.ndarray:
    """The first-level branches a card vertex follows (:class:`realtime.animation.hierarchy.AnimationData`):
    the ``limit`` longest non-adopted level-1 branches, as column indices of the branch data texture."""
    level1 = np.flatnonzero((np.asarray(data.level) == 1) & ~np.asarray(data.adopted, bool))
    order = np.argsort(-np.asarray(data.length)[level1], kind="stable")
    return level1[order[:limit]].astype(np.int32)


@dataclass
class ImpostorAtlas:
    """A baked impostor: the four maps (``(frames * cell_px, frames * cell_px, 4)`` float32 in [0, 1],
    row 0 the first row of cells, ``[j * cell_px, i * cell_px]`` the corner of cell ``(i, j)``; the
    module docstring), the bounding sphere (object space) and the spec."""

    albedo: np.ndarray
    normal: np.ndarray
    translucency: np.ndarray
    ao: np.ndarray
    centre: np.ndarray
    radius: float
    spec: ImpostorSpec

    def cell(self, name: str, i: int, j: int) -> np.ndarray:
        """One view's texels of map ``name`` (row 0: the view's bottom, as GL reads it)."""
        c = self.spec.cell_px
        return getattr(self, name)[j * c:(j + 1) * c, i * c:(i + 1) * c]

    def coverage(self) -> float:
        """Mean coverage over every view (a tree's crown density as the impostor sees it)."""
        return float(self.albedo[..., 3].mean())


def _ortho(radius: float) -> np.ndarray:
    """Orthographic projection of the box [-R, R]^2 x depth [R, 3R] in front of the eye."""
    r = float(radius)
    m = np.eye(4)
    m[0, 0] = m[1, 1] = 1.0 / r
    m[2, 2], m[2, 3] = -2.0 / (2.0 * r), -(4.0 * r) / (2.0 * r)
    return m


def bake_impostor(renderer, asset_index: int, spec: ImpostorSpec, *, centre: np.ndarray, radius: float
                  ) -> ImpostorAtlas:
    """Bake asset ``asset_index`` of ``renderer`` (a :class:`realtime.forward.SceneRenderer`, whose
    full-detail meshes, leaf maps, bark albedo and AO are drawn: the real-time renderer bakes its own
    far level) into an :class:`ImpostorAtlas` over the bounding sphere ``centre`` / ``radius``
    (object space, metres). One orthographic draw per view, ``impostor_bake.frag.glsl``."""
    import moderngl

    from realtime.camera import look_at
    from realtime.forward import vertex_format
    from realtime.glsl import load_glsl

    spec = spec.validate()
    ctx = renderer.ctx
    G, C, S = int(spec.frames), int(spec.cell_px), int(spec.supersample)
    here = Path(__file__).resolve().parent.parent   # realtime/: the renderer's shaders
    prog = ctx.program(vertex_shader=load_glsl(here / "forward.vert.glsl"),
                       fragment_shader=load_glsl(here / "impostor_bake.frag.glsl"))
    identity = ctx.buffer(np.eye(4, dtype=np.float32).tobytes())
    view_px = C * S
    targets = [ctx.texture((view_px, view_px), 4, dtype="f4") for _ in range(4)]
    depth = ctx.depth_renderbuffer((view_px, view_px))
    fbo = ctx.framebuffer(color_attachments=targets, depth_attachment=depth)
    maps = [np.zeros((G * C, G * C, 4), np.float32) for _ in range(4)]
    vaos = []
    try:
        for d in renderer.meshes:
            if d.asset_index != asset_index or d.level != 0:
                continue
            content = [(d.vbo, *vertex_format()), (identity, "16f/i", "in_model")]
            vaos.append((ctx.vertex_array(prog, content, d.ibo, skip_errors=True), d.is_leaf))
        c = np.asarray(centre, np.float64)
        prog["u_centre"].value = tuple(float(x) for x in c)
        prog["u_radius"].value = float(radius)
        for name, value in (("u_albedo", 0), ("u_translucency", 1), ("u_alpha_cutoff", float(renderer.options.alpha_cutoff)),
                            ("u_bark_albedo", renderer.bark_reflectance)):
            if name in prog:
                prog[name].value = value
        renderer.albedo.use(0)
        renderer.translucency.use(1)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        dirs = frame_directions(G)
        for j in range(G):
            for i in range(G):
                dvec = dirs[j, i]
                _, up = frame_basis(dvec[None])
                view = look_at(c + 2.0 * float(radius) * dvec, c, up[0])
                prog["u_view_proj"].write((_ortho(radius) @ view).T.astype(np.float32).tobytes())
                prog["u_frame_dir"].value = tuple(float(x) for x in dvec)
                fbo.use()
                ctx.viewport = (0, 0, view_px, view_px)
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                for vao, is_leaf in vaos:
                    prog["u_is_leaf"].value = int(is_leaf)
                    vao.render(moderngl.TRIANGLES)
                for m, t in zip(maps, targets):   # box filter: coverage becomes the covered area
                    texels = np.frombuffer(t.read(), np.float32).reshape(C, S, C, S, 4)
                    m[j * C:(j + 1) * C, i * C:(i + 1) * C] = texels.mean(axis=(1, 3))
    finally:
        for vao, _ in vaos:
            vao.release()
        for r in (fbo, depth, *targets, identity, prog):
            r.release()
    return ImpostorAtlas(*maps, centre=c, radius=float(radius), spec=spec)
