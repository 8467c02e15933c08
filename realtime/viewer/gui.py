"""ImGui widgets of the viewer: its panels (:func:`draw_gui`), a generic dataclass editor and the frame-time history.

:func:`draw_gui` draws the viewer's window of collapsible panels (frame times, camera, camera path,
sun and sky, passes, post, shadows, forward pass, shading parameters, animation) over a live
:class:`realtime.viewer.app.Viewer`, editing its objects in place.

:func:`edit_dataclass` builds one widget per field from the field's *current value* (so it works for
dataclasses written elsewhere, e.g. :class:`realtime.animation.AnimationParams`, whatever their
annotations): ``bool`` -> checkbox, ``float`` -> slider, ``int`` -> integer slider, a tuple of 2-4
numbers -> a multi-component slider (or drag when no range is known); anything else is shown as text.
Ranges come from ``ranges`` (name -> (min, max[, "log"])) or a heuristic around the default value.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import fields, is_dataclass, replace

import numpy as np

from realtime.camera_path import INTERPOLATIONS, CameraPath
from realtime.viewer.fly import sun_angles, sun_direction
from scenes.errors import CanopyError

__all__ = ["draw_gui", "GUI_POS", "GUI_SIZE", "FrameHistory", "edit_dataclass", "field_kind", "default_range", "PIPELINE_RANGES", "SHADOW_RANGES",
           "HISTORY_LENGTH", "BOGUS_TIMER_MS"]

#: the GUI window's first position and size (pixels, top-left origin); the screenshot test looks there
GUI_POS = (8, 8)
GUI_SIZE = (380, 0)          # height 0: the window height minus the margins
HISTORY_LENGTH = 200
#: GPU timer results at or above this are unavailable queries (llvmpipe answers 2^32 - 1 ns at first)
BOGUS_TIMER_MS = 4000.0

#: slider ranges of PipelineSettings' parameters (the toggles need none)
PIPELINE_RANGES = {
    "key": (0.01, 1.0, "log"),
    "white": (0.5, 20.0, "log"),
    "saturation": (0.0, 2.0),
    "color_shift": (0.0, 0.2),
    "adaptation_tau_s": (0.0, 5.0),
    "bloom_cutoff": (0.0, 5.0),
    "bloom_strength": (0.0, 4.0),
    "shaft_density": (0.0, 2.0),
    "shaft_decay": (0.8, 1.0),
    "shaft_strength": (0.0, 1.0),
    "edge_threshold": (0.001, 1.0, "log"),
}
SHADOW_RANGES = {"bias_constant": (0.0, 10.0), "bias_slope": (0.0, 10.0), "poisson_radius": (0.0, 8.0),
                 "cascade_split": (0.0, 1.0), "cascade_blend": (0.0, 0.5)}


def field_kind(value) -> str | None:
    """``bool``, ``float``, ``int``, ``vecN`` (a tuple/list of N = 2..4 numbers) or None (not editable)."""
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (float, np.floating)):
        return "float"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (tuple, list, np.ndarray)) and 2 <= len(value) <= 4 and all(
            isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) for x in value):
        return f"vec{len(value)}"
    return None


def default_range(value) -> tuple[float, float]:
    """A slider range for a number (or numbers) without a declared range: 0..4x for positive defaults,
    symmetric for negative ones, 0..1 for zero."""
    m = float(np.max(np.abs(np.asarray(value, dtype=np.float64)))) if np.size(value) else 0.0
    hi = 1.0 if m == 0.0 else 4.0 * m
    lo = -hi if float(np.min(np.asarray(value, dtype=np.float64))) < 0 else 0.0
    return lo, hi


def edit_dataclass(obj, *, ranges: dict | None = None, skip=(), only=None, id_prefix: str = "") -> list[str]:
    """Draw widgets for ``obj``'s fields and write the edits back; returns the names that changed.

    ``only``: ``"bool"`` or ``"value"`` limits the widgets to toggles or to everything else.
    Must run between ``imgui.begin`` and ``imgui.end``.
    """
    from imgui_bundle import imgui

    if not is_dataclass(obj):
        raise TypeError(f"{type(obj).__name__} is not a dataclass")
    ranges = ranges or {}
    changed = []
    for f in fields(obj):
        if f.name in skip or f.name.startswith("_"):
            continue
        value = getattr(obj, f.name)
        kind = field_kind(value)
        if only == "bool" and kind != "bool" or only == "value" and kind == "bool":
            continue
        label = f"{f.name}##{id_prefix}{f.name}"
        rng = ranges.get(f.name)
        lo, hi = (rng[0], rng[1]) if rng else default_range(value) if kind not in (None, "bool") else (0, 1)
        flags = imgui.SliderFlags_.logarithmic.value if rng and len(rng) > 2 and rng[2] == "log" else 0
        if kind == "bool":
            hit, new = imgui.checkbox(label, bool(value))
        elif kind == "float":
            hit, new = imgui.slider_float(label, float(value), float(lo), float(hi), "%.4g", flags)
        elif kind == "int":
            hit, new = imgui.slider_int(label, int(value), int(math.floor(lo)), int(math.ceil(max(hi, lo + 1))))
        elif kind is not None:
            n = len(value)
            widget = {2: imgui.slider_float2, 3: imgui.slider_float3, 4: imgui.slider_float4}[n]
            hit, new = widget(label, [float(x) for x in value], float(lo), float(hi), "%.3g", flags)
            new = tuple(float(x) for x in new)
        else:
            imgui.text(f"{f.name}: {value!r}")
            continue
        if hit:
            setattr(obj, f.name, type(value)(new) if kind in ("bool", "float", "int") else new)
            changed.append(f.name)
    return changed


class FrameHistory:
    """The last ``length`` frames: CPU frame time and each pass's GPU time (milliseconds)."""

    def __init__(self, length: int = HISTORY_LENGTH):
        self.length = int(length)
        self.cpu_ms: deque = deque(maxlen=self.length)
        self.gpu_ms: dict[str, deque] = {}
        self.frames = 0

    def add(self, cpu_ms: float, timings_ms: dict[str, float] | None = None) -> None:
        self.frames += 1
        self.cpu_ms.append(float(cpu_ms))
        timings_ms = timings_ms or {}
        for name in list(self.gpu_ms) + [n for n in timings_ms if n not in self.gpu_ms]:
            series = self.gpu_ms.setdefault(name, deque([0.0] * (len(self.cpu_ms) - 1), maxlen=self.length))
            v = float(timings_ms.get(name, 0.0))
            series.append(v if 0.0 <= v < BOGUS_TIMER_MS else 0.0)

    def cpu(self) -> np.ndarray:
        return np.asarray(self.cpu_ms, dtype=np.float32)

    def gpu(self, name: str) -> np.ndarray:
        return np.asarray(self.gpu_ms.get(name, ()), dtype=np.float32)

    def gpu_total(self) -> np.ndarray:
        if not self.gpu_ms:
            return np.zeros(len(self.cpu_ms), np.float32)
        return np.sum([self.gpu(n) for n in self.gpu_ms], axis=0).astype(np.float32)

    def mean_cpu_ms(self, last: int = 30) -> float:
        a = self.cpu()[-last:]
        return float(a.mean()) if a.size else 0.0

    def latest(self) -> dict[str, float]:
        return {n: float(s[-1]) for n, s in self.gpu_ms.items() if s}


