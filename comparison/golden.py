"""Golden images: a stored render (EXR) plus a JSON sidecar, and the check of a new render against it.

Used by the pytest plugin (:mod:`comparison.pytest_plugin`) and by ``canopy check``
(:mod:`comparison.check`). A golden ``NAME`` in a folder is two files:

* ``NAME.exr``: the image (``R, G, B[, A]``, linear radiance). A *path-traced* golden also holds the
  variance of its mean, ``var.R, var.G, var.B`` (:mod:`reference.render`).
* ``NAME.json``: the sidecar. ``kind`` (``"realtime"`` or ``"reference"``), ``family`` (the renderer
  family that made it), ``renderer`` (GL vendor / renderer / version strings, Mitsuba variant, Canopy
  version), ``params`` (what was rendered: scene, camera, size, options), ``thresholds`` per renderer
  family, ``pixel_tolerance``, ``alpha`` and ``dof`` (path-traced goldens), and ``image`` (size and
  the SHA-256 of the float32 pixels, so an unchanged render is known to be byte-identical).

A real-time golden is checked with thresholds on :func:`comparison.metrics.compare_images`' metrics
(relMSE, FLIP, CIEDE2000, and ``failing_pixel_share``: the share of pixels with any channel off by more
than ``pixel_tolerance`` in tone-mapped [0, 1] values, as OpenImageIO's ``idiff -fail/-failpercent``
and Filament's renderdiff do). A path-traced golden is checked with the noise-aware test
(:func:`comparison.metrics.noise_aware_test`, Student's t on the variance of the mean, Sidak-corrected
at ``alpha``) and a minimum pass fraction, as Mitsuba 3's render tests do.

Renderer families
-----------------
Rasterisation differs slightly between Mesa's llvmpipe and a GPU driver (edge coverage, texture
filtering precision, transcendental functions), so thresholds are kept per family:
:func:`renderer_family` maps the GL renderer string to ``"llvmpipe"`` (Mesa's software rasterisers:
llvmpipe, softpipe, swrast) or ``"gpu"``; ``CANOPY_RENDERER_FAMILY`` overrides it. A golden's
thresholds are looked up by the checking machine's family, then ``"default"``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparison.suites import GoldenThresholds, Threshold, threshold_failures
from scenes.atomic import write_text
from scenes.errors import CanopyError

__all__ = ["GOLDEN_FORMAT", "DEFAULT_REALTIME", "DEFAULT_REFERENCE", "Golden", "GoldenResult", "GoldenUpdate",
           "renderer_family", "environment", "golden_thresholds", "golden_paths", "read_golden", "write_golden",
           "read_render", "check_image", "IDENTICAL_METRICS", "write_diff_page", "pixel_digest"]

GOLDEN_FORMAT = 1
_VARIANCE = ("var.R", "var.G", "var.B")

#: Default thresholds of a real-time golden. Same family: the renderer is deterministic (a rerun is
#: byte-identical, tests/test_goldens.py), so the bounds only leave room for a driver update moving a
#: few edge pixels; they sit well below what a 5 % brightness change gives on the 64x64 goldens (relMSE
#: 1.1e-3 - 1.6e-3, FLIP 0.038, CIEDE2000 0.28, 58-100 % of the pixels failing; tests/test_goldens.py). Another family's rasteriser differs at edges and in texture
#: filtering: choose its bounds from measurements (docs/ci.md) and store them in the golden.
DEFAULT_REALTIME = GoldenThresholds(by_family=(
    ("default", (Threshold("relmse", max=1e-4), Threshold("flip_ldr", max=0.005),
                 Threshold("ciede2000_mean", max=0.05), Threshold("failing_pixel_share", max=0.002))),
))

#: Default thresholds of a path-traced golden: Mitsuba 3's render-test acceptance (99.75 % of the
#: pixel-channels pass the Sidak-corrected test at alpha = 0.01).
DEFAULT_REFERENCE = GoldenThresholds(by_family=(
    ("default", (Threshold("noise_aware_pass_fraction", min=0.9975),)),
), alpha=0.01)


def renderer_family(gl_renderer: str | None = None) -> str:
    """``"llvmpipe"`` for Mesa's software rasterisers, ``"gpu"`` otherwise; ``CANOPY_RENDERER_FAMILY`` wins.

    Without ``gl_renderer`` the current GL context is asked; with no context, ``"default"``.
    """
    forced = os.environ.get("CANOPY_RENDERER_FAMILY")
    if forced:
        return forced
    if gl_renderer is None:
        try:
            from realtime.context import gl_info

            gl_renderer = gl_info().renderer
        except CanopyError:
            return "default"
    r = gl_renderer.lower()
    return "llvmpipe" if any(k in r for k in ("llvmpipe", "softpipe", "swrast", "software rasterizer")) else "gpu"


def environment(*, kind: str = "realtime", variant: str | None = None) -> dict:
    """The renderer strings a sidecar records."""
    from importlib import metadata

    env: dict = {}
    try:
        from realtime.context import gl_info

        info = gl_info()
        env.update(gl_vendor=info.vendor, gl_renderer=info.renderer, gl_version=info.version)
    except CanopyError as exc:
        env["gl_error"] = str(exc)
    try:
        env["canopy"] = metadata.version("canopy")
    except metadata.PackageNotFoundError:
        env["canopy"] = "unknown"
    if kind == "reference":
        env["mitsuba_variant"] = variant
        try:
            env["mitsuba"] = metadata.version("mitsuba")
        except metadata.PackageNotFoundError:
            pass
    return env


# ------------------------------------------------------------------------------------------------
# thresholds from plain data


def _threshold_set(spec, where: str) -> tuple[Threshold, ...]:
    from comparison.metrics import METRIC_NAMES

    if not isinstance(spec, dict):
        raise CanopyError(f"{where}: thresholds must be a table of metric -> {{max: ..}} / {{min: ..}}, got {spec!r}")
    out = []
    for metric, bound in spec.items():
        if metric not in METRIC_NAMES:
            raise CanopyError(f"{where}: unknown metric '{metric}'; metrics: {', '.join(METRIC_NAMES)}")
        if isinstance(bound, (int, float)) and not isinstance(bound, bool):
            bound = {"min": bound} if metric in ("psnr_ldr", "ssim_ldr", "noise_aware_pass_fraction") else {"max": bound}
        if not isinstance(bound, dict) or not bound or set(bound) - {"min", "max"}:
            raise CanopyError(f"{where}: {metric}: give {{'max': x}} and/or {{'min': x}}, got {bound!r}")
        for k, v in bound.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CanopyError(f"{where}: {metric}.{k}: expected a finite number, got {v!r}")
        out.append(Threshold(metric, max=bound.get("max"), min=bound.get("min")))
    return tuple(out)


def golden_thresholds(spec=None, *, base: GoldenThresholds = DEFAULT_REALTIME, pixel_tolerance: float | None = None,
                      alpha: float | None = None, where: str = "thresholds") -> GoldenThresholds:
    """Thresholds from ``spec``: a :class:`GoldenThresholds`, ``{metric: bound}`` (one set for every
    family), or ``{family: {metric: bound}}``; a bound is ``{"max": x}``, ``{"min": x}`` or a number
    (``max``, or ``min`` for PSNR, SSIM and the noise pass fraction). None: ``base``."""
    from comparison.metrics import METRIC_NAMES

    if spec is None:
        g = base
    elif isinstance(spec, GoldenThresholds):
        g = spec
    elif isinstance(spec, dict) and spec and all(k in METRIC_NAMES for k in spec):
        g = GoldenThresholds(by_family=(("default", _threshold_set(spec, where)),), pixel_tolerance=base.pixel_tolerance,
                             alpha=base.alpha)
    elif isinstance(spec, dict):
        g = GoldenThresholds(by_family=tuple((str(f), _threshold_set(s, f"{where}.{f}")) for f, s in spec.items()),
                             pixel_tolerance=base.pixel_tolerance, alpha=base.alpha)
    else:
        raise CanopyError(f"{where}: expected a table of thresholds, got {spec!r}")
    if pixel_tolerance is not None:
        g = GoldenThresholds(by_family=g.by_family, pixel_tolerance=float(pixel_tolerance), alpha=g.alpha)
    if alpha is not None:
        g = GoldenThresholds(by_family=g.by_family, pixel_tolerance=g.pixel_tolerance, alpha=float(alpha))
    return g


def _thresholds_from_sidecar(data: dict, where: str) -> GoldenThresholds:
    base = DEFAULT_REFERENCE if data.get("kind") == "reference" else DEFAULT_REALTIME
    spec = data.get("thresholds")
    return golden_thresholds(spec or None, base=base, pixel_tolerance=data.get("pixel_tolerance"),
                             alpha=data.get("alpha"), where=where)


# ------------------------------------------------------------------------------------------------
# files


@dataclass
class Golden:
    name: str
    image: np.ndarray                 # H x W x C float32
    sidecar: dict
    variance: np.ndarray | None = None
    exr: Path | None = None

    @property
    def kind(self) -> str:
        return self.sidecar.get("kind", "realtime")

    @property
    def thresholds(self) -> GoldenThresholds:
        return _thresholds_from_sidecar(self.sidecar, str(self.exr.with_suffix(".json") if self.exr else self.name))


def golden_paths(folder: str | Path, name: str) -> tuple[Path, Path]:
    base = Path(folder) / name
    return base.with_name(base.name + ".exr"), base.with_name(base.name + ".json")


def pixel_digest(image: np.ndarray) -> str:
    """SHA-256 of the image's float32 pixels and shape (byte identity of renders)."""
    a = np.ascontiguousarray(image, dtype=np.float32)
    h = hashlib.sha256(repr(a.shape).encode())
    h.update(a.tobytes())
    return h.hexdigest()


