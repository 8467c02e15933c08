"""``canopy view``: the interactive viewer (moderngl-window + Dear ImGui through imgui-bundle).

Each frame renders the demo :class:`~realtime.pipeline.Pipeline` offscreen and draws its tone-mapped
``final_tex`` over the whole window, then the GUI on top. The GUI edits the live objects: the
pipeline's :class:`~realtime.pipeline.PipelineSettings` (pass toggles and every post parameter), the
shadow pass (filter, bias; a new size re-creates the renderer's :class:`~realtime.shadow.ShadowPass`),
the sun (azimuth/elevation written to ``scene.sun.direction``), the forward pass's alpha cutoff and
translucency, and the :class:`realtime.animation.AnimationParams` the trees move with (the animation
parameters, built generically from the dataclass's fields). A graph shows the last 200 frames: CPU
frame time and each pass's GPU time (``Frame.timings_ms``).

Controls (while the GUI does not hold the keyboard / mouse):

* W/S A/D forward/back left/right, E/Q (or Space/C) up/down; Shift x4, Ctrl x0.25; wheel: base speed
* drag with the left or right mouse button: look around
* R start/stop recording key frames (every ``interval`` seconds of flight), K add one key,
  P play the recorded path back in the window, F12 save a screenshot, H hide/show the GUI, Esc quits

``--frames N --screenshot PNG`` renders N frames, saves the whole window (scene and GUI) and exits;
the viewer then prints one line ``viewer: {json}`` with frame statistics and the GUI window's rectangle.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from realtime.camera_path import CameraPath, CameraRecorder
from realtime.viewer.fly import FlyCamera
from realtime.viewer.gui import GUI_POS, GUI_SIZE, FrameHistory, draw_gui
from scenes.errors import CanopyError
from scenes.imageio import write_png_u8

__all__ = ["ViewerOptions", "Viewer", "run_viewer", "create_window", "format_stats", "GUI_POS", "GUI_SIZE", "WINDOW_BACKENDS", "GL_VERSION"]

GL_VERSION = (4, 3)          # the pipeline's shaders are #version 430 core
#: window backends tried and supported (pyglet: moderngl-window's default, pure Python, works under Xvfb)
WINDOW_BACKENDS = ("pyglet", "glfw")

@dataclass
class ViewerOptions:
    scene: str = "tree-dense"
    camera: str | None = None
    width: int = 1280
    height: int = 720
    #: the pipeline renders at window size x render_scale (then scaled to the window)
    render_scale: float = 1.0
    backend: str = "pyglet"
    #: 0: run until the window closes; N: render N frames and exit
    frames: int = 0
    screenshot: Path | None = None
    #: a camera path to load (for playback, or to extend by recording)
    path: Path | None = None
    #: where the GUI's "save" writes the recorded path (default: camera-path.toml)
    record_to: Path | None = None
    record_interval: float = 0.5
    shadow_size: int = 2048
    #: shadow cascades: 1 to 4, or "auto" (a forest gets realtime.shadow.FOREST_CASCADES, other scenes 1)
    shadow_cascades: int | str = "auto"
    #: the forward pass's baked ambient occlusion (the first bake of a big tree takes a while; cached)
    ao: bool = True
    vsync: bool = True
    visible: bool = True
    #: the shading parameters (realtime.params) to start from: a TOML file, or None for the defaults
    params: Path | None = None
    #: where the GUI's "save parameters" writes them (default: the --params file, else shading-params.toml)
    params_save_to: Path | None = None
    #: levels of detail for the trees (realtime.lod.LodSettings defaults): forests at frame rate
    lod: bool = False
    #: with ``lod``: every switch size times this (LodSettings.scaled; above 1 coarser, faster)
    lod_scale: float = 1.0
    #: with ``lod``: the shadow pass this many levels coarser (LodSettings.shadow_offset)
    lod_shadow_offset: int = 1
    #: with ``lod``: the far level's impostors (False: the coarsest geometric level to the horizon)
    lod_impostors: bool = True


class Viewer:
    """One scene in one moderngl-window window. :meth:`frame` renders one frame (pipeline, blit, GUI)."""

    def __init__(self, wnd, scene, options: ViewerOptions):
        import moderngl
        from imgui_bundle import imgui

        from realtime.animation import AnimationParams
        from realtime.forward import RenderOptions
        from realtime.glsl import load_glsl
        from realtime.pipeline import PipelineSettings
        from realtime.shadow import ShadowSettings
        from scenes.textures import texture_set_for

        self.wnd, self.ctx, self.options = wnd, wnd.ctx, options
        self.scene = scene
        # the viewer's own sun and sky: it edits them in place
        scene.sun = replace(scene.sun)
        scene.sky = replace(scene.sky)
        self.settings = PipelineSettings()
        from realtime.params import ShadingParams, load_params

        self.params = load_params(options.params) if options.params is not None else ShadingParams()
        self.render_options = RenderOptions(supersample=1, shadows=ShadowSettings(
            size=options.shadow_size, cascades=options.shadow_cascades).validate(), params=self.params)
        self.render_options.ao = bool(options.ao)
        if options.lod:
            from realtime.lod import LodSettings

            self.render_options.lod = LodSettings().adjusted(scale=float(options.lod_scale),
                                                             shadow_offset=options.lod_shadow_offset,
                                                             impostors=options.lod_impostors)
        self.textures = texture_set_for(scene.leaf_textures, scene.base_dir)
        self.pipeline = None
        self._pipeline_size = None
        self.render_scale = float(options.render_scale)

        imgui.create_context()
        self.implot = None
        try:
            from imgui_bundle import implot

            implot.create_context()
            self.implot = implot
        except Exception:   # pragma: no cover - implot ships with imgui-bundle
            self.implot = None
        self.io = imgui.get_io()
        self.io.set_ini_filename("")      # no imgui.ini in the working directory
        self.gui_renderer = _GuiRenderer(wnd)
        self.show_gui = True
        self.gui_rect = None

        self.blit_prog = ctx_prog = self.ctx.program(
            vertex_shader=load_glsl(Path(__file__).parents[1] / "fullscreen.vert.glsl"),
            fragment_shader=load_glsl(Path(__file__).parent / "blit.frag.glsl"))
        ctx_prog["u_image"].value = 0
        self.blit_vao = self.ctx.vertex_array(ctx_prog, [])
        self._moderngl = moderngl

        self.build_pipeline()
        pts = self.pipeline.renderer.world_points
        self.extent = float(np.max(np.ptp(pts, axis=0))) if len(pts) else 1.0
        self.fly = FlyCamera.from_camera(scene.camera(options.camera), speed=max(0.25 * self.extent, 0.02))
        self.camera_names = list(scene.cameras)
        self.camera_index = self.camera_names.index(options.camera or scene.default_camera)

        path = CameraPath.load(options.path) if options.path else CameraPath(scene=scene.name)
        if path.scene is None:
            path.scene = scene.name
        self.recorder = CameraRecorder(path, interval=options.record_interval)
        self.path_file = str(options.record_to or options.path or "camera-path.toml")
        self.playing = False
        self.play_time = 0.0
        self.status = ""

        self.animation = AnimationParams()
        self.render_options.animation = self.animation  # the trees move; the GUI edits these live
        self.animate_time = True

        self.history = FrameHistory()
        self.time = 0.0
        self.frames = 0
        self._looking = False
        self._want_screenshot = None
        self._screenshots = 0
        self._last_frame_start = None
        self._pending_size = None

        wnd.key_event_func = self.on_key_event
        wnd.mouse_position_event_func = self.on_mouse_position_event
        wnd.mouse_drag_event_func = self.on_mouse_drag_event
        wnd.mouse_press_event_func = self.on_mouse_press_event
        wnd.mouse_release_event_func = self.on_mouse_release_event
        wnd.mouse_scroll_event_func = self.on_mouse_scroll_event
        wnd.unicode_char_entered_func = self.on_unicode_char_entered
        wnd.resize_func = self.on_resize

    # -- resources --------------------------------------------------------------------------------
    def _render_size(self) -> tuple[int, int]:
        w, h = self.wnd.buffer_size
        s = self.render_scale
        return max(int(round(w * s)), 16), max(int(round(h * s)), 16)

    @property
    def pipeline_size(self) -> tuple[int, int]:
        """(width, height) the current pipeline renders at."""
        return self._pipeline_size

    def request_resize(self, size) -> None:
        """Rebuild the pipeline at the next frame (window ``size`` x the render scale)."""
        self._pending_size = tuple(size)

    def build_pipeline(self, *, force: bool = False) -> None:
        from realtime.pipeline import Pipeline

        size = self._render_size()
        if self.pipeline is not None and size == self._pipeline_size and not force:
            return
        if self.pipeline is not None:
            self.pipeline.release()
        self.pipeline = Pipeline(self.scene, width=size[0], height=size[1], settings=self.settings,
                                 render_options=self.render_options, textures=self.textures, timers=True,
                                 ctx=self.ctx)
        self._pipeline_size = size

    def set_shadow_size(self, size: int) -> None:
        """Re-create the renderer's shadow pass at ``size`` texels (filter and biases kept)."""
        from realtime.shadow import ShadowPass

        renderer = self.pipeline.renderer
        new = replace(renderer.shadow.settings, size=int(size)).validate()
        old = renderer.shadow
        renderer.shadow = ShadowPass(self.ctx, new, vertex_defines=renderer.vertex_defines)
        old.release()
        self.render_options.shadows = renderer.options.shadows = new

    def set_shadow_settings(self, **changes) -> None:
        renderer = self.pipeline.renderer
        if "size" in changes and changes["size"] != renderer.shadow.settings.size:
            self.set_shadow_size(changes.pop("size"))
        changes.pop("size", None)
        if changes:
            new = replace(renderer.shadow.settings, **changes).validate()
            renderer.shadow.settings = new
            self.render_options.shadows = renderer.options.shadows = new
            # the shading parameters hold the same three numbers: keep them in step
            self.params = self.params.changed(shadow_bias_constant=float(new.bias_constant),
                                              shadow_bias_slope=float(new.bias_slope),
                                              shadow_filter_radius=float(new.poisson_radius))
            renderer.params = renderer.options.params = self.render_options.params = self.params

    def set_params(self, params) -> None:
        """New :class:`realtime.params.ShadingParams` on the live renderer (re-bakes only when needed)."""
        self.params = params
        self.render_options.params = params
        self.pipeline.renderer.set_params(params)

    def save_params(self, path=None) -> Path:
        """Write the current shading parameters as TOML (``canopy ... --params`` reads it back)."""
        from realtime.params import write_params

        target = Path(path or self.options.params_save_to or self.options.params or "shading-params.toml")
        return write_params(self.params, target, info={"saved_by": "canopy view", "scene": self.scene.name})

    # -- events -----------------------------------------------------------------------------------
    def on_resize(self, width: int, height: int) -> None:
        self.gui_renderer.resize(width, height)
        self.request_resize((width, height))

    def on_key_event(self, key, action, modifiers) -> None:
        self.gui_renderer.key_event(key, action, modifiers)
        keys = self.wnd.keys
        if action != keys.ACTION_PRESS or self.io.want_capture_keyboard:
            return
        cam = self.current_camera()
        if key == keys.R:
            self.recorder.toggle(cam)
            self.status = "recording" if self.recorder.recording else f"stopped: {len(self.recorder.path)} keys"
        elif key == keys.K:
            self.recorder.add_key(cam)
            self.status = f"key {len(self.recorder.path)} at {self.recorder.clock:.2f} s"
        elif key == keys.P:
            self.toggle_playback()
        elif key == keys.H:
            self.show_gui = not self.show_gui
        elif key == keys.F12:
            name = Path(f"canopy-screenshot-{self._screenshots:03d}.png")
            self._screenshots += 1
            self._want_screenshot = name

    def on_mouse_position_event(self, x, y, dx, dy) -> None:
        self.gui_renderer.mouse_position_event(x, y, dx, dy)

    def on_mouse_drag_event(self, x, y, dx, dy) -> None:
        self.gui_renderer.mouse_drag_event(x, y, dx, dy)
        if self._looking and not self.playing:
            self.fly.look(dx, dy)

    def on_mouse_press_event(self, x, y, button) -> None:
        self.gui_renderer.mouse_press_event(x, y, button)
        if not self.io.want_capture_mouse:
            self._looking = True

    def on_mouse_release_event(self, x, y, button) -> None:
        self.gui_renderer.mouse_release_event(x, y, button)
        self._looking = False

    def on_mouse_scroll_event(self, x_offset, y_offset) -> None:
        self.gui_renderer.mouse_scroll_event(x_offset, y_offset)
        if not self.io.want_capture_mouse:
            self.fly.speed *= 1.2 ** float(y_offset)

    def on_unicode_char_entered(self, char) -> None:
        self.gui_renderer.unicode_char_entered(char)

    # -- camera -----------------------------------------------------------------------------------
    def current_camera(self):
        w, h = self._pipeline_size
        if self.playing and len(self.recorder.path):
            return self.recorder.path.sample(self.recorder.path.start + self.play_time, width=w, height=h)
        return self.fly.camera(w, h)

    def toggle_playback(self) -> None:
        if self.playing:
            self.playing = False
            self.status = "playback stopped"
        elif len(self.recorder.path):
            if self.recorder.recording:
                self.recorder.stop(self.fly.camera(*self._pipeline_size))
            self.playing, self.play_time = True, 0.0
            self.status = f"playing {self.recorder.path.duration:.1f} s"
        else:
            self.status = "no path to play: record keys first (R or K)"

    def _update_camera(self, dt: float) -> None:
        if self.playing:
            self.play_time += dt
            if self.play_time > self.recorder.path.duration:
                self.playing = False
                self.fly.set_camera(self.recorder.path.keys[-1].camera())
                self.status = "playback finished"
            return
        if not self.io.want_capture_keyboard:
            k, pressed = self.wnd.keys, self.wnd.is_key_pressed
            axis = lambda pos, neg: float(any(pressed(x) for x in pos)) - float(any(pressed(x) for x in neg))
            mods = self.wnd.modifiers
            self.fly.move(dt, forward=axis((k.W, k.UP), (k.S, k.DOWN)), right=axis((k.D, k.RIGHT), (k.A, k.LEFT)),
                          up=axis((k.E, k.SPACE), (k.Q, k.C)), fast=bool(mods.shift), slow=bool(mods.ctrl))
        self.recorder.tick(dt, self.fly.camera(*self._pipeline_size))

    # -- frame ------------------------------------------------------------------------------------
    def frame(self, dt: float) -> None:
        """Render one frame into the window's back buffer (the caller swaps)."""
        moderngl = self._moderngl
        from imgui_bundle import imgui

        now = time.perf_counter()
        frame_ms = 1e3 * (now - self._last_frame_start) if self._last_frame_start is not None else 1e3 * dt
        self._last_frame_start = now
        if self._pending_size is not None:
            self._pending_size = None
            self.build_pipeline()
        self._update_camera(dt)
        if self.animate_time:
            self.animation.time = float(self.animation.time) + dt
        self.pipeline.animation = self.animation
        result = self.pipeline.render(self.current_camera(), dt=max(dt, 1e-4))
        self.history.add(frame_ms, result.timings_ms)

        self.wnd.use()
        self.ctx.viewport = self.wnd.viewport
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        self.ctx.scissor = None
        self.pipeline.final_tex.use(0)
        self.blit_vao.render(moderngl.TRIANGLES, vertices=3)

        self.io.delta_time = max(float(dt), 1e-4)
        imgui.new_frame()
        if self.show_gui:
            draw_gui(self, imgui)
        imgui.render()
        self.gui_renderer.render(imgui.get_draw_data())
        self.time += dt
        self.frames += 1
        shot = self._want_screenshot
        if shot is not None:
            self._want_screenshot = None
            self.save_screenshot(shot)
            self.status = f"saved {shot}"

    def screenshot(self) -> np.ndarray:
        """The window's back buffer (scene and GUI) as H x W x 3 uint8, row 0 at the top."""
        vp = self.wnd.viewport
        raw = self.wnd.fbo.read(viewport=vp, components=3, alignment=1)
        return np.frombuffer(raw, dtype=np.uint8).reshape(vp[3], vp[2], 3)[::-1].copy()

    def save_screenshot(self, path) -> Path:
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise CanopyError(f"{path}: screenshots are PNG; name the file *.png")
        return write_png_u8(path, self.screenshot())


