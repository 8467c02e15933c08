"""Per-species optical parameters of a leaf, shared by both renderers.

A leaf is modelled as the thesis does (Kusternig 2009, sections 3.5.2-3.5.3, after Habel et al.
2007): one homogeneous slab of tissue between two smooth dielectric faces, plus a Cook-Torrance
(Beckmann) specular lobe on the front (section 3.3.3). :class:`LeafMaterial` holds, per species:

==================  ==========================================================================
field               meaning, unit
==================  ==========================================================================
``thickness_mm``    default slab thickness d (mm): the lamina thickness between the veins
``ior``             refractive index of the tissue relative to air (both faces)
``g``               anisotropy that goes with the multipole set (0: the diffusion model sees sigma_s' only)
``roughness``       Beckmann RMS slope m of the Cook-Torrance specular lobe
``sigma_a_rgb``     absorption coefficient per linear-RGB channel (1/mm)
``sigma_s_rgb``     scattering coefficient per channel (1/mm); reduced sigma_s' = sigma_s (1 - g)
``sigma_a_510``     absorption at 510 nm (1/mm): the thesis's single-wavelength HL2 bake
``sigma_s_510``     scattering at 510 nm (1/mm)
``target_*``        the total (R, T) at normal incidence the coefficients were fitted to
``transport_*``     sigma_a, sigma_s (1/mm) fitted to the same targets with *exact* transport
                    (adding-doubling), for path tracing the slab as a volume
``transport_g``     Henyey-Greenstein anisotropy of that medium (0.9, sources below)
``isotropic_*``     the same fit with g = 0: the ablation ``model="transport-isotropic"``
``prospect``        the PROSPECT-D inputs behind the targets
==================  ==========================================================================

Sources
-------
* **Target reflectance / transmittance** (``target_R_*``, ``target_T_*``): the PROSPECT-D leaf model
  (Feret et al. 2017, after Jacquemoud & Baret 1990) run with the ``prosail`` package 2.0.5,
  ``run_prospect(N=1.5, cab, car=8, cbrown=0, cw=0.01, cm=0.009, ant=0, prospect_version="D")``
  (N = 1.5 and Cab = 40 ug/cm^2 are the typical values of the research notes, which give R ~ 0.07,
  T ~ 0.05 at 510 nm and R ~ 0.15, T ~ 0.15 at 550 nm). The RGB channels are the means of R(lambda)
  and T(lambda) over 600-700 nm (R), 500-600 nm (G) and 400-500 nm (B); 510 nm is the value at
  510 nm. (A colorimetric D65 / sRGB conversion of the same spectra gives a *negative* blue
  transmittance -- the spectra are outside the sRGB gamut -- hence the band means.) Per species
  only the chlorophyll content differs: ``broadleaf`` keeps Cab = 40; for ``maple`` and ``beech``
  Cab was solved so that PROSPECT's green-band transmittance equals the lamina translucency of that
  species' procedural texture set (:mod:`scenes.textures`: 0.112 and 0.122), giving Cab = 37.9 and
  33.6. These are plausible leaves of those species, not measurements of them.
* **Thickness**: the lamina thickness of each species' procedural texture set (0.17 / 0.16 /
  0.14 mm), inside the 0.1-0.4 mm of broad leaves (thesis section 3.5.2: "a very thin ... medium").
* **ior** = 1.48: PROSPECT-D's refractive index of leaf material is 1.486 at 510 nm and 1.474 at
  550 nm (``prosail`` spectral library, ``nr``); within the 1.2-1.7 the thesis quotes from Bousquet
  et al. 2005 for the Cook-Torrance Fresnel term. One index for all species and channels.
* **roughness** (Beckmann m): the thesis (section 3.3.3, after Bousquet et al. 2005, "Leaf BRDF
  measurements and model for specular and diffuse components differentiation") gives 0.078-0.5
  across species. Chosen within that range, not measured: broadleaf 0.30 (generic), maple 0.35 (matt),
  beech 0.20 (its glossy, waxy cuticle).
* **g** = 0 for the *multipole* set: the diffusion model only sees sigma_s' = sigma_s (1 - g), so its
  coefficients are stated with an isotropic phase function (sigma_s = sigma_s').
* **transport_g** = 0.9 (Henyey-Greenstein) for the *transport* set, the medium the path-traced
  reference (:mod:`reference.leaf`, :mod:`reference.slab`) scatters in. Light in the mesophyll
  scatters at cell-wall / air interfaces, strongly forward-peaked; measured leaf transmission is close
  to Lambertian, with at most a mild forward peak (Walter-Shea & Norman 1991, "Leaf optical
  properties", in Myneni & Ross (eds.), *Photon-Vegetation Interactions*, section 2.2.3; Breece &
  Holmes 1971; Brakke, Smith & Harnden 1989). No measured HG g of leaf mesophyll was at hand; 0.9 is
  a typical value for soft biological tissue (Prahl 1988, PhD dissertation, conclusions of the
  phase-function chapter: HG g = 0.92 measured on human dermis; Jacques 2013, "Optical properties of
  biological tissues: a review", Phys. Med. Biol. 58, R37: tissues mostly between about 0.8 and
  0.95). The check that it gives a *leaf* is the measured one above: path traced
  (:func:`reference.slab.slab_btdf`, tests/test_slab.py) the slab's transmitted radiance stays
  within +-25 % of its mean over view zenith 0-60 degrees for incidence at 0, 30 and 60 degrees, and
  the unscattered (see-through) part exp(-(sigma_a + sigma_s) d) is below 1 % of T in every channel
  (below 5e-4 here, broadleaf blue 4.1e-4; by the same bound the g = 0 medium's was 67-71 % of the green
  and 92-96 % of the red transmittance). The value is a stand-in chosen to meet those two measured
  properties, not a measurement of mesophyll: at g = 0.85 the blue beam is 0.86-0.98 % of T, just
  inside the bound, at 0.8 it is 4-5 %; 0.9 leaves a margin of about 25.
* **sigma_a, sigma_s**: *fitted*, per RGB channel and at 510 nm, to the targets:

  - ``model="multipole"`` (``sigma_*``): :func:`scenes.multipole.fit_sigma` solves
    ``multipole_rt_total(sigma_a, sigma_s, thickness_mm, ior, g=0) == (target_R, target_T)`` (Donner &
    Jensen's thin-slab multipole with the surfaces' Fresnel terms at normal incidence): the real-time
    HL2 bake's medium (the thesis's model, section 3.5.3);
  - ``model="transport"`` (``transport_sigma_*``, with ``transport_g``): adding-doubling (``iadpython``,
    Prahl; ``Sample(a, b, g, n, n_above=1, n_below=1, quad_pts=32).rt()`` = total (R, T) at normal
    incidence) -- exact radiative transfer, the medium a path tracer solves;
  - ``model="transport-isotropic"`` (``isotropic_sigma_*``): the same fit with g = 0, the reference
    before the forward-peaked medium; kept as an ablation so that earlier numbers stay reproducible.
    Fitted this way the lamina is only 2.6 optical depths thick in green: most of what it transmits
    is a see-through beam, which no real leaf shows.

  :func:`from_prospect` runs PROSPECT-D and all three fits; :data:`LEAF_MATERIALS` holds its output for
  the three bundled species (tests/test_leaf_material.py regenerates them to 4 significant digits),
  and tests/test_slab.py path traces the transport sets (Mitsuba) and a NumPy random walk against
  the targets: independent of the adding-doubling fit.

Either set reproduces the targets only in its own model: the multipole-fitted leaves have a low
single-scattering albedo and a small optical depth, and path traced they transmit about twice the
target in green (reference.slab.slab_rt; the leaf study's slab table).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from scenes.errors import CanopyError

__all__ = ["LeafMaterial", "LEAF_MATERIALS", "MATERIAL_SPECIES", "MATERIAL_MODELS", "PROSPECT_DEFAULTS",
           "PROSPECT_RANGES", "RGB_BANDS_NM", "leaf_material", "as_leaf_material", "species_material", "from_prospect",
           "prospect_targets", "fit_transport", "load_material", "save_material"]

#: the coefficient sets a :class:`LeafMaterial` carries (see the module docstring)
MATERIAL_MODELS = ("multipole", "transport", "transport-isotropic")
#: wavelength bands (nm, half open) whose mean R(lambda), T(lambda) stand for the R, G, B channels
RGB_BANDS_NM = ((600.0, 700.0), (500.0, 600.0), (400.0, 500.0))
#: the thesis's single wavelength (section 3.5.4)
WAVELENGTH_510_NM = 510.0
#: PROSPECT-D inputs (Feret et al. 2017): structure N, contents in ug/cm^2 (cab, car, ant), brown
#: pigment fraction (cbrown), equivalent water thickness and dry-matter content in g/cm^2 (cw, cm)
PROSPECT_DEFAULTS = {"N": 1.5, "cab": 40.0, "car": 8.0, "ant": 0.0, "cbrown": 0.0, "cw": 0.01, "cm": 0.009}
#: valid ranges of the inputs (inclusive): N >= 1 by PROSPECT's definition (layers of a plate model),
#: contents non-negative; the upper bounds are well beyond measured leaves (LOPEX / ANGERS ranges)
PROSPECT_RANGES = {"N": (1.0, 4.0), "cab": (0.0, 200.0), "car": (0.0, 60.0), "ant": (0.0, 60.0),
                   "cbrown": (0.0, 1.0), "cw": (0.0, 0.2), "cm": (0.0, 0.1)}
_RANGES = {"thickness_mm": (1e-3, 5.0), "ior": (1.0, 3.0), "roughness": (1e-3, 1.0), "g": (0.0, 0.99)}
_AD_QUAD_PTS = 32
_FIT_TOL = 1e-6


@dataclass(frozen=True)
class LeafMaterial:
    species: str
    thickness_mm: float
    ior: float
    g: float
    roughness: float
    sigma_a_rgb: tuple[float, float, float]
    sigma_s_rgb: tuple[float, float, float]
    sigma_a_510: float
    sigma_s_510: float
    target_R_rgb: tuple[float, float, float]
    target_T_rgb: tuple[float, float, float]
    target_R_510: float
    target_T_510: float
    transport_sigma_a_rgb: tuple[float, float, float]
    transport_sigma_s_rgb: tuple[float, float, float]
    transport_sigma_a_510: float
    transport_sigma_s_510: float
    #: Henyey-Greenstein anisotropy of the transport set's medium (module docstring: its source)
    transport_g: float = 0.9
    #: the transport fit with g = 0 (the ablation ``model="transport-isotropic"``)
    isotropic_sigma_a_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    isotropic_sigma_s_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    isotropic_sigma_a_510: float = 0.0
    isotropic_sigma_s_510: float = 0.0
    chlorophyll_ug_cm2: float = 40.0  # PROSPECT-D Cab behind the targets
    #: the PROSPECT-D inputs behind the targets, as (name, value) pairs (:data:`PROSPECT_DEFAULTS`)
    prospect: tuple[tuple[str, float], ...] = ()

    def _prefix(self, model: str) -> str:
        if model not in MATERIAL_MODELS:
            raise CanopyError(f"leaf material model '{model}' is unknown; use "
                              f"{', '.join(repr(m) for m in MATERIAL_MODELS)}")
        return {"multipole": "", "transport": "transport_", "transport-isotropic": "isotropic_"}[model]

    def coefficients(self, mode: str = "rgb", model: str = "multipole") -> tuple[np.ndarray, np.ndarray]:
        """``(sigma_a, sigma_s)`` in 1/mm: arrays of 3 for ``"rgb"``, 0-d arrays for ``"510nm"``;
        ``model`` one of :data:`MATERIAL_MODELS`: ``"multipole"`` (the diffusion fit, for the HL2 bake),
        ``"transport"`` (exact radiative transfer with :attr:`transport_g`, for path tracing the slab)
        or ``"transport-isotropic"`` (the same with g = 0: the ablation). Their phase function's
        anisotropy is :meth:`phase_g`."""
        pre = self._prefix(model)
        if mode == "rgb":
            return (np.asarray(getattr(self, pre + "sigma_a_rgb"), np.float64),
                    np.asarray(getattr(self, pre + "sigma_s_rgb"), np.float64))
        if mode == "510nm":
            return (np.asarray(getattr(self, pre + "sigma_a_510"), np.float64),
                    np.asarray(getattr(self, pre + "sigma_s_510"), np.float64))
        raise CanopyError(f"leaf material mode '{mode}' is unknown; use 'rgb' or '510nm'")

    def phase_g(self, model: str = "multipole") -> float:
        """The Henyey-Greenstein anisotropy that goes with ``coefficients(mode, model)``."""
        self._prefix(model)
        return float(self.transport_g) if model == "transport" else float(self.g) if model == "multipole" else 0.0

    def targets(self, mode: str = "rgb") -> tuple[np.ndarray, np.ndarray]:
        """The fitted-to total ``(R, T)`` at normal incidence for ``mode``."""
        if mode == "rgb":
            return np.asarray(self.target_R_rgb, np.float64), np.asarray(self.target_T_rgb, np.float64)
        if mode == "510nm":
            return np.asarray(self.target_R_510, np.float64), np.asarray(self.target_T_510, np.float64)
        raise CanopyError(f"leaf material mode '{mode}' is unknown; use 'rgb' or '510nm'")

    def unscattered_fraction(self, mode: str = "rgb", model: str = "transport") -> np.ndarray:
        """The see-through part of the total transmittance at normal incidence: the ballistic beam
        through both smooth faces with its internal reflections, ``(1 - F)^2 e^-tau / (1 - F^2 e^-2 tau)``
        (``F`` the faces' normal-incidence Fresnel reflectance, ``tau = (sigma_a + sigma_s) d``), over
        the target ``T``. At most ``exp(-tau) / T``, the bound the tests hold the media to."""
        from scenes.multipole import fresnel_dielectric

        sa, ss = self.coefficients(mode, model)
        F = fresnel_dielectric(1.0, self.ior)
        e = np.exp(-(sa + ss) * self.thickness_mm)
        return (1.0 - F) ** 2 * e / (1.0 - F * F * e * e) / self.targets(mode)[1]


# ----------------------------------------------------------------------------------------------------
# PROSPECT-D and the fits


def _check_range(name: str, value, lo: float, hi: float, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CanopyError(f"leaf material: {name} = {value!r} must be a finite number in [{lo:g}, {hi:g}]{unit}")
    if not lo <= value <= hi:
        raise CanopyError(f"leaf material: {name} = {value:g} is outside its valid range [{lo:g}, {hi:g}]{unit}")
    return float(value)


def prospect_targets(*, N: float, cab: float, car: float, ant: float, cbrown: float, cw: float,
                     cm: float) -> dict[str, np.ndarray | float]:
    """Total leaf ``R``, ``T`` at normal incidence from PROSPECT-D (Feret et al. 2017) through the
    ``prosail`` package (optional extra ``canopy[prospect]``): band means over :data:`RGB_BANDS_NM`
    (``R_rgb``, ``T_rgb``) and the values at 510 nm (``R_510``, ``T_510``)."""
    try:
        import prosail
    except ImportError:
        raise CanopyError("PROSPECT-D needs the 'prosail' package: pip install 'canopy[prospect]'") from None
    wl, R, T = prosail.run_prospect(N, cab, car, cbrown, cw, cm, ant=ant, prospect_version="D")
    wl, R, T = (np.asarray(v, np.float64) for v in (wl, R, T))
    bands = [(wl >= lo) & (wl < hi) for lo, hi in RGB_BANDS_NM]
    i510 = int(np.argmin(np.abs(wl - WAVELENGTH_510_NM)))
    return {"R_rgb": np.array([R[b].mean() for b in bands]), "T_rgb": np.array([T[b].mean() for b in bands]),
            "R_510": float(R[i510]), "T_510": float(T[i510])}


def _ad_rt(sigma_a: float, sigma_s: float, thickness_mm: float, ior: float, g: float) -> tuple[float, float]:
    try:
        import iadpython
    except ImportError:
        raise CanopyError("the transport fit needs the 'iadpython' package: pip install 'canopy[prospect]'") from None
    st = sigma_a + sigma_s
    smp = iadpython.Sample(a=sigma_s / st, b=st * thickness_mm, g=g, n=ior, n_above=1.0, n_below=1.0,
                           quad_pts=_AD_QUAD_PTS)
    R, T = smp.rt()[:2]
    return float(R), float(T)


def fit_transport(R_target: float, T_target: float, *, thickness_mm: float, ior: float, g: float,
                  x0: tuple[float, float] | None = None) -> tuple[float, float]:
    """``(sigma_a, sigma_s)`` in 1/mm of the homogeneous slab (smooth faces of index ``ior`` in air,
    Henyey-Greenstein ``g``) whose exact total ``(R, T)`` at normal incidence are the targets: solved
    by least squares in log space on adding-doubling (Prahl's ``iadpython``). Raises
    :class:`CanopyError` when no slab of that thickness and index reaches the targets."""
    from scipy.optimize import least_squares

    if x0 is None:  # a diffusion-like start: absorption from T, scattering scaled by 1 / (1 - g)
        x0 = (max(-math.log(max(T_target, 1e-6)) / thickness_mm, 0.1), 10.0 / (1.0 - g))

    def resid(p):
        sa, ss = np.exp(p)
        return np.array(_ad_rt(sa, ss, thickness_mm, ior, g)) - [R_target, T_target]

    sol = least_squares(resid, np.log(np.asarray(x0, np.float64)), xtol=1e-13, ftol=1e-13, max_nfev=400)
    if np.max(np.abs(sol.fun)) > _FIT_TOL:
        raise CanopyError(f"no slab of d = {thickness_mm:g} mm, ior = {ior:g}, g = {g:g} reaches R = {R_target:.4g}, "
                          f"T = {T_target:.4g} (residual {np.max(np.abs(sol.fun)):.1e}); change the thickness or "
                          f"the PROSPECT inputs")
    sa, ss = np.exp(sol.x)
    return float(sa), float(ss)


def _fit_multipole(R: float, T: float, thickness_mm: float, ior: float) -> tuple[float, float]:
    from scenes.multipole import fit_sigma

    try:
        return fit_sigma(R, T, thickness_mm, ior, 0.0)
    except ValueError:
        raise CanopyError(f"the multipole slab of d = {thickness_mm:g} mm, ior = {ior:g} cannot reach R = {R:.4g}, "
                          f"T = {T:.4g}; change the thickness or the PROSPECT inputs") from None


def _sig(x: float, digits: int = 5) -> float:
    return float(f"{x:.{digits}g}")


def from_prospect(*, N: float, cab: float, car: float, ant: float, cbrown: float, cw: float, cm: float,
                  thickness_mm: float, ior: float = 1.48, roughness: float = 0.3, g: float = 0.9,
                  species: str = "custom") -> LeafMaterial:
    """A :class:`LeafMaterial` from PROSPECT-D inputs (see :data:`PROSPECT_DEFAULTS` for their units):
    RGB band means and 510 nm targets (:func:`prospect_targets`), then all three coefficient sets
    fitted to them -- the multipole (:func:`scenes.multipole.fit_sigma`, g = 0), the transport set with
    Henyey-Greenstein ``g`` and its isotropic ablation (:func:`fit_transport`). ``thickness_mm`` is the
    lamina thickness d (mm), ``ior`` the tissue's index, ``roughness`` the cuticle's Beckmann m. Values
    are kept to 5 significant digits and the targets to 1e-4, as stored. Bad input raises a one-line :class:`CanopyError`
    naming the parameter and its valid range, before PROSPECT runs."""
    inputs = {k: _check_range(k, v, *PROSPECT_RANGES[k], " (PROSPECT-D)")
              for k, v in dict(N=N, cab=cab, car=car, ant=ant, cbrown=cbrown, cw=cw, cm=cm).items()}
    d = _check_range("thickness_mm", thickness_mm, *_RANGES["thickness_mm"], " mm")
    ior = _check_range("ior", ior, *_RANGES["ior"])
    roughness = _check_range("roughness", roughness, *_RANGES["roughness"], " (Beckmann m)")
    g = _check_range("g", g, *_RANGES["g"], " (Henyey-Greenstein)")
    if not isinstance(species, str) or not species:
        raise CanopyError(f"leaf material: species = {species!r} must be a non-empty name")
    tg = prospect_targets(**inputs)
    # targets to 1e-4 (absolute): far below PROSPECT's own error against measured leaves (RMSE ~ 0.01-0.02,
    # Feret et al. 2017), and the precision the bundled materials were first fitted at
    R_rgb, T_rgb = (tuple(round(float(v), 4) for v in tg[k]) for k in ("R_rgb", "T_rgb"))
    R_510, T_510 = round(tg["R_510"], 4), round(tg["T_510"], 4)
    targets = list(zip(R_rgb, T_rgb)) + [(R_510, T_510)]
    sets = {}
    for name, fit in (("multipole", lambda R, T: _fit_multipole(R, T, d, ior)),
                      ("transport", lambda R, T: fit_transport(R, T, thickness_mm=d, ior=ior, g=g)),
                      ("isotropic", lambda R, T: fit_transport(R, T, thickness_mm=d, ior=ior, g=0.0))):
        sets[name] = [tuple(_sig(v) for v in fit(R, T)) for R, T in targets]
    kw = {}
    for name, pre in (("multipole", ""), ("transport", "transport_"), ("isotropic", "isotropic_")):
        pairs = sets[name]
        kw[pre + "sigma_a_rgb"] = tuple(p[0] for p in pairs[:3])
        kw[pre + "sigma_s_rgb"] = tuple(p[1] for p in pairs[:3])
        kw[pre + "sigma_a_510"], kw[pre + "sigma_s_510"] = pairs[3]
    return LeafMaterial(species=species, thickness_mm=d, ior=ior, g=0.0, roughness=roughness,
                        target_R_rgb=R_rgb, target_T_rgb=T_rgb, target_R_510=R_510, target_T_510=T_510,
                        transport_g=g, chlorophyll_ug_cm2=inputs["cab"], prospect=tuple(inputs.items()), **kw)


# ----------------------------------------------------------------------------------------------------
# material files


def save_material(material: LeafMaterial, path: str | os.PathLike) -> Path:
    """Write ``material`` as a TOML file (atomically) that :func:`load_material` and a scene file's
    ``[leaf_textures] material = "..."`` read."""
    import tomli_w

    from scenes.atomic import write_text

    data = {"format": "canopy-leaf-material", "version": 1}
    for f in fields(LeafMaterial):
        v = getattr(material, f.name)
        if f.name == "prospect":
            if v:
                data["prospect"] = {k: float(x) for k, x in v}
        else:
            data[f.name] = list(v) if isinstance(v, tuple) else v
    text = "# Canopy leaf material (scenes.leaf_material): PROSPECT-D targets and the fitted slab media\n"
    return write_text(path, text + tomli_w.dumps(data))


#: keys a material file may leave out (the rest are required, the isotropic set included)
_OPTIONAL_KEYS = ("chlorophyll_ug_cm2", "prospect")


def _material_fields(data: dict) -> dict:
    """A material file's table checked key by key (types, ranges, targets that a slab can have)."""
    default = LEAF_MATERIALS["broadleaf"]
    kw: dict = {}
    for name, value in data.items():
        ref = getattr(default, name)
        if name == "prospect":
            if not isinstance(value, dict) or set(value) - set(PROSPECT_RANGES):
                raise CanopyError(f"[prospect] must be a table of {sorted(PROSPECT_RANGES)}")
            kw[name] = tuple((k, _check_range(f"prospect.{k}", v, *PROSPECT_RANGES[k])) for k, v in value.items())
        elif isinstance(ref, str):
            if not isinstance(value, str) or not value:
                raise CanopyError(f"{name} must be a non-empty string, got {value!r}")
            kw[name] = value
        elif isinstance(ref, tuple):
            if (not isinstance(value, list) or len(value) != 3
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                               and x >= 0 for x in value)):
                raise CanopyError(f"{name} must be a list of 3 non-negative numbers, got {value!r}")
            kw[name] = tuple(float(x) for x in value)
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise CanopyError(f"{name} must be a non-negative number, got {value!r}")
            kw[name] = float(value)
    missing = sorted(f.name for f in fields(LeafMaterial) if f.name not in kw and f.name not in _OPTIONAL_KEYS)
    if missing:
        raise CanopyError(f"missing key(s) {missing}")
    for name in ("thickness_mm", "ior", "roughness"):
        _check_range(name, kw[name], *_RANGES[name])
    _check_range("g", kw["g"], *_RANGES["g"], " (Henyey-Greenstein)")
    _check_range("transport_g", kw["transport_g"], *_RANGES["g"], " (Henyey-Greenstein)")
    for suffix in ("rgb", "510"):
        R, T = np.atleast_1d(kw[f"target_R_{suffix}"]), np.atleast_1d(kw[f"target_T_{suffix}"])
        if np.any(R + T >= 1.0) or np.any(R > 1.0):
            raise CanopyError(f"target_R_{suffix} + target_T_{suffix} = {(R + T).tolist()}: a leaf absorbs, so "
                              f"R + T must stay below 1")
    for pre in ("", "transport_", "isotropic_"):
        for suffix in ("rgb", "510"):
            if np.any(np.atleast_1d(kw[f"{pre}sigma_a_{suffix}"]) + np.atleast_1d(kw[f"{pre}sigma_s_{suffix}"]) <= 0):
                raise CanopyError(f"{pre}sigma_a_{suffix} + {pre}sigma_s_{suffix} must be positive (1/mm)")
    return kw


def load_material(path: str | os.PathLike) -> LeafMaterial:
    """Read a material file of :func:`save_material`; errors name the file and the key."""
    from scenes.tomlfile import read_toml

    path = Path(path)
    data = read_toml(path, missing="no such leaf material file; write one with 'canopy material fit ... --out FILE'")
    if data.pop("format", None) != "canopy-leaf-material" or data.pop("version", None) != 1:
        raise CanopyError(f"{path}: not a Canopy leaf material (format = 'canopy-leaf-material', version = 1 "
                          f"expected); write one with 'canopy material fit'")
    known = {f.name: f for f in fields(LeafMaterial)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise CanopyError(f"{path}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    try:
        kw = _material_fields(data)
    except CanopyError as exc:
        raise CanopyError(f"{path}: {str(exc).removeprefix('leaf material: ')}") from None
    return LeafMaterial(**kw)


# ----------------------------------------------------------------------------------------------------
# the bundled species


#: from_prospect(N=1.5, cab, car=8, ant=0, cbrown=0, cw=0.01, cm=0.009, thickness_mm, ior=1.48, roughness,
#: g=0.9) -- regenerated by tests/test_leaf_material.py; path traced by tests/test_slab.py
def _prospect(*, cab: float) -> tuple[tuple[str, float], ...]:
    return tuple({**PROSPECT_DEFAULTS, "cab": cab}.items())


LEAF_MATERIALS: dict[str, LeafMaterial] = {
    "broadleaf": LeafMaterial(
        species="broadleaf", thickness_mm=0.17, ior=1.48, g=0.0, roughness=0.3,
        sigma_a_rgb=(7.3218, 4.8034, 11.98), sigma_s_rgb=(1.541, 5.2841, 0.70058),
        sigma_a_510=7.0019, sigma_s_510=2.8878,
        target_R_rgb=(0.0548, 0.1139, 0.0424), target_T_rgb=(0.0377, 0.1075, 0.0038),
        target_R_510=0.0702, target_T_510=0.0521,
        transport_sigma_a_rgb=(10.211, 3.9452, 23.439), transport_sigma_s_rgb=(65.835, 92.71, 55.151),
        transport_sigma_a_510=7.4721, transport_sigma_s_510=81.346, transport_g=0.9,
        isotropic_sigma_a_rgb=(14.506, 5.3256, 29.795), isotropic_sigma_s_rgb=(4.991, 9.8181, 2.8074),
        isotropic_sigma_a_510=10.774, isotropic_sigma_s_510=7.3714,
        chlorophyll_ug_cm2=40.0, prospect=_prospect(cab=40.0)),
    "maple": LeafMaterial(
        species="maple", thickness_mm=0.16, ior=1.48, g=0.0, roughness=0.35,
        sigma_a_rgb=(7.6827, 4.9461, 12.574), sigma_s_rgb=(1.8409, 5.7872, 0.76537),
        sigma_a_510=7.3585, sigma_s_510=3.1662,
        target_R_rgb=(0.0571, 0.1177, 0.0426), target_T_rgb=(0.0412, 0.1119, 0.0041),
        target_R_510=0.0715, target_T_510=0.0538,
        transport_sigma_a_rgb=(10.166, 4.0173, 24.377), transport_sigma_s_rgb=(72.418, 99.149, 59.288),
        transport_sigma_a_510=7.7427, transport_sigma_s_510=87.11, transport_g=0.9,
        isotropic_sigma_a_rgb=(14.535, 5.3881, 31.121), isotropic_sigma_s_rgb=(5.708, 10.558, 3.0531),
        isotropic_sigma_a_510=11.154, isotropic_sigma_s_510=7.9687,
        chlorophyll_ug_cm2=37.9, prospect=_prospect(cab=37.9)),
    "beech": LeafMaterial(
        species="beech", thickness_mm=0.14, ior=1.48, g=0.0, roughness=0.2,
        sigma_a_rgb=(8.4581, 5.2555, 13.815), sigma_s_rgb=(2.6612, 7.0516, 0.90698),
        sigma_a_510=8.215, sigma_s_510=3.8542,
        target_R_rgb=(0.0629, 0.1266, 0.043), target_T_rgb=(0.0497, 0.122, 0.005),
        target_R_510=0.0743, target_T_510=0.0574,
        transport_sigma_a_rgb=(10.065, 4.1753, 26.466), transport_sigma_s_rgb=(88.414, 114.92, 68.499),
        transport_sigma_a_510=8.4033, transport_sigma_s_510=101.13, transport_g=0.9,
        isotropic_sigma_a_rgb=(14.505, 5.5178, 34.051), isotropic_sigma_s_rgb=(7.5217, 12.37, 3.6052),
        isotropic_sigma_a_510=12.077, isotropic_sigma_s_510=9.4238,
        chlorophyll_ug_cm2=33.6, prospect=_prospect(cab=33.6)),
}

MATERIAL_SPECIES = tuple(LEAF_MATERIALS)


def leaf_material(species: str) -> LeafMaterial:
    """The :class:`LeafMaterial` of ``species`` (one of :data:`MATERIAL_SPECIES`)."""
    try:
        return LEAF_MATERIALS[species]
    except KeyError:
        raise CanopyError(f"no leaf material for species '{species}'; known: {', '.join(MATERIAL_SPECIES)}") from None


def as_leaf_material(material, *, what: str = "leaf material") -> LeafMaterial:
    """``material`` itself when it is a :class:`LeafMaterial`, the species' material for a species name
    (:func:`leaf_material`); anything else is a :class:`CanopyError` naming ``what``."""
    if isinstance(material, LeafMaterial):
        return material
    if isinstance(material, str):
        return leaf_material(material)
    raise CanopyError(f"{what} {material!r}: give a scenes.leaf_material.LeafMaterial or a species name")


def species_material(species: str) -> LeafMaterial:
    """The material of a leaf texture species (:data:`scenes.textures.LEAF_SPECIES`): its own where
    :data:`LEAF_MATERIALS` has one, else broadleaf's. The real-time thesis shader and the reference's
    specular leaf both take their roughness and ior from here, so they always agree."""
    return LEAF_MATERIALS.get(species, LEAF_MATERIALS["broadleaf"])
