"""Per-species optical parameters of a leaf, shared by both renderers.

A leaf is modelled as the thesis does (Kusternig 2009, sections 3.5.2-3.5.3, after Habel et al.
2007): one homogeneous slab of tissue between two smooth dielectric faces, plus a Cook-Torrance
(Beckmann) specular lobe on the front (section 3.3.3). :class:`LeafMaterial` holds, per species:

==================  ==========================================================================
field               meaning, unit
==================  ==========================================================================
``thickness_mm``    default slab thickness d (mm): the lamina thickness between the veins
``ior``             refractive index of the tissue relative to air (both faces)
``g``               Henyey-Greenstein anisotropy of the tissue's phase function
``roughness``       Beckmann RMS slope m of the Cook-Torrance specular lobe
``sigma_a_rgb``     absorption coefficient per linear-RGB channel (1/mm)
``sigma_s_rgb``     scattering coefficient per channel (1/mm); reduced sigma_s' = sigma_s (1 - g)
``sigma_a_510``     absorption at 510 nm (1/mm): the thesis's single-wavelength HL2 bake
``sigma_s_510``     scattering at 510 nm (1/mm)
``target_*``        the total (R, T) at normal incidence the coefficients were fitted to
``transport_*``     sigma_a, sigma_s (1/mm) fitted to the same targets with *exact* transport
                    (adding-doubling), for path tracing the slab as a volume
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
* **g** = 0: the diffusion model only sees sigma_s' = sigma_s (1 - g); no measured phase function of
  leaf mesophyll was at hand, so the path-traced reference (:mod:`reference.slab`) uses the same
  isotropic medium the model assumes.
* **sigma_a, sigma_s**: *fitted*. ``realtime.translucency.multipole.fit_sigma`` solves
  ``multipole_rt_total(sigma_a, sigma_s, thickness_mm, ior, g) == (target_R, target_T)`` (Donner &
  Jensen's thin-slab multipole with the surfaces' Fresnel terms at normal incidence). This module may
  not import :mod:`realtime`, so the fitted numbers are written here; tests/test_multipole.py re-runs
  the fit and checks they agree (to 4 significant digits).

Two coefficient sets (read this before path tracing a leaf volume)
-----------------------------------------------------------------
The multipole-fitted leaves have a low single-scattering albedo (alpha' ~ 0.5 in green, ~ 0.06 in
blue) and an optical thickness of only ~1.7 (green): a large part of the light a real slab of that
kind transmits is *unscattered*, which the diffusion model does not represent (it turns all entering
light into a point source one transport length deep). Path-traced (reference.slab.slab_rt), the
multipole coefficients transmit about twice the target in green (0.20 instead of 0.11) and 30x in
blue. So :meth:`LeafMaterial.coefficients` offers two sets fitted to the *same* PROSPECT targets:

* ``model="multipole"`` (default): for the real-time HL2 bake (the thesis's model);
* ``model="transport"``: for a renderer that solves the radiative transfer exactly (Mitsuba's volpath
  on a homogeneous slab with dielectric faces): fitted by adding-doubling (``iadpython`` 0.5.3,
  Prahl; ``Sample(a, b, g, n, n_above=1, n_below=1, quad_pts=32).rt()`` = (R, T) total at normal
  incidence) and checked against ``slab_rt`` in tests/test_slab.py.

Either set reproduces the targets only in its own model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.errors import CanopyError

__all__ = ["LeafMaterial", "LEAF_MATERIALS", "MATERIAL_SPECIES", "leaf_material", "species_material"]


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
    chlorophyll_ug_cm2: float = 40.0  # PROSPECT-D Cab behind the targets

    def coefficients(self, mode: str = "rgb", model: str = "multipole") -> tuple[np.ndarray, np.ndarray]:
        """``(sigma_a, sigma_s)`` in 1/mm: arrays of 3 for ``"rgb"``, 0-d arrays for ``"510nm"``;
        ``model="multipole"`` (the diffusion fit, for the HL2 bake) or ``"transport"`` (the exact
        radiative-transfer fit, for path tracing the slab)."""
        if model not in ("multipole", "transport"):
            raise CanopyError(f"leaf material model '{model}' is unknown; use 'multipole' or 'transport'")
        pre = "" if model == "multipole" else "transport_"
        if mode == "rgb":
            return (np.asarray(getattr(self, pre + "sigma_a_rgb"), np.float64),
                    np.asarray(getattr(self, pre + "sigma_s_rgb"), np.float64))
        if mode == "510nm":
            return (np.asarray(getattr(self, pre + "sigma_a_510"), np.float64),
                    np.asarray(getattr(self, pre + "sigma_s_510"), np.float64))
        raise CanopyError(f"leaf material mode '{mode}' is unknown; use 'rgb' or '510nm'")

    def targets(self, mode: str = "rgb") -> tuple[np.ndarray, np.ndarray]:
        """The fitted-to total ``(R, T)`` at normal incidence for ``mode``."""
        if mode == "rgb":
            return np.asarray(self.target_R_rgb, np.float64), np.asarray(self.target_T_rgb, np.float64)
        if mode == "510nm":
            return np.asarray(self.target_R_510, np.float64), np.asarray(self.target_T_510, np.float64)
        raise CanopyError(f"leaf material mode '{mode}' is unknown; use 'rgb' or '510nm'")


# sigma values: fit_sigma(target_R, target_T, thickness_mm, ior=1.48, g=0) -- re-checked by
# tests/test_multipole.py::test_material_fit_reproduces_stored_coefficients.
# transport_sigma values: adding-doubling fit (iadpython, quad_pts=32) -- re-checked by
# tests/test_slab.py (path traced with slab_rt; re-fitted when iadpython is installed).
LEAF_MATERIALS: dict[str, LeafMaterial] = {
    "broadleaf": LeafMaterial(
        species="broadleaf", thickness_mm=0.17, ior=1.48, g=0.0, roughness=0.30,
        sigma_a_rgb=(7.3218, 4.8034, 11.980), sigma_s_rgb=(1.5410, 5.2841, 0.70060),
        sigma_a_510=7.0019, sigma_s_510=2.8878,
        target_R_rgb=(0.0548, 0.1139, 0.0424), target_T_rgb=(0.0377, 0.1075, 0.0038),
        target_R_510=0.0702, target_T_510=0.0521,
        transport_sigma_a_rgb=(14.506, 5.3256, 29.795), transport_sigma_s_rgb=(4.9911, 9.8181, 2.8074),
        transport_sigma_a_510=10.774, transport_sigma_s_510=7.3714, chlorophyll_ug_cm2=40.0),
    "maple": LeafMaterial(
        species="maple", thickness_mm=0.16, ior=1.48, g=0.0, roughness=0.35,
        sigma_a_rgb=(7.6827, 4.9461, 12.574), sigma_s_rgb=(1.8409, 5.7872, 0.76540),
        sigma_a_510=7.3585, sigma_s_510=3.1662,
        target_R_rgb=(0.0571, 0.1177, 0.0426), target_T_rgb=(0.0412, 0.1119, 0.0041),
        target_R_510=0.0715, target_T_510=0.0538,
        transport_sigma_a_rgb=(14.535, 5.3881, 31.121), transport_sigma_s_rgb=(5.7080, 10.558, 3.0531),
        transport_sigma_a_510=11.154, transport_sigma_s_510=7.9687, chlorophyll_ug_cm2=37.9),
    "beech": LeafMaterial(
        species="beech", thickness_mm=0.14, ior=1.48, g=0.0, roughness=0.20,
        sigma_a_rgb=(8.4581, 5.2555, 13.815), sigma_s_rgb=(2.6612, 7.0516, 0.90700),
        sigma_a_510=8.2150, sigma_s_510=3.8542,
        target_R_rgb=(0.0629, 0.1266, 0.0430), target_T_rgb=(0.0497, 0.1220, 0.0050),
        target_R_510=0.0743, target_T_510=0.0574,
        transport_sigma_a_rgb=(14.505, 5.5178, 34.051), transport_sigma_s_rgb=(7.5217, 12.370, 3.6052),
        transport_sigma_a_510=12.077, transport_sigma_s_510=9.4238, chlorophyll_ug_cm2=33.6),
}

MATERIAL_SPECIES = tuple(LEAF_MATERIALS)


def leaf_material(species: str) -> LeafMaterial:
    """The :class:`LeafMaterial` of ``species`` (one of :data:`MATERIAL_SPECIES`)."""
    try:
        return LEAF_MATERIALS[species]
    except KeyError:
        raise CanopyError(f"no leaf material for species '{species}'; known: {', '.join(MATERIAL_SPECIES)}") from None


def species_material(species: str) -> LeafMaterial:
    """The material of a leaf texture species (:data:`scenes.textures.LEAF_SPECIES`): its own where
    :data:`LEAF_MATERIALS` has one, else broadleaf's. The real-time thesis shader and the reference's
    specular leaf both take their roughness and ior from here, so they always agree."""
    return LEAF_MATERIALS.get(species, LEAF_MATERIALS["broadleaf"])
