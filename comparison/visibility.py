"""Direct-sun visibility: the shadow map against ray-traced visibility (thesis sections 3.3.2, 6.3.1).

Both renderers draw the scene lit by the sun alone (no sky, direct light only). Dividing each by the
real-time render without shadows (the same shading with visibility 1) gives a per-pixel sun
visibility: from the shadow map on the real-time side, from ray-traced shadow rays on the reference
side (Mitsuba's ``volpath`` next-event estimation, through the leaves' alpha). The ratio is a
visibility only where both sides shade alike, so the bark is drawn flat here (the set's mean albedo,
flat normals, no relief): Mitsuba's normal-mapped bark carries a bump-terminator shadowing factor the
real-time shader does not have, and parallax shifts the texture lookups. A pixel is "wrong" when
one says lit (visibility > 0.5) and the other shadowed. Only pixels fully covered on both sides and
with a non-zero unshadowed value count. Reported per filter and shadow-map resolution. The scene's
ground is left out on both sides (the tree's own shadows; :mod:`comparison.ground_shadow` measures the
leaves' shadows on the ground).
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from scenes.colour import luminance

__all__ = ["visibility_table", "visibility_reference_task", "flat_bark"]


def flat_bark(bark):
    """``bark`` with its mean albedo everywhere, flat normals and a flat height field."""
    h, w = bark.resolution
    normal = np.zeros((h, w, 3), np.float32)
    normal[..., 2] = 1.0
    return replace(bark, albedo=np.broadcast_to(bark.albedo.reshape(-1, 3).mean(0), (h, w, 3)).astype(np.float32),
                    normal=normal, height=np.full((h, w), 0.5, np.float32), name=f"{bark.name}-flat")


def _setup(scene_name: str, camera: str, size: int):
    from scenes.catalogue import get_scene
    from scenes.textures import texture_set_for

    scene = get_scene(scene_name)
    scene.cameras[camera] = replace(scene.camera(camera), width=size, height=size)
    textures = texture_set_for(scene.leaf_textures, scene.base_dir)
    return scene, textures, flat_bark(scene.bark_texture_set())


def _task(scene, textures, bark, camera: str, spp: int):
    from comparison.executor import RenderTask

    return RenderTask(fn="comparison.executor:scene_reference", label=f"visibility {camera} reference",
                      kwargs=dict(scene=scene, camera=camera, spp=spp, passes=4, textures=textures, max_depth=2,
                                  sky=False, bark_textures=bark, ground=False))


def visibility_reference_task(scene_name: str = "tree-dense-ci", camera: str = "near", *, size: int = 128,
                              spp: int = 64):
    """The ray-traced reference of :func:`visibility_table` (sun only, direct light) as a
    :class:`comparison.executor.RenderTask`."""
    scene, textures, bark = _setup(scene_name, camera, size)
    return _task(scene, textures, bark, camera, spp)


def visibility_table(scene_name: str = "tree-dense-ci", camera: str = "near", *, size: int = 128, spp: int = 64,
                     filters=("pcf", "poisson12", "vsm"), sizes=(1024, 2048, 4096), supersample: int = 4,
                     executor=None) -> dict:
    """The table; the reference renders on ``executor`` (:mod:`comparison.executor`; None: in this process)."""
    from comparison.executor import InProcess
    from realtime.forward import RenderOptions, render_scene
    from realtime.shadow import ShadowSettings

    scene, textures, bark = _setup(scene_name, camera, size)
    base = dict(supersample=supersample, sky=False, ao=False, ground=False)
    unshadowed = render_scene(scene, camera=camera, textures=textures, bark_textures=bark,
                              options=RenderOptions(shadows=ShadowSettings(filter="off"), **base))
    executor = executor if executor is not None else InProcess()
    task = _task(scene, textures, bark, camera, spp)
    ref = SimpleNamespace(mean=executor.get(task)["mean"])
    l0 = luminance(unshadowed)
    valid = (unshadowed[..., 3] == 1.0) & (ref.mean[..., 3] > 0.999) & (l0 > 1e-6)
    v_ref = luminance(ref.mean) / np.where(valid, l0, 1.0)
    rows = []
    for filt in filters:
        for n in sizes:
            img = render_scene(scene, camera=camera, textures=textures, bark_textures=bark,
                               options=RenderOptions(shadows=ShadowSettings(size=n, filter=filt), **base))
            v_rt = luminance(img) / np.where(valid, l0, 1.0)
            wrong = valid & ((v_rt > 0.5) != (v_ref > 0.5))
            rows.append({"filter": filt, "size": n, "wrong_fraction": float(wrong.sum() / max(valid.sum(), 1)),
                         "mean_abs_visibility_error": float(np.abs(v_rt - v_ref)[valid].mean())})
    where = executor.record_of(task) or {}
    return {"scene": scene_name, "camera": camera, "pixels": int(valid.sum()), "reference_spp": spp,
            "reference_host": where.get("host"), "reference_variant": where.get("variant"),
            "shadowed_fraction_reference": float(((v_ref < 0.5) & valid).sum() / max(valid.sum(), 1)), "rows": rows}
