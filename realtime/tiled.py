"""Tiled rendering for posters beyond the framebuffer limit (thesis section 6.3.7, Fig. 6.9).

The view frustum is split into tiles; each tile is rendered at full framebuffer detail through an
off-centre crop of the projection (:meth:`realtime.forward.SceneRenderer.draw` with ``window``) and
written into one image, so 8192 x 6144 or more stitches into a single EXR or PNG. The shadow map is
rendered once and shared by all tiles; the directly seen sky is composited over the whole image at the
end, as in :func:`realtime.forward.render_scene`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.progress import Progress

from realtime.forward import RenderOptions, SceneRenderer
from scenes.colour import luminance
from scenes.errors import CanopyError
from scenes.scene import Scene
from scenes.textures import LeafTextureSet

__all__ = ["render_tiled", "write_poster"]


def render_tiled(scene: Scene, *, camera: str | None = None, width: int, height: int, tile: int = 2048,
                 textures: LeafTextureSet | None = None, options: RenderOptions | None = None,
                 progress: bool = False) -> np.ndarray:
    """``width`` x ``height`` linear HDR (RGBA float32, row 0 at the top) from ``tile``-sized pieces."""
    options = options or RenderOptions(supersample=1)
    if tile < 16 or width < 1 or height < 1:
        raise CanopyError(f"tiled render {width}x{height} in tiles of {tile}: sizes must be positive, tiles >= 16")
    cam = replace(scene.camera(camera), width=width, height=height)
    s = int(options.supersample)
    out = np.zeros((height, width, 4), np.float32)
    renderer = SceneRenderer(scene, textures=textures, options=options)
    ctx = renderer.ctx
    tiles = [(x, y) for y in range(0, height, tile) for x in range(0, width, tile)]
    color = depth = fbo = None
    try:
        color = ctx.texture((tile * s, tile * s), 4, dtype="f4")
        depth = ctx.depth_renderbuffer((tile * s, tile * s))
        fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        renderer.begin_frame(cam, height_px=height)
        renderer.render_shadows()
        with Progress(transient=True, disable=not progress) as bar:
            task = bar.add_task(f"tiles of {tile}", total=len(tiles))
            for x, y in tiles:
                w, h = min(tile, width - x), min(tile, height - y)
                # the tile's rectangle in NDC (y up; image rows run down)
                x0, x1 = 2.0 * x / width - 1.0, 2.0 * (x + w) / width - 1.0
                y1, y0 = 1.0 - 2.0 * y / height, 1.0 - 2.0 * (y + h) / height
                fbo.use()
                ctx.viewport = (0, 0, w * s, h * s)
                fbo.clear(*renderer.background(), 0.0, depth=1.0)
                renderer.draw(cam, window=(x0, y0, x1, y1))
                raw = np.frombuffer(fbo.read(viewport=(0, 0, w * s, h * s), components=4, dtype="f4"),
                                    dtype=np.float32).reshape(h * s, w * s, 4)[::-1]
                if s > 1:
                    raw = raw.reshape(h, s, w, s, 4).mean(axis=(1, 3))
                out[y:y + h, x:x + w] = raw
                bar.advance(task)
    finally:
        for r in (fbo, depth, color):
            if r is not None:
                r.release()
        renderer.release()
    if options.sky and scene.sky.model != "constant":
        out[..., :3] += (1.0 - out[..., 3:4]) * scene.sky_radiance(cam.pixel_directions()).astype(np.float32)
    return out


def write_poster(image: np.ndarray, path: str | Path) -> Path:
    """EXR keeps the linear HDR; PNG is tone mapped once over the whole poster (per-channel Reinhard
    with the exposure of the covered pixels' median), so tiles cannot differ in exposure."""
    from scenes.imageio import write_exr, write_png

    path = Path(path)
    if path.suffix.lower() == ".exr":
        return write_exr(path, image)
    lum = luminance(image)
    covered = image[..., 3] > 0.5
    mid = float(np.median(lum[covered])) if covered.any() else float(np.median(lum))
    k = 0.5 / max(mid, 1e-8)
    return write_png(path, (image[..., :3] * k) / (1.0 + image[..., :3] * k))
