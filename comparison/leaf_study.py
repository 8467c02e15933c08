"""The ``leaf`` experiment: how far is the HL2 leaf from path-traced ground truth, and which
approximation costs what (Kusternig 2009, chapter 3; Habel et al. 2007).

Set-up
------
One procedural leaf (:func:`scenes.textures.generate_leaf_textures`), lit by a sun of unit irradiance
from each of the study's directions (leaf frame: x = u, y = v, z = front normal; at least 8 lighting
the front and 8 the back in the full suite, grazing ones included), seen *from the unlit side* by an
orthographic camera along the normal with one texel per pixel: the picture is the transmitted
radiance, the quantity the HL2 map stands for (thesis section 3.5.4). No sky, no shadows, no AO.

* **reference**: the volume leaf of :mod:`reference.leaf` (displaced closed mesh, rough dielectric
  faces, homogeneous medium with the material's *transport* coefficients, i.e. the ones fitted to the
  same PROSPECT targets by exact transport), path traced with boundary next-event estimation
  (:mod:`reference.leaf_paths`); mean and per-pixel variance.
* **thesis** (``hl2-510nm``): the real-time leaf shader (``leaf_hl2.frag.glsl``, rendered by OpenGL)
  with the thesis's 510 nm HL2 bake tinted by the translucency map;
* ``hl2-rgb``: the same shader with the per-channel RGB bake (beyond the thesis);
* ``lambertian``: the shader's Lambertian-translucency switch, the thesis's baseline (Fig. 3.10);
* ``multipole``: the bake's transport for exactly this sun direction, without the HL2 projection
  (:func:`realtime.translucency.bake.transmitted_radiance`, RGB; NumPy);
* ``hl2-rgb-numpy``: the RGB HL2 reconstruction in NumPy (the same numbers the shader gets).

The decomposition (each row of the report's table is one comparison):

(a) diffusion model vs path tracing: ``multipole`` against the reference; and (a') against
    ``reference-multipole``, the volume leaf path traced with the *multipole's* sigma (the HL2 bake's
    own medium): the diffusion approximation alone, without the difference between the two fits;
(b) HL2 projection: ``hl2-rgb-numpy`` against ``multipole`` (3 coefficients instead of the exact
    per-direction transport);
(c) the Lambertian baseline: ``lambertian`` against the reference;
(d) 510 nm luminance vs RGB bake: ``hl2-510nm`` and ``hl2-rgb`` each against the reference.

Per direction and comparison, all over the leaf interior: relMSE of the luminance (epsilon 1 % of the
reference's mean; per channel it would be swamped by the near-zero blue the leaf lets through),
FLIP (LDR, exposure from the reference) and mean CIEDE2000 (maps of
:func:`comparison.metrics.compare_images`),
the ratio of mean transmitted luminance (bias), and the
thesis's claim: the **fraction of leaf area whose transmitted radiance (luminance) is within 3 % of the
reference** (section 3.5.3), over leaf texels one texel inside the outline. Beside it the *noise
ceiling*: the fraction a perfect model would score against this reference's Monte Carlo noise,
``mean(erf(0.03 Y / (sigma sqrt 2)))``.

Also: the multipole's total R and T (:func:`~realtime.translucency.multipole.multipole_rt_total`)
against the path-traced infinite slab (:func:`reference.slab.slab_rt`) with *the same* coefficients,
for the default leaves (the multipole-fitted sigma of every species, green) and a thickness sweep.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comparison.suites import Threshold, threshold_failures
from scenes.colour import luminance

__all__ = ["score_key", "SUMMARY_LABELS", "LeafStudy", "QUICK_LEAF_STUDY", "FULL_LEAF_STUDY", "STUDIES", "leaf_section",
           "sun_vector", "COMPARISONS", "direction_reference_tasks", "direction_references", "study_reference_tasks",
           "leaf_point_scores", "POINT_SHADERS"]

#: (row name, test image, against) -- "reference" is the path tracer
COMPARISONS = (
    ("thesis: HL2 510 nm + tint", "hl2-510nm", "reference"),
    ("(d) HL2 RGB bake", "hl2-rgb", "reference"),
    ("(a) diffusion: per-direction multipole", "multipole", "reference"),
    ("(a') diffusion, same medium: per-direction multipole", "multipole", "reference-multipole"),
    ("(b) HL2 projection: 3 coefficients vs per-direction", "hl2-rgb-numpy", "multipole"),
    ("(c) Lambertian baseline", "lambertian", "reference"),
    # the ablation: against the reference's earlier isotropic medium (g = 0; a leaf one can see the sun
    # through), so that the old numbers stay reproducible beside the new ones
    ("ablation: thesis against the g = 0 reference", "hl2-510nm", "reference-isotropic"),
    ("ablation: per-direction multipole against the g = 0 reference", "multipole", "reference-isotropic"),
)
_TOLERANCE = 0.03
#: relMSE's epsilon, relative to the reference's mean over the leaf (the images are per unit sun
#: irradiance, ~0.01 /sr, so the harness's absolute epsilon of 1e-2 would swamp them)
_RELMSE_EPS = 0.01
#: the error maps show log2(real-time / reference), clipped at +-2 (a factor of 4 either way)
_MAP_STOPS = 2.0


#: the summary's label of each comparison (thresholds and the report use it)
SUMMARY_LABELS = {"hl2-510nm": "thesis", "hl2-rgb": "rgb", "multipole": "multipole",
                  "multipole vs reference-multipole": "multipole_same_medium",
                  "hl2-rgb-numpy vs multipole": "projection", "lambertian": "lambertian",
                  "hl2-510nm vs reference-isotropic": "thesis_g0_reference",
                  "multipole vs reference-isotropic": "multipole_g0_reference"}


def score_key(key: str, against: str) -> str:
    """The name of a comparison's scores in a row: the test image's name against the reference,
    ``"<test> vs <against>"`` otherwise."""
    return key if against == "reference" else f"{key} vs {against}"


def sun_vector(elevation_deg: float, azimuth_deg: float, side: str) -> np.ndarray:
    """Unit vector towards the sun in the leaf frame: ``elevation`` above the lit side's plane,
    ``azimuth`` from +u towards +v."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    z = math.sin(e) if side == "front" else -math.sin(e)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), z])


