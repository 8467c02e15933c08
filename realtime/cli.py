"""``canopy realtime ...``: render a scene with the real-time (OpenGL) renderer."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

app = typer.Typer(help="Real-time renderer (moderngl, OpenGL 4.3 core, headless EGL).", no_args_is_help=True)


@app.command("render")
def render(scene: str = typer.Argument(..., help="scene name or path to a scene .toml"),
           out: Path = typer.Option(..., "--out", "-o", help="output image (.exr linear HDR, or .png)"),
           camera: str = typer.Option(None, help="camera name (default: the scene's default camera)"),
           width: int = typer.Option(None, help="override the camera's image width"),
           height: int = typer.Option(None, help="override the camera's image height"),
           supersample: int = typer.Option(4, help="sub-pixels per pixel along each axis"),
           params: Path = typer.Option(None, "--params", help="shading parameters TOML (realtime.params; e.g. canopy tune's tuned.toml)")) -> None:
    """Render SCENE to OUT (linear radiance + coverage alpha)."""
    from realtime.forward import MAX_FRAMEBUFFER, RenderOptions, render_scene
    from scenes.catalogue import get_scene
    from scenes.imageio import write_image
    from scenes.limits import MAX_SUPERSAMPLE, check_image_size, check_int, check_output_file

    out = check_output_file(out, name="--out", suffixes=(".exr", ".png"))
    for opt, value in (("--width", width), ("--height", height)):
        if value is not None:
            check_int(value, name=opt, minimum=1, maximum=MAX_FRAMEBUFFER, unit="pixels")
    supersample = check_int(supersample, name="--supersample", minimum=1, maximum=MAX_SUPERSAMPLE)
    from realtime.params import load_params

    shading = load_params(params) if params is not None else None
    sc = get_scene(scene)
    cam_name = camera or sc.default_camera
    cam = sc.camera(cam_name)
    cam = replace(cam, width=cam.width if width is None else width, height=cam.height if height is None else height)
    check_image_size(cam.width * supersample, cam.height * supersample, name="supersampled framebuffer",
                     max_side=MAX_FRAMEBUFFER, fix="lower --width, --height or --supersample")
    sc.cameras[cam_name] = cam.validate()
    image = render_scene(sc, camera=cam_name, options=RenderOptions(supersample=supersample, params=shading))
    typer.echo(f"wrote {write_image(out, image)}")


@app.command("poster")
def poster(scene: str = typer.Argument(..., help="scene name or path to a scene .toml"),
           out: Path = typer.Option(..., "--out", "-o", help="poster image: .exr (linear HDR) or .png (tone mapped)"),
           camera: str = typer.Option(None, help="camera name (default: the scene's default camera)"),
           width: int = typer.Option(8192, help="poster width, pixels"),
           height: int = typer.Option(6144, help="poster height, pixels"),
           tile: int = typer.Option(2048, help="tile size, pixels (at most the framebuffer limit)"),
           supersample: int = typer.Option(1, help="sub-pixels per pixel along each axis")) -> None:
    """Render SCENE in tiles and stitch one large image (thesis section 6.3.7)."""
    from realtime.forward import MAX_FRAMEBUFFER, RenderOptions
    from realtime.tiled import render_tiled, write_poster
    from scenes.catalogue import get_scene
    from scenes.limits import MAX_SUPERSAMPLE, check_image_size, check_int, check_output_file

    out = check_output_file(out, name="--out", suffixes=(".exr", ".png"))
    supersample = check_int(supersample, name="--supersample", minimum=1, maximum=MAX_SUPERSAMPLE)
    tile = check_int(tile, name="--tile", minimum=16, maximum=MAX_FRAMEBUFFER // supersample, unit="pixels",
                     why=f"tile x supersample is at most the {MAX_FRAMEBUFFER} framebuffer limit")
    # the poster (RGBA float32), its tone-mapped copies for PNG, and one supersampled tile
    check_image_size(width, height, name="poster", max_side=None, bytes_per_pixel=48,
                     fix="lower --width and --height")
    check_image_size(tile * supersample, tile * supersample, name="supersampled tile", max_side=None,
                     fix="lower --tile or --supersample")
    sc = get_scene(scene)
    sc.camera(camera)
    image = render_tiled(sc, camera=camera, width=width, height=height, tile=tile,
                         options=RenderOptions(supersample=supersample), progress=True)
    typer.echo(f"wrote {write_poster(image, out)} ({width}x{height})")
