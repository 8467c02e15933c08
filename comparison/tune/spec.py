"""The tuning spec: what ``canopy tune`` fits, on which views, against which reference.

A spec is a TOML file (or a preset, :mod:`comparison.tune.presets`)::

    name = "ao"
    objective = { relmse = 1.0 }        # weights of relmse, flip, ciede2000 (default: relmse alone)
    sampler = "tpe"                     # tpe (default), cmaes or random
    seed = 0
    trials = 60                         # default of --trials

    [free]                              # the parameters to fit and their ranges (realtime.params)
    ao_strength = [0.25, 2.0]
    indirect_sun = [0.0, 0.5]

    [params]                            # fixed values of other parameters (default: their defaults)

    [render]                            # realtime.forward.RenderOptions overrides for every view
    leaf_shader = "thesis"
    translucency_model = "lambertian"
    supersample = 2

    [reference]                         # kind = "path" (Mitsuba, cached) or "realtime" (a real-time
    kind = "path"                       # render at [reference.params]: the recovery test)
    spp = 256
    passes = 8
    seed = 0
    leaf_model = "thesis"               # other keys: max_depth, sky (reference.render.render_reference)

    [[train]]                           # the views fitted on; one or more
    scene = "tree-dense-ci"
    camera = "near"
    sun = [0.45, 0.8, 0.4]              # optional: direction towards the sun (default: the scene's)
    width = 128
    height = 128

    [[held_out]]                        # the views kept out of the fit; one or more
    ...

Every key is checked; a bad spec raises a one-line :class:`~scenes.errors.CanopyError` naming the
file and the fix.

The objective of a view is a weighted sum of image errors over the pixels both images cover fully
(alpha >= 0.999; silhouette pixels are left out, :func:`comparison.tune.engine.covered_mask`): ``relmse`` (the suites' relative MSE, :func:`comparison.metrics.pixel.relmse_map`,
eps = 1e-2), ``flip`` (mean LDR-FLIP) and ``ciede2000`` (mean Delta E 2000), the last two on images
tone mapped with the reference's exposure; the objective of a set of views is their mean.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from realtime.params import PARAMS, ShadingParams, params_from_dict
from scenes.errors import CanopyError

__all__ = ["View", "TuneSpec", "load_spec", "spec_from_dict", "OBJECTIVE_TERMS", "SAMPLERS"]

OBJECTIVE_TERMS = ("relmse", "flip", "ciede2000")
SAMPLERS = ("tpe", "cmaes", "random")
_REFERENCE_KINDS = ("path", "realtime")
_RENDER_KEYS = ("supersample", "leaf_shader", "translucency_model", "hl2_mode", "bark_shader", "ao", "sky",
                "shadows_filter", "shadows_size", "flat_bark")
_REFERENCE_KEYS = ("kind", "spp", "passes", "seed", "leaf_model", "max_depth", "sky", "params", "flat_bark")


@dataclass(frozen=True)
class View:
    """One image of the fit: a scene, a camera, a sun direction (None: the scene's) and a size."""

    scene: str
    camera: str
    sun: tuple[float, float, float] | None = None
    width: int = 128
    height: int = 128

    @property
    def name(self) -> str:
        sun = "" if self.sun is None else "@sun(" + ",".join(f"{x:g}" for x in self.sun) + ")"
        return f"{self.scene}/{self.camera}{sun}"


@dataclass(frozen=True)
class TuneSpec:
    name: str
    train: tuple[View, ...]
    held_out: tuple[View, ...]
    free: tuple[tuple[str, float, float], ...]
    params: ShadingParams = field(default_factory=ShadingParams)
    objective: tuple[tuple[str, float], ...] = (("relmse", 1.0),)
    sampler: str = "tpe"
    seed: int = 0
    trials: int = 60
    render: tuple[tuple[str, object], ...] = ()
    reference: tuple[tuple[str, object], ...] = (("kind", "path"),)
    source: str = "spec"

    @property
    def reference_kind(self) -> str:
        return dict(self.reference).get("kind", "path")

    def start_params(self) -> ShadingParams:
        """The fixed parameters with every free one at its default: what the tuned values are compared to."""
        return self.params

    def digest(self) -> str:
        """A hash of everything that determines the study (not the source's name)."""
        d = asdict(self)
        d.pop("source")
        d.pop("trials")
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = self.params.to_dict()
        return d


def _err(source: str, msg: str) -> CanopyError:
    return CanopyError(f"{source}: {msg}")


def _view(d, source: str, where: str) -> View:
    if not isinstance(d, dict):
        raise _err(source, f"{where} must be a table with scene and camera")
    unknown = set(d) - {"scene", "camera", "sun", "width", "height"}
    if unknown:
        raise _err(source, f"{where}: unknown key '{sorted(unknown)[0]}'; use scene, camera, sun, width, height")
    for key in ("scene", "camera"):
        if not isinstance(d.get(key), str):
            raise _err(source, f"{where}: '{key}' (a name) is missing")
    sun = d.get("sun")
    if sun is not None:
        if (not isinstance(sun, list) or len(sun) != 3 or not all(isinstance(x, (int, float)) for x in sun)
                or not math.isfinite(sum(sun)) or sum(x * x for x in sun) == 0):
            raise _err(source, f"{where}: sun = {sun!r} must be a non-zero direction [x, y, z] towards the sun")
        sun = tuple(float(x) for x in sun)
    size = {}
    for key in ("width", "height"):
        v = d.get(key, 128)
        if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 4096:
            raise _err(source, f"{where}: {key} = {v!r} must be an integer in [16, 4096]")
        size[key] = v
    return View(scene=d["scene"], camera=d["camera"], sun=sun, **size)


def spec_from_dict(data: dict, *, source: str = "spec") -> TuneSpec:
    """Check ``data`` (the spec's TOML as a dict) and build the :class:`TuneSpec`."""
    allowed = {"name", "objective", "sampler", "seed", "trials", "free", "params", "render", "reference",
               "train", "held_out"}
    unknown = set(data) - allowed
    if unknown:
        raise _err(source, f"unknown key '{sorted(unknown)[0]}'; a spec has {', '.join(sorted(allowed))}")
    free_d = data.get("free")
    if not isinstance(free_d, dict) or not free_d:
        raise _err(source, "no [free] parameters; name at least one as name = [low, high]")
    free = []
    for name, rng in free_d.items():
        if name not in PARAMS:
            raise _err(source, f"[free]: unknown parameter '{name}'; known: {', '.join(PARAMS)}")
        spec = PARAMS[name]
        if (not isinstance(rng, list) or len(rng) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                  for x in rng)):
            raise _err(source, f"[free]: {name} = {rng!r} must be [low, high]")
        lo, hi = float(rng[0]), float(rng[1])
        if not lo < hi:
            raise _err(source, f"[free]: {name} = [{lo:g}, {hi:g}] is an empty range; need low < high")
        if lo < spec.lo or hi > spec.hi:
            raise _err(source, f"[free]: {name} = [{lo:g}, {hi:g}] leaves its allowed range [{spec.lo:g}, "
                               f"{spec.hi:g}] ({spec.unit})")
        free.append((name, lo, hi))
    params = params_from_dict(data.get("params", {}), source=f"{source} [params]")
    obj = data.get("objective", {"relmse": 1.0})
    if isinstance(obj, str):
        obj = {obj: 1.0}
    if not isinstance(obj, dict) or not obj:
        raise _err(source, f"objective = {obj!r}: name one of {', '.join(OBJECTIVE_TERMS)} or a table of weights")
    for k, w in obj.items():
        if k not in OBJECTIVE_TERMS:
            raise _err(source, f"objective: unknown term '{k}'; use {', '.join(OBJECTIVE_TERMS)}")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0:
            raise _err(source, f"objective: weight of {k} = {w!r} must be > 0")
    sampler = data.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise _err(source, f"sampler = {sampler!r}: use {', '.join(SAMPLERS)}")
    for key in ("seed", "trials"):
        v = data.get(key, 0 if key == "seed" else 60)
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "seed" else 1):
            raise _err(source, f"{key} = {v!r} must be an integer >= {0 if key == 'seed' else 1}")
    render = data.get("render", {})
    if not isinstance(render, dict) or set(render) - set(_RENDER_KEYS):
        bad = sorted(set(render) - set(_RENDER_KEYS)) if isinstance(render, dict) else [repr(render)]
        raise _err(source, f"[render]: unknown key '{bad[0]}'; use {', '.join(_RENDER_KEYS)}")
    ref = dict(data.get("reference", {"kind": "path"}))
    if set(ref) - set(_REFERENCE_KEYS):
        raise _err(source, f"[reference]: unknown key '{sorted(set(ref) - set(_REFERENCE_KEYS))[0]}'; use "
                           f"{', '.join(_REFERENCE_KEYS)}")
    ref.setdefault("kind", "path")
    if ref["kind"] not in _REFERENCE_KINDS:
        raise _err(source, f"[reference]: kind = {ref['kind']!r}; use {', '.join(_REFERENCE_KINDS)}")
    if "params" in ref:
        ref["params"] = tuple(sorted(params_from_dict(ref["params"], source=f"{source} [reference.params]")
                                     .to_dict().items()))
    views = {}
    for key in ("train", "held_out"):
        raw = data.get(key)
        if not raw:
            what = "training views ([[train]])" if key == "train" else "held-out views ([[held_out]]): tuning needs views it did not fit on to validate"
            raise _err(source, f"no {what}")
        if not isinstance(raw, list):
            raise _err(source, f"{key} must be an array of tables [[{key}]]")
        views[key] = tuple(_view(v, source, f"[[{key}]] #{i + 1}") for i, v in enumerate(raw))
    _check_scenes(views["train"] + views["held_out"], source)
    return TuneSpec(name=str(data.get("name", Path(source).stem)), train=views["train"], held_out=views["held_out"],
                    free=tuple(free), params=params, objective=tuple(sorted((k, float(w)) for k, w in obj.items())),
                    sampler=sampler, seed=int(data.get("seed", 0)), trials=int(data.get("trials", 60)),
                    render=tuple(sorted(render.items())), reference=tuple(sorted(ref.items())), source=source)


