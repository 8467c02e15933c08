"""``canopy view SCENE`` (the interactive viewer) and ``canopy path ...`` (camera paths).

Registered in :mod:`comparison.cli` with::

    from realtime.cli_view import path_app, view
    app.command("view")(view)
    app.add_typer(path_app, name="path")

``canopy path play`` runs headless (EGL, no window); ``canopy view`` and ``canopy path record`` need a
display (or ``xvfb-run``).
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["view", "path_app", "record", "play", "show"]

path_app = typer.Typer(help="Camera paths: record them in the viewer, play them back to PNG sequences.",
                       no_args_is_help=True)


def view(scene: str = typer.Argument("tree-dense", help="scene name or path to a scene .toml"),
         camera: str = typer.Option(None, help="start from this scene camera (default: the scene's default)"),
         width: int = typer.Option(1280, help="window width (pixels)"),
         height: int = typer.Option(720, help="window height (pixels)"),
         render_scale: float = typer.Option(1.0, "--render-scale", help="pipeline resolution / window resolution"),
         shadow_size: int = typer.Option(2048, "--shadow-size", help="shadow map size: 1024, 2048 or 4096"),
         shadow_cascades: str = typer.Option("auto", "--shadow-cascades",
                                             help="cascaded shadow maps: 1 to 4, or auto (forests 3, other scenes 1)"),
         ao: bool = typer.Option(True, "--ao/--no-ao", help="baked ambient occlusion (first bake is slow, cached)"),
         backend: str = typer.Option("pyglet", help="moderngl-window backend: pyglet or glfw"),
         path: Path = typer.Option(None, "--path", help="load this camera path (.toml/.json) for playback (P)"),
         record_to: Path = typer.Option(None, "--record-to", help="file the GUI's 'save' writes the path to"),
         frames: int = typer.Option(0, help="render this many frames, then exit (0: until the window closes)"),
         screenshot: Path = typer.Option(None, help="with --frames: save the last frame, GUI included (.png)"),
         vsync: bool = typer.Option(True, "--vsync/--no-vsync", help="wait for the display's refresh"),
         params: Path = typer.Option(None, "--params", help="start from these shading parameters (TOML, realtime.params); the GUI's save writes them back"),
         params_save_to: Path = typer.Option(None, "--params-save-to", help="file the GUI's 'save parameters' writes (default: --params, else shading-params.toml)"),
         lod: bool = typer.Option(False, "--lod/--no-lod", help="levels of detail for the trees (realtime.lod)"),
         lod_scale: float = typer.Option(1.0, "--lod-scale",
                                         help="with --lod: every switch size times this (above 1: coarser levels "
                                              "nearer, faster; 1/16 to 16)"),
         lod_shadow_offset: int = typer.Option(1, "--lod-shadow-offset",
                                               help="with --lod: the shadow pass draws this many levels coarser"),
         lod_impostors: bool = typer.Option(True, "--lod-impostors/--no-lod-impostors",
                                            help="with --lod: the far level's impostors (off: the coarsest mesh "
                                                 "level to the horizon)")) -> None:
    """Open SCENE in a window: fly camera (WASD + mouse), GUI for every pass and parameter, frame times."""
    from realtime.shadow import parse_cascades
    from realtime.viewer.app import ViewerOptions, format_stats, run_viewer

    cascades = parse_cascades(shadow_cascades)
    if params is not None:
        from realtime.params import load_params

        load_params(params)  # a bad file fails here, before a window opens
    stats = run_viewer(ViewerOptions(scene=scene, camera=camera, width=width, height=height,
                                     render_scale=render_scale, backend=backend, frames=frames,
                                     screenshot=screenshot, path=path, record_to=record_to,
                                     shadow_size=shadow_size, shadow_cascades=cascades, ao=ao, vsync=vsync,
                                     params=params,
                                     params_save_to=params_save_to, lod=lod, lod_scale=lod_scale,
                                     lod_shadow_offset=lod_shadow_offset, lod_impostors=lod_impostors))
    typer.echo(format_stats(stats))


@path_app.command("record")
def record(scene: str = typer.Argument(..., help="scene name or path to a scene .toml"),
           out: Path = typer.Argument(..., help="camera path file to write (.toml or .json)"),
           camera: str = typer.Option(None, help="start from this scene camera"),
           interval: float = typer.Option(0.5, help="seconds between recorded key frames"),
           width: int = typer.Option(1280, help="window width"),
           height: int = typer.Option(720, help="window height"),
           ao: bool = typer.Option(True, "--ao/--no-ao", help="baked ambient occlusion"),
           backend: str = typer.Option("pyglet", help="moderngl-window backend: pyglet or glfw")) -> None:
    """Fly through SCENE in the viewer and record a camera path (R: start/stop, K: one key).

    The path is written to OUT when the window closes (and whenever the GUI's 'save' is pressed).
    """
    from realtime.camera_path import CameraPath
    from realtime.viewer.app import ViewerOptions, Viewer, check_viewer_options, create_window
    from scenes.catalogue import get_scene
    from scenes.errors import CanopyError

    if Path(out).suffix.lower() not in (".toml", ".json"):
        raise CanopyError(f"{out}: camera paths are .toml or .json")
    opts = ViewerOptions(scene=scene, camera=camera, width=width, height=height, backend=backend,
                         record_to=out, record_interval=interval, ao=ao,
                         path=out if Path(out).is_file() else None)
    check_viewer_options(opts)
    sc = get_scene(scene)
    wnd = create_window(opts)
    viewer = Viewer(wnd, sc, opts)
    viewer.status = f"R: record, K: add key; saved to {out} on exit"
    import time

    last = time.perf_counter()
    while not wnd.is_closing:
        now = time.perf_counter()
        viewer.frame(now - last if viewer.frames else 1.0 / 60.0)
        last = now
        wnd.swap_buffers()
    rec = viewer.recorder
    rec.stop(viewer.fly.camera(*viewer.pipeline_size))
    viewer.pipeline.release()
    if not rec.path.keys:
        typer.echo("no key frames recorded; nothing written")
        raise typer.Exit(code=1)
    path: CameraPath = rec.path
    typer.echo(f"wrote {path.save(out)} ({len(path)} keys, {path.duration:.2f} s)")


@path_app.command("play")
def play(scene: str = typer.Argument(..., help="scene name or path to a scene .toml"),
         path: Path = typer.Argument(..., help="camera path (.toml or .json)"),
         out: Path = typer.Option(..., "--out", "-o", help="folder for the numbered PNGs"),
         fps: float = typer.Option(30.0, help="frames per second of path time"),
         width: int = typer.Option(640, help="image width"),
         height: int = typer.Option(360, help="image height"),
         shadow_size: int = typer.Option(2048, "--shadow-size", help="shadow map size: 1024, 2048 or 4096"),
         shadow_filter: str = typer.Option("poisson12", "--shadow-filter", help="off, pcf, poisson12 or vsm"),
         shadow_cascades: str = typer.Option("auto", "--shadow-cascades",
                                             help="cascaded shadow maps: 1 to 4, or auto (forests 3, other scenes 1)"),
         ao: bool = typer.Option(True, "--ao/--no-ao", help="baked ambient occlusion (first bake is slow, cached)"),
         pattern: str = typer.Option("frame_{:05d}.png", help="file name pattern ({} = frame number)"),
         quiet: bool = typer.Option(False, "--quiet", help="no progress output")) -> None:
    """Render PATH through SCENE's demo pipeline to OUT/frame_00000.png ... (headless, tone mapped)."""
    from realtime.camera_path import CameraPath, check_pattern, frame_count, render_sequence
    from realtime.forward import MAX_FRAMEBUFFER, RenderOptions
    from realtime.shadow import ShadowSettings, parse_cascades
    from scenes.catalogue import get_scene
    from scenes.limits import check_float, check_image_size, check_output_dir

    out = check_output_dir(out, name="--out")
    check_pattern(pattern)
    fps = check_float(fps, name="--fps", minimum=0.0, exclusive_minimum=True, maximum=1000.0,
                      unit="frames per second")
    check_image_size(width, height, name="frame", max_side=MAX_FRAMEBUFFER, fix="lower --width and --height")
    shadows = ShadowSettings(size=shadow_size, filter=shadow_filter, cascades=parse_cascades(shadow_cascades)).validate()
    cam_path = CameraPath.load(path)
    frame_count(cam_path.duration, fps)  # a bounded number of frames
    sc = get_scene(scene)
    opts = RenderOptions(supersample=1, shadows=shadows)
    if hasattr(opts, "ao"):
        opts.ao = ao

    def progress(k, n):
        if not quiet and (k == n or k % max(int(fps), 1) == 0):
            typer.echo(f"  frame {k}/{n}", err=True)

    files = render_sequence(sc, cam_path, out, fps=fps, width=width, height=height, render_options=opts,
                            pattern=pattern, progress=progress)
    typer.echo(f"wrote {len(files)} frames ({cam_path.duration:.2f} s at {fps:g} fps) to {Path(out).resolve()}")


@path_app.command("show")
def show(path: Path = typer.Argument(..., help="camera path (.toml or .json)")) -> None:
    """Print a camera path's keys (and check that it loads)."""
    from realtime.camera_path import CameraPath

    p = CameraPath.load(path)
    typer.echo(f"{path}: {len(p)} keys, {p.duration:.2f} s, {p.interpolation}"
               + (f", recorded in {p.scene}" if p.scene else ""))
    for k in p.keys:
        typer.echo(f"  t={k.time:8.3f}  pos=({k.position[0]:.3f}, {k.position[1]:.3f}, {k.position[2]:.3f})  "
                   f"target=({k.target[0]:.3f}, {k.target[1]:.3f}, {k.target[2]:.3f})  fov={k.fov_y_deg:.1f}")


def _standalone_app() -> typer.Typer:
    """``python -m realtime.cli_view view ...`` / ``... path play ...``: the same commands without the
    rest of ``canopy`` (used by the tests)."""
    app = typer.Typer(no_args_is_help=True, pretty_exceptions_enable=False, add_completion=False)
    app.command("view")(view)
    app.add_typer(path_app, name="path")
    return app


def main() -> None:
    from scenes.signals import main as run_main

    run_main(_standalone_app())


if __name__ == "__main__":
    main()
