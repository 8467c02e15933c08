"""Validation suites: named lists of experiments, each a scene, a camera and pass/fail thresholds.

A threshold bounds one metric of :func:`comparison.metrics.compare_images` from above (``max``) or
below (``min``). ``canopy validate`` exits non-zero when any experiment fails any threshold, so CI can
gate on it.

The bundled suites are TOML files in ``comparison/suite_files/`` (``quick.toml``, ``full.toml``; the
thresholds' measurements are commented there); :mod:`comparison.suite_file` reads and writes the format,
and users pass their own with ``canopy validate --suite FILE.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from scenes.errors import CanopyError

__all__ = ["Threshold", "threshold_failures", "GoldenThresholds", "Experiment", "Suite", "SUITES", "get_suite"]


@dataclass(frozen=True)
class Threshold:
    metric: str
    max: float | None = None
    min: float | None = None

    def check(self, value: float) -> bool:
        if value != value:  # NaN never passes
            return False
        if self.max is not None and value > self.max:
            return False
        if self.min is not None and value < self.min:
            return False
        return True

    def describe(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f">= {self.min:g}")
        if self.max is not None:
            parts.append(f"<= {self.max:g}")
        return " and ".join(parts)

    def to_json(self) -> dict:
        return {k: v for k, v in (("max", self.max), ("min", self.min)) if v is not None}


def threshold_failures(thresholds, metrics: dict) -> list[str]:
    """One line per threshold that ``metrics`` (name -> value) fails, ``"name = value (needs >= a)"``;
    a metric missing from ``metrics`` counts as NaN, which never passes."""
    out = []
    for t in thresholds:
        value = metrics.get(t.metric, float("nan"))
        if not t.check(value):
            out.append(f"{t.metric} = {value:.4g} (needs {t.describe()})")
    return out


@dataclass(frozen=True)
class GoldenThresholds:
    """Thresholds of a golden-image check, per renderer family (:func:`comparison.golden.renderer_family`).

    ``by_family`` maps a family (``"llvmpipe"``, ``"gpu"``, ...) or ``"default"`` to its thresholds;
    ``pixel_tolerance`` is the per-channel tolerance of ``failing_pixel_share`` (tone-mapped [0, 1]);
    ``alpha`` and the ``noise_aware_pass_fraction`` bound serve checks against path-traced goldens.
    """

    by_family: tuple[tuple[str, tuple[Threshold, ...]], ...]
    pixel_tolerance: float = 2.0 / 255.0
    alpha: float = 0.01

    def for_family(self, family: str) -> tuple[Threshold, ...]:
        table = dict(self.by_family)
        if family in table:
            return table[family]
        return table.get("default", ())

    def to_json(self) -> dict:
        return {"thresholds": {fam: {t.metric: t.to_json() for t in ths} for fam, ths in self.by_family},
                "pixel_tolerance": self.pixel_tolerance, "alpha": self.alpha}


@dataclass(frozen=True)
class Experiment:
    name: str
    scene: str
    camera: str
    thresholds: tuple[Threshold, ...]
    description: str = ""
    spp: int = 512
    passes: int = 16
    width: int = 256
    height: int = 256
    supersample: int = 4
    #: overrides of :class:`realtime.forward.RenderOptions` (e.g. ``{"ao": False}``)
    render: tuple[tuple[str, object], ...] = ()
    #: keyword arguments of :func:`reference.render.render_reference` (e.g. ``max_depth``, ``sky``)
    reference: tuple[tuple[str, object], ...] = ()
    #: the reference's random seed (``canopy validate --seed`` overrides it)
    seed: int = 0
    #: a real-time parameter file (``--params``), resolved against the suite file's folder
    params: str | None = None


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    experiments: tuple[Experiment, ...] = field(default_factory=tuple)
    #: include the animation section (comparison.animation_report)
    animation: bool = False
    #: include the sun-visibility section (comparison.visibility): shadow map against ray tracing
    visibility: bool = False
    #: include the AO-against-probes section (comparison.ao_probe)
    ao_probes: bool = False
    #: include the levels-of-detail section (comparison.lod_report); ``lod_study``: its settings
    #: (comparison.lod_report.LOD_STUDIES key; None: "quick")
    lod: bool = False
    lod_study: str | None = None
    #: include the leaf-shadows-on-the-ground section (comparison.ground_shadow)
    ground_shadow: bool = False
    #: the leaf experiment's settings (comparison.leaf_study.STUDIES key), or None
    leaf_study: str | None = None
    #: family-wise level of the noise-aware test (comparison.metrics.noise), Mitsuba's 0.01 by default
    alpha: float = 0.01
    #: thresholds of golden-image checks (``canopy check --suite``), or None for the goldens' own
    golden: GoldenThresholds | None = None
    #: the file the suite was read from (None: built in code)
    path: str | None = None


def get_suite(name: str) -> Suite:
    """A bundled suite by name (``comparison/suite_files/NAME.toml``) or a suite file by path."""
    from comparison.suite_file import bundled_suite_names, bundled_suite_path, load_suite

    if name in bundled_suite_names():
        return load_suite(bundled_suite_path(name))
    if name.endswith(".toml") or "/" in name:
        return load_suite(name)
    raise CanopyError(f"unknown suite '{name}'; bundled suites: {', '.join(bundled_suite_names())} "
                      f"(or pass a suite .toml path)")


def __getattr__(name: str):
    if name == "SUITES":  # the bundled suites, read from their files
        from comparison.suite_file import bundled_suite_names

        return {n: get_suite(n) for n in bundled_suite_names()}
    raise AttributeError(name)
