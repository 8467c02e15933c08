"""``canopy scene ...``: list, build, describe and export catalogue scenes and their assets."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

app = typer.Typer(help="Scenes: the assets both renderers draw (leaves, branches, trees, groves, forests, ground).",
                  no_args_is_help=True)

_NAME = typer.Argument(..., help="scene name (see 'canopy scene list') or path to a scene .toml")


@app.command("list")
def list_scenes() -> None:
    """List the catalogue's scenes and their cameras."""
    from scenes.catalogue import scene_names, scene_summary

    for name in scene_names():
        cameras, description = scene_summary(name)
        doc = description if name in ("grove", "forest") else f"cameras: {', '.join(cameras)} — {description}"
        typer.echo(f"{name:16s} {doc}")


@app.command("build")
def build(name: str = _NAME) -> None:
    """Generate (or load from the cache) every asset of a scene and print what it holds."""
    from scenes.assets import scene_info
    from scenes.catalogue import get_scene
    from scenes.textures import texture_set_for

    t0 = time.perf_counter()
    scene = get_scene(name)
    info = scene_info(scene)
    texture_set_for(scene.leaf_textures, scene.base_dir)
    if info["branches"]:
        scene.bark_texture_set()
    ground = ""
    if scene.ground is not None:
        scene.ground_texture_set()
        ground = f", ground {scene.ground.size:g} m ({info['ground']['triangles']} triangles)"
    typer.echo(f"{scene.name}: {info['triangles']} triangles, {info['vertices']} vertices, {info['leaves']} leaves, "
               f"{info['branches']} branches {info['branches_per_level']}, {info['instances']} instance(s){ground} "
               f"in {time.perf_counter() - t0:.2f} s")


@app.command("info")
def info(name: str = _NAME, as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Counts (triangles, vertices, leaves, branches per level) and bounds of a scene."""
    from scenes.assets import scene_info
    from scenes.catalogue import get_scene

    data = scene_info(get_scene(name))
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    for key in ("scene", "triangles", "vertices", "leaves", "branches", "branches_per_level", "levels", "instances"):
        typer.echo(f"{key:20s} {data[key]}")
    lo, hi = data["bbox"]
    typer.echo(f"{'bbox (m)':20s} {[round(x, 3) for x in lo]} .. {[round(x, 3) for x in hi]}")


@app.command("show")
def show(name: str = _NAME) -> None:
    """Print a scene as TOML (the tree definition file format)."""
    import tomli_w

    from scenes.catalogue import get_scene
    from scenes.scene import scene_to_dict

    typer.echo(tomli_w.dumps(scene_to_dict(get_scene(name))))


@app.command("export")
def export(name: str = _NAME,
           obj: Path = typer.Option(None, "--obj", help="write the scene's first tree as OBJ (groups branches, leaves)"),
           toml: Path = typer.Option(None, "--toml", help="write the scene description here"),
           textures: Path = typer.Option(None, "--textures", help="write the leaf texture set (EXR + PNG previews) here"),
           bark: Path = typer.Option(None, "--bark-textures", help="write the bark texture set (EXR + PNG previews) here")
           ) -> None:
    """Export a scene's tree geometry, description, leaf and/or bark texture set."""
    from scenes.assets import scene_assets
    from scenes.catalogue import get_scene
    from scenes.errors import CanopyError
    from scenes.scene import save_scene
    from scenes.textures import save_leaf_textures, texture_set_for

    from scenes.limits import check_output_dir, check_output_file

    if obj is None and toml is None and textures is None and bark is None:
        raise CanopyError("scene export: nothing to do; pass --obj PATH, --toml PATH, --textures DIR and/or "
                          "--bark-textures DIR")
    if obj is not None:
        obj = check_output_file(obj, name="--obj", suffixes=(".obj",))
    if toml is not None:
        toml = check_output_file(toml, name="--toml", suffixes=(".toml",))
    if textures is not None:
        textures = check_output_dir(textures, name="--textures")
    if bark is not None:
        bark = check_output_dir(bark, name="--bark-textures")
    scene = get_scene(name)
    if obj is not None:
        from scenes.obj import write_obj

        asset = scene_assets(scene)[0]
        typer.echo(f"wrote {write_obj(obj, asset.branches, asset.leaves)} ({asset.name}, object space)")
    if toml is not None:
        typer.echo(f"wrote {save_scene(scene, toml)}")
    if textures is not None:
        typer.echo(f"wrote {save_leaf_textures(texture_set_for(scene.leaf_textures, scene.base_dir), textures)}")
    if bark is not None:
        from scenes.bark import save_bark_textures

        typer.echo(f"wrote {save_bark_textures(scene.bark_texture_set(), bark)}")


@app.command("path")
def path(name: str = _NAME, out: Path = typer.Option(..., "--out", help="camera path file to write (.toml)"),
         keys: int = typer.Option(9, "--keys", help="key frames along the fly-through (>= 2)")) -> None:
    """Write a forest scene's fly-through (scenes.forest.fly_path) as a camera path for 'canopy path play'
    and the viewer's --path."""
    import tomli_w

    from scenes.atomic import write_text
    from scenes.catalogue import get_scene
    from scenes.errors import CanopyError
    from scenes.forest import fly_path
    from scenes.limits import check_int, check_output_file

    out = check_output_file(out, name="--out", suffixes=(".toml",))
    keys = check_int(keys, name="--keys", minimum=2, maximum=10_000)
    scene = get_scene(name)
    if scene.forest is None:
        raise CanopyError(f"scene '{scene.name}' has no forest; the fly-through path belongs to forest-N scenes "
                          f"and scene files with a [forest] table")
    data = {"format": "canopy-camera-path", "version": 1, "interpolation": "catmull-rom", "scene": scene.name,
            "keys": fly_path(scene.forest, ground=scene.ground, keys=keys)}
    typer.echo(f"wrote {write_text(out, tomli_w.dumps(data))} ({keys} keys, {scene.forest.path_seconds:g} s)")
