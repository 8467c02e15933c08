"""``canopy reference ...``: render a scene's path-traced reference with Mitsuba 3."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

app = typer.Typer(help="Reference renderer (Mitsuba 3 path tracing).", no_args_is_help=True)


@app.command("render")
def render(scene: str = typer.Argument(..., help="scene name or path to a scene .toml"),
           out: Path = typer.Option(..., "--out", "-o", help="output .exr (mean); the variance goes to *_variance.exr"),
           camera: str = typer.Option(None, help="camera name (default: the scene's default camera)"),
           spp: int = typer.Option(256, help="samples per pixel"),
           passes: int = typer.Option(16, help="independent passes (variance estimate has passes-1 dof)"),
           seed: int = typer.Option(0, help="random seed"),
           width: int = typer.Option(None, help="override the camera's image width"),
           height: int = typer.Option(None, help="override the camera's image height"),
           variant: str = typer.Option(None, help="Mitsuba variant (default: detected; env CANOPY_MITSUBA_VARIANT)")) -> None:
    """Render SCENE's reference to OUT, with the per-pixel variance of the mean beside it."""
    from rich.progress import Progress

    from reference.render import MAX_PASSES, MAX_SPP, max_seed, render_reference
    from reference.variant import activate
    from scenes.catalogue import get_scene
    from scenes.errors import CanopyError
    from scenes.imageio import write_exr
    from scenes.limits import MAX_IMAGE_SIDE, check_image_size, check_int, check_output_file
    from scenes.mitsuba_variant import check_variant_name

    if out.suffix.lower() != ".exr":
        raise CanopyError(f"{out}: the reference is linear HDR; write it as .exr")
    check_variant_name(variant)
    out = check_output_file(out, name="--out", suffixes=(".exr",))
    var_path = check_output_file(out.with_name(out.stem + "_variance.exr"), name="--out (its variance file)")
    passes = check_int(passes, name="--passes", minimum=2, maximum=MAX_PASSES,
                       why="the variance estimate needs two passes or more")
    spp = check_int(spp, name="--spp", minimum=passes, maximum=MAX_SPP, why="at least one sample per pass")
    seed = check_int(seed, name="--seed", minimum=0, maximum=max_seed(passes),
                     why="pass k renders with Mitsuba seed seed * 1000003 + k, a 32-bit integer")
    for opt, value in (("--width", width), ("--height", height)):
        if value is not None:
            check_int(value, name=opt, minimum=1, maximum=MAX_IMAGE_SIDE, unit="pixels")
    sc = get_scene(scene)
    cam_name = camera or sc.default_camera
    cam = sc.camera(cam_name)
    cam = replace(cam, width=cam.width if width is None else width, height=cam.height if height is None else height)
    # every pass's image (float64 RGBA) is kept until the mean and the variance are taken
    check_image_size(cam.width, cam.height, name="reference image", bytes_per_pixel=32 * passes + 64,
                     fix="lower --width, --height or --passes")
    sc.cameras[cam_name] = cam.validate()
    chosen = activate(variant)
    with Progress(transient=True) as bar:
        task = bar.add_task(f"{chosen}: {spp} spp", total=passes)
        ref = render_reference(sc, camera=cam_name, spp=spp, passes=passes, seed=seed,
                               progress=lambda done, total: bar.update(task, completed=done))
    write_exr(out, ref.mean)
    write_exr(var_path, ref.variance, channels=("var.R", "var.G", "var.B"))
    typer.echo(f"wrote {out} and {var_path} ({ref.variant}, {ref.spp} spp, {ref.seconds:.1f} s)")
