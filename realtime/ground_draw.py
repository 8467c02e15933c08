"""The ground on the GPU: the scene's terrain patch (:mod:`scenes.ground`) in the forward renderer.

The ground is drawn with the bark program (``bark.frag.glsl``, :mod:`realtime.bark_shading` its NumPy
twin): the same normal-mapped (and, in the default mode, parallax-mapped) Lambert under the
shadow-mapped sun and the AO-scaled sky, with the ground's texture set bound on the bark's texture
units, its mean albedo as the Lambert mode's colour and one tile per uv unit (the mesh's uvs are world
metres over the tile size). It receives the shadow map, so the leaves' shadows fall on it (thesis
section 6.3.4), and does not cast into it (nothing lies below it). Its per-vertex AO is the tree bake's
ground term (:attr:`realtime.bake.ao.AOBake.ground`) when the scene holds one tree placed at the origin,
else 1 (a forest's ground is lit by the open sky; the shadow map still draws every tree's shadow).
The reference renders the very same mesh and maps (:func:`reference.scene_dict.mitsuba_scene_dict`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GroundDraw"]


class GroundDraw:
    """One ground patch resident on the GPU: vertex, index, tangent and identity-instance buffers and the
    albedo, normal and height maps; :meth:`draw` renders it with the bark program."""

    def __init__(self, ctx, mesh, textures, ao: np.ndarray | None, *, keep):
        from realtime.forward import make_texture, vertex_bytes

        self.mesh = mesh
        self.textures = textures
        self.mean_albedo = tuple(float(x) for x in textures.mean_albedo)
        self.parallax_scale = float(textures.parallax_scale)
        n = mesh.vertex_count
        ao = np.ones((n, 3), np.float32) if ao is None else np.asarray(ao, np.float32)
        self.ao = ao
        self.vbo = keep(ctx.buffer(vertex_bytes(mesh.positions, mesh.normals, mesh.uvs, ao, ao)))
        self.ibo = keep(ctx.buffer(mesh.indices.astype(np.uint32).tobytes()))
        self.tangents = keep(ctx.buffer(np.asarray(mesh.tangents, np.float32).tobytes()))
        self.instance = keep(ctx.buffer(np.eye(4, dtype=np.float32).tobytes()))
        # per-pass animation's vertex inputs, all zero: the ground does not bend (an unbound vec4 input
        # would read (0, 0, 0, 1), a full weight on the last level)
        self.still = keep(ctx.buffer(np.zeros((n, 5), np.float32).tobytes()))
        self.maps = [keep(make_texture(ctx, image, repeat=True))
                     for image in (textures.albedo, textures.normal, textures.height)]
        self._ctx = ctx
        self._keep = keep
        self._vaos: dict = {}
        p = np.asarray(mesh.positions, np.float64)
        lo, hi = p.min(axis=0), p.max(axis=0)
        #: the patch's world bounding box corners (1, 8, 3), for the clip planes
        self.corners = np.array([[[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]])

    def set_ao(self, ao: np.ndarray | None) -> None:
        """Re-write the per-vertex AO (None: 1), e.g. after the bounce albedos changed."""
        from realtime.forward import vertex_bytes

        m = self.mesh
        self.ao = np.ones((m.vertex_count, 3), np.float32) if ao is None else np.asarray(ao, np.float32)
        self.vbo.write(vertex_bytes(m.positions, m.normals, m.uvs, self.ao, self.ao))

    def vao(self, prog):
        from realtime.forward import vertex_format

        if prog.glo not in self._vaos:
            content = [(self.vbo, *vertex_format()), (self.instance, "16f/i", "in_model"),
                       (self.tangents, "4f", "in_tangent"), (self.still, "1f 4f", "in_branch", "in_weights")]
            self._vaos[prog.glo] = self._keep(self._ctx.vertex_array(prog, content, self.ibo, skip_errors=True))
        return self._vaos[prog.glo]

    def draw(self, prog, units: dict[str, int], *, writer=None) -> None:
        """Draw with the bark program ``prog`` (its frame uniforms already set): the ground's maps on the
        bark units ``units`` (uniform name -> unit), its mean albedo, parallax scale and one tile per uv.
        ``writer``: the program's :class:`realtime.uniforms.UniformWriter`, when the caller writes its
        uniforms through one (so that it knows the bark's values must be written again next frame)."""
        import moderngl

        for tex, unit in zip(self.maps, units.values()):
            tex.use(unit)
        for name, value in (("u_bark_albedo", self.mean_albedo), ("u_parallax_scale", self.parallax_scale),
                            ("u_bark_repeat", 1.0)):
            if writer is not None:
                writer.set(name, value)
            elif name in prog:
                prog[name].value = value
        self.vao(prog).render(moderngl.TRIANGLES, instances=1)