def _ring(side: str, offset: float) -> tuple:
    elevations = (90.0, 75.0, 60.0, 45.0, 30.0, 20.0, 10.0, 5.0)
    return tuple((e, (offset + 45.0 * k) % 360.0, side) for k, e in enumerate(elevations))


@dataclass(frozen=True)
class LeafStudy:
    """What the leaf experiment renders. ``directions``: (elevation deg, azimuth deg, lit side)."""

    species: str = "broadleaf"
    seed: int = 1
    resolution: int = 64
    spp: int = 8192
    directions: tuple = field(default_factory=lambda: _ring("front", 0.0) + _ring("back", 22.5))
    slab_thickness_mm: tuple = (0.05, 0.1, 0.17, 0.25, 0.35, 0.5)
    slab_spp: int = 1 << 16
    grid: int = 256
    thresholds: tuple = ()
    #: also path trace the g = 0 medium (``model="transport-isotropic"``), for the ablation rows
    ablation: bool = True
    #: samples per pixel of the forward-peaked reference (None: ``spp``); per sample its standard deviation
    #: is ~6 x that of the two g = 0 media (reference/leaf_paths.py), so a GPU run gives it more
    transport_spp: int | None = None
    #: sun zenith angles (deg) of the slab BRDF / BTDF plot (:func:`reference.slab.slab_btdf`)
    btdf_incidence_deg: tuple = (0.0, 30.0, 60.0)
    btdf_spp: int = 1 << 15


#: Bounds on what the approximations reach, measured by the quick study on the CPU box (llvm_ad_rgb,
#: 32x32 texels, 2048 spp, 4 directions, 2026-12-18) against the forward-peaked reference (HG g = 0.9;
#: its Monte Carlo noise is ~27 % per texel here, ~1.5 % on a leaf mean), with headroom for that noise;
#: a change of the shader, the bake, the tint, the material fit or the reference moves them out.
#: Measured: thesis relMSE 0.24, CIEDE2000 9.8 (FLIP 0.60 over the leaf: not gated), luminance ratio
#: 0.60 (the 510 nm bake tinted by the translucency map is darker than the path-traced leaf); HL2
#: projection against the per-direction multipole relMSE 0.24, ratio 1.12; the per-direction multipole
#: 0.98 x the reference (against the g = 0 reference it was 2.67 x: that excess was the isotropic
#: medium's see-through beam leaving away from the camera, not the diffusion model), and 2.32 x the
#: volume path traced with the multipole's own sigma (optical depth 1.7, single-scattering albedo
#: 0.52: too thin and too absorbing for diffusion); the path-traced slab transmits 1.88 x the
#: multipole's total T with the same sigma, mostly unscattered.
_QUICK_THRESHOLDS = (
    Threshold("thesis relmse_mean", max=0.5),
    Threshold("thesis ciede2000_mean_mean", max=14.0),
    Threshold("thesis luminance_ratio_median", min=0.45, max=0.75),
    Threshold("projection relmse_mean", max=0.5),
    Threshold("projection luminance_ratio_median", min=0.9, max=1.35),
    Threshold("multipole luminance_ratio_median", min=0.8, max=1.2),
    Threshold("multipole_same_medium luminance_ratio_median", min=1.8, max=2.9),
    Threshold("slab T_path/T_multipole", min=1.6, max=2.2),
)

