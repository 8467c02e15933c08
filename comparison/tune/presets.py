"""The specs behind ``canopy tune --preset NAME`` (:mod:`comparison.tune.spec` for the format).

* ``ao``: the AO strength, the AO bake's bounce albedos, the indirect sun and the sky scale on
  tree-dense-ci (thesis section 3.4), fitted on the near and far cameras under the scene's sun; held
  out: the inside camera and the near camera under a second sun (lower, from the other side). The
  leaves and the reference as in the suites' tree experiments (thesis leaf shader with Lambertian
  translucency against the reference's ``leaf_model="thesis"``, :func:`comparison.suites._tree_experiments`),
  so what is fitted is the tree lighting.
* ``shadows``: the shadow map's constant and slope bias and the Poisson filter radius (thesis sections
  3.3.2 and 6.3.1) against ray-traced sun visibility, as :mod:`comparison.visibility` measures it: sun
  only, direct light only, the bark drawn flat on both sides, so the images differ only where the
  visibility does. Fitted on near and far; held out: inside and a second sun.
* ``leaf``: :mod:`comparison.tune.leaf` (the leaf study's reference).
"""

from __future__ import annotations

from comparison.tune.spec import TuneSpec, spec_from_dict

__all__ = ["PRESETS", "preset", "SECOND_SUN"]

#: the held-out sun of the tree presets: 35 degrees up, from the other side of the crown than the
#: scene's (0.45, 0.8, 0.4)
SECOND_SUN = [-0.55, 0.57, -0.6]

PRESETS = ("ao", "leaf", "shadows")


def _views(cams, size: int, sun=None) -> list[dict]:
    return [{"scene": "tree-dense-ci", "camera": c, "width": size, "height": size, **({"sun": sun} if sun else {})}
            for c in cams]


def preset_dict(name: str, *, size: int = 128, spp: int | None = None) -> dict:
    """The spec of preset ``name`` as a dict; ``size``: image side (pixels); ``spp``: reference samples."""
    if name == "ao":
        return {
            "name": "ao", "objective": {"relmse": 1.0}, "sampler": "tpe", "seed": 0, "trials": 60,
            "free": {"ao_strength": [0.25, 2.5], "indirect_sun": [0.0, 0.5], "sky_scale": [0.5, 2.5],
                     "ao_leaf_albedo_scale": [0.0, 1.5], "ao_bark_albedo_scale": [0.0, 2.0]},
            "render": {"leaf_shader": "thesis", "translucency_model": "lambertian", "supersample": 2},
            "reference": {"kind": "path", "spp": spp or 256, "passes": 8, "seed": 0, "leaf_model": "thesis"},
            "train": _views(("near", "far"), size),
            "held_out": _views(("inside",), size) + _views(("near",), size, SECOND_SUN),
        }
    if name == "shadows":
        return {
            "name": "shadows", "objective": {"relmse": 1.0}, "sampler": "tpe", "seed": 0, "trials": 60,
            "free": {"shadow_bias_constant": [0.0, 6.0], "shadow_bias_slope": [0.0, 8.0],
                     "shadow_filter_radius": [0.0, 5.0]},
            "render": {"leaf_shader": "lambert", "supersample": 4, "sky": False, "ao": False, "flat_bark": True},
            "reference": {"kind": "path", "spp": spp or 128, "passes": 4, "seed": 0, "max_depth": 2, "sky": False,
                          "flat_bark": True},
            "train": _views(("near", "far"), size),
            "held_out": _views(("inside",), size) + _views(("near",), size, SECOND_SUN),
        }
    if name == "leaf":
        from comparison.tune.leaf import leaf_preset_dict

        return leaf_preset_dict(size=size, spp=spp)
    from scenes.errors import CanopyError

    raise CanopyError(f"unknown preset '{name}'; use {', '.join(PRESETS)}")


def preset(name: str, *, size: int = 128, spp: int | None = None) -> TuneSpec:
    return spec_from_dict(preset_dict(name, size=size, spp=spp), source=f"preset {name}")