# ----------------------------------------------------------------------------------------------------
# the viewer's panels


def draw_gui(viewer, imgui) -> None:
    """The viewer's ImGui window (call between ``imgui.new_frame()`` and ``imgui.render()``)."""
    cond = imgui.Cond_.first_use_ever.value
    height = GUI_SIZE[1] or max(viewer.wnd.height - 2 * GUI_POS[1], 100)
    imgui.set_next_window_pos(imgui.ImVec2(*GUI_POS), cond)
    imgui.set_next_window_size(imgui.ImVec2(GUI_SIZE[0], height), cond)
    imgui.begin("Canopy viewer")
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    viewer.gui_rect = (float(pos.x), float(pos.y), float(size.x), float(size.y))
    imgui.push_item_width(-170)
    h = viewer.history
    gpu = h.latest()
    imgui.text(f"{viewer.scene.name}  {viewer.pipeline_size[0]}x{viewer.pipeline_size[1]}  "
               f"{1e3 / max(h.mean_cpu_ms(), 1e-3):.1f} fps")
    imgui.text(f"frame {h.mean_cpu_ms():.1f} ms   GPU {sum(gpu.values()):.1f} ms")
    if viewer.status:
        imgui.text_wrapped(viewer.status)

    if imgui.collapsing_header("Frame times", imgui.TreeNodeFlags_.default_open.value):
        _draw_graph(viewer, imgui)
    if imgui.collapsing_header("Camera", imgui.TreeNodeFlags_.default_open.value):
        _draw_camera(viewer, imgui)
    if imgui.collapsing_header("Camera path"):
        _draw_path(viewer, imgui)
    if imgui.collapsing_header("Sun", imgui.TreeNodeFlags_.default_open.value):
        _draw_sun(viewer, imgui)
    if imgui.collapsing_header("Passes", imgui.TreeNodeFlags_.default_open.value):
        edit_dataclass(viewer.settings, only="bool", id_prefix="pass.")
    if imgui.collapsing_header("Lighting and post", imgui.TreeNodeFlags_.default_open.value):
        edit_dataclass(viewer.settings, only="value", ranges=PIPELINE_RANGES, id_prefix="post.")
        if imgui.button("defaults##post"):
            from realtime.pipeline import PipelineSettings

            defaults = PipelineSettings()
            for f in fields(defaults):
                setattr(viewer.settings, f.name, getattr(defaults, f.name))
    if imgui.collapsing_header("Shadows", imgui.TreeNodeFlags_.default_open.value):
        _draw_shadows(viewer, imgui)
    if imgui.collapsing_header("Forward pass"):
        _draw_forward(viewer, imgui)
    if imgui.collapsing_header("Shading parameters"):
        _draw_params(viewer, imgui)
    if imgui.collapsing_header("Animation"):
        _draw_animation(viewer, imgui)
    imgui.pop_item_width()
    imgui.end()