#: The full study adds normal and 5-10 degree grazing suns. Measured with its 16 directions on the CPU box
#: (llvm_ad_rgb, 2026-12-18) at the quick study's 32x32 texels and 2048 spp (benchmarks/leaf_study_cpu.py;
#: the full 64x64 at 8192 spp takes hours there against the forward-peaked reference): thesis relMSE
#: 0.26, CIEDE2000 9.7, ratio 0.54; per-direction multipole ratio 0.96, same medium 2.08; slab 1.87;
#: HL2 projection ratio 1.01, relMSE 0.50 (0.61 at 64x64 in the 2026-12-13 run; 3.6-5.3 at 5 degrees:
#: the three lobes cannot follow the grazing falloff). All inside the quick study's bounds but the
#: projection's relMSE, which gets its own.
_FULL_THRESHOLDS = tuple(Threshold("projection relmse_mean", max=1.5) if t.metric == "projection relmse_mean" else t
                         for t in _QUICK_THRESHOLDS)

QUICK_LEAF_STUDY = LeafStudy(
    resolution=32, spp=2048, ablation=False, btdf_incidence_deg=(30.0,), btdf_spp=1 << 13,
    directions=((60.0, 30.0, "front"), (15.0, 200.0, "front"), (45.0, 120.0, "back"), (8.0, 300.0, "back")),
    slab_thickness_mm=(0.1, 0.17, 0.3), slab_spp=1 << 14, grid=128, thresholds=_QUICK_THRESHOLDS)
#: 16 directions at 32 x 32 texels (2.8 x 3.8 mm), 2048 spp, three references per direction (the
#: forward-peaked medium, the multipole's, the g = 0 ablation): ~28 % noise per texel against the
#: forward-peaked reference, 54 minutes on the 2-core CPU box while shared with other jobs (2026-12-18).
#: The 2026-12-13 setting (64 x 64 texels at 8192 spp, ~2 % noise against the g = 0 medium) would take
#: hours there now; benchmarks/gpu_leaf_references.py renders such references on a GPU.
FULL_LEAF_STUDY = LeafStudy(resolution=32, spp=2048, grid=128, thresholds=_FULL_THRESHOLDS)
STUDIES = {"quick": QUICK_LEAF_STUDY, "full": FULL_LEAF_STUDY}


# ----------------------------------------------------------------------------------------------------
# renders


def leaf_scene(textures, sun_dir, resolution: int, side_seen: str):
    """The catalogue's one-leaf scene with the texture square exactly in an orthographic view."""
    from scenes.catalogue import get_scene
    from scenes.scene import Camera, LeafQuad, Sun

    w_mm, l_mm = textures.size_mm
    w, length = w_mm / 1000.0, l_mm / 1000.0
    scene = get_scene("leaf")
    scene.leaves = [LeafQuad(petiole=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), normal=(0.0, 0.0, 1.0), width=w,
                             length=length)]
    centre = (0.0, 0.5 * length, 0.0)
    z = 10.0 if side_seen == "front" else -10.0  # far away: the shaders' view vector is the axis
    scene.cameras["ortho"] = Camera(position=(0.0, 0.5 * length, z), target=centre, up=(0.0, 1.0, 0.0),
                                    width=resolution, height=resolution, ortho_size=(w, length))
    scene.default_camera = "ortho"
    scene.sun = Sun(direction=tuple(float(v) for v in sun_dir), irradiance=(1.0, 1.0, 1.0))
    return scene


def render_realtime_leaf(textures, material, sun_dir, resolution: int, side_seen: str, **options) -> np.ndarray:
    """The real-time thesis shader's image of the study leaf (:func:`leaf_scene`) lit from ``sun_dir``
    and seen from ``side_seen``; ``options`` go to :class:`realtime.forward.RenderOptions`."""
    from realtime.forward import RenderOptions, render_scene
    from realtime.shadow import ShadowSettings

    scene = leaf_scene(textures, sun_dir, resolution, side_seen)
    img = render_scene(scene, camera="ortho", textures=textures, options=RenderOptions(
        leaf_shader="thesis", leaf_material=material, sky=False, ao=False, draw_branches=False,
        shadows=ShadowSettings(filter="off"), supersample=4, **options))[..., :3].astype(np.float64)
    return img[:, ::-1] if side_seen == "back" else img  # the back camera sees +u on its left


def _numpy_terms(textures, material, l: np.ndarray, hl2: dict) -> dict[str, np.ndarray]:
    """``multipole`` and ``hl2-rgb-numpy`` images (texture layout, per unit sun irradiance)."""
    from realtime.translucency.bake import transmitted_radiance
    from realtime.translucency.hl2 import hl2_weights

    lit = "front" if l[2] > 0 else "back"
    lts = np.array([l[0], l[1], abs(l[2])])
    mp = transmitted_radiance(textures, material, lts[None], mode="rgb", side=lit)[0].astype(np.float64)
    c = hl2["front_lit" if lit == "front" else "back_lit"].astype(np.float64)  # (3 basis, H, W, RGB)
    w = hl2_weights(lts)
    recon = np.einsum("i,ihwc->hwc", w, c) * max(lts[2], 0.0)
    return {"multipole": mp, "hl2-rgb-numpy": recon}


