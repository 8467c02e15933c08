"""Shadow mapping for the sun (thesis sections 3.3.2 and 6.3.1).

An orthographic projection along the sun direction is fitted to the world-space bounds of every tree
instance, so the depth it stores is linear. The pass writes a depth texture (read with hardware
comparison: PCF) and the first two depth moments (for variance shadow maps, blurred by a 5x5 separable
Gaussian). Leaves are alpha tested in the pass, so they cast leaf-shaped shadows. The lookup lives in
``lib/shadow.glsl``.

Bias is constant plus slope-scaled, both given in shadow-map texels of world size, so one setting
works for a leaf and for a grove.

Cascaded shadow maps (thesis section 3.3.2 names them as the focusing technique for larger scenes,
its refs. [71] and [78]; the demo of the thesis drew one uniform map). With ``cascades`` = N > 1 the
view frustum between the camera's near plane and the farthest point a shadow can fall on is cut at
view depths :func:`cascade_splits` (the practical split scheme of Zhang et al. 2006: a mix of
logarithmic and uniform splits weighted by ``cascade_split``) and each slice gets its own orthographic
sun projection (:func:`fit_cascade`): the bounding sphere of the slice's 8 corners, so the map's size
does not change when the camera turns, with its centre snapped to whole texels of the fixed sun view,
so a moving camera slides the map by whole texels and the shadow edges do not shimmer (Dimitrov 2007,
"Cascaded Shadow Maps", NVIDIA; Engel 2007, "Cascaded shadow maps", ShaderX5). The depth range
reaches towards the sun over every caster of the scene, so trees outside a slice still cast into it.
A cascade whose sphere would be wider than the one map of the whole scene (far slices of a camera
that sees past the trees) takes that map instead: it is static, so it cannot shimmer, and never
coarser than the single map. The N maps are tiles of one depth texture (an atlas of 2 x 1 or 2 x 2
tiles of ``size`` texels: moderngl 5.13 has no depth texture arrays), so the lookup keeps one
``sampler2DShadow``; the bias keeps its meaning (texels) in every cascade's own texels. The lookup
(``lib/shadow.glsl``) picks the cascade by view depth and cross-fades into the next one over the last
``cascade_blend`` of each slice. With one cascade everything is the single map of before.

References
----------
* F. Zhang, H. Sun, L. Xu, L. K. Lun, "Parallel-split shadow maps for large-scale virtual
  environments", VRCIA 2006 (the practical split scheme); also GPU Gems 3, chapter 10 (2007).
* R. Dimitrov, "Cascaded Shadow Maps", NVIDIA Corporation white paper, 2007.
* W. Engel, "Cascaded shadow maps", ShaderX5, 2007.
* W. Donnelly, A. Lauritzen, "Variance shadow maps", I3D 2006.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import math

import numpy as np

from realtime.camera import look_at
from realtime.glsl import load_glsl
from scenes.errors import CanopyError

__all__ = ["ShadowSettings", "SHADOW_FILTERS", "SHADOW_SIZES", "MAX_CASCADES", "FOREST_CASCADES", "fit_sun_projection",
           "cascade_splits", "slice_corners", "slice_sphere", "sun_view", "fit_cascade", "fit_cascades", "Cascade", "SunFrame", "sun_frame", "cascades_for",
           "parse_cascades", "atlas_layout",
           "ShadowPass"]

_HERE = Path(__file__).parent
SHADOW_FILTERS = {"off": 0, "pcf": 1, "poisson12": 2, "vsm": 3}
SHADOW_SIZES = (1024, 2048, 4096)
#: the most cascades (the atlas's 2 x 2 tiles; ``lib/shadow.glsl``'s uniform arrays)
MAX_CASCADES = 4
#: cascades of a forest scene (``scenes.forest``) when the settings say "auto"
FOREST_CASCADES = 3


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
    #: 1 to 4 cascaded maps of ``size`` texels each, or "auto": :data:`FOREST_CASCADES` for a forest
    #: scene, else 1 (:func:`cascades_for`; the renderer resolves it from its scene)
    cascades: int | str = "auto"
    #: lambda of the practical split scheme (Zhang et al. 2006): 0 = uniform, 1 = logarithmic splits
    cascade_split: float = 0.75
    #: the fraction of each slice's depth range, at its far end, cross-faded into the next cascade
    cascade_blend: float = 0.1

    def validate(self) -> "ShadowSettings":
        if self.size not in SHADOW_SIZES:
            raise CanopyError(f"shadow map size {self.size}: choose one of {', '.join(map(str, SHADOW_SIZES))}")
        if self.filter not in SHADOW_FILTERS:
            raise CanopyError(f"shadow filter '{self.filter}': choose one of {', '.join(SHADOW_FILTERS)}")
        if self.bias_constant < 0 or self.bias_slope < 0 or self.poisson_radius < 0:
            raise CanopyError("shadow bias and Poisson radius must be >= 0 texels")
        c = self.cascades
        if c != "auto" and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 1 <= c <= MAX_CASCADES):
            raise CanopyError(f"shadow cascades = {c!r}: use 1 to {MAX_CASCADES}, or 'auto' (forests get "
                              f"{FOREST_CASCADES}, other scenes 1)")
        lam = self.cascade_split
        if not (isinstance(lam, (int, float)) and math.isfinite(lam) and 0.0 <= lam <= 1.0):
            raise CanopyError(f"shadow cascade_split = {lam!r}: the split scheme's lambda lies in [0, 1] "
                              f"(0 uniform, 1 logarithmic)")
        b = self.cascade_blend
        if not (isinstance(b, (int, float)) and math.isfinite(b) and 0.0 <= b <= 0.5):
            raise CanopyError(f"shadow cascade_blend = {b!r}: a fraction of each slice in [0, 0.5]")
        return self


def sun_view(points: np.ndarray, sun_dir: np.ndarray) -> tuple[np.ndarray, float]:
    """The world -> sun-eye matrix of every shadow map of ``points`` (N x 3, world): looking along
    ``-sun_dir`` at the centre of their bounding box from twice their bounding radius, and that radius.
    It depends on the sun and the scene only, never on the camera: the fixed texel grid of the cascades."""
    d = np.asarray(sun_dir, dtype=np.float64)
    d = d / np.linalg.norm(d)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = float(np.linalg.norm(points - centre, axis=1).max()) + 1e-6
    up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    return look_at(centre + 2.0 * radius * d, centre, up), radius


def _ortho(cx: float, cy: float, half: float, near: float, far: float) -> np.ndarray:
    """The orthographic projection of the sun-eye box centred on (cx, cy), ``half`` wide each side,
    depths ``near`` to ``far`` along the view (-z)."""
    proj = np.eye(4)
    proj[0, 0], proj[0, 3] = 1.0 / half, -cx / half
    proj[1, 1], proj[1, 3] = 1.0 / half, -cy / half
    proj[2, 2], proj[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return proj


def _sun_box(points: np.ndarray, sun_dir: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """:func:`sun_view` of ``points`` and their bounds (lo, hi) in that view's coordinates."""
    view, radius = sun_view(points, sun_dir)
    p = np.c_[points, np.ones(len(points))] @ view.T
    return view, radius, p[:, :3].min(axis=0), p[:, :3].max(axis=0)


