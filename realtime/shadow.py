"""Shadow mapping for the sun (thesis sections 3.3.2 and 6.3.1).

An orthographic projection along the sun direction is fitted to the world-space bounds of every tree
instance, so the depth it stores is linear. The pass writes a depth texture (read with hardware
comparison: PCF) and the first two depth moments (for variance shadow maps, blurred by a 5x5 separable
Gaussian). Leaves are alpha tested in the pass, so they cast leaf-shaped shadows. The lookup lives in
``lib/shadow.glsl``.

Bias is constant plus slope-scaled, both given in shadow-map texels of world size, so one setting
works for a leaf and for a grove.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from realtime.camera import look_at
from realtime.glsl import load_glsl
from scenes.errors import CanopyError

__all__ = ["ShadowSettings", "SHADOW_FILTERS", "SHADOW_SIZES", "fit_sun_projection", "ShadowPass"]

_HERE = Path(__file__).parent
SHADOW_FILTERS = {"off": 0, "pcf": 1, "poisson12": 2, "vsm": 3}
SHADOW_SIZES = (1024, 2048, 4096)


@dataclass
class ShadowSettings:
    """``size``: 1024, 2048 (default) or 4096 texels; ``filter``: off, pcf, poisson12 (default), vsm;
    ``bias_constant`` and ``bias_slope`` in texels; ``poisson_radius`` in texels.

    The bias and radius defaults are ``canopy tune --preset shadows``'s (docs/tuning.md): fitted against
    ray-traced sun visibility on tree-dense-ci near and far (128x128, CPU box, llvm_ad_rgb), they lowered
    the held-out error (inside camera, a second sun) by 24 % from the earlier 1.0 / 2.5 / 1.5."""

    size: int = 2048
    filter: str = "poisson12"
    bias_constant: float = 0.72
    bias_slope: float = 1.75
    poisson_radius: float = 1.23

    def validate(self) -> "ShadowSettings":
        if self.size not in SHADOW_SIZES:
            raise CanopyError(f"shadow map size {self.size}: choose one of {', '.join(map(str, SHADOW_SIZES))}")
        if self.filter not in SHADOW_FILTERS:
            raise CanopyError(f"shadow filter '{self.filter}': choose one of {', '.join(SHADOW_FILTERS)}")
        if self.bias_constant < 0 or self.bias_slope < 0 or self.poisson_radius < 0:
            raise CanopyError("shadow bias and Poisson radius must be >= 0 texels")
        return self


def fit_sun_projection(points: np.ndarray, sun_dir: np.ndarray, *, margin: float = 1.02
                       ) -> tuple[np.ndarray, float, float]:
    """The light view-projection (4x4, OpenGL clip space) of an orthographic sun camera enclosing
    ``points`` (N x 3, world), its texel-independent width (metres) and depth range (metres)."""
    d = np.asarray(sun_dir, dtype=np.float64)
    d = d / np.linalg.norm(d)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = float(np.linalg.norm(points - centre, axis=1).max()) + 1e-6
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    view = look_at(centre + 2.0 * radius * d, centre, up)
    p = np.c_[points, np.ones(len(points))] @ view.T
    lo, hi = p[:, :3].min(axis=0), p[:, :3].max(axis=0)
    half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1]) * margin
    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
    near, far = -hi[2] - 0.01 * radius, -lo[2] + 0.01 * radius   # eye looks down -z
    proj = np.eye(4)
    proj[0, 0], proj[0, 3] = 1.0 / half, -cx / half
    proj[1, 1], proj[1, 3] = 1.0 / half, -cy / half
    proj[2, 2], proj[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return proj @ view, 2.0 * half, far - near


class ShadowPass:
    """GPU resources of the shadow pass for one render; call :meth:`render`, then :meth:`bind`."""

    def __init__(self, ctx, settings: ShadowSettings, *, vertex_defines: dict | None = None):
        import moderngl

        self.ctx = ctx
        self.settings = settings.validate()
        n = settings.size
        self.program = ctx.program(vertex_shader=load_glsl(_HERE / "forward.vert.glsl", **(vertex_defines or {})),
                                   fragment_shader=load_glsl(_HERE / "shadow_depth.frag.glsl"))
        self.depth = ctx.depth_texture((n, n))
        self.depth.compare_func = "<="
        self.depth.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.depth.repeat_x = self.depth.repeat_y = False
        self.moments = ctx.texture((n, n), 2, dtype="f4")
        self.moments_tmp = ctx.texture((n, n), 2, dtype="f4")
        for t in (self.moments, self.moments_tmp):
            t.filter = (moderngl.LINEAR, moderngl.LINEAR)
            t.repeat_x = t.repeat_y = False
        self.fbo = ctx.framebuffer(color_attachments=[self.moments], depth_attachment=self.depth)
        # PCF and Poisson read the depth only: a depth-only target skips the per-texel RG32F moments
        # write (on the H100 the shadow pass scaled with the map's texel count: 0.44 / 1.24 / 4.62 ms
        # at 1024 / 2048 / 4096, docs/benchmarks.md)
        self.fbo_depth = ctx.framebuffer(depth_attachment=self.depth)
        self.fbo_tmp = ctx.framebuffer(color_attachments=[self.moments_tmp])
        self.fbo_blur = ctx.framebuffer(color_attachments=[self.moments])
        self.blur = ctx.program(vertex_shader=load_glsl(_HERE / "fullscreen.vert.glsl"),
                                fragment_shader=load_glsl(_HERE / "vsm_blur.frag.glsl"))
        self.blur_vao = ctx.vertex_array(self.blur, [])
        self.light_view_proj = np.eye(4)
        self._fit_key = None      # (sun, settings) of the last fit, and its points: refit only when they change
        self._fit_points = None
        self._light_bytes = None  # light_view_proj as the float32 column-major bytes the programs take
        self._writer = None       # the depth program's realtime.uniforms.UniformWriter
        self.bias = (0.0, 0.0)
        self._resources = [self.program, self.depth, self.moments, self.moments_tmp, self.fbo, self.fbo_depth, self.fbo_tmp,
                           self.fbo_blur, self.blur, self.blur_vao]

    def render(self, draws, points: np.ndarray, sun_dir: np.ndarray, *, alpha_cutoff: float, extra=()) -> None:
        """``draws``: iterable of ``(vao_for(program), instances, is_leaf)`` callables' results, see
        :func:`realtime.forward.render_scene`; ``points``: world points bounding every caster; ``extra``:
        callables ``f(light_view_proj_bytes)`` drawing other casters with their own programs into the
        bound map (the impostors, :mod:`realtime.impostor_draw`)."""
        import moderngl

        s = self.settings
        if s.filter == "off":
            return
        key = (tuple(float(x) for x in sun_dir), s.size, s.bias_constant, s.bias_slope)
        # the fit changes only with the sun, the settings or the points (held, so "is" cannot see a new
        # array at a recycled address)
        if key != self._fit_key or points is not self._fit_points:
            self.light_view_proj, width_m, depth_m = fit_sun_projection(points, sun_dir)
            texel_m = width_m / s.size
            self.bias = (s.bias_constant * texel_m / depth_m, s.bias_slope * texel_m / depth_m)
            self._light_bytes = self.light_view_proj.T.astype(np.float32).tobytes()
            self._fit_key = key
            self._fit_points = points
        from realtime.uniforms import UniformWriter

        if self._writer is None:
            self._writer = UniformWriter(self.program)
        w, prog = self._writer, self.program
        w.write("u_view_proj", self._light_bytes)
        w.update({"u_alpha_cutoff": float(alpha_cutoff), "u_albedo": 0})
        target = self.fbo if s.filter == "vsm" else self.fbo_depth
        target.use()
        self.ctx.viewport = (0, 0, s.size, s.size)
        target.clear(1.0, 1.0, 0.0, 0.0, depth=1.0)
        for make_vao, instances, is_leaf in draws:
            w.set("u_alpha_test", int(is_leaf))
            make_vao(prog).render(moderngl.TRIANGLES, instances=instances)
        for draw_extra in extra:
            draw_extra(self._light_bytes)
        if s.filter == "vsm":
            self.blur["u_source"].value = 4
            for src, dst, direction in ((self.moments, self.fbo_tmp, (1.0 / s.size, 0.0)),
                                        (self.moments_tmp, self.fbo_blur, (0.0, 1.0 / s.size))):
                dst.use()
                src.use(4)
                self.blur["u_direction"].value = direction
                self.blur_vao.render(moderngl.TRIANGLES, vertices=3)

    def bind(self, program, *, depth_unit: int = 2, moments_unit: int = 3, writer=None) -> None:
        """Set the lookup uniforms of ``lib/shadow.glsl`` on ``program`` and bind the textures;
        ``writer``: the program's :class:`realtime.uniforms.UniformWriter` (writes only changes)."""
        from realtime.uniforms import UniformWriter

        w = writer if writer is not None else UniformWriter(program)
        s = self.settings
        w.set("u_shadow_filter", SHADOW_FILTERS[s.filter])
        if s.filter == "off":
            return
        w.write("u_light_view_proj", self._light_bytes if self._light_bytes is not None else
                self.light_view_proj.T.astype(np.float32).tobytes())
        w.update({"u_shadow_bias_constant": float(self.bias[0]), "u_shadow_bias_slope": float(self.bias[1]),
                  "u_shadow_radius": float(s.poisson_radius), "u_shadow_map": depth_unit,
                  "u_shadow_moments": moments_unit})
        self.depth.use(depth_unit)
        self.moments.use(moments_unit)

    def release(self) -> None:
        for r in reversed(self._resources):
            r.release()