# ----------------------------------------------------------------------------------------------------
# scoring


def leaf_interior(alpha: np.ndarray) -> np.ndarray:
    """The texels inside the leaf's outline, one texel in from its edge (alpha > 0.5, eroded once)."""
    from scipy.ndimage import binary_erosion

    return binary_erosion(alpha > 0.5, iterations=1)


def _score(ref: np.ndarray, test: np.ndarray, ref_var: np.ndarray | None, dof: float | None,
           interior: np.ndarray) -> tuple[dict, dict]:
    from comparison.metrics import compare_images

    res = compare_images(ref, test, reference_variance=ref_var, variance_dof=dof)
    y_r, y_t = luminance(ref), luminance(test)
    yr, yt = y_r[interior], y_t[interior]

    log_ratio = np.log2(np.maximum(y_t, 1e-12) / np.maximum(y_r, 1e-12))
    eps = (_RELMSE_EPS * float(yr.mean())) ** 2
    relmse = float(np.mean((yt - yr) ** 2 / (yr ** 2 + eps)))
    # FLIP and CIEDE2000 over the leaf only: the empty background (about half the square) would
    # halve them
    out = {"relmse": relmse, "flip_ldr": float(res["maps"]["flip_ldr"][interior].mean()),
           "ciede2000_mean": float(res["maps"]["ciede2000"][interior].mean()),
           "within_3pct": float(np.mean(np.abs(yt - yr) <= _TOLERANCE * yr)),
           "luminance_ratio": float(yt.mean() / max(yr.mean(), 1e-30))}
    if ref_var is not None:
        from scipy.special import erf

        # the channels come from the same paths (R-G correlation ~0.97): bound the luminance's
        # standard deviation as fully correlated, sum_c w_c sd_c (a slightly lower ceiling)
        sd = luminance(np.sqrt(np.maximum(ref_var, 0.0)))[interior]
        out["within_3pct_noise_ceiling"] = float(np.mean(erf(_TOLERANCE * yr / np.maximum(sd, 1e-30) / math.sqrt(2))))
        out["reference_rel_sd_median"] = float(np.median(sd / np.maximum(yr, 1e-30)))
    return out, {"log2_ratio": np.where(interior, log_ratio, np.nan), "flip": res["maps"]["flip_ldr"]}


def _slab_table(study: LeafStudy, progress) -> dict:
    """Multipole totals against the path-traced slab, same coefficients (green, multipole fit)."""
    from realtime.translucency.multipole import multipole_rt_total
    from reference.slab import slab_rt
    from scenes.leaf_material import LEAF_MATERIALS, leaf_material

    rows = []
    species = sorted(LEAF_MATERIALS) if study.slab_spp >= (1 << 16) else [study.species]
    jobs = [(sp, leaf_material(sp).thickness_mm, "default") for sp in species]
    jobs += [(study.species, float(d), "sweep") for d in study.slab_thickness_mm]
    for k, (sp, d, kind) in enumerate(jobs):
        mat = leaf_material(sp)
        sa, ss = (float(np.atleast_1d(v)[1]) for v in mat.coefficients("rgb", model="multipole"))
        R_mp, T_mp = (float(v) for v in multipole_rt_total(sa, ss, d, mat.ior, mat.g))
        # the model's real source sits one transport length deep: a thinner slab puts it beyond the
        # far face, and T_d turns meaningless (negative)
        valid = d > 1.0 / (sa + ss * (1.0 - mat.g))
        pt = slab_rt(sa, ss, d, mat.ior, mat.g, spp=study.slab_spp, seed=11 + k)
        rows.append({"species": sp, "kind": kind, "thickness_mm": d, "sigma_a": sa, "sigma_s": ss,
                     "R_multipole": R_mp, "T_multipole": T_mp, "R_path": pt.R, "T_path": pt.T,
                     "R_path_err": pt.R_err, "T_path_err": pt.T_err, "multipole_valid": bool(valid),
                     "T_ratio": pt.T / T_mp if valid else None,   # None: JSON has no NaN
                     "R_ratio": pt.R / R_mp if valid else None})
        if progress is not None:
            progress(f"slab {sp} d = {d:.2f} mm", k + 1, len(jobs))
    return {"rows": rows, "channel": "G", "model": "multipole-fitted sigma"}


