"""The continuous knobs of the real-time approximations, in one frozen parameter set.

:class:`ShadingParams` holds every continuous parameter of the real-time side that ``canopy tune`` may
fit against the path tracer. Each field's default is the thesis's (or, where the thesis has no such
knob, the value that reproduces the thesis's model exactly: a scale of 1, an extra term of 0), so
``ShadingParams()`` renders exactly what the renderer rendered before the parameters existed, except
for the shadow bias and filter radius, whose defaults ``canopy tune --preset shadows`` fitted
(docs/tuning.md; they live in :class:`realtime.shadow.ShadowSettings` too).
:data:`PARAMS` gives, per field, its unit, its physically sensible range and whether changing it needs a
re-bake (:attr:`ParamSpec.rebake`: ``"ao"`` the AO bake, ``"hl2"`` the HL2 bake, None a uniform).

==========================  =====================================================================
field                       meaning (where it acts)
==========================  =====================================================================
``translucency_scale``      multiplies the leaves' transmitted light, sun and sky (thesis section
                            3.5: the HL2 / Lambertian translucency; 3.4: the sky seen through)
``translucency_tint_r/g/b`` per-channel factors on the same transmitted light
``hl2_sigma_scale``         scales sigma_a and sigma_s of the HL2 bake's multipole (thesis section
                            3.5.2, Eq. 3.20-3.26 after Habel et al. 2007): a denser or thinner leaf
``roughness_scale``         scales the Beckmann RMS slope m of the Cook-Torrance lobe (section 3.3.3)
``ao_strength``             exponent on the baked AO colour, AO^k (section 3.4.1; 1 = the bake)
``ao_leaf_albedo_scale``    scales the leaf albedo the multi-bounce AO bake reflects (section 3.4.1)
``ao_bark_albedo_scale``    scales the bark albedo the AO bake reflects
``indirect_sun``            sunlight scattered onward into the crown, as a second diffuse source of
                            radiance k E_sun / pi occluded by the same AO (Canopy's extension: the
                            thesis's AO carries sky light only, section 3.4); 0 = the thesis
``sky_scale``               scales the sky (ambient) term (section 3.4 / 6.3.5)
``shadow_bias_constant``    shadow-map constant depth bias, texels (section 3.3.2 / 6.3.1)
``shadow_bias_slope``       slope-scaled bias, texels per unit tan(theta)
``shadow_filter_radius``    Poisson-disk PCF radius, texels
==========================  =====================================================================

Files: TOML with a ``[params]`` table (any subset of the fields; the rest keep their defaults) and an
optional ``[tune]`` table of information that ``canopy tune`` writes and the loader ignores. An unknown
key, a wrong type or a value outside its range raises a one-line :class:`~scenes.errors.CanopyError`
naming the file, the key and the allowed range.

References
----------
* Kusternig 2009, diploma thesis, sections 3.3-3.5 and 6.3.
* Habel, R., Kusternig, A., Wimmer, M. (2007). Physically based real-time translucency for leaves. EGSR.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from scenes.errors import CanopyError

__all__ = ["ShadingParams", "ParamSpec", "PARAMS", "load_params", "params_from_dict", "write_params",
           "params_toml", "params_digest", "rebake_kinds"]


@dataclass(frozen=True)
class ParamSpec:
    """One knob: unit, allowed range [lo, hi], the bake it needs re-running (or None), one line of doc."""

    unit: str
    lo: float
    hi: float
    rebake: str | None
    doc: str


#: every field of :class:`ShadingParams`, in order
PARAMS: dict[str, ParamSpec] = {
    "translucency_scale": ParamSpec("1", 0.0, 4.0, None, "factor on the leaves' transmitted light"),
    "translucency_tint_r": ParamSpec("1", 0.0, 4.0, None, "red factor on the transmitted light"),
    "translucency_tint_g": ParamSpec("1", 0.0, 4.0, None, "green factor on the transmitted light"),
    "translucency_tint_b": ParamSpec("1", 0.0, 4.0, None, "blue factor on the transmitted light"),
    "hl2_sigma_scale": ParamSpec("1", 0.25, 4.0, "hl2", "factor on sigma_a and sigma_s of the HL2 bake"),
    "roughness_scale": ParamSpec("1", 0.25, 4.0, None, "factor on the Beckmann RMS slope m"),
    "ao_strength": ParamSpec("1", 0.0, 4.0, None, "exponent k of AO^k"),
    "ao_leaf_albedo_scale": ParamSpec("1", 0.0, 1.5, "ao", "factor on the leaf albedo of the AO bounce"),
    "ao_bark_albedo_scale": ParamSpec("1", 0.0, 2.0, "ao", "factor on the bark albedo of the AO bounce"),
    "indirect_sun": ParamSpec("1", 0.0, 1.0, None, "onward-scattered sun, a diffuse source k E_sun / pi under the AO"),
    "sky_scale": ParamSpec("1", 0.0, 4.0, None, "factor on the sky (ambient) term"),
    "shadow_bias_constant": ParamSpec("texels", 0.0, 8.0, None, "shadow-map constant depth bias"),
    "shadow_bias_slope": ParamSpec("texels", 0.0, 10.0, None, "shadow-map slope-scaled bias"),
    "shadow_filter_radius": ParamSpec("texels", 0.0, 6.0, None, "Poisson PCF disk radius"),
}


@dataclass(frozen=True)
class ShadingParams:
    """The continuous knobs of the real-time approximations (module docstring; ranges in :data:`PARAMS`).

    The defaults reproduce the thesis's model; the shadow defaults equal
    :class:`realtime.shadow.ShadowSettings`'s.
    """

    translucency_scale: float = 1.0
    translucency_tint_r: float = 1.0
    translucency_tint_g: float = 1.0
    translucency_tint_b: float = 1.0
    hl2_sigma_scale: float = 1.0
    roughness_scale: float = 1.0
    ao_strength: float = 1.0
    ao_leaf_albedo_scale: float = 1.0
    ao_bark_albedo_scale: float = 1.0
    indirect_sun: float = 0.0
    sky_scale: float = 1.0
    shadow_bias_constant: float = 0.72    # canopy tune --preset shadows (realtime.shadow.ShadowSettings)
    shadow_bias_slope: float = 1.75
    shadow_filter_radius: float = 1.23

    def __post_init__(self) -> None:
        for f in fields(self):
            check_value(f.name, getattr(self, f.name))

    def translucency_rgb(self) -> tuple[float, float, float]:
        """``translucency_scale`` times the per-channel tint: the factor on the transmitted light."""
        s = self.translucency_scale
        return (s * self.translucency_tint_r, s * self.translucency_tint_g, s * self.translucency_tint_b)

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def changed(self, **values) -> "ShadingParams":
        """A copy with ``values`` changed (validated)."""
        return replace(self, **values)

    def differs(self, other: "ShadingParams", kind: str) -> bool:
        """True when ``other`` differs in a field that needs the ``kind`` re-bake ("ao" or "hl2")."""
        return any(getattr(self, k) != getattr(other, k) for k, s in PARAMS.items() if s.rebake == kind)


def check_value(name: str, value, *, source: str = "ShadingParams") -> float:
    """``value`` as a float, or a one-line error naming ``name`` and its range."""
    spec = PARAMS.get(name)
    if spec is None:
        raise CanopyError(f"{source}: unknown parameter '{name}'; known: {', '.join(PARAMS)}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CanopyError(f"{source}: parameter '{name}' = {value!r} must be a number in "
                          f"[{spec.lo:g}, {spec.hi:g}] ({spec.unit})")
    v = float(value)
    if not math.isfinite(v) or not spec.lo <= v <= spec.hi:
        raise CanopyError(f"{source}: parameter '{name}' = {v:g} is outside its range "
                          f"[{spec.lo:g}, {spec.hi:g}] ({spec.unit})")
    return v


def rebake_kinds(a: ShadingParams, b: ShadingParams) -> set[str]:
    """The bakes ("ao", "hl2") whose inputs differ between ``a`` and ``b``."""
    return {kind for kind in ("ao", "hl2") if a.differs(b, kind)}


def params_from_dict(values: dict, *, source: str = "parameters", base: ShadingParams | None = None) -> ShadingParams:
    """``base`` (default: the defaults) with ``values`` set; every key and value is checked."""
    if not isinstance(values, dict):
        raise CanopyError(f"{source}: [params] must be a table of name = number")
    checked = {k: check_value(k, v, source=source) for k, v in values.items()}
    return replace(base or ShadingParams(), **checked)


def load_params(path: str | Path) -> ShadingParams:
    """Read a parameter file (a ``[params]`` table; an optional ``[tune]`` table is ignored)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CanopyError(f"{path}: no such parameter file; write one with [params] name = value, "
                          f"or use DIR/tuned.toml from canopy tune") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CanopyError(f"{path}: cannot read the parameter file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CanopyError(f"{path}: not valid TOML ({exc})") from None
    unknown = [k for k in data if k not in ("params", "tune")]
    if unknown:
        raise CanopyError(f"{path}: unknown top-level key '{unknown[0]}'; a parameter file holds a [params] "
                          f"table (and optionally [tune])")
    if "params" not in data:
        raise CanopyError(f"{path}: no [params] table; write [params] then name = value lines")
    return params_from_dict(data["params"], source=str(path))


def params_toml(params: ShadingParams, *, info: dict | None = None, only_changed: bool = False) -> str:
    """The TOML text of ``params`` (every field, or only those off their defaults) and an optional
    ``[tune]`` table."""
    import tomli_w

    default = ShadingParams()
    values = {k: v for k, v in params.to_dict().items() if not only_changed or v != getattr(default, k)}
    doc = {"params": values}
    if info:
        doc["tune"] = info
    def unit(k):
        return "" if PARAMS[k].unit == "1" else f" {PARAMS[k].unit}"

    head = "".join(f"# {k}: {PARAMS[k].doc}; range [{PARAMS[k].lo:g}, {PARAMS[k].hi:g}]{unit(k)}, default "
                   f"{getattr(default, k):g}\n" for k in values)
    return head + tomli_w.dumps(doc)


def write_params(params: ShadingParams, path: str | Path, *, info: dict | None = None) -> Path:
    """Write ``params`` (and ``info`` as ``[tune]``) to ``path`` atomically."""
    from scenes.atomic import write_text

    return write_text(path, params_toml(params, info=info))


def params_digest(params: ShadingParams) -> str:
    """A short hash of the values (for cache keys and reports)."""
    blob = ",".join(f"{k}={v!r}" for k, v in params.to_dict().items())
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