class _GuiRenderer:
    """moderngl-window's imgui-bundle renderer plus the modifier keys (for Ctrl+click on sliders)."""

    def __init__(self, wnd):
        from imgui_bundle import imgui
        from moderngl_window.integrations.imgui_bundle import ModernglWindowRenderer

        if not hasattr(imgui.ImFontAtlas, "get_tex_data_as_rgba32"):
            import importlib.metadata as md

            raise CanopyError(f"imgui-bundle {md.version('imgui-bundle')} (Dear ImGui 1.92 font API) does not work with "
                              f"moderngl-window {md.version('moderngl-window')} (moderngl-window issue 222); "
                              f"run: pip install 'imgui-bundle>=1.6.3,<1.92'")
        self._r = ModernglWindowRenderer(wnd)
        self.wnd = wnd

    def __getattr__(self, name):
        return getattr(self._r, name)

    def key_event(self, key, action, modifiers):
        from imgui_bundle import imgui

        self._r.key_event(key, action, modifiers)
        io = self._r.io
        io.add_key_event(imgui.Key.mod_ctrl, bool(modifiers.ctrl))
        io.add_key_event(imgui.Key.mod_shift, bool(modifiers.shift))
        io.add_key_event(imgui.Key.mod_alt, bool(modifiers.alt))


