"""Validation suites: named lists of experiments, each a scene, a camera and pass/fail thresholds.

A threshold bounds one metric of :func:`comparison.metrics.compare_images` from above (``max``) or
below (``min``). ``canopy validate`` exits non-zero when any experiment fails any threshold, so CI can
gate on it.

Quick suite thresholds
----------------------
The foundation's real-time shader and the reference share the same physics (Lambertian reflection
and transmission, direct sun, unoccluded constant sky), so what remains is sampling: the reference's
Monte Carlo noise at 256 spp, bilinear texture lookups without mipmaps against trilinear mipmapped
ones, and the fractional opacity mask against a 4x4-supersampled alpha test. Measured at 256x256 and
256 spp on llvm_ad_rgb (2-core CPU machine): relMSE 1.5e-4, PSNR 47 dB, SSIM 0.988, FLIP 0.0047,
CIEDE2000 0.067, coverage mismatch 3.5e-4, noise-aware pass fraction 1.0. The bounds leave room for
the extra noise of small test renders (64x64 at 128 spp) and sit below what a wrong render gives
(translucency off: back-lit PSNR 16 dB, FLIP 0.17; texture v flipped: see tests/test_validate.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from scenes.errors import CanopyError

__all__ = ["Threshold", "Experiment", "Suite", "SUITES", "get_suite"]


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
    #: the leaf experiment's settings (comparison.leaf_study.STUDIES key), or None
    leaf_study: str | None = None


_LEAF_THRESHOLDS = (
    Threshold("relmse", max=1e-3),
    Threshold("psnr_ldr", min=40.0),
    Threshold("ssim_ldr", min=0.95),
    Threshold("flip_ldr", max=0.015),
    Threshold("ciede2000_mean", max=0.25),
    Threshold("coverage_mismatch", max=0.01),
    # the same physics on both sides: the difference must be Monte Carlo noise (Mitsuba's own render
    # tests ask 99.75 % of pixels to pass the Sidak-corrected test)
    Threshold("noise_aware_pass_fraction", min=0.9975),
)

#: The tree experiments measure the thesis's approximations, so their bounds are what the approximations
#: reach (measured on tree-dense-ci at 128x128, 256 spp, llvm_ad_rgb on the CPU box, with headroom):
#: the shadow-mapped sun against ray-traced visibility, the AO against path-traced sky and
#: inter-reflection, and the constant-ambient baseline (thesis Fig. 3.8) against the same reference.
#: Measured (tree-dense-ci, 128x128, 256 spp; textured oak bark with normal and parallax mapping, thesis
#: leaves with Cook-Torrance on both sides, see _tree_experiments): relMSE 0.0076-0.0090, PSNR 26.7-29.5 dB,
#: SSIM 0.948-0.950, FLIP 0.034-0.083, CIEDE2000 1.0-2.3, coverage mismatch 0.023-0.039 (thin twigs
#: under 2x2 supersampling against the path tracer's area integral). (Before the bark textures and the
#: specular leaves, with constant Lambert bark and Lambert leaves: relMSE 0.0081-0.0082, PSNR 27.3-29.7,
#: SSIM 0.953-0.958, FLIP 0.034-0.072, CIEDE2000 1.0-2.0.) The bounds did not need to move. The AO image
#: is about 10 % darker than the reference inside the crown: the AO carries sky light only, the reference
#: also the sunlight that leaves and bark scatter onward; the real-time leaves reflect the sky
#: diffusely only (their Cook-Torrance lobe sees the sun), the reference's also specularly.
_TREE_THRESHOLDS = (
    Threshold("relmse", max=0.02),
    Threshold("psnr_ldr", min=24.0),
    Threshold("ssim_ldr", min=0.92),
    Threshold("flip_ldr", max=0.1),
    Threshold("ciede2000_mean", max=3.0),
    Threshold("coverage_mismatch", max=0.06),
)


def _tree_experiments(tree: str, camera: str, *, size: int = 128, spp: int = 256):
    # The leaves: the thesis leaf shader (normal mapping, Cook-Torrance on the front, back maps on the
    # back) with its Lambertian-translucency switch (thesis Fig. 3.10), against the reference's "thesis"
    # leaf model (back albedo on the back face, the same Cook-Torrance layer on the front, Lambertian
    # transmission of the translucency map). Both sides then carry the specular term and transmit the
    # same total (the translucency map), so what the experiment measures is the tree lighting (shadow
    # map, AO, sky). The HL2 translucency is left to the leaf study: its 510 nm bake transmits
    # pi c = 0.051 in green where the translucency map holds 0.107, which would otherwise count as
    # tree-lighting error (measured on tree-near: HL2 510 nm relMSE 0.0096-0.0097, FLIP 0.084; HL2 rgb
    # 0.0092, FLIP 0.083; the foundation's Lambert leaves against the Lambert reference 0.0083-0.0091,
    # FLIP 0.071-0.084).
    leaves = (("leaf_shader", "thesis"), ("translucency_model", "lambertian"))
    common = dict(spp=spp, passes=16, width=size, height=size, supersample=2, reference=(("leaf_model", "thesis"),))
    stem = "tree" if tree == "tree-dense-ci" else tree
    return (
        Experiment(f"{stem}-{camera}", tree, camera, _TREE_THRESHOLDS,
                   f"{tree} from the {camera} camera: shadow map + translucent AO + Preetham sky, textured "
                   f"bark (normal and parallax mapping), thesis leaves with Cook-Torrance, against "
                   f"path-traced global illumination.", render=leaves, **common),
        Experiment(f"{stem}-{camera}-constant-ambient", tree, camera, _TREE_THRESHOLDS,
                   "The same view with a constant ambient term instead of the AO (thesis Fig. 3.8 baseline).",
                   render=leaves + (("ao", False),), **common),
    )


SUITES: dict[str, Suite] = {
    "quick": Suite(
        name="quick",
        description="One leaf, foundation shader (Lambert + Lambertian translucency) against the path tracer.",
        experiments=(
            Experiment("leaf-front-lit", "leaf", "front-lit", _LEAF_THRESHOLDS,
                       "Sun and camera on the front side: diffuse reflection plus sky."),
            Experiment("leaf-back-lit", "leaf", "back-lit", _LEAF_THRESHOLDS,
                       "Camera behind the leaf looking towards the sun: diffuse translucency plus sky."),
            Experiment("leaf-grazing", "leaf", "grazing", _LEAF_THRESHOLDS,
                       "Front side at 65 degrees from the normal: perspective texture filtering, thin coverage."),
        ) + _tree_experiments("tree-dense-ci", "near") + _tree_experiments("tree-dense-ci", "far"),
        animation=True,
        visibility=True,
        ao_probes=True,
        leaf_study="quick",
    ),
    "full": Suite(
        name="full",
        description="The leaf at 512x512, and both full-size trees from the far, near and inside cameras.",
        experiments=tuple(Experiment(f"leaf-{cam}", "leaf", cam, _LEAF_THRESHOLDS, width=512, height=512, spp=1024)
                          for cam in ("front-lit", "back-lit", "grazing"))
        + tuple(e for tree in ("tree-dense", "tree-sparse") for cam in ("far", "near", "inside")
                for e in _tree_experiments(tree, cam, size=256, spp=512)),
        animation=True,
        leaf_study="full",
    ),
}


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise CanopyError(f"unknown suite '{name}'; known suites: {', '.join(sorted(SUITES))}")
    return SUITES[name]
