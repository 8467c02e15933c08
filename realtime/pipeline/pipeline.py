"""The demo pipeline of thesis section 6.3, every pass switchable.

Per frame: vertex animation (transform feedback, once for all passes) -> shadow map -> depth-first pass (linear depth, 16F) -> colour pass reusing the depth ->
sky and sun disk -> light shafts (64 samples at a quarter of the resolution) -> luminance
downsampling and eye adaptation -> bloom (cutoff, 9x9 separable Gaussian on a downsampled target) ->
modified Reinhard with key, saturation and colour shift -> edge AA (depth-discontinuity 2x2 blur).

The linear HDR image before tone mapping (:meth:`Frame.hdr`, colour pass plus sky) is what the
comparison harness reads; the tone-mapped image (:meth:`Frame.ldr`) is what people see. Each pass is
timed with a GPU timer query (nanoseconds), which ``canopy bench`` reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from realtime.forward import RenderOptions, SceneRenderer
from realtime.glsl import load_glsl
from scenes.errors import CanopyError
from scenes.scene import Camera, Scene

__all__ = ["PipelineSettings", "Pipeline", "Frame", "PASSES", "SUN_ANGULAR_RADIUS_DEG"]

_HERE = Path(__file__).parent
_FS = _HERE.parent / "fullscreen.vert.glsl"
SUN_ANGULAR_RADIUS_DEG = 0.2667
SKY_DISTANCE_M = 1000.0
PASSES = ("animation", "shadow", "depth", "color", "sky", "shafts", "luminance", "bloom", "tonemap", "edge_aa")


@dataclass
class PipelineSettings:
    """Pass toggles and the post-processing parameters (thesis sections 6.3.2-6.3.6).

    ``key``: Reinhard's key value a; ``white``: the luminance mapped to white (relative to the key);
    ``saturation``: exponent s of (C/L)^s; ``color_shift``: RGB tint added to dark tones (Fig. 6.6);
    ``adaptation_tau_s``: eye-adaptation time constant (0: instant); ``bloom_cutoff``: relative
    luminance where bloom starts; ``shaft_*``: density, decay and strength of the light shafts;
    ``edge_threshold``: relative depth jump that marks an edge.
    """

    shadow: bool = True
    depth_prepass: bool = True
    sky: bool = True
    shafts: bool = True
    adaptation: bool = True
    bloom: bool = True
    tonemap: bool = True
    edge_aa: bool = True
    key: float = 0.18
    white: float = 4.0
    saturation: float = 1.0
    color_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    adaptation_tau_s: float = 0.5
    bloom_cutoff: float = 1.5
    bloom_strength: float = 1.0
    shaft_density: float = 0.9
    shaft_decay: float = 0.97
    shaft_strength: float = 0.15
    edge_threshold: float = 0.1


@dataclass
class Frame:
    """One rendered frame: readbacks on demand, and the GPU time of each pass in milliseconds."""

    pipeline: "Pipeline"
    timings_ms: dict[str, float] = field(default_factory=dict)

    def hdr(self) -> np.ndarray:
        """H x W x 4 float32 linear radiance before tone mapping (alpha = coverage), row 0 at the top."""
        return self.pipeline._read(self.pipeline.hdr_tex, 4)

    def ldr(self) -> np.ndarray:
        """H x W x 3 uint8 sRGB, tone mapped (and edge antialiased), row 0 at the top."""
        tex = self.pipeline.final_tex
        return self.pipeline._read(tex, 3)

    def linear_depth(self) -> np.ndarray:
        """H x W float32 metres along the view direction (the sky at 1,000 m)."""
        return self.pipeline._read(self.pipeline.lin_depth, 1)[..., 0]


class _Timers:
    def __init__(self, ctx, enabled: bool):
        self.ctx, self.enabled = ctx, enabled
        self.queries: dict = {}

    def __call__(self, name: str):
        import contextlib

        if not self.enabled:
            return contextlib.nullcontext()
        if name not in self.queries:
            self.queries[name] = self.ctx.query(time=True)
        return self.queries[name]

    def read(self) -> dict[str, float]:
        # a query with no result yet reads 2^32 - 1 ns on some drivers (Mesa's first frame): leave it out
        return {k: q.elapsed / 1e6 for k, q in self.queries.items() if q.elapsed < 0xFFFFFFFF}


class Pipeline:
    """The whole frame for one scene at one resolution; GPU resources live until :meth:`release`."""

    def __init__(self, scene: Scene, *, width: int, height: int, settings: PipelineSettings | None = None,
                 render_options: RenderOptions | None = None, textures=None, timers: bool = True, ctx=None):
        import moderngl

        if width < 16 or height < 16:
            raise CanopyError(f"pipeline size {width}x{height}: at least 16x16")
        self.settings = settings or PipelineSettings()
        opts = render_options or RenderOptions(supersample=1)
        self.renderer = SceneRenderer(scene, textures=textures, options=opts, ctx=ctx)
        self.ctx = ctx = self.renderer.ctx
        self.scene = scene
        self.width, self.height = width, height
        self._res: list = []
        self._timers = _Timers(ctx, timers)
        self._adapt_index = 0
        self._first_frame = True
        #: animation clock, seconds (advanced by each frame's dt unless :attr:`animation` is assigned)
        self.time = float(getattr(opts.animation, "time", 0.0)) if opts.animation is not None else 0.0
        self._animation = None

        def tex(w, h, c, dtype="f4", *, linear=True):
            t = ctx.texture((w, h), c, dtype=dtype)
            t.filter = (moderngl.LINEAR, moderngl.LINEAR) if linear else (moderngl.NEAREST, moderngl.NEAREST)
            t.repeat_x = t.repeat_y = False
            return self._keep(t)

        def prog(frag, vert=_FS):
            return self._keep(ctx.program(vertex_shader=load_glsl(vert), fragment_shader=load_glsl(_HERE / frag)))

        w, h = width, height
        self.depth_tex = self._keep(ctx.depth_texture((w, h)))
        self.depth_tex.compare_func = ""   # sampled as raw depth by the linearize pass
        self.hdr_tex = tex(w, h, 4, "f4")
        self.lin_depth = tex(w, h, 1, "f2", linear=False)
        self.fbo_depth = self._keep(ctx.framebuffer(color_attachments=[self.lin_depth], depth_attachment=self.depth_tex))
        self.fbo_hdr = self._keep(ctx.framebuffer(color_attachments=[self.hdr_tex], depth_attachment=self.depth_tex))
        self.fbo_lin = self._keep(ctx.framebuffer(color_attachments=[self.lin_depth]))
        q = (max(w // 4, 1), max(h // 4, 1))
        self.mask_tex, self.shaft_tex = tex(*q, 1, "f2"), tex(*q, 1, "f2")
        self.fbo_mask = self._keep(ctx.framebuffer([self.mask_tex]))
        self.fbo_shaft = self._keep(ctx.framebuffer([self.shaft_tex]))
        # luminance chain: each level a quarter of the previous side, down to 1x1
        self.lum_levels = []
        lw, lh = w, h
        while lw > 1 or lh > 1:
            lw, lh = max(lw // 4, 1), max(lh // 4, 1)
            t = tex(lw, lh, 1, "f4")
            self.lum_levels.append((t, self._keep(ctx.framebuffer([t]))))
        self.adapted = [tex(1, 1, 1, "f4", linear=False) for _ in range(2)]
        self.fbo_adapted = [self._keep(ctx.framebuffer([t])) for t in self.adapted]
        self.bloom_a, self.bloom_b = tex(*q, 4, "f2"), tex(*q, 4, "f2")
        self.bloom_half = tex(max(w // 2, 1), max(h // 2, 1), 4, "f2")
        self.fbo_bloom_a = self._keep(ctx.framebuffer([self.bloom_a]))
        self.fbo_bloom_b = self._keep(ctx.framebuffer([self.bloom_b]))
        self.fbo_bloom_half = self._keep(ctx.framebuffer([self.bloom_half]))
        self.ldr_tex, self.aa_tex = tex(w, h, 4, "f1"), tex(w, h, 4, "f1")
        self.fbo_ldr = self._keep(ctx.framebuffer([self.ldr_tex]))
        self.fbo_aa = self._keep(ctx.framebuffer([self.aa_tex]))
        self.black = tex(1, 1, 4, "f2")

        self.p_depth = self._keep(ctx.program(vertex_shader=load_glsl(_HERE.parent / "forward.vert.glsl",
                                                                      **self.renderer.vertex_defines),
                                              fragment_shader=load_glsl(_HERE / "depth.frag.glsl")))
        self.renderer.use_frame_block(self.p_depth)   # u_camera_pos from lib/frame.glsl
        self.p_linearize = prog("linearize.frag.glsl")
        self.p_sky = prog("sky.frag.glsl")
        self.p_mask = prog("shafts_mask.frag.glsl")
        self.p_shafts = prog("shafts.frag.glsl")
        self.p_lum = prog("luminance.frag.glsl")
        self.p_down = prog("downsample.frag.glsl")
        self.p_adapt = prog("adapt.frag.glsl")
        self.p_bright = prog("bright.frag.glsl")
        self.p_blur = prog("blur9.frag.glsl")
        self.p_tonemap = prog("tonemap.frag.glsl")
        self.p_aa = prog("edge_aa.frag.glsl")
        self.p_dome = self._keep(ctx.program(vertex_shader=load_glsl(_HERE / "sky_dome.vert.glsl"),
                                             fragment_shader=load_glsl(_HERE / "sky_dome.frag.glsl")))
        self._dome_vao = None
        self._dome_key = None
        self._fs_vaos = {}
        self._writers: dict = {}   # program glo -> its change-only realtime.uniforms.UniformWriter
        self.final_tex = self.aa_tex

    @property
    def animation(self):
        """The animation parameters; assigning them (the viewer does, every frame) updates the trees and
        makes their ``time`` the animation clock. Needs a pipeline built with an animation."""
        return self._animation

    @animation.setter
    def animation(self, params) -> None:
        self._animation = params
        self.renderer.set_animation(params)

    # ------------------------------------------------------------------------------------------
    def _keep(self, r):
        self._res.append(r)
        return r

    def _dome(self):
        """The Preetham dome's vertex array, rebuilt when the sun or the turbidity change."""
        from scenes.sky import sky_dome

        key = (tuple(self.scene.sun.unit_direction()), self.scene.sky.turbidity)
        if key != self._dome_key:
            positions, indices, colours = sky_dome(key[0], key[1], subdivisions=4)
            vbo = self._keep(self.ctx.buffer(np.hstack([positions, colours]).astype(np.float32).tobytes()))
            ibo = self._keep(self.ctx.buffer(indices.astype(np.uint32).tobytes()))
            self._dome_vao = self._keep(self.ctx.vertex_array(self.p_dome, [(vbo, "3f 3f", "in_position", "in_color")], ibo))
            self._dome_key = key
        return self._dome_vao

    def _fs(self, program, fbo, size, **uniforms):
        """Draw a full-screen triangle with ``program`` into ``fbo``."""
        import moderngl

        key = program.glo
        if key not in self._fs_vaos:
            self._fs_vaos[key] = self._keep(self.ctx.vertex_array(program, []))
        w = self._writer(program)
        fbo.use()
        self.ctx.viewport = (0, 0, *size)
        unit = 5
        for name, value in uniforms.items():
            if hasattr(value, "use"):   # a texture: bound to the next unit, the sampler set to it
                value.use(unit)
                w.set(name, unit)
                unit += 1
            else:
                w.set(name, value)
        self._fs_vaos[key].render(moderngl.TRIANGLES, vertices=3)

    def _writer(self, program):
        from realtime.uniforms import UniformWriter

        w = self._writers.get(program.glo)
        if w is None:
            w = self._writers[program.glo] = UniformWriter(program)
        return w

    def _read(self, tex, components):
        """``tex`` as an array, row 0 at the top: uint8 for 8-bit targets, float32 otherwise."""
        np_dtype = {"f4": np.float32, "f1": np.uint8, "f2": np.float16}[tex.dtype]
        a = np.frombuffer(tex.read(), dtype=np_dtype).reshape(tex.height, tex.width, tex.components)
        a = a[::-1, :, :components]
        return np.ascontiguousarray(a if np_dtype is np.uint8 else a.astype(np.float32))

    # ------------------------------------------------------------------------------------------
    def render(self, camera: Camera, *, dt: float = 1.0 / 60.0, finish: bool = True) -> Frame:
        """Render one frame from ``camera`` (its width/height are ignored: the pipeline's size wins).
        ``finish=False`` returns as soon as the frame is submitted, leaving it in flight (no
        ``glFinish``, no timer readback: :attr:`Frame.timings_ms` stays empty); readbacks still wait."""
        import moderngl

        ctx, s, r = self.ctx, self.settings, self.renderer
        cam = Camera(position=camera.position, target=camera.target, up=camera.up, fov_y_deg=camera.fov_y_deg,
                     width=self.width, height=self.height)
        size = (self.width, self.height)
        vp_matrix, near, far = r.view_projection(cam)   # once per frame, for every pass below
        vp_bytes = vp_matrix.T.astype(np.float32).tobytes()
        forward = np.subtract(cam.target, cam.position)
        forward = forward / np.linalg.norm(forward)
        T = self._timers
        light = r.lighting()
        sun_dir = np.asarray(light["sun_dir"])

        r.begin_frame(cam, height_px=self.height)   # the frame block and the levels of detail, before every pass
        with T("animation"):
            if r.animated:
                if self._animation is not None:  # an external clock (the viewer edits the parameters)
                    self.time = float(getattr(self._animation, "time", self.time))
                else:
                    self.time += 0.0 if self._first_frame else dt
                r.set_time(self.time)
        with T("shadow"):
            if s.shadow:
                r.render_shadows()

        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        with T("depth"):
            self.fbo_depth.use()
            ctx.viewport = (0, 0, *size)
            self.fbo_depth.clear(SKY_DISTANCE_M, 0.0, 0.0, 0.0, depth=1.0)
            if s.depth_prepass:
                w = self._writer(self.p_depth)
                w.write("u_view_proj", vp_bytes)
                w.update({"u_camera_forward": tuple(forward),
                          "u_alpha_cutoff": float(r.options.alpha_cutoff), "u_albedo": 0})
                r.albedo.use(0)
                for make_vao, n, is_leaf in r.draw_calls():
                    w.set("u_alpha_test", int(is_leaf))
                    make_vao(self.p_depth).render(moderngl.TRIANGLES, instances=n)
                r.draw_impostor_depth(cam, view_proj=vp_bytes, forward=forward)
                if r.ground is not None:
                    # the terrain too: the shafts' sky mask and edge AA read this pass's linear depth, where
                    # a missing ground would read as sky (as the depth-buffer path below has it)
                    w.set("u_alpha_test", 0)
                    r.ground.vao(self.p_depth).render(moderngl.TRIANGLES, instances=1)
        with T("color"):
            self.fbo_hdr.use()
            ctx.viewport = (0, 0, *size)
            if s.depth_prepass:   # keep the depth of the depth-first pass, clear colour only
                self.fbo_hdr.depth_mask = False
                self.fbo_hdr.clear(0.0, 0.0, 0.0, 0.0)
                self.fbo_hdr.depth_mask = True
            else:
                self.fbo_hdr.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            if s.depth_prepass:
                ctx.depth_func = "<="
            r.draw(cam, shadows=s.shadow, depth_prepassed=s.depth_prepass)
            ctx.depth_func = "<"
        if not s.depth_prepass:
            ctx.disable(moderngl.DEPTH_TEST)
            self._fs(self.p_linearize, self.fbo_lin, size, u_depth=self.depth_tex, u_near=near, u_far=far,
                     u_sky_distance=SKY_DISTANCE_M)
        with T("sky"):
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<="
            self.fbo_hdr.depth_mask = False
            sun_solid_angle = 2 * math.pi * (1 - math.cos(math.radians(SUN_ANGULAR_RADIUS_DEG)))
            sun_radiance = tuple(x / sun_solid_angle for x in light["sun_irradiance"]) if s.sky else (0.0,) * 3
            cos_radius = math.cos(math.radians(SUN_ANGULAR_RADIUS_DEG))
            vp = vp_matrix
            if self.scene.sky.model == "constant" or not s.sky:
                sky = tuple(float(x) for x in self.scene.sky.radiance) if s.sky else (0.0, 0.0, 0.0)
                self.p_sky["u_inv_view_proj"].write(np.linalg.inv(vp).T.astype(np.float32).tobytes())
                self._fs(self.p_sky, self.fbo_hdr, size, u_camera_pos=tuple(cam.position), u_sky_radiance=sky,
                         u_sun_dir=tuple(sun_dir), u_sun_radiance=sun_radiance, u_sun_cos_radius=cos_radius)
            else:
                dome = self._dome()
                w = self._writer(self.p_dome)
                w.write("u_view_proj", vp_bytes)
                w.update({"u_camera_pos": tuple(cam.position), "u_radius": float(0.5 * (near + far)),
                          "u_sun_dir": light["sun_dir"], "u_sun_radiance": sun_radiance, "u_sun_cos_radius": cos_radius,
                          "u_scale": float(self.scene.sky.scale)})
                self.fbo_hdr.use()
                ctx.viewport = (0, 0, *size)
                dome.render(moderngl.TRIANGLES)
            self.fbo_hdr.depth_mask = True
            ctx.depth_func = "<"
            ctx.disable(moderngl.DEPTH_TEST)
        q = self.mask_tex.size
        with T("shafts"):
            sun_clip = vp_matrix @ np.r_[np.asarray(cam.position) + sun_dir * far, 1.0]
            visible = float(sun_clip[3] > 0 and s.shafts)
            sun_uv = tuple((sun_clip[:2] / sun_clip[3] * 0.5 + 0.5).tolist()) if sun_clip[3] > 0 else (0.5, 0.5)
            if s.shafts:
                self._fs(self.p_mask, self.fbo_mask, q, u_linear_depth=self.lin_depth, u_sky_distance=SKY_DISTANCE_M)
                self._fs(self.p_shafts, self.fbo_shaft, q, u_mask=self.mask_tex, u_sun_uv=sun_uv,
                         u_density=s.shaft_density, u_decay=s.shaft_decay, u_visible=visible)
            else:
                self.fbo_shaft.clear(0.0, 0.0, 0.0, 0.0)
        with T("luminance"):
            src, src_size = self.hdr_tex, size
            for k, (t, fbo) in enumerate(self.lum_levels):
                p = self.p_lum if k == 0 else self.p_down
                self._fs(p, fbo, t.size, u_source=src, u_texel=(1.0 / src_size[0], 1.0 / src_size[1]))
                src, src_size = t, t.size
            prev, nxt = self._adapt_index, 1 - self._adapt_index
            blend = 1.0 if (self._first_frame or not s.adaptation or s.adaptation_tau_s <= 0) else \
                1.0 - math.exp(-dt / s.adaptation_tau_s)
            self._fs(self.p_adapt, self.fbo_adapted[nxt], (1, 1), u_log_average=src, u_previous=self.adapted[prev],
                     u_blend=blend)
            self._adapt_index = nxt
            adapted = self.adapted[nxt]
        with T("bloom"):
            if s.bloom:
                half = self.bloom_half.size
                self._fs(self.p_bright, self.fbo_bloom_half, half, u_source=self.hdr_tex, u_adapted=adapted,
                         u_key=s.key, u_cutoff=s.bloom_cutoff)
                self._fs(self.p_down, self.fbo_bloom_a, q, u_source=self.bloom_half,
                         u_texel=(0.5 / half[0], 0.5 / half[1]))
                self._fs(self.p_blur, self.fbo_bloom_b, q, u_source=self.bloom_a, u_direction=(1.0 / q[0], 0.0))
                self._fs(self.p_blur, self.fbo_bloom_a, q, u_source=self.bloom_b, u_direction=(0.0, 1.0 / q[1]))
            else:
                self.fbo_bloom_a.clear(0.0, 0.0, 0.0, 0.0)
        with T("tonemap"):
            sun_colour = np.asarray(light["sun_irradiance"], dtype=np.float64)
            sun_colour = sun_colour / max(float(sun_colour.max()), 1e-9) * s.shaft_strength
            key = s.key if s.tonemap else 1.0
            self._fs(self.p_tonemap, self.fbo_ldr, size, u_hdr=self.hdr_tex, u_bloom=self.bloom_a,
                     u_shafts=self.shaft_tex, u_adapted=adapted, u_key=key,
                     u_white=s.white if s.tonemap else 1e6, u_saturation=s.saturation,
                     u_color_shift=tuple(s.color_shift), u_bloom_strength=s.bloom_strength if s.bloom else 0.0,
                     u_shaft_color=tuple(sun_colour.tolist()) if s.shafts else (0.0, 0.0, 0.0))
        with T("edge_aa"):
            if s.edge_aa:
                self._fs(self.p_aa, self.fbo_aa, size, u_ldr=self.ldr_tex, u_linear_depth=self.lin_depth,
                         u_texel=(1.0 / size[0], 1.0 / size[1]), u_threshold=s.edge_threshold)
                self.final_tex = self.aa_tex
            else:
                self.final_tex = self.ldr_tex
        self._first_frame = False
        frame = Frame(self)
        if finish:
            ctx.finish()
            frame.timings_ms = self._timers.read() if self._timers.enabled else {}
        return frame

    def release(self) -> None:
        self.renderer.release()
        for r in reversed(self._res):
            r.release()
        self._res.clear()