def create_window(options: ViewerOptions):
    """A moderngl-window window with an OpenGL 4.3 core context (``options.backend``)."""
    import moderngl_window as mglw

    if options.backend not in WINDOW_BACKENDS:
        raise CanopyError(f"window backend '{options.backend}': choose one of {', '.join(WINDOW_BACKENDS)}")
    try:
        cls = mglw.get_window_cls(f"moderngl_window.context.{options.backend}.Window")
        wnd = cls(title=f"Canopy - {options.scene}", size=(int(options.width), int(options.height)),
                  fullscreen=False, resizable=True, visible=options.visible, gl_version=GL_VERSION,
                  aspect_ratio=None, vsync=options.vsync, samples=0, cursor=True)
    except Exception as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise CanopyError(f"cannot open a {options.backend} window with OpenGL {GL_VERSION[0]}.{GL_VERSION[1]} "
                          f"({type(exc).__name__}: {first}); a display is needed (DISPLAY, or run under "
                          f"xvfb-run), and the GL driver must offer 4.3 core") from exc
    mglw.activate_context(window=wnd)
    return wnd


def check_viewer_options(options: ViewerOptions) -> ViewerOptions:
    """The viewer's options checked before a window opens (so a bad size is not blamed on the display)."""
    from realtime.shadow import ShadowSettings
    from realtime.lod import LOD_SCALE_RANGE, LodSettings, check_lod_options
    from scenes.limits import MAX_FRAMES, MAX_IMAGE_SIDE, check_float, check_int, check_output_file

    check_int(options.width, name="--width", minimum=1, maximum=MAX_IMAGE_SIDE, unit="pixels")
    check_int(options.height, name="--height", minimum=1, maximum=MAX_IMAGE_SIDE, unit="pixels")
    if options.frames < 0:
        raise CanopyError(f"--frames {options.frames}: must be >= 0 (0 runs until the window closes)")
    check_int(options.frames, name="--frames", minimum=0, maximum=MAX_FRAMES)
    if options.screenshot is not None and Path(options.screenshot).suffix.lower() != ".png":
        raise CanopyError(f"{options.screenshot}: screenshots are PNG; name the file *.png")
    if options.screenshot is not None:
        check_output_file(options.screenshot, name="--screenshot", suffixes=(".png",))
    if options.record_to is not None:
        check_output_file(options.record_to, name="--record-to", suffixes=(".toml", ".json"))
    if not 0.1 <= options.render_scale <= 2.0:
        raise CanopyError(f"render scale {options.render_scale}: choose 0.1 to 2")
    if not (options.record_interval > 0 and options.record_interval < 3600):
        raise CanopyError(f"--interval {options.record_interval}: choose a number of seconds in (0, 3600)")
    ShadowSettings(size=options.shadow_size, cascades=options.shadow_cascades).validate()
    check_float(options.lod_scale, name="--lod-scale", minimum=LOD_SCALE_RANGE[0], maximum=LOD_SCALE_RANGE[1])
    if options.lod_scale != 1.0 and not options.lod:
        raise CanopyError(f"--lod-scale {options.lod_scale:g} needs --lod (levels of detail are off)")
    check_lod_options(shadow_offset=options.lod_shadow_offset, impostors=options.lod_impostors)
    if (options.lod_shadow_offset != LodSettings().shadow_offset or not options.lod_impostors) and not options.lod:
        raise CanopyError("--lod-shadow-offset and --no-lod-impostors need --lod (levels of detail are off)")
    return options



