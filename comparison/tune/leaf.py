"""``canopy tune --preset leaf``: the translucency parameters against the leaf study's reference.

The views are the leaf study's (:mod:`comparison.leaf_study`, thesis section 3.5): one procedural
leaf (the quick study's species, seed and 32 x 32 texels), the sun of unit irradiance behind it, an
orthographic camera on the unlit side, real-time HL2 (510 nm, the thesis's bake) against the
path-traced volume leaf (:func:`reference.leaf.render_volume_leaf`, ``model="transport"``,
boundary next-event estimation). The reference is produced through the leaf study's own API and
settings, so when the leaf reference changes (its phase function, its ``transport_*`` coefficients
in :mod:`scenes.leaf_material`) the preset tunes against the new one: the cache key holds the
material's every coefficient.

Fitted: the per-channel translucency tint (the scale is left at 1: tint and scale are one degree of
freedom per channel). Training: suns 60 and 30 degrees above the front and 45 above the back; held
out: the other elevations, 15 and 75 degrees (front) and 8 degrees (back). As in the leaf study, errors
are relative to the leaf's mean transmitted luminance (both images are divided by the reference's
mean over the leaf interior), and only the leaf's interior texels count (the reference's alpha is
the study's eroded leaf mask).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LEAF_SCENE", "LeafTarget", "leaf_preset_dict", "TRAIN_DIRECTIONS", "HELD_OUT_DIRECTIONS"]

#: the scene name of leaf-study views in a spec
LEAF_SCENE = "leaf-study"
CAMERAS = ("orthographic-front", "orthographic-back")
#: (elevation deg, azimuth deg, lit side)
TRAIN_DIRECTIONS = ((60.0, 30.0, "front"), (30.0, 120.0, "front"), (45.0, 120.0, "back"))
HELD_OUT_DIRECTIONS = ((15.0, 200.0, "front"), (75.0, 300.0, "front"), (8.0, 300.0, "back"))


def _views(directions, size: int) -> list[dict]:
    from comparison.leaf_study import sun_vector

    return [{"scene": LEAF_SCENE, "camera": f"orthographic-{'back' if side == 'front' else 'front'}",
             "sun": [float(x) for x in sun_vector(e, a, side)], "width": size, "height": size}
            for e, a, side in directions]


def leaf_preset_dict(*, size: int = 128, spp: int | None = None) -> dict:
    from comparison.leaf_study import QUICK_LEAF_STUDY as study

    res = study.resolution  # one texel per pixel, as the study; --size does not apply
    return {
        "name": "leaf", "objective": {"relmse": 1.0}, "sampler": "tpe", "seed": 0, "trials": 60,
        "free": {"translucency_tint_r": [0.1, 3.0], "translucency_tint_g": [0.1, 3.0],
                 "translucency_tint_b": [0.1, 3.0]},
        "render": {"leaf_shader": "thesis", "hl2_mode": "510nm", "supersample": 4, "sky": False, "ao": False},
        "reference": {"kind": "path", "spp": spp or study.spp, "seed": study.seed},
        "train": _views(TRAIN_DIRECTIONS, res), "held_out": _views(HELD_OUT_DIRECTIONS, res),
    }


class LeafTarget:
    """The leaf study's leaf: its textures, material, interior mask, scenes and cached references."""

    def __init__(self):
        from comparison.leaf_study import QUICK_LEAF_STUDY, leaf_interior
        from scenes.leaf_material import leaf_material
        from scenes.textures import generate_leaf_textures

        self.study = s = QUICK_LEAF_STUDY
        self.textures = generate_leaf_textures(seed=s.seed, resolution=s.resolution, species=s.species)
        self.material = leaf_material(s.species)
        self.interior = leaf_interior(self.textures.alpha)

    def scene(self, view):
        from comparison.leaf_study import leaf_scene

        return leaf_scene(self.textures, view.sun, view.width, view.camera.split("-")[1])

    def render_options(self, spec, params):
        from realtime.forward import RenderOptions
        from realtime.shadow import ShadowSettings

        r = dict(spec.render)
        return RenderOptions(leaf_shader="thesis", leaf_material=self.material, sky=False, ao=False,
                             draw_branches=False, shadows=ShadowSettings(filter="off"),
                             supersample=int(r.get("supersample", 4)), hl2_mode=r.get("hl2_mode", "510nm"),
                             translucency_model=r.get("translucency_model", "hl2"), params=params)

    def orient(self, image: np.ndarray, view) -> np.ndarray:
        """The study's texture layout: the back camera sees +u on its left."""
        return image[:, ::-1] if view.camera.endswith("back") else image

    def reference_task(self, spec, view, variant: str):
        """The view's path-traced volume leaf as a :class:`comparison.executor.RenderTask`."""
        from dataclasses import asdict

        from comparison.executor import RenderTask
        from reference.leaf import volume_leaf_mesh
        from scenes.cache import cache_key

        ref = dict(spec.reference)
        spp, seed = int(ref.get("spp", self.study.spp)), int(ref.get("seed", self.study.seed))
        s = self.study
        key = cache_key("tune-leaf-reference", 1, self.textures.digest(), asdict(self.material), view.sun, view.camera,
                        view.width, spp, seed, s.grid, variant)
        return RenderTask(fn="comparison.executor:volume_leaf", label=f"tune {view.name} leaf reference",
                          kind="tune-reference", key=key, variant=variant,
                          kwargs=dict(textures=self.textures, material=self.material, sun_direction=np.asarray(view.sun),
                                      width=view.width, height=view.height, spp=spp, camera=view.camera,
                                      estimator="boundary-nee", mesh=volume_leaf_mesh(self.textures, grid=s.grid),
                                      model="transport", seed=seed))

    def reference(self, spec, view, variant: str, executor=None) -> np.ndarray:
        """RGBA: the path-traced volume leaf per unit sun irradiance, alpha = the study's leaf interior;
        rendered by ``executor`` (:mod:`comparison.executor`; None: in this process)."""
        from comparison.executor import InProcess

        executor = executor if executor is not None else InProcess()
        mean = executor.get(self.reference_task(spec, view, variant))["mean"]
        return np.dstack([mean, self.interior.astype(np.float64)]).astype(np.float32)