def fit_sun_projection(points: np.ndarray, sun_dir: np.ndarray, *, margin: float = 1.02
                       ) -> tuple[np.ndarray, float, float]:
    """The light view-projection (4x4, OpenGL clip space) of an orthographic sun camera enclosing
    ``points`` (N x 3, world), its texel-independent width (metres) and depth range (metres)."""
    return _fit_box(*_sun_box(points, sun_dir), margin=margin)


def _fit_box(view: np.ndarray, radius: float, lo: np.ndarray, hi: np.ndarray, *, margin: float = 1.02
             ) -> tuple[np.ndarray, float, float]:
    """:func:`fit_sun_projection` from :func:`_sun_box`'s result."""
    half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1]) * margin
    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
    near, far = -hi[2] - 0.01 * radius, -lo[2] + 0.01 * radius   # eye looks down -z
    return _ortho(cx, cy, half, near, far) @ view, 2.0 * half, far - near


def cascade_splits(near: float, far: float, *, count: int, lam: float) -> np.ndarray:
    """The view depths (metres) ``C_0 = near < C_1 < ... < C_count = far`` that cut the frustum into
    ``count`` slices, by the practical split scheme of Zhang et al. 2006 (parallel-split shadow maps):
    ``C_i = lam * n (f / n)^(i / N) + (1 - lam) (n + (f - n) i / N)``, the logarithmic split (equal
    ratios: texels match the perspective's shrinking pixels) mixed with the uniform one by ``lam``."""
    if not (0.0 < near < far) or not 1 <= count <= MAX_CASCADES or not 0.0 <= lam <= 1.0:
        raise CanopyError(f"cascade splits of [{near}, {far}] m in {count} with lambda {lam}: need 0 < near < far, "
                          f"1 to {MAX_CASCADES} slices and lambda in [0, 1]")
    t = np.arange(count + 1, dtype=np.float64) / count
    c = lam * near * (far / near) ** t + (1.0 - lam) * (near + (far - near) * t)
    c[0], c[-1] = near, far
    return c


