"""The impostor level's draws inside :class:`realtime.forward.SceneRenderer` (thesis section 7.2;
:mod:`realtime.lod.impostor` bakes the atlases).

One :class:`ImpostorDraws` per renderer: the card (a ``card_grid`` x ``card_grid`` grid of quads in
[-1, 1]^2, shared by every tree), three programs from ``impostor.vert.glsl`` / ``impostor.frag.glsl``
(colour; ``DEPTH_PASS``, the pipeline's depth-first pass; ``SHADOW_PASS``) and per tree asset its baked
atlas on texture units 20-23. Each draw is one instanced call per asset over the impostor level's
instances of this frame (the renderer's level-of-detail buffers: the view's, frustum-culled and
dithered, or the shadow pass's).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from realtime.glsl import load_glsl
from realtime.lod.impostor import MAX_SWAY_BRANCHES, sway_branches

__all__ = ["ImpostorDraws", "IMPOSTOR_UNITS", "card_grid"]

_HERE = Path(__file__).parent
#: texture units of the four impostor maps (the renderer's other maps use 0-19)
IMPOSTOR_UNITS = {"u_imp_albedo": 20, "u_imp_normal": 21, "u_imp_translucency": 22, "u_imp_ao": 23}
_MAPS = ("albedo", "normal", "translucency", "ao")


def card_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The card: ``(n + 1)^2`` corners in [-1, 1]^2 (float32, (V, 2)) and ``2 n^2`` triangles (uint32, (T, 3))."""
    g = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(g, g)
    corners = np.stack([x.ravel(), y.ravel()], axis=1).astype(np.float32)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    return corners, tris.astype(np.uint32)


def _rgba8(image: np.ndarray) -> bytes:
    """An atlas map (premultiplied values in [0, 1], (H, W, 4)) as RGBA8 bytes."""
    return np.ascontiguousarray(np.clip(np.round(np.asarray(image, np.float32) * 255.0), 0, 255)
                                .astype(np.uint8)).tobytes()


def _upload(ctx, image: np.ndarray):
    """An RGBA8 atlas texture (premultiplied values in [0, 1]) with trilinear mipmaps."""
    import moderngl

    h, w = image.shape[:2]
    tex = ctx.texture((w, h), 4, _rgba8(image), dtype="f1")
    tex.build_mipmaps()
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex


class ImpostorDraws:
    """The impostors of one renderer (module docstring). ``atlases``: asset index -> its
    :class:`realtime.lod.ImpostorAtlas`; ``animations``: asset index -> its
    :class:`realtime.animation.runtime.TreeAnimation` (the cards sway; empty for static trees)."""

    def __init__(self, ctx, atlases: dict, *, card: int, animations: dict, unshaded: bool, keep) -> None:
        self.ctx = ctx
        self.atlases = atlases
        self.animations = animations
        defines = {"ANIMATE": 1} if animations else {}
        vert = load_glsl(_HERE / "impostor.vert.glsl", **defines)
        colour = {"UNSHADED": 1} if unshaded else {}
        self.programs = {
            "color": keep(ctx.program(vertex_shader=vert, fragment_shader=load_glsl(_HERE / "impostor.frag.glsl", **colour))),
            "depth": keep(ctx.program(vertex_shader=vert, fragment_shader=load_glsl(_HERE / "impostor.frag.glsl",
                                                                                   DEPTH_PASS=1))),
            "shadow": keep(ctx.program(vertex_shader=vert, fragment_shader=load_glsl(_HERE / "impostor.frag.glsl",
                                                                                    SHADOW_PASS=1)))}
        from realtime.uniforms import UniformWriter

        self.writers = {name: UniformWriter(p) for name, p in self.programs.items()}
        corners, tris = card_grid(int(card))
        self.card_vbo = keep(ctx.buffer(corners.tobytes()))
        self.card_ibo = keep(ctx.buffer(tris.tobytes()))
        self.card_triangles = len(tris)
        self.textures = {a: [keep(_upload(ctx, getattr(atlas, m))) for m in _MAPS] for a, atlas in atlases.items()}
        #: per animated asset: (first-level branches followed, the padded uniform array of their columns)
        self.sway = {}
        for a, anim in animations.items():
            branches = [int(b) for b in sway_branches(anim.data)]
            self.sway[a] = (len(branches), branches + [0] * (MAX_SWAY_BRANCHES - len(branches)))
        self._keep = keep
        self._vaos: dict = {}

    def update(self, atlases: dict) -> None:
        """Replace the maps of the assets in ``atlases`` (asset index -> a re-baked
        :class:`realtime.lod.ImpostorAtlas` of the same spec) in place, mipmaps rebuilt."""
        for a, atlas in atlases.items():
            if a not in self.textures:
                raise KeyError(f"impostor update: asset {a} has no impostor")
            for tex, m in zip(self.textures[a], _MAPS):
                tex.write(_rgba8(getattr(atlas, m)))
                tex.build_mipmaps()
            self.atlases[a] = atlas

    def program(self, name: str):
        return self.programs[name]

    def _vao(self, name: str, a_index: int, instances, dither):
        key = (name, a_index, instances.glo)
        if key not in self._vaos:
            content = [(self.card_vbo, "2f", "in_corner"), (instances, "16f/i", "in_model")]
            if dither is not None:
                content.append((dither, "1f/i", "in_lod_dither"))
            self._vaos[key] = self._keep(self.ctx.vertex_array(self.programs[name], content, self.card_ibo,
                                                               skip_errors=True))
        return self._vaos[key]

    def draw(self, name: str, draws, *, view_proj: bytes, time: float, eye=None, view_dir=None,
             uniforms: dict | None = None) -> None:
        """Pass ``name`` ("color", "depth", "shadow") of every asset in ``draws``: an iterable of
        ``(asset index, instance buffer, dither buffer or None, instance count)``. The cards face
        ``eye`` (world) or, with ``view_dir`` (world, unit, towards the viewer: the sun), that
        direction; ``uniforms``: the pass's others (lighting, the depth pass's camera axis)."""
        import moderngl

        prog, w = self.programs[name], self.writers[name]
        w.write("u_view_proj", view_proj)
        if view_dir is not None:
            w.update({"u_imp_ortho": 1, "u_imp_view_dir": tuple(float(x) for x in view_dir)})
        else:
            w.update({"u_imp_ortho": 0, "u_imp_eye": tuple(float(x) for x in eye)})
        if uniforms:
            w.update(uniforms)
        for a_index, instances, dither, count in draws:
            if count <= 0 or a_index not in self.atlases:
                continue
            atlas = self.atlases[a_index]
            w.update({"u_imp_centre": tuple(float(x) for x in atlas.centre), "u_imp_radius": float(atlas.radius),
                      "u_imp_frames": int(atlas.spec.frames), **IMPOSTOR_UNITS})
            for tex, unit in zip(self.textures[a_index], IMPOSTOR_UNITS.values()):
                tex.use(unit)
            anim = self.animations.get(a_index)
            if anim is not None:
                anim.bind(prog, leaves=False, time=time)
                n_sway, columns = self.sway[a_index]
                w.set("u_sway_count", n_sway)
                if n_sway:
                    w.set("u_sway_branch", columns)
            self._vao(name, a_index, instances, dither).render(moderngl.TRIANGLES, instances=int(count))