def read_render(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """An EXR as ``(RGB[A] image, variance or None)``."""
    from scenes.imageio import read_exr_channels

    layers = read_exr_channels(path)
    names = next((n for n in (("R", "G", "B", "A"), ("R", "G", "B")) if all(c in layers for c in n)), None)
    if names is None:
        raise CanopyError(f"{path}: EXR has no R, G, B channels (it holds {sorted(layers)}); write RGB or RGBA")
    image = np.stack([layers[c] for c in names], axis=-1)
    variance = np.stack([layers[c] for c in _VARIANCE], axis=-1) if all(c in layers for c in _VARIANCE) else None
    return image, variance


def read_golden(folder: str | Path, name: str) -> Golden | None:
    """The golden ``name`` in ``folder``, or None when its EXR does not exist."""
    exr, side = golden_paths(folder, name)
    if not exr.is_file():
        return None
    image, variance = read_render(exr)
    sidecar: dict = {}
    if side.is_file():
        try:
            sidecar = json.loads(side.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise CanopyError(f"{side}: malformed sidecar JSON ({exc}); fix it or regenerate the golden") from exc
        if not isinstance(sidecar, dict):
            raise CanopyError(f"{side}: the sidecar must be a JSON object; regenerate the golden")
        if sidecar.get("format_version", GOLDEN_FORMAT) != GOLDEN_FORMAT:
            raise CanopyError(f"{side}: format_version {sidecar.get('format_version')!r} is not {GOLDEN_FORMAT}; "
                              f"regenerate the golden")
    elif variance is not None:
        sidecar = {"kind": "reference"}
    g = Golden(name=name, image=image, sidecar=sidecar, variance=variance, exr=exr)
    g.thresholds  # validate the sidecar's thresholds now, with its path in the message
    return g


@dataclass
class GoldenUpdate:
    """What ``--canopy-update-goldens`` / ``canopy check --update`` did to one golden."""

    name: str
    status: str                        # "new", "changed", "unchanged", "sidecar" (only the sidecar changed)
    metrics: dict = field(default_factory=dict)
    path: str = ""

    def describe(self) -> str:
        if self.status == "changed" and self.metrics:
            m = self.metrics
            how = ", ".join(f"{k} {m[k]:.3g}" for k in ("relmse", "flip_ldr", "ciede2000_mean", "failing_pixel_share",
                                                         "size") if isinstance(m.get(k), (int, float)))
            return f"{self.name}: changed ({how or m.get('size', '')})"
        if self.status == "changed":
            return f"{self.name}: changed ({self.metrics.get('size', 'new size')})"
        return {"new": f"{self.name}: new", "unchanged": f"{self.name}: unchanged (byte-identical)",
                "sidecar": f"{self.name}: pixels byte-identical, sidecar updated"}[self.status]


def _sidecar_text(data: dict) -> str:
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def write_golden(folder: str | Path, name: str, image: np.ndarray, *, kind: str = "realtime",
                 params: dict | None = None, thresholds: GoldenThresholds | None = None,
                 renderer: dict | None = None, family: str | None = None, variance: np.ndarray | None = None,
                 dof: float | None = None) -> GoldenUpdate:
    """Write (or rewrite) golden ``name``; an unchanged image keeps its EXR untouched.

    Returns what changed and by how much (the metrics of the new image against the old one).
    """
    from scenes.imageio import write_exr

    if kind not in ("realtime", "reference"):
        raise CanopyError(f"kind={kind!r}: a golden is 'realtime' or 'reference'")
    img = np.ascontiguousarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise CanopyError(f"golden {name}: shape {img.shape} is not an H x W x 3 or x 4 image")
    bad = int(np.count_nonzero(~np.isfinite(img)))
    if bad:
        raise CanopyError(f"golden {name}: {bad} NaN or infinite values; fix the render before storing it as a golden")
    exr, side = golden_paths(folder, name)
    try:
        old = read_golden(folder, name) if exr.is_file() else None
    except CanopyError:  # an unreadable old golden or sidecar is replaced, not compared
        old = None
    th = thresholds or (DEFAULT_REFERENCE if kind == "reference" else DEFAULT_REALTIME)
    digest = pixel_digest(img)
    sidecar = {
        "format_version": GOLDEN_FORMAT, "name": name, "kind": kind,
        "family": family or renderer_family(), "renderer": renderer or environment(kind=kind),
        "params": params or {}, **th.to_json(),
        "image": {"width": int(img.shape[1]), "height": int(img.shape[0]), "channels": int(img.shape[2]),
                  "sha256": digest},
    }
    if kind == "reference":
        sidecar["dof"] = dof
    same_pixels = (old is not None and old.sidecar.get("image", {}).get("sha256") == digest
                   and pixel_digest(old.image) == digest
                   and (variance is None) == (old.variance is None)
                   and (variance is None or np.array_equal(np.asarray(variance, np.float32), old.variance)))
    if same_pixels:
        if side.is_file() and side.read_text(encoding="utf-8") == _sidecar_text(sidecar):
            return GoldenUpdate(name, "unchanged", path=str(exr))
        write_text(side, _sidecar_text(sidecar))
        return GoldenUpdate(name, "sidecar", path=str(exr))
    metrics: dict = {}
    if old is not None:
        if old.image.shape == img.shape and np.all(np.isfinite(old.image)):
            from comparison.metrics import compare_images

            try:
                metrics = compare_images(old.image, img, pixel_tolerance=th.pixel_tolerance)["metrics"]
            except CanopyError:
                metrics = {}
        else:
            metrics = {"size": f"{old.image.shape[1]}x{old.image.shape[0]} -> {img.shape[1]}x{img.shape[0]}"}
    if variance is not None:
        v = np.asarray(variance, dtype=np.float32)
        layers = {c: img[..., i] for i, c in enumerate("RGBA"[: img.shape[2]])}
        layers.update({c: v[..., i] for i, c in enumerate(_VARIANCE)})
        write_exr(exr, layers)
    else:
        write_exr(exr, img)
    write_text(side, _sidecar_text(sidecar))
    return GoldenUpdate(name, "new" if old is None else "changed", metrics=metrics, path=str(exr))


# ------------------------------------------------------------------------------------------------
# the check


@dataclass
class GoldenResult:
    """One image against its golden."""

    name: str
    passed: bool
    failures: list[str]
    metrics: dict = field(default_factory=dict)
    thresholds: dict = field(default_factory=dict)
    family: str = "default"
    kind: str = "realtime"
    identical: bool = False
    #: compare_images' result (maps, scale), kept for the diff page; None for NaN / size failures
    comparison: dict | None = None

    def message(self) -> str:
        return "; ".join(self.failures) if self.failures else "pass"

    def to_json(self) -> dict:
        def num(v):
            return v if isinstance(v, float) and math.isfinite(v) else str(v)

        return {"passed": self.passed, "failures": self.failures, "metrics": {k: num(v) for k, v in self.metrics.items()},
                "thresholds": self.thresholds, "family": self.family, "kind": self.kind,
                "identical": self.identical}


#: compare_images' metrics of an image against itself (PSNR of a zero MSE is inf, as compare_images reports)
IDENTICAL_METRICS = {"relmse": 0.0, "psnr_ldr": float("inf"), "ssim_ldr": 1.0, "flip_ldr": 0.0, "flip_hdr": 0.0,
                     "ciede2000_mean": 0.0}


def _nonfinite(image: np.ndarray) -> int:
    return int(np.count_nonzero(~np.isfinite(image).all(axis=-1)))


def check_image(name: str, image: np.ndarray, golden: Golden, *, thresholds: GoldenThresholds | None = None,
                family: str | None = None, maps: bool = False) -> GoldenResult:
    """Check ``image`` against ``golden`` under ``thresholds`` (default: the golden's own) for ``family``.

    A NaN or infinite pixel, or a size mismatch, fails with its own message before any metric. A
    byte-identical real-time image skips the metric computation (its metrics are
    :data:`IDENTICAL_METRICS`) unless ``maps`` asks for the error maps of a diff page.
    """
    from comparison.metrics import compare_images

    fam = family or renderer_family()
    th = thresholds or golden.thresholds
    chosen = th.for_family(fam)
    th_json = {t.metric: t.to_json() for t in chosen}
    img = np.asarray(image, dtype=np.float32)
    kind = golden.kind
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        return GoldenResult(name, False, [f"render has shape {img.shape}, not an H x W x 3 or x 4 image"],
                            thresholds=th_json, family=fam, kind=kind)
    bad = _nonfinite(img)
    if bad:
        return GoldenResult(name, False, [f"render has {bad} NaN or infinite pixel(s) of {img.shape[0] * img.shape[1]}"],
                            metrics={"nonfinite_pixels": float(bad)}, thresholds=th_json, family=fam, kind=kind)
    bad_golden = _nonfinite(golden.image)
    if bad_golden:
        return GoldenResult(name, False, [f"golden has {bad_golden} NaN or infinite pixel(s); regenerate it"],
                            thresholds=th_json, family=fam, kind=kind)
    if img.shape[:2] != golden.image.shape[:2]:
        return GoldenResult(name, False, [f"size mismatch: render {img.shape[1]}x{img.shape[0]}, golden "
                                          f"{golden.image.shape[1]}x{golden.image.shape[0]}"],
                            thresholds=th_json, family=fam, kind=kind)
    if img.shape[2] != golden.image.shape[2]:
        return GoldenResult(name, False, [f"channel mismatch: render has {img.shape[2]}, golden "
                                          f"{golden.image.shape[2]} channels (RGB vs RGBA)"],
                            thresholds=th_json, family=fam, kind=kind)
    if float(img.min()) < 0.0:
        return GoldenResult(name, False, [f"render holds negative radiance (min {float(img.min()):.4g})"],
                            thresholds=th_json, family=fam, kind=kind)
    variance = golden.variance if kind == "reference" else None
    if kind == "reference" and variance is None:
        raise CanopyError(f"{golden.exr}: a path-traced golden needs var.R, var.G, var.B channels; regenerate it")
    identical = pixel_digest(img) == pixel_digest(golden.image)
    if identical and kind == "realtime" and not maps:
        # byte-identical (the usual case on the golden's own renderer): every metric has its identity value
        result = None
        metrics = {**IDENTICAL_METRICS, "failing_pixel_share": 0.0}
        if img.shape[2] == 4:
            metrics["coverage_mismatch"] = 0.0
    else:
        try:
            result = compare_images(golden.image, img, reference_variance=variance,
                                    variance_dof=golden.sidecar.get("dof"), noise_alpha=th.alpha,
                                    pixel_tolerance=th.pixel_tolerance)
        except CanopyError as exc:
            return GoldenResult(name, False, [f"cannot compare: {exc}"], thresholds=th_json, family=fam, kind=kind)
        metrics = result["metrics"]
    failures = threshold_failures(chosen, metrics)
    if not chosen:
        failures.append(f"no thresholds for renderer family '{fam}' (and no 'default' set); add them to the "
                        f"golden's sidecar or the suite")
    return GoldenResult(name, not failures, failures, metrics=metrics, thresholds=th_json, family=fam, kind=kind,
                        identical=identical, comparison=result)


def write_diff_page(results: list[tuple[GoldenResult, Golden | None, np.ndarray | None]], folder: str | Path, *,
                    title: str = "golden check", environment_info: dict | None = None) -> Path:
    """Write ``folder/report.html`` (the validation report's page: slider, error maps, metrics against
    thresholds) for the given results, with each pair's images in ``folder/NAME/``."""
    from comparison.report import write_report
    from comparison.validate import write_comparison_images

    folder = Path(folder)
    experiments = {}
    for res, golden, image in results:
        entry = {"description": "", "metrics": res.to_json()["metrics"], "thresholds": res.thresholds,
                 "passed": res.passed, "failures": res.failures, "images": {},
                 "labels": ["render", "golden"],
                 "reference": {"label": f"{res.kind} golden, renderer family {golden.sidecar.get('family', '?') if golden else '?'}"
                                        f"; checked on family {res.family}" + ("; byte-identical" if res.identical else "")}}
        if res.comparison is not None and golden is not None and image is not None:
            imgs = write_comparison_images(folder / res.name, reference=golden.image, test=np.asarray(image, np.float32),
                                           result=res.comparison, variance=golden.variance, names=("golden", "render"))
            entry["images"] = {k: str(Path(v).relative_to(folder)) for k, v in imgs.items()}
        else:
            entry["images"] = _placeholder_images(folder, res.name, golden, image)
        experiments[res.name] = entry
    data = {"suite": title, "title": "Canopy golden check", "passed": all(r.passed for r, _, _ in results),
            "intro": "Renders compared with their stored goldens. Images are linear HDR in the EXR files; the PNGs are "
                     "tone mapped with one scale per image, taken from the golden.",
            "environment": environment_info or {}, "experiments": experiments, "timings_s": {}}
    return write_report(data, folder / "report.html")


def _placeholder_images(folder: Path, name: str, golden: Golden | None, image: np.ndarray | None) -> dict:
    """PNGs of whatever exists when no comparison ran (size mismatch, NaN): the report needs both slots."""
    from comparison.metrics import exposure_scale, tonemap
    from scenes.imageio import write_png

    out = {}
    src = golden.image if golden is not None else image
    finite = None if src is None else np.nan_to_num(np.asarray(src, np.float64)[..., :3], nan=0.0, posinf=0.0, neginf=0.0)
    scale = exposure_scale(np.maximum(finite, 0.0)) if finite is not None and finite.max() > 0 else 1.0
    for key, img in (("reference_png", golden.image if golden is not None else None), ("realtime_png", image)):
        if img is None:
            img = np.zeros((8, 8, 3), np.float32)
        a = np.nan_to_num(np.asarray(img, np.float64)[..., :3], nan=0.0, posinf=0.0, neginf=0.0)
        p = write_png(folder / name / f"{'golden' if key == 'reference_png' else 'render'}.png",
                      tonemap(np.maximum(a, 0.0), scale=scale))
        out[key] = str(p.relative_to(folder))
    return out