def _camera_frame(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The eye and its right, up and forward unit vectors (rows of :func:`realtime.camera.look_at`)."""
    view = look_at(camera.position, camera.target, camera.up)
    return np.asarray(camera.position, np.float64), view[0, :3], view[1, :3], -view[2, :3]


def _eye_forward(camera) -> tuple[np.ndarray, np.ndarray]:
    """The eye and the unit view direction (the per-frame part of :func:`_camera_frame`)."""
    eye = np.asarray(camera.position, np.float64)
    f = np.asarray(camera.target, np.float64) - eye
    return eye, f / math.sqrt(float(f @ f))


def _half_extent(camera, depth: float) -> tuple[float, float]:
    """Half width and half height (metres) of ``camera``'s view at view depth ``depth``."""
    if camera.ortho_size is not None:
        return 0.5 * float(camera.ortho_size[0]), 0.5 * float(camera.ortho_size[1])
    th = math.tan(math.radians(camera.fov_y_deg) / 2.0)
    return th * camera.width / camera.height * depth, th * depth


def slice_corners(camera, near: float, far: float) -> np.ndarray:
    """The 8 world corners (8 x 3) of ``camera``'s view frustum between view depths ``near`` and ``far``."""
    eye, right, up, fwd = _camera_frame(camera)
    out = []
    for depth in (near, far):
        hw, hh = _half_extent(camera, depth)
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                out.append(eye + fwd * depth + right * (sx * hw) + up * (sy * hh))
    return np.array(out)


def slice_sphere(camera, near: float, far: float) -> tuple[np.ndarray, float]:
    """The smallest sphere (world centre, radius in metres) around the frustum slice ``[near, far]``:
    its centre lies on the view axis where the near and the far corners are equally far,
    ``z = (n + f)(1 + a^2) / 2`` with ``a`` the corners' tangent (perspective; capped at ``f``), or at
    the middle (orthographic). The radius follows from the view's shape alone, so it does not change
    when the camera turns."""
    eye, fwd = _eye_forward(camera)
    wn, hn = _half_extent(camera, near)
    wf, hf = _half_extent(camera, far)
    if camera.ortho_size is not None:
        z = 0.5 * (near + far)
    else:
        a2 = (wf * wf + hf * hf) / (far * far)
        z = min(0.5 * (near + far) * (1.0 + a2), far)
    radius = max(math.sqrt((z - near) ** 2 + wn * wn + hn * hn), math.sqrt((far - z) ** 2 + wf * wf + hf * hf))
    return eye + fwd * z, radius


def _quantised(radius: float) -> float:
    """``radius`` rounded up to 16 steps per octave: round-off of the slice (a camera moving by a
    fraction of a texel) leaves the cascade's size, hence its texel grid, unchanged."""
    return float(2.0 ** (math.ceil(math.log2(radius) * 16.0 - 1e-9) / 16.0))


@dataclass(frozen=True)
class Cascade:
    """One cascade: ``view_proj`` (world -> its clip cube), the view depths of its slice (metres), its
    texel's width and its depth range (metres), and ``fitted``: "slice" (the slice's snapped sphere)
    or "scene" (the one map of the whole scene, for a slice wider than it)."""

    view_proj: np.ndarray
    near_depth: float
    far_depth: float
    texel_m: float
    depth_m: float
    fitted: str


def fit_cascade(view: np.ndarray, scene_fit: tuple[np.ndarray, float, float], scene_near: float, camera,
                near: float, far: float, *, size: int) -> Cascade:
    """The cascade of the slice ``[near, far]`` (view depths, metres) of ``camera``: the slice's bounding
    sphere (:func:`slice_sphere`, its radius :func:`_quantised`) in the fixed sun view ``view``
    (:func:`sun_view`), its centre snapped to whole texels of ``size``; depths from ``scene_near``
    (the casters' nearest depth towards the sun, sun-eye metres) to the sphere's far side. When the
    sphere is wider than ``scene_fit`` (:func:`fit_sun_projection`'s result for the scene), that."""
    centre, radius = slice_sphere(camera, near, far)
    r = _quantised(radius)
    if 2.0 * r >= scene_fit[1]:
        return Cascade(scene_fit[0], near, far, scene_fit[1] / size, scene_fit[2], "scene")
    c = view[:3, :3] @ centre + view[:3, 3]
    texel = 2.0 * r / size
    cx, cy = math.floor(c[0] / texel + 0.5) * texel, math.floor(c[1] / texel + 0.5) * texel
    z_near = min(scene_near, -c[2] - r) - 1e-3 * r
    z_far = -c[2] + r * (1.0 + 1e-3)
    return Cascade(_ortho(cx, cy, r, z_near, z_far) @ view, near, far, texel, z_far - z_near, "slice")


@dataclass(frozen=True)
class SunFrame:
    """What the cascades take from the sun and the casters, computed once per sun and scene
    (:func:`sun_frame`): the fixed sun view, the scene's single-map fit, the casters' nearest depth
    towards the sun (sun-eye metres) and the 8 corners of the casters' world bounding box."""

    view: np.ndarray
    scene_fit: tuple
    scene_near: float
    corners: np.ndarray


def sun_frame(points: np.ndarray, sun_dir: np.ndarray) -> SunFrame:
    """:class:`SunFrame` of the casters ``points`` (N x 3 world) under the sun ``sun_dir``."""
    view, radius, lo, hi = _sun_box(points, sun_dir)
    a, b = points.min(axis=0), points.max(axis=0)
    corners = np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])])
    return SunFrame(view, _fit_box(view, radius, lo, hi), float(-hi[2]) - 0.01 * radius, corners)