def _draw_graph(viewer, imgui) -> None:
    h = viewer.history
    cpu = h.cpu()
    if not cpu.size:
        return
    implot = viewer.implot
    if implot is None:
        imgui.plot_lines("frame ms", cpu, graph_size=imgui.ImVec2(0, 80))
        return
    skip = 2 if cpu.size > 4 else 1 if cpu.size > 1 else 0     # the first frames compile shaders
    steady = np.r_[cpu[skip:], h.gpu_total()[skip:]]
    ymax = float(np.percentile(steady, 98)) * 1.25 + 1.0
    if implot.begin_plot("##frametimes", imgui.ImVec2(-1, 200)):
        implot.setup_axes("frame", "ms")
        implot.setup_axes_limits(0, h.length, 0, ymax, implot.Cond_.always.value)
        implot.setup_legend(implot.Location_.east.value, implot.LegendFlags_.outside.value)
        implot.plot_line("frame", cpu)
        implot.plot_line("GPU", h.gpu_total())
        for name in h.gpu_ms:
            implot.plot_line(name, h.gpu(name))
        implot.end_plot()
    latest = h.latest()
    if latest:
        imgui.text_wrapped("  ".join(f"{k} {v:.1f}" for k, v in latest.items()))

def _draw_camera(viewer, imgui) -> None:
    fly = viewer.fly
    p = fly.position
    imgui.text(f"pos {p[0]:.2f} {p[1]:.2f} {p[2]:.2f}  yaw {fly.yaw_deg:.0f} pitch {fly.pitch_deg:.0f}")
    hit, idx = imgui.combo("scene camera", viewer.camera_index, viewer.camera_names)
    if hit:
        viewer.camera_index = idx
        fly.set_camera(viewer.scene.camera(viewer.camera_names[idx]))
        viewer.playing = False
    _, fly.fov_y_deg = imgui.slider_float("fov y (deg)", fly.fov_y_deg, 10.0, 120.0, "%.1f")
    _, fly.speed = imgui.slider_float("speed (m/s)", fly.speed, 0.01 * viewer.extent + 1e-3, 5.0 * viewer.extent,
                                      "%.3g", imgui.SliderFlags_.logarithmic.value)
    _, fly.sensitivity = imgui.slider_float("look (deg/px)", fly.sensitivity, 0.02, 1.0, "%.2f")
    hit, scale = imgui.slider_float("render scale", viewer.render_scale, 0.25, 1.0, "%.2f")
    if hit:
        viewer.render_scale = scale
        viewer.request_resize(viewer.wnd.size)
    imgui.text_disabled("WASD/QE move, Shift fast, Ctrl slow, drag: look")