def run_viewer(options: ViewerOptions) -> dict:
    """Open the window and run until it closes (or for ``options.frames`` frames); returns statistics."""
    from scenes.catalogue import get_scene

    check_viewer_options(options)
    scene = get_scene(options.scene)
    if options.camera is not None:
        scene.camera(options.camera)   # a clear error for an unknown camera name
    wnd = create_window(options)
    viewer = Viewer(wnd, scene, options)
    wnd.swap_buffers()                 # let the first resize events arrive
    wnd.set_default_viewport()
    t_start = time.perf_counter()
    last = t_start
    try:
        while not wnd.is_closing:
            now = time.perf_counter()
            dt, last = now - last, now
            viewer.frame(dt if viewer.frames else 1.0 / 60.0)
            if options.frames and viewer.frames >= options.frames:
                if options.screenshot is not None:
                    viewer.save_screenshot(options.screenshot)
                wnd.swap_buffers()
                break
            wnd.swap_buffers()
        stats = {
            "frames": viewer.frames,
            "seconds": round(time.perf_counter() - t_start, 3),
            "mean_frame_ms": round(viewer.history.mean_cpu_ms(last=max(viewer.frames - 1, 1)), 2),
            "gpu_ms": {k: round(v, 3) for k, v in viewer.history.latest().items()},
            "window": list(wnd.buffer_size),
            "render_size": list(viewer._pipeline_size),
            "gui_rect": viewer.gui_rect,
            "screenshot": str(options.screenshot) if options.screenshot is not None else None,
            "gl_renderer": wnd.ctx.info.get("GL_RENDERER"),
            "animation": viewer.animation is not None,
            "lod": viewer.render_options.lod is not None,
            "drawn_triangles": viewer.pipeline.renderer.drawn_triangles if viewer.pipeline is not None else 0,
            "path_keys": len(viewer.recorder.path),
            "camera": {"position": [round(float(x), 4) for x in viewer.fly.position],
                       "yaw_deg": round(viewer.fly.yaw_deg, 2), "pitch_deg": round(viewer.fly.pitch_deg, 2)},
        }
    finally:
        try:
            viewer.pipeline.release()
        except Exception:
            pass
        try:
            wnd.destroy()
            if options.backend == "pyglet":   # moderngl-window's pyglet destroy() is a no-op
                wnd._window.close()
        except Exception:
            pass
    return stats


def format_stats(stats: dict) -> str:
    return "viewer: " + json.dumps(stats)