def fit_cascades(points: np.ndarray, sun_dir: np.ndarray, camera, near: float, far: float, *, count: int,
                 lam: float, size: int, frame: SunFrame | None = None) -> list[Cascade]:
    """The ``count`` cascades of ``camera`` (clip planes ``near``, ``far``) for the casters ``points``
    (N x 3 world points bounding every caster and where its shadow can fall): the slices of
    :func:`cascade_splits` between ``near`` and the farthest view depth of the points' bounding box
    (beyond it no shadow falls), each fitted by :func:`fit_cascade`. ``frame``: :func:`sun_frame` of
    ``points`` and ``sun_dir`` if already computed (then ``points`` is not read: per frame the cost
    does not grow with the scene)."""
    frame = frame if frame is not None else sun_frame(points, sun_dir)
    eye, fwd = _eye_forward(camera)
    reach = float(((frame.corners - eye) @ fwd).max())
    shadow_far = min(far, reach) if reach > near * 1.01 else far
    splits = cascade_splits(near, shadow_far, count=count, lam=lam)
    return [fit_cascade(frame.view, frame.scene_fit, frame.scene_near, camera, float(a), float(b), size=size)
            for a, b in zip(splits[:-1], splits[1:])]


def parse_cascades(text) -> int | str:
    """A ``--shadow-cascades`` value: "auto" or a whole number 1 to :data:`MAX_CASCADES`."""
    t = str(text).strip().lower()
    if t == "auto":
        return "auto"
    if not t.isdigit() or not 1 <= int(t) <= MAX_CASCADES:
        raise CanopyError(f"--shadow-cascades {text}: use 1 to {MAX_CASCADES}, or auto (forests get {FOREST_CASCADES}, "
                          f"other scenes 1)")
    return int(t)


def cascades_for(scene, settings: "ShadowSettings") -> int:
    """The number of cascades ``settings`` asks for on ``scene``: its ``cascades``, or for "auto"
    :data:`FOREST_CASCADES` when the scene is a forest (``scene.forest``: :mod:`scenes.forest`, the
    catalogue's ``forest-N`` and scene files with a ``[forest]``) and 1 otherwise (one tree, a grove seen
    from outside, the leaf scenes: the single map of the whole scene)."""
    if settings.cascades != "auto":
        return int(settings.cascades)
    return FOREST_CASCADES if getattr(scene, "forest", None) is not None else 1