def _draw_path(viewer, imgui) -> None:
    rec = viewer.recorder
    path = rec.path
    imgui.text(f"{len(path)} keys, {path.duration:.2f} s{'  [REC]' if rec.recording else ''}"
               f"{'  [PLAY]' if viewer.playing else ''}")
    cam = viewer.fly.camera(*viewer.pipeline_size)
    if imgui.button("stop rec (R)" if rec.recording else "record (R)"):
        rec.toggle(cam)
    imgui.same_line()
    if imgui.button("add key (K)"):
        rec.add_key(cam)
    imgui.same_line()
    if imgui.button("stop (P)" if viewer.playing else "play (P)"):
        viewer.toggle_playback()
    imgui.same_line()
    if imgui.button("clear"):
        rec.clear()
        viewer.playing = False
    _, rec.interval = imgui.slider_float("key interval (s)", rec.interval, 0.05, 5.0, "%.2f")
    _, rec.manual_spacing = imgui.slider_float("manual spacing (s)", rec.manual_spacing, 0.1, 10.0, "%.1f")
    if path.keys:
        names = list(INTERPOLATIONS)
        hit, i = imgui.combo("interpolation", names.index(path.interpolation), names)
        if hit:
            path.interpolation = names[i]
        hit, t = imgui.slider_float("scrub (s)", viewer.play_time, 0.0, max(path.duration, 1e-3), "%.2f")
        if hit:
            viewer.play_time = t
            viewer.fly.set_camera(path.sample(path.start + t))
    _, viewer.path_file = imgui.input_text("file (.toml/.json)", viewer.path_file)
    if imgui.button("save"):
        try:
            viewer.status = f"saved {path.save(viewer.path_file)}"
        except CanopyError as exc:
            viewer.status = str(exc)
    imgui.same_line()
    if imgui.button("load"):
        try:
            rec.path = CameraPath.load(viewer.path_file)
            rec.clock = rec.path.end
            viewer.status = f"loaded {len(rec.path)} keys"
        except CanopyError as exc:
            viewer.status = str(exc)
    imgui.text_disabled("canopy path play SCENE FILE --out DIR --fps 30")

def _draw_sun(viewer, imgui) -> None:
    az, el = sun_angles(viewer.scene.sun.direction)
    hit_a, az = imgui.slider_float("azimuth (deg)", az, -180.0, 180.0, "%.1f")
    hit_e, el = imgui.slider_float("elevation (deg)", el, -10.0, 90.0, "%.1f")
    if hit_a or hit_e:
        viewer.scene.sun.direction = sun_direction(az, el)
    irr = [float(x) for x in viewer.scene.sun.irradiance]
    hit, irr = imgui.slider_float3("irradiance", irr, 0.0, 10.0, "%.2f")
    if hit:
        viewer.scene.sun.irradiance = tuple(float(x) for x in irr)
    sky = viewer.scene.sky
    editable = [f.name for f in fields(sky) if f.name != "model"]
    if editable:
        imgui.text(f"sky: {sky.model}")
        old = replace(sky)
        changed = edit_dataclass(sky, skip=("model",), ranges={"turbidity": (1.7, 10.0), "scale": (0.01, 10.0, "log"),
                                                               "radiance": (0.0, 1.0)}, id_prefix="sky.")
        if changed:
            try:
                sky.validate()
            except CanopyError as exc:
                for f in fields(sky):
                    setattr(sky, f.name, getattr(old, f.name))
                viewer.status = str(exc)

