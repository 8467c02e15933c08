"""The floor of a frame: the same triangles and full-screen passes as a :class:`realtime.pipeline.Pipeline`,
drawn with trivial shaders, so that a frame time can be read against what the GPU does at all.

A :class:`FloorFrame` is built from a pipeline and shares its vertex, index and instance buffers:

* the transform-feedback pass (animated pipelines in ``"feedback"`` mode): a pass-through capture of
  the same vertices in the same 10-float layout (position, normal, tangent);
* the shadow pass: every mesh with the instances the pipeline's last frame drew in its shadow pass
  (levels of detail: that frame's selection), into a depth-only map of the pipeline's shadow size,
  once per cascade into the tiles of the same atlas (:func:`realtime.shadow.atlas_layout`);
* the depth and colour passes: every mesh with the instances of the last frame's view (levels of
  detail: that frame's selection; no frustum culling of trees without levels), constant colour;
* the post chain: one full-screen triangle with a constant fragment shader per full-screen pass of the
  pipeline, each at that pass's target size (sky, shaft mask and shafts at a quarter, the luminance
  chain down to 1x1, adaptation, bloom bright-pass at a half and its down-sample and two blurs, tone
  mapping, edge AA; :meth:`realtime.pipeline.Pipeline.render`, thesis section 6.3).

No textures, no alpha test, no lighting, no dither: the lower bound on the same work.
"""

from __future__ import annotations

from pathlib import Path

from scenes.errors import CanopyError

__all__ = ["FloorFrame", "fullscreen_pass_sizes"]

_HERE = Path(__file__).parent


def fullscreen_pass_sizes(pipe) -> list[tuple[int, int]]:
    """Target sizes of the pipeline's full-screen passes with every pass on, in drawing order."""
    size = (pipe.width, pipe.height)
    q = tuple(pipe.mask_tex.size)
    half = tuple(pipe.bloom_half.size)
    sizes = [size]                                   # sky (constant sky; a dome for Preetham: same pixels)
    sizes += [q, q]                                  # shaft mask, shafts
    sizes += [tuple(t.size) for t, _ in pipe.lum_levels]   # luminance chain
    sizes += [(1, 1)]                                # eye adaptation
    sizes += [half, q, q, q]                         # bloom: bright pass, down-sample, two blurs
    sizes += [size, size]                            # tone mapping, edge AA
    return sizes


class FloorFrame:
    """Trivial-shader twin of ``pipe`` (which must stay alive while this is used)."""

    def __init__(self, pipe, *, shadow_size: int, cascades: int = 1) -> None:
        import moderngl

        from realtime.glsl import load_glsl

        self.pipe = pipe
        ctx = self.ctx = pipe.ctx
        r = pipe.renderer
        self._res: list = []
        keep = self._keep
        self.geo = keep(ctx.program(vertex_shader=load_glsl(_HERE / "floor.vert.glsl"),
                                    fragment_shader=load_glsl(_HERE / "floor.frag.glsl")))
        self.fs = keep(ctx.program(vertex_shader=load_glsl(_HERE / "fullscreen.vert.glsl"),
                                   fragment_shader=load_glsl(_HERE / "floor.frag.glsl")))
        from realtime.forward import VERTEX_LAYOUT

        floats = sum(size for _, size in VERTEX_LAYOUT)
        if tuple(VERTEX_LAYOUT[:2]) != (("in_position", 3), ("in_normal", 3)):
            raise CanopyError("realtime.floor: the vertex layout no longer starts with position and normal")
        self.vaos = {False: [], True: []}   # per pass (view, shadow): (vao, mesh index)
        for k, d in enumerate(r.meshes):
            for shadow in (False, True):
                buf, _ = r.instances(k, shadow=shadow)
                self.vaos[shadow].append((keep(ctx.vertex_array(
                    self.geo, [(d.vbo, f"3f {4 * (floats - 3)}x", "in_position"), (buf, "16f/i", "in_model")], d.ibo)), k))
        self.feedback = []
        if r.animated and not r.per_pass:
            self.fb_prog = keep(ctx.program(vertex_shader=load_glsl(_HERE / "floor_feedback.vert.glsl"),
                                            varyings=["out_position", "out_normal", "out_tangent"]))
            self._fb_fbo = keep(ctx.simple_framebuffer((1, 1)))
            for k, a in r.animated.items():
                out = keep(ctx.buffer(reserve=a.vertex_count * 10 * 4))
                vao = keep(ctx.vertex_array(self.fb_prog, [(r.meshes[k].vbo, f"3f 3f {4 * (floats - 6)}x", "in_position",
                                                            "in_normal")]))
                self.feedback.append((vao, out, a.vertex_count))
        w, h = pipe.width, pipe.height
        from realtime.shadow import atlas_layout

        atlas, self.shadow_viewports = atlas_layout(int(cascades), int(shadow_size))
        self.shadow_depth = keep(ctx.depth_texture(atlas))
        self.fbo_shadow = keep(ctx.framebuffer(depth_attachment=self.shadow_depth))
        self.depth = keep(ctx.depth_texture((w, h)))
        self.hdr = keep(ctx.texture((w, h), 4, dtype="f4"))
        self.fbo_main = keep(ctx.framebuffer(color_attachments=[self.hdr], depth_attachment=self.depth))
        self.targets = []
        for size in fullscreen_pass_sizes(pipe):
            t = keep(ctx.texture(size, 4, dtype="f2"))
            self.targets.append((keep(ctx.framebuffer([t])), size))
        self.fs_vao = keep(ctx.vertex_array(self.fs, []))
        self._moderngl = moderngl

    def _keep(self, r):
        self._res.append(r)
        return r

    def render(self, view_proj_bytes: bytes, shadow_proj_bytes: bytes, *, finish: bool = False) -> None:
        """One floor frame: ``view_proj_bytes`` / ``shadow_proj_bytes`` are column-major float32 4x4."""
        mgl, ctx = self._moderngl, self.ctx
        for vao, out, n in self.feedback:
            self._fb_fbo.use()
            vao.transform(out, mode=mgl.POINTS, vertices=n)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.CULL_FACE | mgl.BLEND)
        self.fbo_shadow.use()
        ctx.viewport = (0, 0, *self.shadow_depth.size)
        self.fbo_shadow.clear(depth=1.0)
        self.geo["u_view_proj"].write(shadow_proj_bytes)
        r = self.pipe.renderer
        cascaded = len(self.shadow_viewports) > 1
        for c, viewport in enumerate(self.shadow_viewports):
            ctx.viewport = viewport
            for vao, k in self.vaos[True]:   # each cascade's casters as the renderer culled them
                n = r.instances(k, shadow=True, cascade=c if cascaded else None)[1]
                if n:
                    vao.render(mgl.TRIANGLES, instances=n)
        self.fbo_main.use()
        ctx.viewport = (0, 0, self.pipe.width, self.pipe.height)
        self.fbo_main.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.geo["u_view_proj"].write(view_proj_bytes)
        for func in ("<", "<="):   # the depth-first pass, then the colour pass over its depth (as the pipeline)
            ctx.depth_func = func
            for vao, k in self.vaos[False]:
                n = r.instances(k)[1]
                if n:
                    vao.render(mgl.TRIANGLES, instances=n)
        ctx.depth_func = "<"
        ctx.disable(mgl.DEPTH_TEST)
        for fbo, size in self.targets:
            fbo.use()
            ctx.viewport = (0, 0, *size)
            self.fs_vao.render(mgl.TRIANGLES, vertices=3)
        if finish:
            ctx.finish()

    def release(self) -> None:
        for r in reversed(self._res):
            r.release()
        self._res.clear()
