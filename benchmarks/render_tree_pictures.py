"""Pictures for docs/images/: the catalogue trees on their ground through the real-time path (far, near,
inside), a forest (``forest``: forest-1000 from its overview and fly-through cameras), and close-ups of
the bark (``bark``: the trunk of tree-dense-ci (oak) and tree-sparse-ci (beech) with the
plain Lambert bark, normal mapping, normal + parallax mapping, and the path-traced reference)."""

from __future__ import annotations

import sys
import time

import numpy as np

from comparison.metrics import luminance, tonemap
from realtime.forward import RenderOptions, render_scene
from scenes.catalogue import get_scene
from scenes.imageio import write_png


def bark_pictures(trees=("tree-dense-ci", "tree-sparse-ci"), *, size: int = 256, spp: int = 256) -> None:
    """docs/images/bark-SPECIES.png: a trunk close-up, left to right bark_shader "lambert", "normal",
    "parallax" (thesis section 3.3.1) and the Mitsuba reference (twosided normalmap diffuse)."""
    from reference.render import render_reference
    from reference.variant import activate
    from scenes.assets import scene_assets
    from scenes.scene import Camera

    activate()
    for tree in trees:
        scene = get_scene(tree)
        asset = scene_assets(scene)[0]
        lo, hi = asset.bbox()
        trunk = asset.branches.positions[asset.branches.level == 0].astype(np.float64)
        y = lo[1] + 0.25 * (hi[1] - lo[1])
        axis = trunk[:, [0, 2]].mean(axis=0)
        ring = trunk[np.abs(trunk[:, 1] - y) < 0.05 * (hi[1] - lo[1])]
        r = float(np.linalg.norm(ring[:, [0, 2]] - axis, axis=1).mean())
        c = np.array([axis[0], y, axis[1]])
        scene.cameras["bark"] = Camera(position=tuple(c + r * np.array([1.2, 0.3, 3.5])), target=tuple(c),
                                       fov_y_deg=40.0, width=size, height=size)
        t0 = time.perf_counter()
        frames = [render_scene(scene, camera="bark", options=RenderOptions(supersample=2, bark_shader=mode))
                  for mode in ("lambert", "normal", "parallax")]
        frames.append(render_reference(scene, camera="bark", spp=spp, passes=4).mean)
        ref = frames[-1]   # one exposure for the four, from the reference's median bark pixel
        s = 0.12 / np.median(luminance(ref)[ref[..., 3] > 0.5])
        name = scene.bark_textures.species
        write_png(f"docs/images/bark-{name}.png", np.concatenate([tonemap(f[..., :3], scale=s) for f in frames], axis=1))
        print(f"bark-{name}: 3 real-time views and a {spp} spp reference at {size}x{size} in "
              f"{time.perf_counter() - t0:.1f} s")


def main(names=("tree-dense", "tree-sparse", "grove-3")) -> None:
    for name in names:
        scene = get_scene(name)
        t0 = time.perf_counter()
        frames = [render_scene(scene, camera=cam, options=RenderOptions(supersample=2))
                  for cam in ("far", "near", "inside")]
        # one exposure per tree, from the median of the covered pixels of the far view
        lum = luminance(frames[0])
        s = 0.5 / np.median(lum[frames[0][..., 3] > 0.5])
        write_png(f"docs/images/{name}.png", np.concatenate([tonemap(f[..., :3], scale=s) for f in frames], axis=1))
        print(f"{name}: 3 views at 512x512 (2x2 supersampled) in {time.perf_counter() - t0:.1f} s")


def forest_pictures(name: str = "forest-1000", *, size: int = 512) -> None:
    """docs/images/NAME.png: the forest from its ``overview``, ``fly-start`` and ``fly-inside`` cameras."""
    from dataclasses import replace

    scene = get_scene(name)
    t0 = time.perf_counter()
    frames = []
    for cam in ("overview", "fly-start", "fly-inside"):
        scene.cameras[cam] = replace(scene.camera(cam), width=size, height=size)
        frames.append(render_scene(scene, camera=cam, options=RenderOptions(supersample=2)))
    lum = luminance(frames[1])   # the exposure of the fly-through view
    s = 0.5 / np.median(lum[frames[1][..., 3] > 0.5])
    write_png(f"docs/images/{name}.png", np.concatenate([tonemap(f[..., :3], scale=s) for f in frames], axis=1))
    print(f"{name}: 3 views at {size}x{size} (2x2 supersampled) in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    if sys.argv[1:] == ["bark"]:
        bark_pictures()
    elif sys.argv[1:2] == ["forest"]:
        forest_pictures(*sys.argv[2:3])
    else:
        main(tuple(sys.argv[1:]) or ("tree-dense", "tree-sparse", "grove-3"))