def _btdf_table(study: LeafStudy, material) -> dict:
    """The reference medium's slab BRDF and BTDF (green, the study's species, rough faces of the
    material's roughness), per incidence of :attr:`LeafStudy.btdf_incidence_deg`, beside a Lambertian
    transmitter of the same total (T / pi)."""
    from reference.slab import slab_btdf

    sa, ss = (float(np.atleast_1d(v)[1]) for v in material.coefficients("rgb", model="transport"))
    rows = []
    for k, th in enumerate(study.btdf_incidence_deg):
        b = slab_btdf(sa, ss, material.thickness_mm, material.ior, material.phase_g("transport"), float(th),
                      roughness=float(material.roughness), spp=study.btdf_spp, bins=9, seed=31 + k)
        rows.append({"theta_in_deg": float(th), "theta_deg": b.theta_deg.tolist(), "reflected": b.reflected.tolist(),
                     "transmitted": b.transmitted.tolist(), "reflected_err": b.reflected_err.tolist(),
                     "transmitted_err": b.transmitted_err.tolist(), "R": b.R, "T": b.T,
                     "lambertian_T": b.T / math.pi})
    return {"rows": rows, "channel": "G", "g": material.phase_g("transport"), "roughness": float(material.roughness)}


# ----------------------------------------------------------------------------------------------------
# pictures