def _check_scenes(views, source: str) -> None:
    """Every view's scene loads and has its camera (one-line errors naming the spec)."""
    from scenes.catalogue import get_scene

    seen = {}
    for v in views:
        if v.scene == "leaf-study":   # comparison.tune.leaf: the leaf study's leaf
            if v.camera not in ("orthographic-front", "orthographic-back") or v.sun is None:
                raise _err(source, f"view {v.name}: a leaf-study view needs camera orthographic-front or "
                                   f"orthographic-back and a sun direction in the leaf frame")
            continue
        if v.scene not in seen:
            try:
                seen[v.scene] = get_scene(v.scene)
            except CanopyError as exc:
                raise _err(source, f"view {v.name}: {exc}") from None
        if v.camera not in seen[v.scene].cameras:
            raise _err(source, f"view {v.name}: scene '{v.scene}' has no camera '{v.camera}'; it has "
                               f"{', '.join(sorted(seen[v.scene].cameras))}")


def load_spec(path: str | Path) -> TuneSpec:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CanopyError(f"{path}: no such spec file; pass a spec .toml or --preset ao|leaf|shadows") from None
    except tomllib.TOMLDecodeError as exc:
        raise CanopyError(f"{path}: not valid TOML ({exc})") from None
    return spec_from_dict(data, source=str(path))