def _atlas_grid(cascades: int) -> tuple[int, int]:
    """Columns and rows of the atlas's tiles: 1 x 1, 2 x 1, 2 x 2 (3 cascades leave one tile unused)."""
    return (1, 1) if cascades == 1 else (2, 1) if cascades == 2 else (2, 2)


def atlas_layout(cascades: int, size: int) -> tuple[tuple[int, int], list[tuple[int, int, int, int]]]:
    """The depth atlas of ``cascades`` maps of ``size`` texels: its (width, height) and each cascade's
    viewport (x, y, width, height), cascade ``i`` in column ``i % 2``, row ``i // 2``."""
    cols, rows = _atlas_grid(int(cascades))
    return (cols * size, rows * size), [((i % cols) * size, (i // cols) * size, size, size) for i in range(cascades)]


class ShadowPass:
    """GPU resources of the shadow pass for one render; call :meth:`render`, then :meth:`bind`.

    ``settings.cascades`` must be a number here ("auto" reads as 1: the renderer resolves it from its
    scene, :func:`cascades_for`). Changing ``settings`` (the viewer does) takes effect at the next
    :meth:`render`, which re-allocates the maps when the size or the number of cascades changed."""

    def __init__(self, ctx, settings: ShadowSettings, *, vertex_defines: dict | None = None):
        self.ctx = ctx
        self.settings = settings.validate()
        self.program = ctx.program(vertex_shader=load_glsl(_HERE / "forward.vert.glsl", **(vertex_defines or {})),
                                   fragment_shader=load_glsl(_HERE / "shadow_depth.frag.glsl"))
        self.blur = ctx.program(vertex_shader=load_glsl(_HERE / "fullscreen.vert.glsl"),
                                fragment_shader=load_glsl(_HERE / "vsm_blur.frag.glsl"))
        self.blur_vao = ctx.vertex_array(self.blur, [])
        self.light_view_proj = np.eye(4)
        self._fit_key = None      # (sun, settings) of the last fit, and its points: refit only when they change
        self._fit_points = None
        self._light_bytes = None  # light_view_proj as the float32 column-major bytes the programs take
        self._writer = None       # the depth program's realtime.uniforms.UniformWriter
        self.bias = (0.0, 0.0)
        #: this frame's cascades (:class:`Cascade`, empty with one map) and their lookup uniforms
        self.cascades: list[Cascade] = []
        self._cascade_uniforms: dict = {}
        self._cascade_key = None
        self._maps: list = []
        self._allocated = None
        self._allocate()

    @property
    def cascade_count(self) -> int:
        """The cascades the settings ask for ("auto": 1)."""
        c = self.settings.cascades
        return 1 if c == "auto" else int(c)

    def _allocate(self) -> None:
        """The depth atlas (``size`` texels per cascade tile) and its framebuffers; the VSM moments are
        made on the first VSM frame (:meth:`_moments`)."""
        import moderngl

        for r in reversed(self._maps):
            r.release()
        n, k = self.settings.size, self.cascade_count
        self.atlas, self.viewports = atlas_layout(k, n)
        self.depth = self.ctx.depth_texture(self.atlas)
        self.depth.compare_func = "<="
        self.depth.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.depth.repeat_x = self.depth.repeat_y = False
        # PCF and Poisson read the depth only: a depth-only target skips the per-texel RG32F moments
        # write (on the H100 the shadow pass scaled with the map's texel count: 0.44 / 1.24 / 4.62 ms
        # at 1024 / 2048 / 4096, docs/benchmarks.md)
        self.fbo_depth = self.ctx.framebuffer(depth_attachment=self.depth)
        self.moments = self.moments_tmp = self.fbo = self.fbo_tmp = self.fbo_blur = None
        self._maps = [self.depth, self.fbo_depth]
        self._allocated = (n, k)
        self._fit_key = None
        self._cascade_key = None

    def _moments(self):
        """The VSM moments texture of the atlas (made once, with its framebuffers)."""
        import moderngl

        if self.moments is None:
            self.moments = self.ctx.texture(self.atlas, 2, dtype="f4")
            self.moments_tmp = self.ctx.texture(self.atlas, 2, dtype="f4")
            for t in (self.moments, self.moments_tmp):
                t.filter = (moderngl.LINEAR, moderngl.LINEAR)
                t.repeat_x = t.repeat_y = False
            self.fbo = self.ctx.framebuffer(color_attachments=[self.moments], depth_attachment=self.depth)
            self.fbo_tmp = self.ctx.framebuffer(color_attachments=[self.moments_tmp])
            self.fbo_blur = self.ctx.framebuffer(color_attachments=[self.moments])
            self._maps += [self.moments, self.moments_tmp, self.fbo, self.fbo_tmp, self.fbo_blur]
        return self.moments

    def _fit(self, points: np.ndarray, sun_dir: np.ndarray, camera, near, far) -> None:
        """The single map's projection and bias (refit only when the sun, the settings or the points
        change) and, with cascades, this frame's cascades and their uniforms."""
        s = self.settings
        key = (tuple(float(x) for x in sun_dir), s.size, s.bias_constant, s.bias_slope)
        # the fit changes only with the sun, the settings or the points (held, so "is" cannot see a new
        # array at a recycled address; equal contents, as a renderer's shadow points with a ground are
        # each frame, keep the fit)
        old = self._fit_points
        if key != self._fit_key or (points is not old and not (old is not None and old.shape == points.shape
                                                               and np.array_equal(old, points))):
            self._sun_frame = sun_frame(points, sun_dir)
            self.light_view_proj, width_m, depth_m = self._sun_frame.scene_fit
            texel_m = width_m / s.size
            self.bias = (s.bias_constant * texel_m / depth_m, s.bias_slope * texel_m / depth_m)
            self._light_bytes = self.light_view_proj.T.astype(np.float32).tobytes()
            self._fit_key = key
            self._fit_points = points
            self._cascade_key = None
        k = self.cascade_count
        if k == 1:
            self.cascades = []
            return
        if camera is None or near is None or far is None:
            raise CanopyError("cascaded shadow maps need the frame's camera: call SceneRenderer.begin_frame(camera, "
                              "...) before render_shadows (or set ShadowSettings.cascades = 1)")
        ckey = (tuple(camera.position), tuple(camera.target), tuple(camera.up), camera.fov_y_deg, camera.width,
                camera.height, camera.ortho_size, float(near), float(far), k, float(s.cascade_split),
                float(s.cascade_blend))
        if ckey == self._cascade_key:
            return
        self.cascades = fit_cascades(points, sun_dir, camera, float(near), float(far), count=k,
                                     lam=float(s.cascade_split), size=s.size, frame=self._sun_frame)
        self._cascade_uniforms = self._lookup_uniforms(camera)
        self._cascade_key = ckey

    def _lookup_uniforms(self, camera) -> dict:
        """``lib/shadow.glsl``'s cascade uniforms: per cascade the world -> atlas clip matrix, the tile,
        the bias (its own texels over its own depth range), the slice's far depth and blend start; the
        view-depth plane of the camera."""
        s = self.settings
        cols, rows = _atlas_grid(len(self.cascades))
        mats = np.zeros((MAX_CASCADES, 4, 4), np.float32)
        tiles = np.zeros((MAX_CASCADES, 4), np.float32)
        params = np.zeros((MAX_CASCADES, 4), np.float32)
        half = 0.5 / np.array(self.atlas, np.float64)    # half a texel, atlas uv: taps stay inside the tile
        for i, c in enumerate(self.cascades):
            col, row = i % cols, i // cols
            tile = np.eye(4)
            tile[0, 0], tile[0, 3] = 1.0 / cols, (1.0 + 2.0 * col) / cols - 1.0
            tile[1, 1], tile[1, 3] = 1.0 / rows, (1.0 + 2.0 * row) / rows - 1.0
            mats[i] = (tile @ c.view_proj).T
            tiles[i] = (col / cols + half[0], row / rows + half[1], (col + 1) / cols - half[0],
                        (row + 1) / rows - half[1])
            blend = c.far_depth - float(s.cascade_blend) * (c.far_depth - c.near_depth)
            params[i] = (s.bias_constant * c.texel_m / c.depth_m, s.bias_slope * c.texel_m / c.depth_m,
                         c.far_depth, blend if i < len(self.cascades) - 1 else c.far_depth)
        eye, fwd = _eye_forward(camera)
        return {"u_cascade_view_proj": mats.tobytes(), "u_cascade_tile": tiles.tobytes(),
                "u_cascade_params": params.tobytes(),
                "u_cascade_depth_plane": (float(fwd[0]), float(fwd[1]), float(fwd[2]), float(-fwd @ eye))}

    def render(self, draws, points: np.ndarray, sun_dir: np.ndarray, *, alpha_cutoff: float, extra=(),
               camera=None, near: float | None = None, far: float | None = None) -> None:
        """``draws``: iterable of ``(vao_for(program), instances, is_leaf)`` callables' results, see
        :func:`realtime.forward.render_scene`, or a callable ``draws(cascade, view_proj)`` giving them
        per cascade (``cascade`` None and ``view_proj`` None: the single map; the renderer culls the
        casters per cascade that way); ``points``: world points bounding every caster (and where
        their shadows fall); ``extra``: callables ``f(light_view_proj_bytes)`` drawing other casters
        with their own programs into the bound map (the impostors, :mod:`realtime.impostor_draw`). With
        cascades, ``camera`` and its clip planes ``near``, ``far`` (metres): the frame's view the
        cascades are fitted to; every draw (and every ``extra``) is drawn once per cascade, into its
        tile's viewport, with that cascade's matrix."""
        import moderngl

        s = self.settings
        if s.filter == "off":
            return
        if (s.size, self.cascade_count) != self._allocated:
            self._allocate()
        self._fit(points, sun_dir, camera, near, far)
        from realtime.uniforms import UniformWriter

        if self._writer is None:
            self._writer = UniformWriter(self.program)
        w, prog = self._writer, self.program
        w.update({"u_alpha_cutoff": float(alpha_cutoff), "u_albedo": 0})
        vsm = s.filter == "vsm"
        if vsm:
            self._moments()
        target = self.fbo if vsm else self.fbo_depth
        target.use()
        if callable(draws):
            draws_for = draws
        else:
            fixed = list(draws)

            def draws_for(cascade, view_proj):
                return fixed
        if not self.cascades:
            w.write("u_view_proj", self._light_bytes)
            self.ctx.viewport = (0, 0, s.size, s.size)
            target.clear(1.0, 1.0, 0.0, 0.0, depth=1.0)
            for make_vao, instances, is_leaf in draws_for(None, None):
                w.set("u_alpha_test", int(is_leaf))
                make_vao(prog).render(moderngl.TRIANGLES, instances=instances)
            for draw_extra in extra:
                draw_extra(self._light_bytes)
        else:
            self.ctx.viewport = (0, 0, *self.atlas)
            target.clear(1.0, 1.0, 0.0, 0.0, depth=1.0)
            for k, (c, viewport) in enumerate(zip(self.cascades, self.viewports)):
                self.ctx.viewport = viewport
                light = c.view_proj.T.astype(np.float32).tobytes()
                w.write("u_view_proj", light)
                for make_vao, instances, is_leaf in draws_for(k, c.view_proj):
                    w.set("u_alpha_test", int(is_leaf))
                    make_vao(prog).render(moderngl.TRIANGLES, instances=instances)
                for draw_extra in extra:
                    draw_extra(light)
        if vsm:
            self.blur["u_source"].value = 4
            self.ctx.viewport = (0, 0, *self.atlas)
            for src, dst, direction in ((self.moments, self.fbo_tmp, (1.0 / self.atlas[0], 0.0)),
                                        (self.moments_tmp, self.fbo_blur, (0.0, 1.0 / self.atlas[1]))):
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
                  "u_shadow_moments": moments_unit, "u_cascade_count": max(len(self.cascades), 1)})
        if self.cascades:
            u = self._cascade_uniforms
            for name in ("u_cascade_view_proj", "u_cascade_tile", "u_cascade_params"):
                w.write(name, u[name])
            w.set("u_cascade_depth_plane", u["u_cascade_depth_plane"])
        self.depth.use(depth_unit)
        if self.moments is not None:
            self.moments.use(moments_unit)

    def release(self) -> None:
        for r in reversed(self._maps):
            r.release()
        self._maps = []
        for r in (self.blur_vao, self.blur, self.program):
            r.release()