def _save_figure(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from scenes.atomic import atomic_path

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _btdf_plot(out: Path, btdf: dict) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not btdf["rows"]:
        return {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for r in btdf["rows"]:
        th = np.asarray(r["theta_deg"])
        for ax, key in ((axes[0], "reflected"), (axes[1], "transmitted")):
            ax.errorbar(th, r[key], yerr=2 * np.asarray(r[f"{key}_err"]), fmt="-o", ms=3,
                        label=f"sun at {r['theta_in_deg']:g} deg")
        axes[1].axhline(r["lambertian_T"], ls=":", color="grey", lw=0.8)
    axes[0].set_yscale("log")
    axes[0].set_title(f"reflected (faces: Beckmann {btdf['roughness']:g}; the specular lobe, azimuthally "
                      f"averaged, rises to grazing)", fontsize=8)
    axes[1].set_title(f"transmitted (HG g = {btdf['g']:g}); dotted: Lambertian T / pi", fontsize=9)
    for ax in axes:
        ax.set_xlabel("view zenith from the normal, own side (deg)")
        ax.set_ylabel(f"radiance per unit irradiance (1/sr, {btdf['channel']})")
        ax.legend(fontsize=7)
    _save_figure(fig, out / "slab_btdf.png")
    return {"slab_btdf": "slab_btdf.png"}


def _png(path: Path, rgb: np.ndarray) -> str:
    from scenes.imageio import write_png

    return str(write_png(path, np.clip(rgb, 0.0, 1.0)))


def study_plots(out: Path, rows: list[dict], slab: dict) -> dict[str, str]:
    """The study's plots (per-direction scores, the slab check) written under ``out``: name -> file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, key, marker in (("thesis (HL2 510 nm)", "hl2-510nm", "o"), ("HL2 RGB", "hl2-rgb", "s"),
                              ("per-direction multipole", "multipole", "^"), ("Lambertian", "lambertian", "x")):
        for side, ls in (("front", "-"), ("back", "--")):
            pts = sorted((r["elevation_deg"], r["scores"][key]["relmse"], r["scores"][key]["within_3pct"])
                         for r in rows if r["side"] == side)
            if not pts:
                continue
            e, rm, w3 = zip(*pts)
            axes[0].plot(e, rm, ls, marker=marker, label=f"{name}, {side}-lit")
            axes[1].plot(e, w3, ls, marker=marker, label=f"{name}, {side}-lit")
    elevations = sorted({r["elevation_deg"] for r in rows})
    ceil = [np.mean([r["scores"]["hl2-510nm"].get("within_3pct_noise_ceiling", np.nan) for r in rows
                     if r["elevation_deg"] == e]) for e in elevations]
    axes[1].plot(elevations, ceil, ":", color="grey", label="noise ceiling")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("sun elevation above the lit side (deg)")
    axes[0].set_ylabel("relMSE against the path tracer")
    axes[1].set_xlabel("sun elevation above the lit side (deg)")
    axes[1].set_ylabel("leaf area within 3 % of the reference")
    axes[1].set_ylim(0, 1)
    axes[1].legend(fontsize=6, loc="upper right")
    _save_figure(fig, out / "error_vs_elevation.png")
    files["error_vs_elevation"] = "error_vs_elevation.png"

    sweep = [r for r in slab["rows"] if r["kind"] == "sweep" and r["multipole_valid"]]
    if sweep:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        d = [r["thickness_mm"] for r in sweep]
        ax.plot(d, [r["T_multipole"] for r in sweep], "-o", label="T multipole")
        ax.errorbar(d, [r["T_path"] for r in sweep], yerr=[2 * r["T_path_err"] for r in sweep], fmt="-s",
                    label="T path traced")
        ax.plot(d, [r["R_multipole"] for r in sweep], "-o", label="R multipole")
        ax.errorbar(d, [r["R_path"] for r in sweep], yerr=[2 * r["R_path_err"] for r in sweep], fmt="-s",
                    label="R path traced")
        ax.set_xlabel("slab thickness (mm)")
        ax.set_ylabel(f"total R, T ({slab['channel']}, same sigma)")
        ax.legend(fontsize=7)
        _save_figure(fig, out / "slab_sweep.png")
        files["slab_sweep"] = "slab_sweep.png"
    return files


# ----------------------------------------------------------------------------------------------------
# the section


def _summary(rows: list[dict]) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, label in SUMMARY_LABELS.items():
        if key not in rows[0]["scores"]:
            continue
        for metric in ("relmse", "flip_ldr", "ciede2000_mean", "within_3pct"):
            vals = [r["scores"][key][metric] for r in rows]
            out[f"{label} {metric}_mean"] = float(np.mean(vals))
        out[f"{label} luminance_ratio_median"] = float(np.median([r["scores"][key]["luminance_ratio"] for r in rows]))
    out["noise_ceiling_mean"] = float(np.mean([r["scores"]["hl2-510nm"].get("within_3pct_noise_ceiling", np.nan)
                                               for r in rows]))
    return out


_MODEL_OF = {"reference": "transport", "reference-multipole": "multipole", "reference-isotropic": "transport-isotropic"}


def direction_tag(elevation_deg: float, azimuth_deg: float, side: str) -> str:
    """The name of one sun direction's row and picture folder."""
    return f"{side}-e{elevation_deg:g}-a{azimuth_deg:g}"


def study_leaf(study: LeafStudy):
    """``(textures, material, volume mesh)`` of the study's leaf."""
    from reference.leaf import volume_leaf_mesh
    from scenes.leaf_material import leaf_material
    from scenes.textures import generate_leaf_textures

    textures = generate_leaf_textures(seed=study.seed, resolution=study.resolution, species=study.species)
    return textures, leaf_material(study.species), volume_leaf_mesh(textures, grid=study.grid)


def direction_reference_tasks(study: LeafStudy, textures, material, mesh, k: int) -> dict:
    """The path-traced references of direction ``k`` as :class:`comparison.executor.RenderTask` s,
    ``{model: task}``: the transport medium, the multipole's and (with ``study.ablation``) the g = 0
    medium. Seeded by the study's seed, the direction and the model, so a run elsewhere (a cluster
    worker, the GPU) gives the same images as one here, up to the variant's floating point."""
    from comparison.executor import RenderTask

    elev, azim, side = study.directions[k]
    l = sun_vector(elev, azim, side)
    seen = "back" if side == "front" else "front"
    models = ("transport", "multipole") + (("transport-isotropic",) if study.ablation else ())
    out = {}
    for j, model in enumerate(models):
        spp = int(study.transport_spp or study.spp) if model == "transport" else int(study.spp)
        out[model] = RenderTask(
            fn="comparison.executor:volume_leaf", label=f"leaf {direction_tag(elev, azim, side)} {model}",
            kwargs=dict(textures=textures, material=material, sun_direction=l, width=study.resolution,
                        height=study.resolution, spp=spp, camera=f"orthographic-{seen}", estimator="boundary-nee",
                        mesh=mesh, model=model, seed=study.seed * 7919 + 1000 * j + k))
    return out


def direction_references(study: LeafStudy, textures, material, mesh, k: int, executor=None) -> dict:
    """The references of :func:`direction_reference_tasks`, rendered by ``executor`` (None: in this
    process): ``{model: (mean, variance), "spp": {model: spp}}``."""
    from comparison.executor import InProcess

    executor = executor if executor is not None else InProcess()
    out: dict = {"spp": {}}
    for model, task in direction_reference_tasks(study, textures, material, mesh, k).items():
        arrays = executor.get(task)
        out[model] = (arrays["mean"], arrays["variance"])
        out["spp"][model] = int(task.kwargs["spp"])
    return out


#: the real-time (and NumPy) leaf models one leaf point can score (:func:`leaf_point_scores`)
POINT_SHADERS = ("hl2-510nm", "hl2-rgb", "lambertian", "multipole", "hl2-rgb-numpy")


def leaf_point_scores(textures, material, sun_dir, *, resolution: int, shader: str, reference: np.ndarray,
                      variance: np.ndarray, dof: float) -> dict:
    """One direction's comparison of the study (module docstring): ``shader`` (:data:`POINT_SHADERS`)
    against the path-traced ``reference`` of the leaf seen from its unlit side, scored over the leaf
    interior (relMSE, FLIP, CIEDE2000, within 3 %, luminance ratio, noise ceiling)."""
    l = np.asarray(sun_dir, dtype=np.float64)
    seen = "back" if l[2] > 0 else "front"
    if shader in ("hl2-510nm", "hl2-rgb"):
        test = render_realtime_leaf(textures, material, l, resolution, seen, hl2_mode=shader.split("-")[1])
    elif shader == "lambertian":
        test = render_realtime_leaf(textures, material, l, resolution, seen, translucency_model="lambertian")
    elif shader in ("multipole", "hl2-rgb-numpy"):
        from realtime.leaf_shading import hl2_maps

        test = _numpy_terms(textures, material, l, hl2_maps(textures, material, "rgb"))[shader]
    else:
        from scenes.errors import CanopyError

        raise CanopyError(f"leaf shader '{shader}': choose one of {', '.join(POINT_SHADERS)}")
    return _score(reference, test, variance, dof, leaf_interior(textures.alpha))[0]


def study_reference_tasks(study: LeafStudy) -> list:
    """Every reference task of the study (for :meth:`comparison.executor.Executor.prefetch`)."""
    textures, material, mesh = study_leaf(study)
    return [t for k in range(len(study.directions))
            for t in direction_reference_tasks(study, textures, material, mesh, k).values()]


def study_references(study: LeafStudy, *, progress=None, executor=None) -> dict:
    """Every direction's :func:`direction_references`, keyed by :func:`direction_tag` (what
    ``leaf_section(references=...)`` takes; :func:`save_references` writes it). ``executor``: where
    they render (:mod:`comparison.executor`; None: in this process)."""
    textures, material, mesh = study_leaf(study)
    if executor is not None:
        executor.prefetch(t for k in range(len(study.directions))
                          for t in direction_reference_tasks(study, textures, material, mesh, k).values())
    out = {}
    for k, (elev, azim, side) in enumerate(study.directions):
        if progress is not None:
            progress(f"leaf {direction_tag(elev, azim, side)}: reference", k, len(study.directions))
        out[direction_tag(elev, azim, side)] = direction_references(study, textures, material, mesh, k, executor)
    return out


def save_references(path: str | Path, refs: dict) -> Path:
    """Write :func:`study_references`' output as one compressed ``.npz`` (float32 images)."""
    import json as _json

    from scenes.atomic import atomic_path

    arrays = {"spp": np.frombuffer(_json.dumps({t: r["spp"] for t, r in refs.items()}).encode(), np.uint8)}
    for tag, r in refs.items():
        for model in r["spp"]:
            arrays[f"{tag}|{model}|mean"] = np.asarray(r[model][0], np.float32)
            arrays[f"{tag}|{model}|var"] = np.asarray(r[model][1], np.float32)
    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return Path(path)


def load_references(path: str | Path) -> dict:
    """Read :func:`save_references`' file back (float64 images)."""
    import json as _json

    with np.load(path) as z:
        spp = _json.loads(bytes(z["spp"]).decode())
        out = {tag: {"spp": s} for tag, s in spp.items()}
        for key in z.files:
            if key == "spp":
                continue
            tag, model, what = key.split("|")
            pair = out[tag].setdefault(model, [None, None])
            pair[0 if what == "mean" else 1] = z[key].astype(np.float64)
    return {t: {m: (tuple(v) if m != "spp" else v) for m, v in r.items()} for t, r in out.items()}


def leaf_section(out_dir: str | Path, *, study: LeafStudy = QUICK_LEAF_STUDY, progress=None,
                 references: dict | None = None, executor=None) -> dict:
    """Run the leaf experiment, write its pictures under ``out_dir/leaf/`` and return the report
    section (``rows`` per direction, ``summary``, ``slab``, ``plots``, ``thresholds``, ``passed``).
    ``references``: :func:`study_references` of this study rendered elsewhere (e.g. on a GPU,
    benchmarks/gpu_leaf_references.py); by default they are rendered by ``executor``
    (:mod:`comparison.executor`; None: in this process)."""
    from comparison.errormaps import diverging, heatmap
    from comparison.metrics import exposure_scale, tonemap
    from realtime.leaf_shading import hl2_maps
    from scenes.imageio import write_exr

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    d = out_dir / "leaf"
    textures, material, mesh = study_leaf(study)
    if references is None and executor is not None:  # a cluster starts them all now
        executor.prefetch(t for k in range(len(study.directions))
                          for t in direction_reference_tasks(study, textures, material, mesh, k).values())
    hl2 = hl2_maps(textures, material, "rgb")
    interior = leaf_interior(textures.alpha)
    rows = []
    timings = {"reference": 0.0, "realtime": 0.0, "numpy": 0.0}
    n_dir = len(study.directions)
    for k, (elev, azim, side) in enumerate(study.directions):
        l = sun_vector(elev, azim, side)
        seen = "back" if side == "front" else "front"
        tag = direction_tag(elev, azim, side)
        if progress is not None:
            progress(f"leaf {tag}: reference", k, n_dir)
        t = time.perf_counter()
        refs = references[tag] if references is not None else direction_references(
            study, textures, material, mesh, k, executor)
        (ref, var), (ref_mp, var_mp) = refs["transport"], refs["multipole"]
        if ref.shape[:2] != textures.alpha.shape or ref_mp.shape != ref.shape:
            from scenes.errors import CanopyError

            raise CanopyError(f"leaf study references for {tag}: {ref.shape[1]}x{ref.shape[0]} pixels, the study's "
                              f"leaf has {study.resolution}x{study.resolution} texels; render them with the same "
                              f"LeafStudy settings")
        ref_spp = refs["spp"]
        timings["reference"] += time.perf_counter() - t
        t = time.perf_counter()
        images = {
            "hl2-510nm": render_realtime_leaf(textures, material, l, study.resolution, seen, hl2_mode="510nm"),
            "hl2-rgb": render_realtime_leaf(textures, material, l, study.resolution, seen, hl2_mode="rgb"),
            "lambertian": render_realtime_leaf(textures, material, l, study.resolution, seen, translucency_model="lambertian"),
        }
        timings["realtime"] += time.perf_counter() - t
        t = time.perf_counter()
        images.update(_numpy_terms(textures, material, l, hl2))
        timings["numpy"] += time.perf_counter() - t
        images["reference"], images["reference-multipole"] = ref, ref_mp
        variances = {"reference": var, "reference-multipole": var_mp}
        if "transport-isotropic" in refs:
            images["reference-isotropic"], variances["reference-isotropic"] = refs["transport-isotropic"]
        scores, maps = {}, {}
        for _, key, against in COMPARISONS:
            if against not in images:
                continue
            name = score_key(key, against)
            dof = (refs["spp"].get(_MODEL_OF.get(against, ""), study.spp) - 1) if against in variances else None
            scores[name], maps[name] = _score(images[against], images[key], variances.get(against), dof, interior)
        s = exposure_scale(ref)
        files = {}

        def save(name: str, rgb: np.ndarray) -> str:  # noqa: B023 (used within this iteration only)
            return str(Path(_png(d / tag / f"{name}.png", rgb)).relative_to(out_dir))

        for key in ("reference", "reference-multipole", "reference-isotropic", "hl2-510nm", "hl2-rgb", "multipole",
                    "lambertian"):
            if key in images:
                files[key] = save(key, tonemap(images[key], scale=s))
        write_exr(d / tag / "reference.exr", ref)
        write_exr(d / tag / "reference_variance.exr", var, channels=("var.R", "var.G", "var.B"))
        write_exr(d / tag / "hl2-510nm.exr", images["hl2-510nm"])
        for key in ("hl2-510nm", "multipole", "lambertian"):
            lr = np.nan_to_num(maps[key]["log2_ratio"], nan=0.0)
            files[f"{key}_relerr"] = save(f"{key}_relerr", diverging(lr, limit=_MAP_STOPS))
        files["hl2-510nm_flip"] = save("hl2-510nm_flip", heatmap(maps["hl2-510nm"]["flip"], vmin=0.0, vmax=1.0))
        rows.append({"direction": tag, "elevation_deg": float(elev), "azimuth_deg": float(azim), "side": side,
                     "sun_direction": [float(v) for v in l], "camera": f"orthographic-{seen}", "scores": scores,
                     "images": files})
    if progress is not None:
        progress("leaf: multipole against the path-traced slab", n_dir, n_dir)
    t = time.perf_counter()
    slab = _slab_table(study, None)
    timings["slab"] = time.perf_counter() - t
    t = time.perf_counter()
    btdf = _btdf_table(study, material)
    timings["btdf"] = time.perf_counter() - t
    plots = study_plots(d, rows, slab)
    plots.update(_btdf_plot(d, btdf))
    summary = _summary(rows)
    default = next(r for r in slab["rows"] if r["kind"] == "default" and r["species"] == study.species)
    for key in ("T", "R"):
        v = default[f"{key}_ratio"]
        summary[f"slab {key}_path/{key}_multipole"] = float("nan") if v is None else float(v)
    failures = threshold_failures(study.thresholds, summary)
    timings["total"] = time.perf_counter() - t0
    return {
        "study": {"species": study.species, "seed": study.seed, "resolution": study.resolution, "spp": study.spp,
                  "transport_spp": int(ref_spp["transport"]),
                  "texel_mm": [textures.size_mm[0] / study.resolution, textures.size_mm[1] / study.resolution],
                  "directions": len(study.directions), "estimator": "boundary-nee", "grid": study.grid,
                  "reference_medium": f"transport: HG g = {material.phase_g('transport'):g} "
                                      f"(ablation g = 0: {'rendered' if 'transport-isotropic' in ref_spp else 'not rendered'})"},
        "rows": rows,
        "summary": summary,
        "metrics": summary,
        "slab": slab,
        "btdf": btdf,
        "plots": {k: f"leaf/{v}" for k, v in plots.items()},
        "thresholds": {th.metric: th.to_json() for th in study.thresholds},
        "failures": failures,
        "passed": not failures,
        "seconds": timings["total"],
        "timings_s": timings,
    }