def _draw_shadows(viewer, imgui) -> None:
    from realtime.shadow import MAX_CASCADES, SHADOW_FILTERS, SHADOW_SIZES

    s = viewer.pipeline.renderer.shadow.settings
    names = list(SHADOW_FILTERS)
    hit, i = imgui.combo("filter", names.index(s.filter), names)
    if hit:
        viewer.set_shadow_settings(filter=names[i])
    sizes = [str(n) for n in SHADOW_SIZES]
    hit, i = imgui.combo("map size", sizes.index(str(s.size)), sizes)
    if hit:
        viewer.set_shadow_settings(size=SHADOW_SIZES[i])
    counts = [str(k) for k in range(1, MAX_CASCADES + 1)]   # the renderer resolved "auto" (realtime.shadow)
    hit, i = imgui.combo("cascades", viewer.pipeline.renderer.shadow.cascade_count - 1, counts)
    if hit:
        viewer.set_shadow_settings(cascades=i + 1)
    edited = replace(s)
    changed = edit_dataclass(edited, skip=("size", "filter", "cascades"), ranges=SHADOW_RANGES, id_prefix="shadow.")
    if changed:
        viewer.set_shadow_settings(**{k: getattr(edited, k) for k in changed})

def _draw_params(viewer, imgui) -> None:
    """One slider per :data:`realtime.params.PARAMS` knob over its allowed range; a save button."""
    from realtime.params import PARAMS

    values = {}
    for name, spec in PARAMS.items():
        hit, v = imgui.slider_float(f"{name}##param.{name}", float(getattr(viewer.params, name)), spec.lo, spec.hi,
                                    "%.3f")
        if hit:
            values[name] = float(v)
    if values:
        viewer.set_params(viewer.params.changed(**values))
    if imgui.button("defaults##params"):
        from realtime.params import ShadingParams

        viewer.set_params(ShadingParams())
    imgui.same_line()
    if imgui.button("save parameters"):
        try:
            viewer.status = f"saved {viewer.save_params()}"
        except (OSError, CanopyError) as exc:
            viewer.status = f"could not save the parameters: {exc}"

def _draw_forward(viewer, imgui) -> None:
    o = viewer.pipeline.renderer.options
    _, o.alpha_cutoff = imgui.slider_float("alpha cutoff", float(o.alpha_cutoff), 0.05, 0.95, "%.2f")
    _, o.translucency = imgui.checkbox("translucency", bool(o.translucency))
    _, o.sky = imgui.checkbox("sky light", bool(o.sky))
    # these are built into the renderer's buffers and programs: a change rebuilds the pipeline
    rebuild = False
    for name, label in (("ao", "ambient occlusion (bake)"), ("draw_branches", "branches"),
                        ("draw_leaves", "leaves")):
        hit, value = imgui.checkbox(f"{label}##fwd.{name}", bool(getattr(o, name)))
        if hit:
            setattr(o, name, value)
            rebuild = True
    modes = ["full", "unshaded"]
    hit, i = imgui.combo("shading", modes.index(o.shading) if o.shading in modes else 0, modes)
    if hit:
        o.shading = modes[i]
        rebuild = True
    modes = ["parallax", "normal", "lambert"]   # a uniform of bark.frag.glsl: takes effect at the next frame
    hit, i = imgui.combo("bark", modes.index(o.bark_shader) if o.bark_shader in modes else 0, modes)
    if hit:
        o.bark_shader = modes[i]
    if rebuild:
        viewer.build_pipeline(force=True)

def _draw_animation(viewer, imgui) -> None:
    _, viewer.animate_time = imgui.checkbox("advance time", viewer.animate_time)
    edit_dataclass(viewer.animation, ranges={"levels": (1, 4), "time": (0.0, 600.0)}, id_prefix="anim.")
